"""Lockstep over real processes reproduces the in-process run bit for bit, with or without a
pause (a command given in it acting from the next tick) or a stall of the world in the
middle, and again from the start after a reset; a lockstep world whose slots do not all
join fails naming who is missing."""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass

import msgpack
import pytest
import zenoh

from agent_probe import ctl
from fleet_harness import Fleet, Probe, wait_until, zenfleet
from lockstep_harness import Command, Ticks
from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import (
    AgentState,
)
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration

TICKS = 150
#: Ticks run before a reset, and compared after it: long enough for the paper-moving
#: scenario's agent to meet the first mover (its velocity-aware avoidance reads their states).
REPLAY = 250


@dataclass
class Run:
    """A lockstep run of the default scenario over real processes, and what the probe hears."""

    ids: list[str]
    probe: Probe
    world_states: Inbox[zenoh.Sample]
    agent_states: Inbox[zenoh.Sample]
    ticks: Ticks


def default_run_at_tick_40(fleet: Fleet) -> Run:
    """The default scenario's world in lockstep for TICKS ticks with every agent, at tick 40;
    the agents' states heard until then are drained (before tick 0 they said no-world)."""
    ids = [a.id for a in load_scenario("default").agents]
    fleet.start_router()
    probe = fleet.open_probe()
    world_states = probe.watch(keys.WORLD_STATE)
    agent_states = probe.watch(keys.ALL_AGENT_STATES)
    world = fleet.start_world("default", "--lockstep", "--ticks", str(TICKS))
    for agent_id in ids:
        fleet.start_agent(agent_id)
    ticks = Ticks(world)
    wait_until(world_states, ticks.reached(40), timeout_s=120, what="lockstep tick 40")
    agent_states.drain()
    return Run(ids, probe, world_states, agent_states, ticks)


@pytest.mark.parametrize("scenario", ["default", "paper-moving"])
def test_lockstep_over_zenoh_equals_the_in_process_run(fleet: Fleet, scenario: str) -> None:
    ids = [a.id for a in load_scenario(scenario).agents]
    fleet.start_router()
    probe = fleet.open_probe()
    world_states = probe.watch(keys.WORLD_STATE)
    world = fleet.start_world(scenario, "--lockstep", "--ticks", str(TICKS))
    for agent_id in ids:
        fleet.start_agent(agent_id)
    ticks = Ticks(world)
    wait_until(world_states, ticks.reached(TICKS - 1), timeout_s=150, what=f"{TICKS} ticks")
    ticks.assert_in_process(scenario, TICKS - 1)
    assert ticks.got[TICKS - 1].agents != ticks.got[0].agents  # it moved


def test_a_pause_in_lockstep_leaves_the_run_bit_for_bit_as_it_was(fleet: Fleet) -> None:
    # Paused longer than the agents' 0.5 s sensor timeout: the world sends the tick again
    # (LOCKSTEP_RESEND_S), the agents answer it again without stepping, and none takes its
    # world for lost (that answered the tick with wheels 0, which the world then stepped).
    run = default_run_at_tick_40(fleet)
    ticks = run.ticks
    assert run.probe.world_ctl("pause").data["paused"] is True
    held: list[int] = []

    def repeated(samples: list[zenoh.Sample]) -> bool:
        ticks.fold(samples)
        held[:] = [tick for tick, n in ticks.sent.items() if n >= 30]  # 1.5 s at a 0.05 s resend
        return bool(held)

    wait_until(run.world_states, repeated, timeout_s=30, what="a paused tick sent 30 times")
    during = [AgentState.decode(s.payload.to_bytes()) for s in run.agent_states.drain()]
    assert max(ticks.got) == held[0]  # the clock stood still
    assert {s.id for s in during if s.tick == held[0]} == set(run.ids)
    assert not [s for s in during if s.status == "no-world"]
    assert run.probe.world_ctl("resume").data["paused"] is False
    wait_until(run.world_states, ticks.reached(TICKS - 1), timeout_s=120, what=f"{TICKS} ticks")
    ticks.assert_in_process("default", TICKS - 1)
    assert ticks.got[TICKS - 1].agents != ticks.got[held[0]].agents  # it drove on after


