"""``zenfleet up`` end to end: it starts everything itself and reports per agent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from fleet_harness import free_port, run_up, zenfleet
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration


def test_up_runs_the_default_fleet_to_its_goals(tmp_path: Path) -> None:
    # What `make run` shows, in lockstep: the default scenario's obstacles, crossings and mover
    # need each agent's answer in time, which a realtime world on a loaded machine does not
    # wait for; lockstep does, and gives the in-process run to the bit.
    out = tmp_path / "run"
    result = run_up(out, "--lockstep", timeout_s=180)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / "summary.json").read_text())
    ids = {a.id for a in load_scenario("default").agents}
    assert summary["success"] is True
    assert {a["id"] for a in summary["agents"]} == ids
    for agent in summary["agents"]:
        assert agent["status"] == "arrived" and agent["contacts"] == 0
        assert agent["time_s"] > 0 and agent["path_m"] > 0
    assert summary["outcome"] == "every goal reached"
    assert "every goal reached (success)" in result.stdout
    # A lockstep start waits for every slot: the agents show as waiting, not as "no-world".
    assert "a1: waiting" in result.stdout and "no-world" not in result.stdout
    for agent_id in ids:
        assert agent_id in result.stdout
        assert (out / "logs" / f"agent-{agent_id}.log").is_file()
    assert (out / "logs" / "world.log").is_file()


@pytest.mark.parametrize(("extra", "code"), [((), 0), (("--require-success",), 1)])
def test_up_ends_at_the_duration_and_says_so(
    tmp_path: Path, extra: tuple[str, ...], code: int
) -> None:
    # docs/design.md §6: up "ends when every goal is reached or at --duration, prints a summary,
    # exit 0"; --require-success makes a run whose goals were not all reached exit 1.
    out = tmp_path / ("a-folder-with-a-long-name-" * 4) / "run"
    result = run_up(out, "--duration", "1", "--rerun", "off", *extra, timeout_s=120)
    assert result.returncode == code, result.stdout + result.stderr
    assert "duration of 1 s reached" in result.stdout
    # Piped, a line is not wrapped at 80 columns: the paths in it can be copied.
    assert f"logs in {out}\n" in result.stdout and f"summary in {out / 'summary.json'}" in (
        result.stdout
    )
    # Before the world's first packet an agent is waiting, not "no-world" (not a failure).
    assert "no-world" not in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "duration of 1 s reached"
    assert summary["success"] is False
    assert 1.0 <= summary["t_s"] < 2.0


def _pids_with(text: str) -> list[int]:
    """Processes whose command line contains ``text`` (Linux /proc)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if text in cmdline:
                pids.append(int(entry.name))
    return pids


