"""Where the Rerun web viewer listens and how a browser is pointed at it (no rerun import, so
``zenfleet up`` can check its port flags without loading the SDK)."""

from __future__ import annotations

import argparse
from typing import Final
from urllib.parse import quote

DEFAULT_GRPC_PORT: Final = 9876
DEFAULT_WEB_PORT: Final = 9090
DEFAULT_SPAWN_PORT: Final = 9877


def port_number(text: str) -> int:
    """An argparse ``type=``: a TCP port 1..65535, with a one-line error."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text[:40]!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port in 1..65535, got {text[:40]!r}")
    return value


def client_host(bind: str) -> str:
    """The address a browser on this machine uses for a server bound to ``bind``."""
    return "127.0.0.1" if bind in ("0.0.0.0", "::", "") else bind


def grpc_url(host: str, port: int, path: str) -> str:
    """``rerun+http://HOST:PORT/PATH``: ``proxy`` for the SDK's server, ``relay`` for the
    rerun CLI's (``rerun --serve-web FILE``)."""
    return f"rerun+http://{host}:{port}/{path}"


def web_viewer_url(host: str, web_port: int, data_url: str) -> str:
    """The page that opens the web viewer on ``data_url`` (without ``?url=`` it shows only
    Rerun's welcome page)."""
    return f"http://{host}:{web_port}/?url={quote(data_url, safe='')}"
