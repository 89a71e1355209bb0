"""Membership, the realtime watchdog, world commands and bad wheel input, over real processes.

- a dead agent's body stays where it stopped and is taken over when the agent rejoins;
- an id without a slot is placed at a free spot and published in world/info; one placed by a
  world/info?id= query alone is withdrawn after the join grace;
- a silent (SIGSTOPped, still alive) agent's body is stopped by the watchdog;
- ``zenfleet/world/@ctl/pause|resume|reset|status`` answer with a CommandReply;
- garbage wheel commands are rejected and counted while the world keeps ticking.
"""

from __future__ import annotations

import math
import signal
import time
from collections import Counter
from collections.abc import Callable

import pytest
import zenoh

from agent_probe import fetch_log
from fleet_harness import Fleet, Probe, agent_ids_alive, wait_until
from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import AgentState, WheelCommand, WorldInfo, WorldState
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration

Pose = tuple[float, float, float]


def world_info(probe: Probe) -> WorldInfo:
    replies = [r for r in probe.session.get(keys.WORLD_INFO, timeout=10.0) if r.ok is not None]
    assert len(replies) == 1
    return WorldInfo.decode(replies[0].ok.payload.to_bytes())  # type: ignore[union-attr]


class States:
    """World states as they arrive."""

    def __init__(self, inbox: Inbox[zenoh.Sample]) -> None:
        self.inbox = inbox
        self.seen: list[WorldState] = []

    def until(
        self, pred: Callable[[WorldState], bool], what: str, timeout_s: float = 30
    ) -> WorldState:
        found: list[WorldState] = []

        def fold(samples: list[zenoh.Sample]) -> bool:
            for sample in samples:
                state = WorldState.decode(sample.payload.to_bytes())
                self.seen.append(state)
                if not found and pred(state):
                    found.append(state)
            return bool(found)

        wait_until(self.inbox, fold, timeout_s=timeout_s, what=what)
        return found[0]

    def next_ticks(self, n: int) -> list[WorldState]:
        start = len(self.seen)
        self.until(lambda _s: len(self.seen) - start >= n, f"{n} more world ticks")
        return self.seen[start:]


def start(fleet: Fleet, *world_args: str) -> tuple[Probe, States, Inbox[zenoh.Sample]]:
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    agents_alive = probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    states = States(probe.watch(keys.WORLD_STATE))
    fleet.start_world("lanes", "--rate", "40", *world_args)
    wait_until(world_alive, lambda s: len(s) > 0, timeout_s=30, what="the world")
    return probe, states, agents_alive


def moving(agent_id: str, since: Pose) -> Callable[[WorldState], bool]:
    return lambda s: math.dist(s.agents[agent_id][:2], since[:2]) > 0.05


def test_dead_body_stays_and_is_taken_over_on_rejoin(fleet: Fleet) -> None:
    probe, states, agents_alive = start(fleet)
    start_pose = load_scenario("lanes").agents[0].start
    agent = fleet.start_agent("a1")
    states.until(moving("a1", start_pose), "a1 driving")
    live: set[str] = set()
    agent.process.send_signal(signal.SIGKILL)
    agent.process.wait()
    wait_until(
        agents_alive,
        lambda s: "a1" not in agent_ids_alive(s, live),
        timeout_s=30,
        what="a1's token to go",
    )
    settle = states.next_ticks(5)[-1]
    frozen = states.next_ticks(30)
    assert {s.agents["a1"] for s in frozen} == {settle.agents["a1"]}  # stays, as an obstacle
    assert "a1" not in probe.world_ctl("status").data["live"]
    stopped_at = settle.agents["a1"]
    assert stopped_at[0] > start_pose[0] + 0.05  # it had driven

    fleet.start_agent("a1")
    resumed = states.until(moving("a1", stopped_at), "a1 to drive again")
    # Taken over where it stood (not respawned at its start), and driving on toward its goal.
    before = states.seen[states.seen.index(resumed) - 1].agents["a1"]
    assert math.dist(before[:2], stopped_at[:2]) < 0.05
    assert resumed.agents["a1"][0] > stopped_at[0]


