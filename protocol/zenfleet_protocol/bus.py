"""The Zenoh bus: one helper turns flags (and environment variables) into a ``zenoh.Config``.

Every zenfleet process takes ``--connect EP`` (repeatable), ``--listen EP`` (repeatable),
``--zenoh-config FILE.json5`` and ``--namespace NS``. Environment variables
``ZENFLEET_CONNECT`` / ``ZENFLEET_LISTEN`` (comma-separated endpoints), ``ZENFLEET_ZENOH_CONFIG``
and ``ZENFLEET_NAMESPACE`` give the same settings; flags win over the environment, and both
win over the config file.

Defaults work on one machine with nothing else running: processes are Zenoh *clients* of a
router at ``tcp/127.0.0.1:7447`` (peer mode would build an N² mesh), and multicast scouting
is off so that parallel runs on one host never discover each other by accident.
"""

from __future__ import annotations

import argparse
import json
import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import zenoh

from zenfleet_protocol.process import RuntimeFailure, StopFlag, UsageError, stop_on_signals

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
Mode = Literal["client", "peer", "router"]


class BusError(RuntimeError):
    """The bus could not be configured or reached; the message is one readable line."""


class BusConfigError(BusError):
    """The bus settings themselves are wrong (bad endpoint, unreadable config file)."""


