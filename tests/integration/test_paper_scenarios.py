"""The paper's experiments over real processes: router, lockstep world and one agent process
per robot (the default controller, ``paper``), over Zenoh on loopback."""

from __future__ import annotations

import math

import pytest
import zenoh

from fleet_harness import Fleet, agent_ids_alive, wait_until
from zenfleet.bench.runner import run_in_process
from zenfleet_protocol import keys
from zenfleet_protocol.messages import AgentState, WorldState
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration


def _off_line_m(
    pose: tuple[float, float, float],
    start: tuple[float, float, float],
    goal: tuple[float, float],
) -> float:
    """How far ``pose`` lies from the straight line through ``start`` and ``goal`` (m)."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    return abs(dx * (pose[1] - start[1]) - dy * (pose[0] - start[0])) / math.hypot(dx, dy)


@pytest.mark.parametrize("name", ["paper-stationary", "paper-moving"])
def test_the_paper_scenario_succeeds_over_real_processes(fleet: Fleet, name: str) -> None:
    scenario = load_scenario(name)
    robots = {a.id: a.goal for a in scenario.agents if a.enable.oa}
    fleet.start_router()
    probe = fleet.open_probe()
    agents_alive = probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    states = probe.watch(keys.ALL_AGENT_STATES)
    world_states = probe.watch(keys.WORLD_STATE)
    fleet.start_world(name, "--lockstep", "--step-timeout", "30")
    for agent in scenario.agents:
        fleet.start_agent(agent.id)
    live: set[str] = set()
    wait_until(
        agents_alive,
        lambda s: agent_ids_alive(s, live) >= {a.id for a in scenario.agents},
        timeout_s=60,
        what="every agent's liveliness token",
    )
    latest: dict[str, AgentState] = {}
    avoided = set()
    poses: dict[int, dict[str, tuple[float, float, float]]] = {}
    contacts: list[tuple[str, str]] = []

    def fold(samples: list[zenoh.Sample]) -> bool:
        for sample in samples:
            state = AgentState.decode(sample.payload.to_bytes())
            latest[state.id] = state
            if state.arb.A > 0.5:
                avoided.add(state.id)
        for sample in world_states.drain():
            world = WorldState.decode(sample.payload.to_bytes())
            poses.setdefault(world.tick, world.agents)
            contacts.extend(world.contacts)
        return all(latest.get(i) is not None and latest[i].status == "arrived" for i in robots)

    wait_until(states, fold, timeout_s=300, what=f"the robots of {name} to arrive")
    assert contacts == []
    for agent_id, goal in robots.items():
        state = latest[agent_id]
        assert goal is not None
        assert math.dist(state.pose[:2], goal) <= 0.1 + 1e-9
        assert state.controller == "paper"
        # The obstacles were avoided, not missed by luck: the robot left the straight line
        # from its start to its goal; among the stationary ones L1 did it, and the
        # arbitration telemetry shows it (A > 0.5); the movers were given way to (L2's aim).
        (start,) = [a.start for a in scenario.agents if a.id == agent_id]
        assert max(_off_line_m(p[agent_id], start, goal) for p in poses.values()) > 0.2
        if name == "paper-stationary":
            assert agent_id in avoided
    # Lockstep reproduces the in-process bench run tick for tick, to the bit.
    reference = run_in_process(scenario, controller="paper")
    for tick, agents in sorted(poses.items()):
        if tick > reference.ticks:
            break
        for agent_id, pose in agents.items():
            assert pose == tuple(reference.agents[agent_id].poses[tick]), (tick, agent_id)