def test_joiner_without_a_slot_is_placed_at_a_free_spot(fleet: Fleet) -> None:
    probe, states, _ = start(fleet)
    fleet.start_agent("zz9")
    state = states.until(lambda s: "zz9" in s.agents, "zz9's body")
    info = world_info(probe)
    slot = info.agents["zz9"]
    scenario = load_scenario("lanes")
    assert set(info.agents) == {"a1", "a2", "a3", "zz9"}
    assert slot.goal is None
    x, y, _ = state.agents["zz9"]
    assert (x, y) == slot.start[:2]
    r = slot.body.radius
    assert r <= x <= 10.0 - r and r <= y <= 6.0 - r
    for agent in scenario.agents:
        assert math.dist((x, y), agent.start[:2]) >= r + agent.body.radius_m
    for obstacle in scenario.obstacles:
        center = obstacle.to_dict()["center"]
        assert math.dist((x, y), center) >= r + obstacle.to_dict()["radius"]
    assert "zz9" in probe.world_ctl("status").data["live"]


def test_a_query_that_never_joins_leaves_no_body(fleet: Fleet) -> None:
    # Any client's world/info?id=X places X (the join handshake); without X's token within
    # --join-grace the body is withdrawn: queries alone must not fill the arena.
    probe, states, _ = start(fleet, "--join-grace", "1")
    fleet.start_agent("zz8")  # a real joiner: token and query, kept
    replies = list(probe.session.get(f"{keys.WORLD_INFO}?id=ghost", timeout=10.0))
    assert len(replies) == 1 and replies[0].ok is not None
    assert "ghost" in WorldInfo.decode(replies[0].ok.payload.to_bytes()).agents
    states.until(lambda s: "ghost" in s.agents and "zz8" in s.agents, "both bodies")
    states.until(lambda s: "ghost" not in s.agents, "the ghost's body to go", timeout_s=30)
    assert set(world_info(probe).agents) == {"a1", "a2", "a3", "zz8"}
    assert "zz8" in states.next_ticks(3)[-1].agents


def _world_of(fleet: Fleet, size_m: float, grace_s: float) -> tuple[Probe, States]:
    """Router, probe and a world of an empty size x size arena with that join grace."""
    scenario = fleet.tmp / "empty.toml"
    scenario.write_text(f'name = "empty"\n[world]\nsize = [{size_m}, {size_m}]\n')
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    states = States(probe.watch(keys.WORLD_STATE))
    fleet.start_world(str(scenario), "--rate", "40", "--join-grace", str(grace_s))
    wait_until(world_alive, lambda s: len(s) > 0, timeout_s=30, what="the world")
    return probe, states


def test_a_query_flood_places_at_most_64(fleet: Fleet) -> None:
    probe, states = _world_of(fleet, 20.0, grace_s=600.0)  # room for all 100, none withdrawn
    for i in range(100):
        replies = list(probe.session.get(f"{keys.WORLD_INFO}?id=g{i}", timeout=10.0))
        assert len(replies) == 1 and replies[0].ok is not None  # every query is answered
    states.until(lambda s: len(s.agents) >= 64, "64 ghosts")
    assert {len(s.agents) for s in states.next_ticks(5)} == {64}  # no more are placed
    assert max(len(s.agents) for s in states.seen) == 64


def test_a_joiner_refused_for_room_is_placed_once_the_ghosts_go(fleet: Fleet) -> None:
    probe, states = _world_of(fleet, 2.0, grace_s=1.0)  # a few bodies fill it
    for i in range(30):
        list(probe.session.get(f"{keys.WORLD_INFO}?id=g{i}", timeout=10.0))
    states.until(lambda s: len(s.agents) > 0, "the ghosts")
    token = probe.session.liveliness().declare_token(keys.alive_agent("late"))
    try:
        done = states.until(
            lambda s: "late" in s.agents and not any(a.startswith("g") for a in s.agents),
            "the refused joiner placed and every ghost gone",
            timeout_s=30,
        )
        assert set(done.agents) == {"late"}
    finally:
        token.undeclare()


