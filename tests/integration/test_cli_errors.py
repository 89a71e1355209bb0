"""Bad input gives one line naming the problem and exit 2 (usage/input) or 1 (runtime)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet_harness import free_port, zenfleet

pytestmark = pytest.mark.integration

GOOD = """
name = "t"
[world]
size = [4.0, 4.0]
dt = 0.05
duration = 5.0
[[agents]]
id = "a1"
start = [1.0, 1.0, 0.0]
goal = [3.0, 3.0]
"""


def _one_line_error(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    assert ": error: " in lines[0]
    return lines[0]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("name = 't'\n[world\n", "invalid TOML"),
        (GOOD.replace("size = [4.0, 4.0]", 'size = "big"'), "world.size"),
        (GOOD.replace("dt = 0.05", "dt = 0.05\nspeed = 3"), "world.speed"),
        (GOOD.replace('name = "t"\n', ""), "name"),
        (GOOD.replace("start = [1.0, 1.0, 0.0]\n", ""), "agents[0].start"),
        (GOOD.replace('id = "a1"', 'id = "bad id!"'), "agents[0].id"),
    ],
    ids=["syntax", "wrong-type", "unknown-key", "missing-name", "missing-start", "bad-id"],
)
def test_world_rejects_a_malformed_scenario(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = zenfleet("world", "--scenario", str(path))
    assert result.returncode == 2
    line = _one_line_error(result.stderr)
    assert "bad.toml" in line and expected in line


def test_world_rejects_a_missing_scenario_file(tmp_path: Path) -> None:
    result = zenfleet("world", "--scenario", str(tmp_path / "nope.toml"))
    assert result.returncode == 2
    assert "nope.toml" in _one_line_error(result.stderr)


def test_an_unknown_scenario_name_lists_the_built_ins() -> None:
    result = zenfleet("world", "--scenario", "no-such-scenario")
    assert result.returncode == 2
    line = _one_line_error(result.stderr)
    assert "no-such-scenario" in line and "default" in line


@pytest.mark.parametrize("verb", ["router", "world", "agent", "up", "scenarios"])
def test_an_unknown_option_is_a_usage_error(verb: str) -> None:
    result = zenfleet(verb, "--no-such-option")
    assert result.returncode == 2
    assert "--no-such-option" in _one_line_error(result.stderr)


def test_an_unknown_verb_is_a_usage_error() -> None:
    result = zenfleet("fly")
    assert result.returncode == 2
    assert "fly" in _one_line_error(result.stderr)


@pytest.mark.parametrize(
    "args",
    [["agent", "--id", "a1"], ["world", "--scenario", "default"]],
    ids=["agent", "world"],
)
def test_an_unreachable_router_is_a_runtime_error(args: list[str]) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    result = zenfleet(*args, "--connect", endpoint)
    assert result.returncode == 1
    line = _one_line_error(result.stderr)
    assert endpoint in line and "router" in line


def test_a_bad_agent_id_is_a_usage_error() -> None:
    result = zenfleet("agent", "--id", "a/b")
    assert result.returncode == 2
    assert "a/b" in _one_line_error(result.stderr)


def test_a_bad_endpoint_is_a_usage_error() -> None:
    result = zenfleet("agent", "--id", "a1", "--connect", "127.0.0.1:7447")
    assert result.returncode == 2
    assert "127.0.0.1:7447" in _one_line_error(result.stderr)


@pytest.mark.parametrize(
    ("count", "reason"),
    [("400", "400 bodies would cover 84 % of the 10 x 6 m arena"), ("5000", "at most 4096")],
)
def test_up_refuses_more_agents_than_the_arena_holds_before_starting_anything(
    count: str, reason: str, tmp_path: Path
) -> None:
    result = zenfleet("up", "--agents", count, "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert reason in _one_line_error(result.stderr)
    assert not (tmp_path / "out" / "logs").exists()


def test_scenarios_lists_the_default() -> None:
    result = zenfleet("scenarios")
    assert result.returncode == 0
    assert any(line.startswith("default ") for line in result.stdout.splitlines())


def test_up_refuses_a_non_tcp_listen_endpoint_before_starting_anything() -> None:
    result = zenfleet("up", "--listen", "udp/127.0.0.1:7447")
    assert result.returncode == 2
    assert "udp/127.0.0.1:7447" in _one_line_error(result.stderr)


def test_a_start_on_an_obstacle_is_a_one_line_warning_not_an_error(tmp_path: Path) -> None:
    path = tmp_path / "on-wall.toml"
    wall = '[[obstacles]]\ntype = "segment"\nstart = [1.0, 0.0]\nend = [1.0, 2.0]\n'
    path.write_text(GOOD + wall)
    result = zenfleet("bench", "--scenario", str(path), "--seeds", "1", "--quiet")
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [
        f"zenfleet bench: warning: {path}: agents[0].start: agent 'a1' overlaps obstacles[0] "
        "(segment)"
    ]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (("world", "--rate", "1e-10"), "--rate: expected a float in [0.001, 10000]"),
        (("up", "--rate", "1e5"), "--rate: expected a float in [0.001, 10000]"),
        (("agent", "--id", "a1", "--sensor-timeout", "700"), "expected a float in [0.05, 600]"),
        (("agent", "--id", "a1", "--goal-tolerance", "1e6"), "expected a float in [0.01, 10]"),
        (("spawn", "--count", "1000000"), "--count: expected an int <= 1000"),
        (("operator", "fleet", "--ack-timeout", "1e300"), "expected a float <= 1e+09"),
        (("agent", "--id", "a1", "--namespace", "a/*"), "invalid namespace 'a/*'"),
        (("up", "--out", "/etc/passwd"), "--out /etc/passwd: not a directory"),
        (("up", "--listen", "tcp/127.0.0.1:\u00b2"), "up supports tcp/HOST:PORT endpoints"),
    ],
    ids=[
        "world-rate",
        "up-rate",
        "sensor-timeout",
        "goal-tolerance",
        "spawn-count",
        "ack-timeout",
        "namespace",
        "up-out-file",
        "up-port-digits",
    ],
)
def test_out_of_range_flags_are_one_line_usage_errors(argv: tuple[str, ...], expected: str) -> None:
    result = zenfleet(*argv, timeout_s=60)
    assert result.returncode == 2, result.stderr
    assert expected in _one_line_error(result.stderr)


@pytest.mark.parametrize(
    ("words", "expected"),
    [
        (("goto", "a1", "x", "1"), "bad number 'x' for X"),
        (("enable", "a1", "flying"), "enable.layer: expected one of drive, dtg, oa"),
        (("logs", "a/b"), "invalid agent id 'a/b'"),
        (("collect", "--chunk", "200000"), "--chunk 200000: an agent answers at most"),
        (("collect", "a/b"), "invalid target"),
    ],
    ids=["goto-number", "enable-layer", "logs-id", "collect-chunk", "collect-target"],
)
def test_operator_input_errors_come_before_the_router(
    words: tuple[str, ...], expected: str
) -> None:
    # No router listens there: bad input is still bad input (exit 2), found before connecting.
    result = zenfleet("operator", *words, "--connect", f"tcp/127.0.0.1:{free_port()}")
    assert result.returncode == 2, result.stderr
    assert expected in _one_line_error(result.stderr)
