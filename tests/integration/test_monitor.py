"""``zenfleet monitor`` against a real fleet: router, world, agents and monitor as processes.

Each recording is read back with Rerun's chunk API (``rerun.chunk.RrdReader``).
"""

from __future__ import annotations

import itertools
import json
import math
import signal
import subprocess
import sys
import uuid
from collections import Counter
from pathlib import Path

import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

from fleet_harness import Fleet, wait_until
from monitor_harness import READY, start_monitor, stop_child, wait_line, world_ticks
from rrd_reading import Recording, assert_complete, read_rrd
from zenfleet_protocol import keys
from zenfleet_protocol.messages import WorldState
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration

SCENARIO = load_scenario("default")
IDS = {agent.id for agent in SCENARIO.agents}


def start_fleet(fleet: Fleet) -> None:
    fleet.start_world("default")
    for agent_id in sorted(IDS):
        fleet.start_agent(agent_id)


def assert_scene_is_static(rec: Recording) -> None:
    for entity in ("/map", "/map/arena", "/map/obstacles/discs"):
        assert rec.is_static(entity), f"{entity} is not static"
    # Static data is overwritten, never appended: the last static row is what the viewer shows.
    centers = rec.column("/map/obstacles/discs", "Points2D:positions", static=True)[-1]
    expected = [o.center for o in SCENARIO.obstacles]  # type: ignore[union-attr]
    assert sorted(tuple(round(v, 3) for v in c) for c in centers) == sorted(expected)
    assert rec.ticks("/map/obstacles/discs") == []  # no temporal copy


def assert_one_row_per_tick(rec: Recording, entity: str) -> list[int]:
    ticks = rec.ticks(entity)
    assert ticks, f"{entity} has no rows"
    assert ticks == list(range(ticks[0], ticks[-1] + 1)), f"{entity}: ticks repeat or skip"
    return ticks


def assert_every_agent_present(rec: Recording) -> None:
    assert set(rec.flat("/map/agents", "Points2D:labels")) == IDS
    for name in ("A2", "B2", "dphi_oa", "dphi_dtg", "phi_ref", "v_ref", "speed"):
        names = rec.flat(f"/series/{name}", "SeriesLines:names")
        assert set(names) == IDS, name