def test_watchdog_stops_a_silent_agent(fleet: Fleet) -> None:
    probe, states, _ = start(fleet, "--command-timeout", "0.3")
    start_pose = load_scenario("lanes").agents[0].start
    agent = fleet.start_agent("a1")
    states.until(moving("a1", start_pose), "a1 driving")
    agent.process.send_signal(signal.SIGSTOP)  # alive (its token stays) but silent
    try:
        stopped_since = time.monotonic()
        states.next_ticks(40)  # 1 s at 40 Hz, well past the 0.3 s watchdog
        tail = states.next_ticks(20)
        assert len({s.agents["a1"] for s in tail}) == 1  # the body stopped
        assert "a1" in probe.world_ctl("status").data["live"]
        assert time.monotonic() - stopped_since < 30
    finally:
        agent.process.send_signal(signal.SIGCONT)
    states.until(moving("a1", tail[-1].agents["a1"]), "a1 to drive again")


def test_world_commands_answer_with_replies(fleet: Fleet) -> None:
    probe, states, _ = start(fleet)
    status = probe.world_ctl("status")
    assert status.ok and status.id == "world" and status.verb == "status"
    assert status.data["mode"] == "realtime" and status.data["paused"] is False
    assert status.data["bodies"] == ["a1", "a2", "a3"]

    fleet.start_agent("a1", "--log-every", "1")
    start_pose = load_scenario("lanes").agents[0].start
    states.until(moving("a1", start_pose), "a1 driving")
    a1_states = probe.watch(keys.agent_state("a1"))
    paused = probe.world_ctl("pause")
    assert paused.ok and paused.data["paused"] is True
    frozen = states.next_ticks(20)[5:]
    assert len({s.tick for s in frozen}) == 1  # the clock stands still (packets repeat)
    assert len({s.agents["a1"] for s in frozen}) == 1
    # The agent answers each repeat without stepping: its state of the held tick is one.
    held = [
        state
        for sample in a1_states.drain()
        if (state := AgentState.decode(sample.payload.to_bytes())).tick == frozen[0].tick
    ]
    assert len(held) >= 10 and all(s == held[0] for s in held), held[:3]
    # ... nor logging it again: Layer 4 has one sensor sample per tick.
    logged = Counter(r.tick for r in fetch_log(probe, "a1") if r.kind == "sensors")
    assert logged[frozen[0].tick] == 1 and max(logged.values()) == 1
    resumed = probe.world_ctl("resume")
    assert resumed.ok and resumed.data["paused"] is False
    ticks = [s.tick for s in states.next_ticks(10)]
    assert ticks[-1] > ticks[0]

    reset = probe.world_ctl("reset")
    assert reset.ok and reset.data["tick"] == 0
    back = states.until(lambda s: s.tick <= 2, "tick 0 again")
    assert math.dist(back.agents["a1"][:2], start_pose[:2]) < 0.05

    bad = probe.world_ctl("explode")
    assert bad.ok is False and bad.error is not None and "unknown verb 'explode'" in bad.error


def test_garbage_wheels_are_rejected_counted_and_the_world_keeps_ticking(fleet: Fleet) -> None:
    probe, states, _ = start(fleet)
    fleet.start_agent("a1")
    start_pose = load_scenario("lanes").agents[0].start
    states.until(moving("a1", start_pose), "a1 driving")
    junk = [
        b"",
        b"\xff\x00garbage",
        WheelCommand(tick=0, wheels=(900.0, 900.0)).encode(),  # absurd
        WheelCommand(tick=10**9, wheels=(0.1, 0.1)).encode(),  # future
        b"\x83\xa1v\x01\xa4tick\x00\xa6wheels\x92\xcb\x7f\xf8\x00\x00\x00\x00\x00\x00\x00",  # NaN
    ]
    for payload in junk * 20:
        probe.session.put(keys.agent_wheels("a1"), payload)
        probe.session.put(keys.agent_wheels("nobody"), payload)
    before = states.seen[-1]
    after = states.next_ticks(40)
    assert after[-1].tick > before.tick + 30
    # The body kept following its agent's valid commands (never the absurd or NaN ones).
    assert after[-1].agents["a1"][0] > before.agents["a1"][0]
    speed = math.dist(after[-1].agents["a1"][:2], after[-2].agents["a1"][:2]) / 0.05
    assert speed <= 0.5 + 1e-9
    status = probe.world_ctl("status")
    # Counted (a burst of puts may lose a few in transit under load, so not an exact count).
    assert status.data["rejected"] >= len(junk) * 20
