"""``zenfleet monitor`` rejects bad arguments with one line and exit 2; a runtime problem is one
line and exit 1. Run in-process (``main(argv)``); nothing here needs a router."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleet_harness import free_port
from zenfleet_operator.monitor_cli import main

# A loopback port nobody listens on: connecting fails at once, never reaching a real router.
DEAD = ["--connect", f"tcp/127.0.0.1:{free_port()}"]


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("zenfleet monitor: error: ")
    return lines[0]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([], "no sink"),
        (["--save", "x.txt"], "must end in .rrd"),
        (["--serve", "--grpc-port", "0"], "port in 1..65535"),
        (["--serve", "--web-port", "http"], "expected a port number"),
        (["--serve", "--grpc-port", "9999", "--web-port", "9999"], "must differ"),
        (["--save", "a.rrd", "--recording-id", "a b"], "--recording-id"),
        (["--save", "a.rrd", "--name", "x/y"], "invalid agent id"),
        (["--save", "a.rrd", "--status-every", "-1"], "positive"),
        (["--save", "a.rrd", "--connect", "nonsense"], "invalid endpoint"),
        (["--frobnicate"], "unrecognized arguments"),
    ],
)
def test_usage_errors(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    argv = [a.replace("a.rrd", str(tmp_path / "a.rrd")) for a in argv]
    try:
        code = main([*argv, *DEAD])
    except SystemExit as exc:  # argparse
        code = exc.code
    assert code == 2
    assert expected in one_line(capsys.readouterr().err)
    assert not (tmp_path / "a.rrd").exists()  # nothing created for a refused command


def test_an_unreachable_router_is_exit_1(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["--save", str(tmp_path / "a.rrd"), *DEAD]) == 1
    assert "cannot reach a Zenoh router" in one_line(capsys.readouterr().err)


@pytest.fixture
def busy_port() -> Iterator[int]:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield int(sock.getsockname()[1])


def test_a_web_port_in_use_is_exit_1(busy_port: int, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--serve", "--grpc-port", str(free_port()), "--web-port", str(busy_port), *DEAD]
    assert main(argv) == 1
    assert f"cannot listen on 127.0.0.1:{busy_port}" in one_line(capsys.readouterr().err)


_TOKENS = st.sampled_from(
    ["--save", "--grpc-port", "--web-port", "--recording-id", "--name", "--status-every",
     "--bind", "--rays", "--stats", "x.rrd", "x", "0", "-3", "65536", "1e9", "", "--", "@",
     "é", "--log-level", "LOUD"]
)  # fmt: skip


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(argv=st.lists(_TOKENS, max_size=6))
def test_random_arguments_never_crash(
    argv: list[str],
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    try:
        code = main([*argv, *DEAD])
    except SystemExit as exc:
        code = exc.code
    assert code in (1, 2)
    one_line(capsys.readouterr().err)


def test_spawn_without_a_display_is_exit_1(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["--spawn", "--spawn-port", str(free_port()), *DEAD]) == 1
    line = one_line(capsys.readouterr().err)
    assert "the native viewer cannot start: no DISPLAY" in line
