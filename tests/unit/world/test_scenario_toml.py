"""A scenario written back as TOML loads to the same value, bit for bit."""

from __future__ import annotations

import dataclasses

import pytest

from zenfleet_world.scenario import builtin_scenarios, load_scenario, parse_scenario
from zenfleet_world.scenario.dump import dump_scenario


@pytest.mark.parametrize("name", [name for name, _ in builtin_scenarios()])
def test_builtins_round_trip_exactly(name: str) -> None:
    scenario = load_scenario(name)
    again = parse_scenario(dump_scenario(scenario), source="again.toml")
    assert dataclasses.replace(again, source=scenario.source) == scenario


def test_odd_angles_and_seed_round_trip() -> None:
    text = """
name = "odd"
seed = 12345
[world]
size = [7.3, 4.1]
dt = 0.033
[sensors]
angles_deg = [0.1, 33.3, -71.7, 123.456789, 359.9]
fov_deg = 17.3
noise = 0.013
[[groups]]
pattern = "random"
count = 5
prefix = "q"
"""
    scenario = parse_scenario(text, source="odd.toml")
    scenario = dataclasses.replace(scenario, seed=99)
    again = parse_scenario(dump_scenario(scenario), source="odd.toml")
    assert again == scenario
    assert again.agents[0].sensors.angles_rad == scenario.sensors.angles_rad


def test_communication_settings_round_trip() -> None:
    text = """
name = "comm"
[world]
size = [20.0, 20.0]
[comm]
radius = 7.5
cell = 3.0
[[agents]]
id = "a1"
start = [1.0, 1.0, 0.0]
comm = { radius = 2.5 }
[[groups]]
pattern = "random"
count = 3
"""
    scenario = parse_scenario(text, source="comm.toml")
    again = parse_scenario(dump_scenario(scenario), source="comm.toml")
    assert again == scenario
    assert [a.comm_radius_m for a in again.agents] == [2.5, 7.5, 7.5, 7.5]