def test_monitor_started_before_the_fleet_records_the_whole_run(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    ticks = world_ticks(probe)
    rrd = fleet.tmp / "run.rrd"
    stats = fleet.tmp / "stats.json"
    monitor = start_monitor(fleet, "monitor", "--save", str(rrd), "--stats", str(stats), "--rays")
    wait_line(monitor, READY)
    states = probe.watch(keys.ALL_AGENT_STATES)
    start_fleet(fleet)
    ticks(80)  # 4 s of a 20 Hz world
    heard: Counter[str] = Counter()

    def each_agent_reported(samples: list[zenoh.Sample]) -> bool:
        heard.update(keys.parse_agent_key(str(s.key_expr)).agent_id for s in samples)
        return all(heard[a] >= 40 for a in IDS)

    wait_until(states, each_agent_reported, timeout_s=120, what="40 states from every agent")
    assert stop_child(monitor) == 0
    assert "received SIGTERM" in monitor.last_line()

    assert_complete(rrd)  # SIGTERM closed the recording: footer written
    rec = read_rrd(rrd)
    assert rec.application_id == "zenfleet"
    assert_scene_is_static(rec)
    assert_every_agent_present(rec)
    map_ticks = assert_one_row_per_tick(rec, "/map/agents")
    # There from the world's first ticks (a Zenoh publisher may drop what it puts before it
    # has learnt of its subscribers, so tick 0 itself is not guaranteed).
    assert map_ticks[0] <= 5, map_ticks[:5]
    assert len(map_ticks) >= 60, len(map_ticks)  # the probe saw 80; the monitor may trail it
    assert assert_one_row_per_tick(rec, "/map/headings") == map_ticks
    assert assert_one_row_per_tick(rec, "/series/speed") == map_ticks
    for name in ("A2", "phi_ref", "wheel_ref_left"):
        # Agent states come from the agents, which act on the newest sensor packet only: a
        # starved agent skips a tick by design. So each tick at most once, never repeated,
        # and only ticks the world had.
        series = rec.ticks(f"/series/{name}")
        assert series == sorted(set(series)), f"/series/{name}: ticks repeat"
        assert set(series) <= set(map_ticks)
        assert len(series) >= 30  # the probe heard 40 from each; the monitor may trail it
    # sim_time is tick * dt on every row
    sim = rec.column("/map/agents", "sim_time", static=False)
    tick = rec.column("/map/agents", "tick", static=False)
    dt = SCENARIO.world.dt_s
    assert all(
        math.isclose(s.total_seconds(), k * dt, abs_tol=1e-6)
        for s, k in zip(sim, tick, strict=True)
    )
    # the agents' events, from their very first ones
    for agent_id in IDS:
        lines = rec.flat(f"/events/{agent_id}", "TextLog:text")
        assert any(f"{agent_id}: world" in line for line in lines), lines
        assert any("→ driving" in line for line in lines), lines
    counters = json.loads(stats.read_text())
    assert counters["rejected"] == {} and counters["worlds"] == 1
    # --rays: every sensor of every agent, from its mount on the rim outwards
    rays = [row for row in rec.column("/map/rays", "LineStrips2D:strips") if row]
    sensors = sum(len(a.sensors.angles_rad) for a in SCENARIO.agents)
    assert rays and len(rays[-1]) == sensors
    assert all(len(strip) == 2 for strip in rays[-1])


def test_monitor_started_after_the_fleet_and_restarted_mid_run(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    ticks = world_ticks(probe)
    start_fleet(fleet)
    ticks(20)
    recording_id = f"rec-{uuid.uuid4().hex[:8]}"
    files = [fleet.tmp / "first.rrd", fleet.tmp / "second.rrd"]
    for i, rrd in enumerate(files):
        monitor = start_monitor(
            fleet, f"monitor-{i}", "--save", str(rrd), "--recording-id", recording_id
        )
        wait_line(monitor, READY)
        ticks(40)
        assert stop_child(monitor) == 0
    for f in files:
        assert_complete(f)
    first, second = (read_rrd(f) for f in files)
    last_of_first = -1
    for rec in (first, second):
        assert rec.recording_id == recording_id  # both logged into one recording
        assert_scene_is_static(rec)  # world/info was queried although the world was up
        assert_every_agent_present(rec)
        map_ticks = assert_one_row_per_tick(rec, "/map/agents")
        assert map_ticks[0] > last_of_first and len(map_ticks) >= 30
        last_of_first = map_ticks[-1]
    # One recording: merged, the two processes' rows form a single store on one timeline.
    merged = fleet.tmp / "merged.rrd"
    rerun = Path(sys.executable).with_name("rerun")
    subprocess.run(
        [str(rerun), "rrd", "merge", "-o", str(merged), *map(str, files)], check=True, timeout=120
    )
    reader = RrdReader(merged)
    assert [r.recording_id for r in reader.recordings()] == [recording_id]
    both = read_rrd(merged).ticks("/map/agents")
    assert both == sorted(first.ticks("/map/agents") + second.ticks("/map/agents"))


def test_monitor_follows_a_world_restart(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    ticks = world_ticks(probe)
    rrd = fleet.tmp / "restart.rrd"
    world = fleet.start_world("default")
    for agent_id in sorted(IDS):
        fleet.start_agent(agent_id)
    monitor = start_monitor(fleet, "monitor", "--save", str(rrd))
    wait_line(monitor, READY)
    ticks(30)
    assert stop_child(world) == 0
    fleet.start_world("default")
    ticks(30)
    assert stop_child(monitor) == 0
    rec = read_rrd(rrd)
    notes = rec.flat("/events/monitor", "TextLog:text")
    assert sum("world 'default'" in n for n in notes) == 2, notes
    assert any("the world left" in n for n in notes), notes
    in_order = rec.column("/map/agents", "tick", static=False)
    assert any(b < a for a, b in itertools.pairwise(in_order))  # ticks started over
    assert 0 in in_order  # the new world from its first tick
    assert_scene_is_static(rec)


def test_monitor_notes_an_agent_that_goes_silent_and_is_heard_again(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    ticks = world_ticks(probe)
    rrd = fleet.tmp / "silent.rrd"
    fleet.start_world("default")
    agents = {agent_id: fleet.start_agent(agent_id) for agent_id in sorted(IDS)}
    # INFO: "heard again" is an INFO note (the WARN "silent" one shows at the default level).
    monitor = start_monitor(fleet, "monitor", "--save", str(rrd), "--log-level", "INFO")
    wait_line(monitor, READY)
    ticks(20)
    frozen = sorted(IDS)[0]
    agents[frozen].process.send_signal(signal.SIGSTOP)  # its token stays, its states stop
    try:
        wait_line(monitor, f"{frozen} silent: alive, but no state for")
    finally:
        agents[frozen].process.send_signal(signal.SIGCONT)
    wait_line(monitor, f"{frozen} heard again")
    assert stop_child(monitor) == 0
    notes = read_rrd(rrd).flat("/events/monitor", "TextLog:text")
    changes = [n for n in notes if n.startswith(f"{frozen} ") and ("silent" in n or "heard" in n)]
    assert len(changes) == 2, changes  # each change noted once
    assert changes[0].startswith(f"{frozen} silent: alive, but no state for ")
    assert changes[1] == f"{frozen} heard again"


def test_monitor_survives_garbage_on_every_key_it_reads(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    stats = fleet.tmp / "stats.json"
    monitor = start_monitor(
        fleet, "monitor", "--save", str(fleet.tmp / "g.rrd"), "--stats", str(stats),
        "--status-every", "0.2",
    )  # fmt: skip
    wait_line(monitor, READY)
    targets = [keys.WORLD_STATE, keys.agent_state("a1"), keys.agent_events("a1")]
    sent = [0]

    @settings(
        max_examples=40,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture],
    )
    @given(st.sampled_from(targets), st.binary(max_size=200))
    def publish(key: str, payload: bytes) -> None:
        probe.session.put(key, payload)
        sent[0] += 1

    publish()
    # A valid world state after the garbage: the monitor still works.
    probe.session.put(keys.WORLD_STATE, WorldState(tick=7, t=0.35, agents={}).encode())
    wait_line(monitor, "logged 1 world ticks", timeout_s=60)
    assert stop_child(monitor) == 0
    counters = json.loads(stats.read_text())
    received = sum(counters["received"].values())
    assert received >= sent[0] // 2  # loopback loses next to nothing
    assert sum(counters["rejected"].values()) == received - 1  # all but the valid state
    assert read_rrd(fleet.tmp / "g.rrd").ticks("/map/agents") == [7]