def _start_up(tmp_path: Path, namespace: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable, "-m", "zenfleet", "up",
            "--listen", f"tcp/127.0.0.1:{free_port()}",
            "--namespace", namespace,
            "--out", str(tmp_path / "run"),
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip


def _read_until(process: subprocess.Popen[str], marker: str) -> str:
    assert process.stdout is not None
    seen = []
    for line in process.stdout:
        seen.append(line)
        if marker in line:
            return "".join(seen)
    raise AssertionError(f"{marker!r} never printed:\n{''.join(seen)}")


@pytest.mark.parametrize("how", ["sigint", "child-dies"])
def test_up_stops_every_child_and_says_why(tmp_path: Path, how: str) -> None:
    namespace = f"test-{uuid.uuid4().hex[:12]}"
    process = _start_up(tmp_path, namespace)
    try:
        _read_until(process, "agents live")
        children = _pids_with(namespace)
        assert len(children) >= 5  # router, world, 3 agents (and up itself)
        if how == "sigint":
            process.send_signal(signal.SIGINT)
            expected = "stopped: received SIGINT"
        else:
            (victim,) = [p for p in _pids_with(namespace) if p in _pids_with("--id a2 ")]
            os.kill(victim, signal.SIGKILL)
            expected = "agent-a2 exited with code -9"
        rest, _ = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1
    assert expected in rest
    assert "Traceback" not in rest
    assert _pids_with(namespace) == []
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["success"] is False


def test_up_lockstep_runs_are_identical(tmp_path: Path) -> None:
    summaries = []
    for run in ("first", "second"):
        out = tmp_path / run
        result = run_up(out, "--lockstep", "--rerun", "off", timeout_s=180)
        assert result.returncode == 0, result.stdout + result.stderr
        summary = json.loads((out / "summary.json").read_text())
        assert summary["success"] is True
        assert (out / "memory" / "a1.sqlite").is_file()
        summaries.append(summary)
    first, second = summaries
    # The whole summary, to the bit: the end tick, every pose, path and time (the launcher
    # folds a world tick only once its events are in, zenfleet.progress) — all but how fast
    # the world ran, which is wall time.
    for summary in summaries:
        world = summary.pop("world")
        assert world["rtf"] > 0.0 and world["late_ticks"] == 0
        assert world["missing_commands"] == 0 and world["not_fresh"] == {}
    assert first == second


def test_up_ends_at_the_goals_when_an_agent_has_none(tmp_path: Path) -> None:
    scenario = tmp_path / "idle.toml"
    scenario.write_text(
        'name = "idle"\n[world]\nsize = [4.0, 4.0]\nduration = 60.0\n'
        '[[agents]]\nid = "a1"\nstart = [1.0, 1.0, 0.0]\ngoal = [3.0, 1.0]\n'
        '[[agents]]\nid = "idle"\nstart = [1.0, 3.0, 0.0]\n'
    )
    out = tmp_path / "run"
    result = run_up(out, "--scenario", str(scenario), "--lockstep", "--rerun", "off")
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "every goal reached" and summary["t_s"] < 30
    assert summary["success"] is True
    agents = {a["id"]: a for a in summary["agents"]}
    assert agents["a1"]["status"] == "arrived" and agents["a1"]["success"] is True
    assert agents["idle"]["goal"] is None and agents["idle"]["success"] is True


def test_up_drives_a_world_with_a_coarse_tick_in_realtime(tmp_path: Path) -> None:
    # dt = 0.8 s ticks at 1.25 Hz: the agents' sensors are not lost between packets (3
    # periods, WorldInfo.period_s), the world's watchdog allows two periods, and a command
    # drives the tick it answers. Before, the robot never moved.
    scenario = tmp_path / "coarse.toml"
    scenario.write_text(
        'name = "coarse"\n[world]\nsize = [5.0, 4.0]\ndt = 0.8\nduration = 40.0\n'
        '[[agents]]\nid = "a1"\nstart = [1.0, 2.0, 0.0]\ngoal = [4.0, 2.0]\n'
    )
    out = tmp_path / "run"
    result = run_up(out, "--scenario", str(scenario), "--rerun", "off", timeout_s=120)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "every goal reached", summary
    (agent,) = summary["agents"]
    assert agent["success"] is True and agent["path_m"] < 3.5, agent


def test_up_lockstep_needs_every_slot() -> None:
    result = zenfleet("up", "--lockstep", "--agents", "2")
    assert result.returncode == 2
    assert "--lockstep" in result.stderr and "Traceback" not in result.stderr


def test_up_agents_beyond_the_slots_adds_placed_agents_with_goals(tmp_path: Path) -> None:
    out = tmp_path / "big"
    result = run_up(out, "--agents", "9", "--duration", "3", "--rerun", "off", timeout_s=180)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "9 agents live" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    rows = {row["id"]: row for row in summary["agents"]}
    assert set(rows) == {"a1", "a2", "a3", *(f"x{i}" for i in range(1, 7))}
    assert all(row["goal"] is not None and row["pose"] is not None for row in rows.values())
    # The run's scenario is written out: loading it checks that no two starts overlap.
    written = load_scenario(str(out / "scenario.toml"))
    assert [a.id for a in written.agents] == list(rows)
    assert summary["world"]["ticks"] > 0
