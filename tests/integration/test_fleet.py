"""The walking skeleton, for real: router, world and agent processes over Zenoh on loopback."""

from __future__ import annotations

import math
import signal
from collections.abc import Callable

import pytest
import zenoh

from fleet_harness import Fleet, agent_ids_alive, wait_until
from zenfleet_protocol import keys
from zenfleet_protocol.messages import AgentState, WheelCommand, WorldState
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration

RATE = "60"  # ticks per wall second: 3x real time keeps the test short


def _world_up(samples: list[zenoh.Sample]) -> bool:
    return any(s.kind == zenoh.SampleKind.PUT for s in samples)


def test_three_agents_reach_their_goals_with_zero_contacts(fleet: Fleet) -> None:
    scenario = load_scenario("lanes")
    goals = {a.id: a.goal for a in scenario.agents}
    assert len(goals) == 3
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    agents_alive = probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    states = probe.watch(keys.ALL_AGENT_STATES)
    world_states = probe.watch(keys.WORLD_STATE)

    fleet.start_world("lanes", "--rate", RATE)
    wait_until(world_alive, _world_up, timeout_s=30, what="the world's liveliness token")
    for agent_id in goals:
        fleet.start_agent(agent_id)
    live: set[str] = set()
    wait_until(
        agents_alive,
        lambda s: agent_ids_alive(s, live) >= set(goals),
        timeout_s=30,
        what="every agent's liveliness token",
    )

    latest: dict[str, AgentState] = {}
    contacts: list[tuple[str, str]] = []
    ticks: list[int] = []

    def fold_states(samples: list[zenoh.Sample]) -> bool:
        for sample in samples:
            state = AgentState.decode(sample.payload.to_bytes())
            latest[state.id] = state
        for sample in world_states.drain():
            world = WorldState.decode(sample.payload.to_bytes())
            ticks.append(world.tick)
            contacts.extend(world.contacts)
        return len(latest) == 3 and all(s.status == "arrived" for s in latest.values())

    wait_until(states, fold_states, timeout_s=120, what="every agent to arrive")
    assert contacts == []
    assert ticks == sorted(ticks) and len(ticks) > 100
    for agent_id, state in latest.items():
        goal = goals[agent_id]
        assert goal is not None
        assert math.dist(state.pose[:2], goal) <= 0.1 + 1e-9, agent_id
        assert state.wheels_ref == (0.0, 0.0)
        assert state.controller == "paper"


def test_an_agent_stops_its_wheels_when_the_world_goes_and_resumes_when_it_returns(
    fleet: Fleet,
) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    states = probe.watch(keys.agent_state("a1"))
    wheels = probe.watch(keys.agent_wheels("a1"))
    world = fleet.start_world("default")
    wait_until(world_alive, _world_up, timeout_s=30, what="the world")
    fleet.start_agent("a1", "--sensor-timeout", "0.3")

    def status_is(wanted: str) -> Callable[[list[zenoh.Sample]], bool]:
        def fold(samples: list[zenoh.Sample]) -> bool:
            return any(AgentState.decode(s.payload.to_bytes()).status == wanted for s in samples)

        return fold

    wait_until(states, status_is("driving"), timeout_s=30, what="a1 driving")
    wait_until(
        wheels,
        lambda s: any(WheelCommand.decode(x.payload.to_bytes()).wheels != (0.0, 0.0) for x in s),
        timeout_s=10,
        what="a1 commanding non-zero wheels",
    )
    world.process.send_signal(signal.SIGKILL)
    world.process.wait()
    stopped: list[AgentState] = []

    def fold_no_world(samples: list[zenoh.Sample]) -> bool:
        stopped.extend(
            st
            for s in samples
            if (st := AgentState.decode(s.payload.to_bytes())).status == "no-world"
        )
        return bool(stopped)

    wait_until(states, fold_no_world, timeout_s=10, what="a1 reporting no-world")
    assert stopped[0].wheels_ref == (0.0, 0.0)
    commanded: list[tuple[float, float]] = []

    def fold_zero_wheels(samples: list[zenoh.Sample]) -> bool:
        commanded.extend(WheelCommand.decode(s.payload.to_bytes()).wheels for s in samples)
        return (0.0, 0.0) in commanded

    wait_until(wheels, fold_zero_wheels, timeout_s=10, what="a1 commanding wheels 0")
    # Nothing but zeros after the stop, across further heartbeats.
    wait_until(states, lambda s: len(s) > 0, timeout_s=10, what="a1 heartbeat")
    commanded.extend(WheelCommand.decode(s.payload.to_bytes()).wheels for s in wheels.drain())
    assert set(commanded[commanded.index((0.0, 0.0)) :]) == {(0.0, 0.0)}

    fleet.start_world("default")
    wait_until(states, status_is("driving"), timeout_s=30, what="a1 driving again")
