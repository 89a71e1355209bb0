"""Generated agents: the extra agents of ``up --agents N`` beyond a scenario's slots."""

from __future__ import annotations

import dataclasses
import math

import pytest

from zenfleet_world.scenario import load_scenario, parse_scenario
from zenfleet_world.scenario.dump import dump_scenario
from zenfleet_world.scenario.groups import PlacementError, with_extra_agents
from zenfleet_world.scenario.placement import overlaps


def test_extra_agents_are_placed_clear_of_everything_with_goals() -> None:
    base = load_scenario("paper-moving")
    scenario = with_extra_agents(base, 12)
    extra = scenario.agents[len(base.agents) :]
    assert [a.id for a in extra] == [f"x{i}" for i in range(1, 13)]
    for i, agent in enumerate(scenario.agents):
        x, y, _ = agent.start
        for other in scenario.agents[:i]:
            gap = math.dist((x, y), other.start[:2]) - agent.body.radius_m - other.body.radius_m
            assert gap >= 0.0
    for agent in extra:
        assert agent.goal is not None and agent.body == base.body
        assert agent.comm_radius_m == base.comm.radius_m
        assert not any(overlaps(agent.start[:2], agent.body.radius_m, o) for o in base.obstacles)
        assert not any(overlaps(agent.goal, agent.body.radius_m, o) for o in base.obstacles)
        for other in scenario.agents:
            if other is not agent and other.goal is not None:
                assert math.dist(agent.goal, other.goal) >= 2 * agent.body.radius_m
    # Seeded: the same every time, and it loads back as a scenario file.
    assert with_extra_agents(base, 12) == scenario
    again = parse_scenario(dump_scenario(scenario), source="again.toml")
    assert dataclasses.replace(again, source=scenario.source) == scenario


def test_extra_ids_skip_the_ids_the_scenario_has() -> None:
    text = """
name = "t"
[world]
size = [10.0, 10.0]
[[agents]]
id = "x1"
start = [1.0, 1.0, 0.0]
"""
    scenario = with_extra_agents(parse_scenario(text, source="t.toml"), 2)
    assert [a.id for a in scenario.agents] == ["x1", "x2", "x3"]


def test_no_room_names_the_agent_that_found_none() -> None:
    text = """
name = "tiny"
[world]
size = [1.0, 1.0]
[[agents]]
id = "a1"
start = [0.5, 0.5, 0.0]
"""
    with pytest.raises(PlacementError) as info:
        with_extra_agents(parse_scenario(text, source="tiny.toml"), 20)
    assert info.value.what == "start" and info.value.agent_id.startswith("x")
