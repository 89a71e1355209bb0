"""Scenarios: the schema (:mod:`.schema`), the TOML parser and its validation (:mod:`.parser`),
where bodies may stand (:mod:`.placement`), generated agents (:mod:`.groups`), the built-ins
(:mod:`.builtins`) and the TOML writer (:mod:`.dump`). docs/scenarios.md is the user's guide.
"""

from zenfleet_world.scenario.builtins import builtin_scenarios, load_scenario, read_scenario
from zenfleet_world.scenario.parser import parse_scenario
from zenfleet_world.scenario.placement import Placement
from zenfleet_world.scenario.schema import (
    AgentSpec,
    BodySpec,
    CircleObstacle,
    EnableFlags,
    FieldSource,
    FieldSpec,
    MoverSpec,
    Obstacle,
    PolygonObstacle,
    Scenario,
    ScenarioError,
    SegmentObstacle,
    SensorSpec,
    WorldSpec,
)

__all__ = [
    "AgentSpec",
    "BodySpec",
    "CircleObstacle",
    "EnableFlags",
    "FieldSource",
    "FieldSpec",
    "MoverSpec",
    "Obstacle",
    "Placement",
    "PolygonObstacle",
    "Scenario",
    "ScenarioError",
    "SegmentObstacle",
    "SensorSpec",
    "WorldSpec",
    "builtin_scenarios",
    "load_scenario",
    "parse_scenario",
    "read_scenario",
]
