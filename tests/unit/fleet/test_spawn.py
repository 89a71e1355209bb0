"""``zenfleet spawn``: ids, backoff, and the checks made before any agent starts."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet import spawn
from zenfleet.spawn import Backoff, agent_ids, build_parser, make_plan
from zenfleet_protocol.process import StopFlag, UsageError


def _plan(*argv: str) -> spawn.SpawnPlan:
    args, agent_args = build_parser().parse_known_args(list(argv))
    return make_plan(args, agent_args)


def test_ids_are_prefix_and_number_from_first() -> None:
    assert agent_ids("b", 3) == ("b1", "b2", "b3")
    assert agent_ids("robot-", 2, first=0) == ("robot-0", "robot-1")


@pytest.mark.parametrize(
    ("prefix", "folder"), [("g0-", "spawn-g0-"), ("b", "spawn-b-"), ("-", "spawn-agents-")]
)
def test_the_default_folder_has_one_dash_after_the_prefix(prefix: str, folder: str) -> None:
    plan = _plan("--count", "1", "--prefix", prefix)
    assert plan.out.parent == Path("out") and plan.out.name.startswith(folder)
    assert "--" not in plan.out.name


def test_an_invalid_prefix_is_a_usage_error_naming_it() -> None:
    with pytest.raises(UsageError, match="--prefix 'a/'"):
        agent_ids("a/", 1)


def test_backoff_doubles_up_to_its_cap() -> None:
    backoff = Backoff(initial_s=0.5, max_s=4.0)
    assert [backoff.delay_s(n) for n in range(1, 7)] == [0.5, 1.0, 2.0, 4.0, 4.0, 4.0]
    assert backoff.delay_s(0) == 0.0


@given(
    initial=st.floats(0.01, 10.0),
    cap=st.floats(10.0, 100.0),
    failures=st.integers(1, 10_000),
)
def test_backoff_is_monotonic_and_bounded(initial: float, cap: float, failures: int) -> None:
    backoff = Backoff(initial_s=initial, max_s=cap)
    assert initial <= backoff.delay_s(failures) <= cap
    assert backoff.delay_s(failures) <= backoff.delay_s(failures + 1)


def test_plan_passes_bus_flags_and_agent_options_to_every_agent(tmp_path: Path) -> None:
    plan = _plan(
        "--count", "2", "--prefix", "b", "--connect", "tcp/10.0.0.1:7447",
        "--namespace", "ns1", "--controller", "apf", "--out", str(tmp_path),
        "--log-dir", str(tmp_path / "memory"),
    )  # fmt: skip
    assert list(plan.agent_argv) == ["b1", "b2"]
    assert plan.agent_argv["b2"] == (
        "agent", "--id", "b2", "--connect", "tcp/10.0.0.1:7447", "--namespace", "ns1",
        "--controller", "apf", "--log-dir", str(tmp_path / "memory"),
    )  # fmt: skip
    assert plan.out == tmp_path


def test_zenoh_config_with_id_gives_each_agent_its_own_file(tmp_path: Path) -> None:
    for agent in ("a1", "a2"):
        (tmp_path / f"{agent}.json5").write_text("{}")
    plan = _plan("--count", "2", "--zenoh-config", str(tmp_path / "{id}.json5"))
    for agent in ("a1", "a2"):
        argv = plan.agent_argv[agent]
        assert argv[argv.index("--zenoh-config") + 1] == str(tmp_path / f"{agent}.json5")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--count", "3", "--zenoh-config", "/nonexistent/{id}.json5"), "/nonexistent/a1.json5"),
        (("--count", "2", "--id", "x"), "--id is chosen by spawn"),
        (("--count", "2", "--controller", "nope"), "agent option: argument --controller"),
        (("--count", "2", "--bogus"), "agent option: unrecognized arguments: --bogus"),
        (("--count", "2", "--backoff", "5", "--max-backoff", "1"), "--max-backoff 1"),
    ],
)
def test_bad_input_is_one_usage_error_before_anything_starts(
    argv: tuple[str, ...], message: str
) -> None:
    with pytest.raises(UsageError, match=message.replace("*", r"\*")) as info:
        _plan(*argv)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "argv", [["--count", "0"], ["--count", "x"], ["--first", "-1"], [], ["--count", "1001"]]
)
def test_bad_numbers_exit_2_with_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        spawn.main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("zenfleet spawn: error:") and "\n" not in err


def test_a_stop_while_starting_starts_no_more_agents(tmp_path: Path) -> None:
    # A signal during a long start (each start forks an interpreter) ends the starting.
    supervisor = spawn.Supervisor(_plan("--count", "5", "--out", str(tmp_path)), say=print)
    stop = StopFlag()
    stop.set("received SIGTERM")
    supervisor.start_all(stop)
    assert supervisor.group.children == []
    assert all(slot.child is None for slot in supervisor.slots.values())


@given(st.lists(st.text(max_size=12), max_size=6))
def test_arbitrary_agent_arguments_never_crash_the_plan(extra: list[str]) -> None:
    try:
        args, agent_args = build_parser().parse_known_args(["--count", "1", *extra])
    except SystemExit:
        return  # argparse's own one-line usage error
    message = ""
    try:
        make_plan(args, agent_args)
    except UsageError as exc:
        message = str(exc)
    assert "\n" not in message