def test_a_command_during_a_lockstep_pause_acts_from_the_next_tick(fleet: Fleet) -> None:
    # The agent had answered the paused tick; the world steps it with that answer and refuses
    # any other, so the agent answers it again as before and the command acts from the next
    # tick (stepping it again put its controller a tick ahead, and each resend's new answer
    # was refused).
    run = default_run_at_tick_40(fleet)
    ticks = run.ticks
    assert run.probe.world_ctl("pause").data["paused"] is True
    held: list[int] = []

    def resent(times: int) -> Callable[[list[zenoh.Sample]], bool]:
        def enough(samples: list[zenoh.Sample]) -> bool:
            ticks.fold(samples)
            held[:] = [tick for tick, n in ticks.sent.items() if n >= times]
            return bool(held)

        return enough

    wait_until(run.world_states, resent(10), timeout_s=30, what="a paused tick sent 10 times")
    slower = msgpack.packb({"name": "speed_scale", "value": 0.5})
    assert ctl(run.probe, "a1", "set", slower).ok
    wait_until(run.world_states, resent(20), timeout_s=30, what="10 more resends")
    assert run.probe.world_ctl("status").data["rejected"] == 0
    assert run.probe.world_ctl("resume").data["paused"] is False
    wait_until(run.world_states, ticks.reached(TICKS - 1), timeout_s=120, what=f"{TICKS} ticks")
    after = {held[0] + 1: [Command("a1", "set", slower)]}
    ticks.assert_in_process("default", TICKS - 1, commands=after)


def test_a_stalled_lockstep_world_resumes_the_run_bit_for_bit(fleet: Fleet) -> None:
    # The world process stopped (SIGSTOP: a stalled or swapped-out host) past the agents'
    # sensor timeout: every agent stops its wheels (no-world), and when the world resumes
    # and sends its tick again each answers it as before, without stepping it a second time
    # (which left its controller a tick ahead of the world, which kept the first answer).
    run = default_run_at_tick_40(fleet)
    stopped: set[str] = set()

    def all_stopped(samples: list[zenoh.Sample]) -> bool:
        states = [AgentState.decode(s.payload.to_bytes()) for s in samples]
        stopped.update(s.id for s in states if s.status == "no-world")
        return stopped == set(run.ids)

    run.ticks.world.process.send_signal(signal.SIGSTOP)
    try:
        wait_until(run.agent_states, all_stopped, timeout_s=30, what="every agent at no-world")
    finally:
        run.ticks.world.process.send_signal(signal.SIGCONT)
    wait_until(run.world_states, run.ticks.reached(TICKS - 1), timeout_s=120, what=f"{TICKS} ticks")
    run.ticks.assert_in_process("default", TICKS - 1)


@pytest.mark.parametrize("scenario", ["default", "paper-moving"])
def test_a_reset_in_lockstep_runs_again_bit_for_bit_as_from_the_start(
    fleet: Fleet, scenario: str
) -> None:
    # After the reset every agent sees the ticks go back and starts its controller afresh,
    # and each drops the others' states of the run before (Layer 6 neighbours): the run
    # from tick 0 is the in-process run again, not one carrying the old run's memory.
    ids = [a.id for a in load_scenario(scenario).agents]
    fleet.start_router()
    probe = fleet.open_probe()
    world_states = probe.watch(keys.WORLD_STATE)
    world = fleet.start_world(scenario, "--lockstep")
    for agent_id in ids:
        fleet.start_agent(agent_id)
    first = Ticks(world)
    wait_until(world_states, first.reached(REPLAY), timeout_s=120, what=f"lockstep tick {REPLAY}")
    assert probe.world_ctl("reset").data["tick"] == 0
    again = Ticks(world, from_tick_0=True)
    wait_until(world_states, again.reached(REPLAY), timeout_s=120, what=f"{REPLAY} ticks again")
    again.assert_in_process(scenario, REPLAY)
    assert first.got[REPLAY].agents != again.got[0].agents  # it had driven before the reset


def test_lockstep_fails_naming_the_slots_that_did_not_join(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    agents_alive = probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    fleet.start_agent("a2")
    # An outside client holding a1's token but never asking world/info?id=a1 (the handshake).
    token = probe.session.liveliness().declare_token(keys.alive_agent("a1"))
    seen: set[str] = set()

    def both(samples: list[zenoh.Sample]) -> bool:
        seen.update(str(s.key_expr) for s in samples)
        return len(seen) == 2

    try:
        wait_until(agents_alive, both, timeout_s=30, what="a1's and a2's tokens")
        result = zenfleet("world", "--lockstep", "--join-timeout", "2", *fleet.bus, timeout_s=60)
    finally:
        token.undeclare()
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last == (
        "zenfleet world: error: lockstep: 2 of 3 agents did not join within 2 s: "
        "a1 (alive, but never asked zenfleet/world/info?id=a1), a3"
    )
