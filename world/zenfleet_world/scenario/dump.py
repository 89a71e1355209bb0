"""Write a :class:`~zenfleet_world.scenario.Scenario` back as TOML that loads to the same value.

``parse_scenario(dump_scenario(s), source=…)`` equals ``s`` (except ``source``) bit for bit,
so a generated scenario (a bench family, a seed override) can be handed to a world process as
a file. Groups are written as their expanded agents; every agent carries its full body and
sensor tables. Angles are stored in radians but written in degrees: for each one the nearest
decimal whose ``math.radians`` is exactly the stored value is searched (a few ulps around
``math.degrees``), and :class:`ValueError` is raised if there is none.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from zenfleet_world.scenario import AgentSpec, Scenario, SensorSpec

__all__ = ["dump_scenario"]

_ULP_SEARCH = 64


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write the non-finite number {value} exactly")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _degrees(angle_rad: float) -> float:
    """A float d with ``math.radians(d) == angle_rad`` exactly (ValueError if none near)."""
    d = math.degrees(angle_rad)
    if math.radians(d) == angle_rad:
        return d
    up = down = d
    for _ in range(_ULP_SEARCH):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        for candidate in (up, down):
            if math.radians(candidate) == angle_rad:
                return candidate
    raise ValueError(f"angle {angle_rad!r} rad has no exact degree form")


def _sensors(spec: SensorSpec) -> dict[str, Any]:
    n = spec.count
    table: dict[str, Any] = {}
    if spec.angles_rad == tuple(2.0 * math.pi * i / n for i in range(n)):
        table["count"] = n
    else:
        table["angles_deg"] = [_degrees(a) for a in spec.angles_rad]
    table.update(
        {
            "range": spec.range_m,
            "fov_deg": _degrees(spec.fov_rad),
            "rays": spec.rays_per_cone,
            "noise": spec.noise_m,
            "dropout": spec.dropout,
            "dead": list(spec.dead),
        }
    )
    return table


def _agent(agent: AgentSpec) -> list[str]:
    lines = ["[[agents]]", f"id = {_value(agent.id)}", f"start = {_value(list(agent.start))}"]
    if agent.goal is not None:
        lines.append(f"goal = {_value(list(agent.goal))}")
    lines += [
        f"enable = {_value(agent.enable.to_dict())}",
        f"body = {_value(agent.body.to_dict())}",
        f"sensors = {_value(_sensors(agent.sensors))}",
        f"comm = {_value({'radius': agent.comm_radius_m})}",
    ]
    return lines


def dump_scenario(scenario: Scenario) -> str:
    """TOML text of ``scenario`` (see the module docstring)."""
    world = scenario.world
    lines = [
        f"name = {_value(scenario.name)}",
        f"description = {_value(scenario.description)}",
        f"seed = {scenario.seed}",
        "[world]",
        f"size = {_value(list(world.size_m))}",
        f"dt = {_value(world.dt_s)}",
        f"duration = {_value(world.duration_s)}",
        f"border = {_value(world.border)}",
        "[body]",
        *(f"{k} = {_value(v)}" for k, v in scenario.body.to_dict().items()),
        "[sensors]",
        *(f"{k} = {_value(v)}" for k, v in _sensors(scenario.sensors).items()),
        "[comm]",
        f"radius = {_value(scenario.comm.radius_m)}",
    ]
    if scenario.comm.cell_m is not None:
        lines.append(f"cell = {_value(scenario.comm.cell_m)}")
    for obstacle in scenario.obstacles:
        lines.append("[[obstacles]]")
        lines += [f"{k} = {_value(v)}" for k, v in obstacle.to_dict().items()]
    for mover in scenario.movers:
        lines.append("[[movers]]")
        lines += [f"{k} = {_value(v)}" for k, v in mover.to_dict().items()]
    for agent in scenario.agents:
        lines += _agent(agent)
    for spec in scenario.fields:
        lines.append("[[fields]]")
        lines += [f"{k} = {_value(v)}" for k, v in spec.to_dict().items()]
    return "\n".join(lines) + "\n"