@dataclass(frozen=True, slots=True)
class BusOptions:
    """Resolved bus settings of one process."""

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: Path | None = None
    namespace: str | None = None

    @classmethod
    def from_args(
        cls, args: argparse.Namespace, env: Mapping[str, str] | None = None
    ) -> BusOptions:
        """Combine parsed flags (see :func:`add_bus_arguments`) with the environment."""
        env = os.environ if env is None else env

        def endpoints(flag: Sequence[str] | None, var: str) -> tuple[str, ...]:
            if flag:
                return tuple(flag)
            return tuple(ep.strip() for ep in env.get(var, "").split(",") if ep.strip())

        config = args.zenoh_config or env.get("ZENFLEET_ZENOH_CONFIG") or None
        namespace = args.namespace or env.get("ZENFLEET_NAMESPACE") or None
        return cls(
            connect=endpoints(args.connect, "ZENFLEET_CONNECT"),
            listen=endpoints(args.listen, "ZENFLEET_LISTEN"),
            zenoh_config=Path(config) if config else None,
            namespace=namespace,
        )

    def describe(self) -> str:
        """Where this process connects or listens, for one-line messages."""
        if self.connect:
            return ", ".join(self.connect)
        if self.listen:
            return ", ".join(self.listen)
        if self.zenoh_config is not None:
            return f"the endpoints of {self.zenoh_config}"
        return DEFAULT_ENDPOINT


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the four bus flags every zenfleet process accepts."""
    group = parser.add_argument_group("Zenoh bus")
    group.add_argument(
        "--connect",
        action="append",
        metavar="EP",
        help=f"router to connect to, repeatable (default {DEFAULT_ENDPOINT}; env ZENFLEET_CONNECT)",
    )
    group.add_argument(
        "--listen",
        action="append",
        metavar="EP",
        help="endpoint to listen on, repeatable (env ZENFLEET_LISTEN)",
    )
    group.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a Zenoh json5 config file (zenohd-compatible; env ZENFLEET_ZENOH_CONFIG)",
    )
    group.add_argument(
        "--namespace",
        metavar="NS",
        help="Zenoh namespace isolating this fleet's keys (env ZENFLEET_NAMESPACE)",
    )


def _is_endpoint(endpoint: str) -> bool:
    proto, sep, address = endpoint.partition("/")
    return bool(sep and proto and address) and proto.isalnum()


def make_config(options: BusOptions, *, mode: Mode = "client") -> zenoh.Config:
    """Build the ``zenoh.Config`` for ``options``.

    The file (if any) is the base; ``mode``, endpoints, namespace and the scouting switch are
    then inserted. A client with no endpoint at all connects to :data:`DEFAULT_ENDPOINT`; a
    router with no listen endpoint listens there.
    """
    for endpoint in (*options.connect, *options.listen):
        if not _is_endpoint(endpoint):
            raise BusConfigError(
                f"invalid endpoint {endpoint!r}: expected PROTO/ADDRESS, e.g. {DEFAULT_ENDPOINT}"
            )
    if options.zenoh_config is not None:
        if not options.zenoh_config.is_file():
            raise BusConfigError(f"{options.zenoh_config}: no such Zenoh config file")
        try:
            config = zenoh.Config.from_file(str(options.zenoh_config))
        except zenoh.ZError as exc:
            raise BusConfigError(
                f"{options.zenoh_config}: invalid Zenoh config: {_first_line(exc)}"
            ) from None
    else:
        config = zenoh.Config()
    file_sets_mode = options.zenoh_config is not None and _config_has(config, "mode")
    if not file_sets_mode:
        config.insert_json5("mode", json.dumps(mode))
    if options.zenoh_config is None:
        config.insert_json5("scouting/multicast/enabled", "false")
    connect = list(options.connect)
    listen = list(options.listen)
    from_file = options.zenoh_config is not None
    if mode == "client" and not connect and not from_file:
        connect = [DEFAULT_ENDPOINT]
    if mode == "router" and not listen and not from_file:
        listen = [DEFAULT_ENDPOINT]
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if options.namespace:
        try:
            config.insert_json5("namespace", json.dumps(options.namespace))
        except zenoh.ZError:
            # Zenoh's own error is a multi-line JSON5 dump; the rule it enforces is this.
            raise BusConfigError(
                f"invalid namespace {options.namespace[:80]!r}: expected a key expression "
                "without wildcards or empty chunks, e.g. fleet-1 or site/fleet-1"
            ) from None
    return config


def _config_has(config: zenoh.Config, key: str) -> bool:
    try:
        return config.get_json(key) not in (None, "null")
    except zenoh.ZError:
        return False


_SOURCE_PATH = re.compile(r"\s+at \S+\.rs:\d+\.?")
_OS_ERROR = re.compile(r"([A-Za-z][^:\[\]]*?) \(os error \d+\)")


def _first_line(exc: BaseException) -> str:
    """A Zenoh error as one line for a person: the innermost OS error when there is one
    ("Address already in use"), never the Rust source paths Zenoh appends."""
    text = str(exc).strip().splitlines()
    line = _SOURCE_PATH.sub("", text[0]) if text else type(exc).__name__
    os_error = _OS_ERROR.search(line)
    return os_error.group(1) if os_error else line


def serve(
    options: BusOptions,
    body: Callable[[zenoh.Session, StopFlag], None],
    *,
    mode: Mode = "client",
) -> None:
    """Open the session, route SIGINT/SIGTERM to a StopFlag, and run ``body(session, stop)``.

    Bus problems become the CLI's error types: bad settings are a UsageError (exit 2), an
    unreachable router or an unbindable endpoint a RuntimeFailure (exit 1).
    """
    try:
        with stop_on_signals(StopFlag()) as stop, open_session(options, mode=mode) as session:
            body(session, stop)
    except BusConfigError as exc:
        raise UsageError(str(exc)) from None
    except BusError as exc:
        raise RuntimeFailure(str(exc)) from None


@contextmanager
def open_session(options: BusOptions, *, mode: Mode = "client") -> Iterator[zenoh.Session]:
    """Open a Zenoh session for ``options`` and always close it.

    Raises :class:`BusError` with one readable line when the router cannot be reached or the
    listen endpoint cannot be bound.
    """
    config = make_config(options, mode=mode)
    try:
        session = zenoh.open(config)
    except zenoh.ZError as exc:
        where = options.describe()
        if mode == "router":
            raise BusError(f"cannot listen on {where}: {_first_line(exc)}") from None
        raise BusError(
            f"cannot reach a Zenoh router at {where} (is `zenfleet router` running?)"
        ) from None
    try:
        yield session
    finally:
        session.close()
