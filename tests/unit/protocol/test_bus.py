from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from zenfleet_protocol.bus import (
    DEFAULT_ENDPOINT,
    BusConfigError,
    BusError,
    BusOptions,
    add_bus_arguments,
    make_config,
    open_session,
)


def _parse(*argv: str, env: dict[str, str] | None = None) -> BusOptions:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    return BusOptions.from_args(parser.parse_args(argv), env or {})


def _get(config: object, key: str) -> object:
    return json.loads(config.get_json(key))  # type: ignore[attr-defined]


def test_default_is_a_client_of_the_local_router_without_multicast() -> None:
    config = make_config(_parse())
    assert _get(config, "mode") == "client"
    assert _get(config, "connect/endpoints") == [DEFAULT_ENDPOINT]
    assert _get(config, "scouting/multicast/enabled") is False


def test_a_router_listens_on_the_default_endpoint() -> None:
    config = make_config(_parse(), mode="router")
    assert _get(config, "mode") == "router"
    assert _get(config, "listen/endpoints") == [DEFAULT_ENDPOINT]


def test_flags_are_repeatable_and_win_over_the_environment() -> None:
    env = {"ZENFLEET_CONNECT": "tcp/10.0.0.1:7447", "ZENFLEET_NAMESPACE": "envns"}
    options = _parse("--connect", "tcp/127.0.0.1:1", "--connect", "tcp/127.0.0.1:2", env=env)
    assert options.connect == ("tcp/127.0.0.1:1", "tcp/127.0.0.1:2")
    assert options.namespace == "envns"
    config = make_config(options)
    assert _get(config, "connect/endpoints") == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"]
    assert _get(config, "namespace") == "envns"


def test_the_environment_gives_comma_separated_endpoints() -> None:
    options = _parse(env={"ZENFLEET_CONNECT": " tcp/127.0.0.1:1 ,tcp/127.0.0.1:2,"})
    assert options.connect == ("tcp/127.0.0.1:1", "tcp/127.0.0.1:2")


def test_a_config_file_is_the_base(tmp_path: Path) -> None:
    path = tmp_path / "client.json5"
    path.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:9999"] } }')
    config = make_config(_parse("--zenoh-config", str(path)))
    assert _get(config, "connect/endpoints") == ["tcp/127.0.0.1:9999"]


@pytest.mark.parametrize("endpoint", ["127.0.0.1:7447", "tcp/", "/x", "t cp/a:1"])
def test_bad_endpoints_are_config_errors(endpoint: str) -> None:
    with pytest.raises(BusConfigError, match="invalid endpoint"):
        make_config(_parse("--connect", endpoint))


@pytest.mark.parametrize("namespace", ["a/*", "a//b", "/a", "a/", "a?b", "**"])
def test_bad_namespaces_are_one_line_config_errors(namespace: str) -> None:
    with pytest.raises(BusConfigError) as info:
        make_config(_parse("--namespace", namespace))
    assert str(info.value).startswith(f"invalid namespace {namespace!r}: expected a key")
    assert "\n" not in str(info.value)


def test_a_nested_namespace_is_fine() -> None:
    assert _get(make_config(_parse("--namespace", "site/fleet-1")), "namespace") == "site/fleet-1"


def test_a_missing_or_broken_config_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(BusConfigError, match="no such Zenoh config file"):
        make_config(_parse("--zenoh-config", str(tmp_path / "missing.json5")))
    broken = tmp_path / "broken.json5"
    broken.write_text("{ mode: ")
    with pytest.raises(BusConfigError, match="invalid Zenoh config"):
        make_config(_parse("--zenoh-config", str(broken)))


def test_an_unreachable_router_is_one_readable_line(unused_tcp_endpoint: str) -> None:
    with pytest.raises(BusError) as info, open_session(_parse("--connect", unused_tcp_endpoint)):
        pass
    assert str(info.value) == (
        f"cannot reach a Zenoh router at {unused_tcp_endpoint} (is `zenfleet router` running?)"
    )


@pytest.fixture
def unused_tcp_endpoint() -> str:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"tcp/127.0.0.1:{port}"


def test_namespaces_isolate_two_fleets_on_one_router(unused_tcp_endpoint: str) -> None:
    from zenfleet_protocol.channels import Inbox

    router = BusOptions(listen=(unused_tcp_endpoint,))
    with open_session(router, mode="router"):
        got: dict[str, Inbox[bytes]] = {"A": Inbox(1000), "B": Inbox(1000)}
        with (
            open_session(BusOptions(connect=(unused_tcp_endpoint,), namespace="A")) as a,
            open_session(BusOptions(connect=(unused_tcp_endpoint,), namespace="B")) as b,
        ):
            subs = [
                a.declare_subscriber("zenfleet/x", lambda s: got["A"].put(s.payload.to_bytes())),
                b.declare_subscriber("zenfleet/x", lambda s: got["B"].put(s.payload.to_bytes())),
            ]
            seen: dict[str, list[bytes]] = {"A": [], "B": []}
            for name, session in (("A", a), ("B", b)):
                # Publish until our own subscriber hears it: subscriptions propagate asynchronously.
                for _ in range(100):
                    session.put("zenfleet/x", name.encode())
                    if got[name].wait(0.05):
                        seen[name] += got[name].drain()
                        break
            seen["A"] += got["A"].drain()
            seen["B"] += got["B"].drain()
            for sub in subs:
                sub.undeclare()
    assert seen["A"] and set(seen["A"]) == {b"A"}
    assert seen["B"] and set(seen["B"]) == {b"B"}
