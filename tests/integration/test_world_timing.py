"""A realtime world says when it falls behind: a stalled world's late ticks and a stalled
agent's missing commands show on world status, in every world state, on the world's stderr
and in up's summary; and a realtime clock waits for the agents before it starts."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import zenoh

from fleet_harness import REPO, Fleet, Probe, agent_ids_alive, free_port, wait_until
from monitor_harness import READY, start_monitor, stop_child, wait_line
from rrd_reading import read_rrd
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, open_session
from zenfleet_protocol.messages import AgentEvent, WorldState

pytestmark = pytest.mark.integration


def _stalled(pid: int, seconds: float) -> None:
    """Stop a process for ``seconds`` of wall time, then let it go on."""
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)  # the stall itself: what is measured is the world's account of it
    finally:
        os.kill(pid, signal.SIGCONT)


def _newest_world_state(samples: list[zenoh.Sample]) -> WorldState | None:
    return WorldState.decode(samples[-1].payload.to_bytes()) if samples else None


def test_a_stalled_world_and_a_stalled_agent_are_reported(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    world_states = probe.watch(keys.WORLD_STATE)
    alive = probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    rrd = fleet.tmp / "timing.rrd"
    monitor = start_monitor(fleet, "monitor", "--save", str(rrd))
    wait_line(monitor, READY)
    world = fleet.start_world("default")
    agents = {agent_id: fleet.start_agent(agent_id) for agent_id in ("a1", "a2", "a3")}
    live: set[str] = set()
    wait_until(
        alive, lambda s: agent_ids_alive(s, live) >= set(agents), timeout_s=60, what="agents"
    )

    def driving_on_fresh_commands(samples: list[zenoh.Sample]) -> bool:
        state = _newest_world_state(samples)
        return state is not None and state.timing is not None and state.timing.fresh_commands > 60

    wait_until(world_states, driving_on_fresh_commands, timeout_s=60, what="fresh commands")
    before = probe.world_ctl("status").data
    _stalled(world.process.pid, 0.6)  # the world itself: its next tick is late
    _stalled(agents["a2"].process.pid, 1.0)  # a2 answers nothing for 20 ticks

    def reported(samples: list[zenoh.Sample]) -> bool:
        state = _newest_world_state(samples)
        timing = state.timing if state is not None else None
        return (
            timing is not None
            and timing.late_ticks > before["late_ticks"]
            and (
                timing.missing_commands + timing.stale_commands
                > before["missing_commands"] + before["stale_commands"]
            )
        )

    wait_until(world_states, reported, timeout_s=30, what="late ticks and missing commands")
    status = probe.world_ctl("status").data
    assert status["not_fresh"].get("a2", 0) >= 10
    assert status["late_ticks"] >= 1 and status["latency_p99_s"] > 0.0
    assert 0.0 < status["rtf_total"] < 1.0  # the stalls cost real time

    def warned() -> bool:
        return "falling behind" in world.log_path.read_text(errors="replace")

    deadline = time.monotonic() + 30
    while not warned() and time.monotonic() < deadline:
        world_states.wait(0.5)
    log = world.log_path.read_text(errors="replace")
    assert "falling behind over the last 5 s" in log and "without a fresh command" in log
    assert "a2" in log.split("falling behind", 1)[1]
    # The monitor plots the real-time factor and said, once, that the world fell behind.
    wait_line(monitor, "× real time")
    assert stop_child(monitor) == 0
    rec = read_rrd(rrd)
    rtf = [row[0] for row in rec.column("/world/timing/rtf", "Scalars:scalars") if row]
    assert len(rtf) >= 40 and min(rtf) < 0.95 and max(rtf) > 0.95, rtf
    lines = rec.flat("/events/world", "TextLog:text")
    assert sum("× real time" in line and "runs at" in line for line in lines) == 1, lines


def test_a_realtime_clock_holds_at_tick_0_until_every_slot_is_live(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    world_states = probe.watch(keys.WORLD_STATE)
    events = probe.watch("zenfleet/agent/*/events")
    fleet.start_world("default", "--wait-for-agents", "120")
    fleet.start_agent("a1")
    fleet.start_agent("a2")
    # Two of three: the world sends tick 0 again and again, and does not step.
    seen: list[WorldState] = []

    def repeated_tick_0(samples: list[zenoh.Sample]) -> bool:
        seen.extend(WorldState.decode(s.payload.to_bytes()) for s in samples)
        return sum(1 for s in seen if s.tick == 0) >= 40

    wait_until(world_states, repeated_tick_0, timeout_s=60, what="tick 0 sent 40 times")
    assert {s.tick for s in seen} == {0}
    fleet.start_agent("a3")

    def stepping(samples: list[zenoh.Sample]) -> bool:
        return any(WorldState.decode(s.payload.to_bytes()).tick >= 20 for s in samples)

    wait_until(world_states, stepping, timeout_s=60, what="the clock to start")
    # Every agent started driving at tick 0: none of the time went into its boot.
    driving = {}
    for sample in events.drain():
        event = AgentEvent.decode(sample.payload.to_bytes())
        if event.kind == "status" and event.data.get("to") == "driving":
            driving[keys.parse_agent_key(str(sample.key_expr)).agent_id] = event.tick
    assert driving == {"a1": 0, "a2": 0, "a3": 0}


def _pids_with(text: str) -> dict[str, int]:
    """Agent processes whose command line contains ``text``, by agent id (Linux /proc)."""
    pids = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        if text in argv and "agent" in argv and "--id" in argv:
            pids[argv[argv.index("--id") + 1]] = int(entry.name)
    return pids


def test_up_summary_reports_the_world_falling_behind(tmp_path: Path) -> None:
    namespace = f"test-{uuid.uuid4().hex[:12]}"
    out = tmp_path / "run"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    command = [sys.executable, "-m", "zenfleet", "up", "--listen", endpoint]
    command += ["--namespace", namespace, "--out", str(out), "--no-progress", "--rerun", "off"]
    up = subprocess.Popen(
        [*command, "--duration", "12"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert up.stdout is not None
        for line in up.stdout:
            if "agents live" in line:
                break
        else:
            raise AssertionError("up never said its agents were live")
        with open_session(BusOptions(connect=(endpoint,), namespace=namespace)) as session:
            probe = Probe(session)
            world_states = probe.watch(keys.WORLD_STATE)

            def stepping(samples: list[zenoh.Sample]) -> bool:
                return any(WorldState.decode(s.payload.to_bytes()).tick >= 20 for s in samples)

            # The clock holds at tick 0 until every agent is live: stall a2 once it runs.
            wait_until(world_states, stepping, timeout_s=60, what="the clock to run")
            probe.close()
        _stalled(_pids_with(namespace)["a2"], 1.0)
        rest, _ = up.communicate(timeout=120)
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()
    assert up.returncode == 0, rest
    summary = json.loads((out / "summary.json").read_text())
    world = summary["world"]
    assert world["not_fresh"].get("a2", 0) >= 10
    assert world["missing_commands"] + world["stale_commands"] >= 10
    assert "commands not fresh" in rest  # the table's caption says it too
