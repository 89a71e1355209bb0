"""Scenario files: the TOML text read and validated into a :class:`~.schema.Scenario`.

Every problem is reported as a :class:`~.schema.ScenarioError` with a one-line message
``<file>: <dotted.key>: <reason>``, e.g.
``my.toml: agents[1].start: expected 3 numbers [x, y, heading_rad], got 2``.

The whole schema (docs/scenarios.md): ``name``, ``description``, ``seed``, ``[world]`` (with
``border``: whether the arena edge is a wall, default true), ``[body]``, ``[sensors]``,
``[[obstacles]]``, ``[[movers]]``, ``[[agents]]``, ``[[groups]]`` (``circle`` and ``random``
patterns, expanded into agents at load time, after the explicit agents) and ``[[fields]]``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import date, datetime, time
from typing import Any, Final

import numpy as np

from zenfleet_protocol import limits
from zenfleet_protocol.cells import (
    DEFAULT_RADIUS_M,
    MAX_CELLS,
    CellGrid,
    margins_for,
)
from zenfleet_world.polygons import self_crossing
from zenfleet_world.scenario.groups import (
    Members,
    PlacementError,
    circle_group,
    goal_placement,
    random_group,
)
from zenfleet_world.scenario.placement import (
    PLACEMENT_TRIES,
    Placement,
    Scene,
    check_placement,
    fmt,
)
from zenfleet_world.scenario.schema import (
    MOVER_LOOPS,
    AgentSpec,
    BodySpec,
    CircleObstacle,
    CommSpec,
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

__all__ = ["MAX_TRAVEL_RADII", "MIN_RADIUS_M", "MIN_SIGMA_M", "parse_scenario"]

_ID_PATTERN: Final = re.compile(r"[A-Za-z0-9_-]{1,64}")
_FIELD_NAME_PATTERN: Final = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]{0,63}")
_MAX_GROUP: Final = 10_000
#: The smallest body or mover radius and wheel base (m): the physics' substeps are fractions
#: of the radius, and the turn rate is the wheel speeds' difference over the wheel base.
MIN_RADIUS_M: Final = 0.01
#: How many radii a body or a mover may move in one tick (two physics substeps each).
MAX_TRAVEL_RADII: Final = 100
#: The narrowest field source (m): a narrower Gaussian underflows to NaN near its centre.
MIN_SIGMA_M: Final = 1e-3
_MAX_SENSORS: Final = 256
_MAX_RAYS: Final = 32

_WORLD_KEYS: Final = ("size", "dt", "duration", "border")
_BODY_KEYS: Final = ("radius", "wheel_base", "max_wheel_speed")
_SENSOR_KEYS: Final = (
    "count",
    "angles_deg",
    "range",
    "fov_deg",
    "rays",
    "noise",
    "dropout",
    "dead",
)
_OBSTACLE_KEYS: Final[Mapping[str, tuple[str, ...]]] = {
    "circle": ("type", "center", "radius"),
    "segment": ("type", "start", "end"),
    "polygon": ("type", "points"),
}
_AGENT_KEYS: Final = ("id", "start", "goal", "enable", "body", "sensors", "comm")
_COMM_KEYS: Final = ("radius", "cell")
_AGENT_COMM_KEYS: Final = ("radius",)
_MOVER_KEYS: Final = ("radius", "path", "speed", "loop")
_FIELD_KEYS: Final = ("name", "sources", "base")
_SOURCE_KEYS: Final = ("center", "strength", "sigma")
_GROUP_KEYS: Final[Mapping[str, tuple[str, ...]]] = {
    "circle": (
        *("pattern", "count", "center", "radius", "prefix", "enable", "body", "sensors", "comm"),
    ),
    "random": (
        *("pattern", "count", "region", "goals", "prefix", "enable", "body", "sensors", "comm"),
    ),
}
_GROUP_REQUIRED: Final[Mapping[str, tuple[str, ...]]] = {
    "circle": ("count", "center", "radius"),
    "random": ("count",),
}
_ENABLE_KEYS: Final = ("oa", "dtg", "drive")
_TOP_KEYS: Final = (
    "name",
    "description",
    "seed",
    "world",
    "body",
    "sensors",
    "comm",
    "obstacles",
    "movers",
    "agents",
    "groups",
    "fields",
)

_BODY_DEFAULTS: Final[Mapping[str, float]] = {
    "radius": 0.2,
    "wheel_base": 0.3,
    "max_wheel_speed": 0.5,
}


def _type_name(value: object) -> str:
    """The TOML name of a parsed value's type, for error messages."""
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, dict):
        return "table"
    if isinstance(value, datetime | date | time):
        return "datetime"
    return type(value).__name__


class _Parser:
    """Validation helpers bound to one source name (so messages start with the file)."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.seed = 0
        self.dt_s = 0.05  # the world's, once parsed (a speed's reach per tick)

    def error(self, key: str, reason: str) -> ScenarioError:
        return ScenarioError(
            f"{self.source}: {key}: {reason}" if key else f"{self.source}: {reason}"
        )

    # ---- generic values -------------------------------------------------------------------

    def table(self, value: object, key: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {_type_name(value)}")
        return value

    def check_keys(
        self,
        table: Mapping[str, Any],
        prefix: str,
        allowed: tuple[str, ...],
        required: tuple[str, ...] = (),
    ) -> None:
        for name in table:
            if name not in allowed:
                raise self.error(
                    _join(prefix, name), f"unknown key (expected one of {', '.join(allowed)})"
                )
        for name in required:
            if name not in table:
                raise self.error(_join(prefix, name), "missing required key")

    def string(self, value: object, key: str) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {_type_name(value)}")
        return value

    def boolean(self, value: object, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(key, f"expected a boolean, got {_type_name(value)}")
        return value

    def number(self, value: object, key: str) -> float:
        # bool is a subclass of int in Python, but `radius = true` is a mistake, not 1.0.
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"expected a number, got {_type_name(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.error(key, f"expected a finite number, got {value}")
        # Coordinates, lengths, angles, speeds and times all go on the wire, whose decoders
        # refuse magnitudes beyond limits.MAX_COORD (the agents would never hear their world).
        if abs(number) > limits.MAX_COORD:
            raise self.error(
                key, f"expected a number of magnitude <= {limits.MAX_COORD:g}, got {value}"
            )
        return number

    def integer(self, value: object, key: str, low: int, high: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {_type_name(value)}")
        if value < low or (high is not None and value > high):
            bounds = f"in {low}..{high}" if high is not None else f">= {low}"
            raise self.error(key, f"expected an integer {bounds}, got {value}")
        return value

    def positive(self, value: object, key: str) -> float:
        number = self.number(value, key)
        if number <= 0.0:
            raise self.error(key, f"expected a number > 0, got {fmt(number)}")
        return number

    def non_negative(self, value: object, key: str) -> float:
        number = self.number(value, key)
        if number < 0.0:
            raise self.error(key, f"expected a number >= 0, got {fmt(number)}")
        return number

    def in_range(
        self, value: object, key: str, low: float, high: float, *, low_open: bool = False
    ) -> float:
        number = self.number(value, key)
        if number < low or number > high or (low_open and number == low):
            bracket = "(" if low_open else "["
            raise self.error(
                key, f"expected a number in {bracket}{fmt(low)}, {fmt(high)}], got {fmt(number)}"
            )
        return number

    def at_most(self, items: Sequence[Any], key: str, limit: int, *, what: str = "") -> None:
        """At most ``limit`` items: the wire carries no more (world info, world state)."""
        if len(items) > limit:
            raise self.error(key, f"expected at most {limit} {what or key}, got {len(items)}")

    def array(self, value: object, key: str, what: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.error(key, f"expected {what}, got {_type_name(value)}")
        return value

    def vector(self, value: object, key: str, labels: str) -> tuple[float, ...]:
        """A fixed-length list of numbers; ``labels`` like ``"x, y"`` gives length and names."""
        n = len(labels.split(","))
        what = f"{n} numbers [{labels}]"
        items = self.array(value, key, what)
        if len(items) != n:
            raise self.error(key, f"expected {what}, got {len(items)}")
        return tuple(self.number(item, f"{key}[{i}]") for i, item in enumerate(items))

    def point(self, value: object, key: str) -> tuple[float, float]:
        x, y = self.vector(value, key, "x, y")
        return (x, y)

    # ---- sections ---------------------------------------------------------------------------

    def world(self, doc: Mapping[str, Any]) -> WorldSpec:
        if "world" not in doc:
            raise self.error("world", "missing required table")
        table = self.table(doc["world"], "world")
        self.check_keys(table, "world", _WORLD_KEYS, required=("size",))
        w, h = self.vector(table["size"], "world.size", "width, height")
        for i, extent in enumerate((w, h)):
            if extent <= 0.0:
                raise self.error(f"world.size[{i}]", f"expected a number > 0, got {fmt(extent)}")
        dt = self.in_range(table.get("dt", 0.05), "world.dt", 0.0, 1.0, low_open=True)
        duration = self.positive(table.get("duration", 60.0), "world.duration")
        border = self.boolean(table.get("border", True), "world.border")
        return WorldSpec(size_m=(w, h), dt_s=dt, duration_s=duration, border=border)

    def body(self, table: Mapping[str, Any], key_of: Callable[[str], str]) -> BodySpec:
        radius = self.radius(table["radius"], key_of("radius"))
        speed_key = key_of("max_wheel_speed")
        speed = self.in_range(
            table["max_wheel_speed"], speed_key, 0.0, limits.MAX_WHEEL_SPEED, low_open=True
        )
        self.travel(speed, radius, speed_key)
        return BodySpec(
            radius_m=radius,
            wheel_base_m=self.in_range(
                table["wheel_base"], key_of("wheel_base"), MIN_RADIUS_M, limits.MAX_COORD
            ),
            max_wheel_speed_mps=speed,
        )

    def radius(self, value: object, key: str) -> float:
        """A body's or a mover's radius: at least MIN_RADIUS_M (the physics' substeps are
        fractions of it: 1e-300 m never finished a tick)."""
        radius = self.positive(value, key)
        if radius < MIN_RADIUS_M:
            raise self.error(key, f"expected a radius >= {MIN_RADIUS_M:g} m, got {fmt(radius)}")
        return radius

    def travel(self, speed_mps: float, radius_m: float, key: str) -> None:
        """At most MAX_TRAVEL_RADII radii a tick (each is two substeps of the physics)."""
        reach = speed_mps * self.dt_s
        if reach > MAX_TRAVEL_RADII * radius_m:
            raise self.error(
                key,
                f"{fmt(speed_mps)} m/s for dt {fmt(self.dt_s)} s moves {fmt(reach)} m a tick, "
                f"more than {MAX_TRAVEL_RADII} times the radius {fmt(radius_m)} m",
            )

    def sensors(self, table: Mapping[str, Any], key_of: Callable[[str], str]) -> SensorSpec:
        count: int | None = None
        if "count" in table:
            count = self.integer(table["count"], key_of("count"), 1, _MAX_SENSORS)
        if "angles_deg" in table:
            key = key_of("angles_deg")
            items = self.array(table["angles_deg"], key, "an array of angles in degrees")
            if not 1 <= len(items) <= _MAX_SENSORS:
                raise self.error(key, f"expected 1..{_MAX_SENSORS} angles, got {len(items)}")
            angles = tuple(
                math.radians(self.number(item, f"{key}[{i}]")) for i, item in enumerate(items)
            )
            if count is not None and count != len(angles):
                raise self.error(
                    key_of("count"),
                    f"count {count} does not match the {len(angles)} entries of angles_deg "
                    "(omit count when giving angles_deg)",
                )
        else:
            n = 16 if count is None else count
            angles = tuple(2.0 * math.pi * i / n for i in range(n))
        dead_key = key_of("dead")
        dead_items = self.array(table.get("dead", []), dead_key, "an array of sensor indices")
        dead: list[int] = []
        for i, item in enumerate(dead_items):
            index = self.integer(item, f"{dead_key}[{i}]", 0)
            if index >= len(angles):
                raise self.error(
                    f"{dead_key}[{i}]",
                    f"sensor index {index} out of range (0..{len(angles) - 1} for "
                    f"{len(angles)} sensors)",
                )
            if index in dead:
                raise self.error(f"{dead_key}[{i}]", f"duplicate sensor index {index}")
            dead.append(index)
        return SensorSpec(
            angles_rad=angles,
            range_m=self.in_range(
                table.get("range", 2.0), key_of("range"), 0.0, limits.MAX_RANGE, low_open=True
            ),
            fov_rad=math.radians(
                self.in_range(
                    table.get("fov_deg", 20.0), key_of("fov_deg"), 0.0, 360.0, low_open=True
                )
            ),
            rays_per_cone=self.integer(table.get("rays", 3), key_of("rays"), 1, _MAX_RAYS),
            noise_m=self.in_range(table.get("noise", 0.0), key_of("noise"), 0.0, limits.MAX_RANGE),
            dropout=self.in_range(table.get("dropout", 0.0), key_of("dropout"), 0.0, 1.0),
            dead=tuple(sorted(dead)),
        )

    def obstacle(self, value: object, key: str) -> Obstacle:
        table = self.table(value, key)
        if "type" not in table:
            raise self.error(f"{key}.type", "missing required key (circle, segment or polygon)")
        kind = self.string(table["type"], f"{key}.type")
        if kind not in _OBSTACLE_KEYS:
            raise self.error(
                f"{key}.type",
                f"unknown obstacle type {kind!r} (expected circle, segment or polygon)",
            )
        allowed = _OBSTACLE_KEYS[kind]
        self.check_keys(table, key, allowed, required=allowed)
        if kind == "circle":
            return CircleObstacle(
                center=self.point(table["center"], f"{key}.center"),
                radius_m=self.positive(table["radius"], f"{key}.radius"),
            )
        if kind == "segment":
            start = self.point(table["start"], f"{key}.start")
            end = self.point(table["end"], f"{key}.end")
            if start == end:
                raise self.error(f"{key}.end", "segment has zero length (end equals start)")
            return SegmentObstacle(start=start, end=end)
        pkey = f"{key}.points"
        items = self.array(table["points"], pkey, "an array of [x, y] points")
        if len(items) < 3:
            raise self.error(pkey, f"expected at least 3 points, got {len(items)}")
        self.at_most(items, pkey, limits.MAX_ITEMS, what="points")
        points = tuple(self.point(item, f"{pkey}[{i}]") for i, item in enumerate(items))
        if abs(_shoelace_area(points)) <= 1e-12:
            raise self.error(pkey, "polygon has zero area")
        crossing = self_crossing(points)
        if crossing is not None:
            i, j = crossing
            raise self.error(
                pkey,
                f"the polygon crosses itself: its edge from point {i} meets its edge from "
                f"point {j} (give the outline in order, without loops)",
            )
        return PolygonObstacle(points=points)

    def comm_radius(self, value: object, key: str) -> float:
        return self.in_range(value, key, 0.0, limits.MAX_RANGE, low_open=True)

    def comm(self, table: Mapping[str, Any]) -> CommSpec:
        self.check_keys(table, "comm", _COMM_KEYS)
        radius = self.comm_radius(table.get("radius", DEFAULT_RADIUS_M), "comm.radius")
        cell = None
        if "cell" in table:
            cell = self.in_range(table["cell"], "comm.cell", 0.0, limits.MAX_RANGE, low_open=True)
        return CommSpec(radius_m=radius, cell_m=cell)

    def enable(self, value: object, key: str) -> EnableFlags:
        table = self.table(value, key)
        self.check_keys(table, key, _ENABLE_KEYS)
        flags = {name: self.boolean(item, f"{key}.{name}") for name, item in table.items()}
        return EnableFlags(**flags)

    def mover(self, value: object, key: str, size: tuple[float, float]) -> MoverSpec:
        table = self.table(value, key)
        self.check_keys(table, key, _MOVER_KEYS, required=("radius", "path", "speed"))
        radius = self.radius(table["radius"], f"{key}.radius")
        pkey = f"{key}.path"
        items = self.array(table["path"], pkey, "an array of [x, y] waypoints")
        if not 1 <= len(items) <= 1024:
            raise self.error(pkey, f"expected 1..1024 waypoints, got {len(items)}")
        path = tuple(self.point(item, f"{pkey}[{i}]") for i, item in enumerate(items))
        w, h = size
        for i, (x, y) in enumerate(path):
            if not (0.0 <= x <= w and 0.0 <= y <= h):
                raise self.error(
                    f"{pkey}[{i}]",
                    f"waypoint ({fmt(x)}, {fmt(y)}) is outside the {fmt(w)} x {fmt(h)} m arena",
                )
        speed = self.non_negative(table["speed"], f"{key}.speed")
        if speed > 1e3:
            raise self.error(f"{key}.speed", f"expected a number <= 1000, got {fmt(speed)}")
        self.travel(speed, radius, f"{key}.speed")
        loop = self.string(table.get("loop", "bounce"), f"{key}.loop")
        if loop not in MOVER_LOOPS:
            raise self.error(f"{key}.loop", f"expected bounce or cycle, got {loop!r}")
        if speed > 0.0 and all(p == path[0] for p in path):
            raise self.error(pkey, "a moving mover needs a path of non-zero length")
        return MoverSpec(radius_m=radius, path=path, speed_mps=speed, loop=loop)

    def field_spec(self, value: object, key: str) -> FieldSpec:
        table = self.table(value, key)
        self.check_keys(table, key, _FIELD_KEYS, required=("name", "sources"))
        name = self.string(table["name"], f"{key}.name")
        if not _FIELD_NAME_PATTERN.fullmatch(name):
            raise self.error(
                f"{key}.name",
                f"expected a name matching [A-Za-z_][A-Za-z0-9_.-]{{0,63}}, got {name!r}",
            )
        skey = f"{key}.sources"
        items = self.array(table["sources"], skey, "an array of tables")
        if len(items) > 1024:  # none: a constant field, its base
            raise self.error(skey, f"expected at most 1024 sources, got {len(items)}")
        sources = []
        for i, item in enumerate(items):
            k = f"{skey}[{i}]"
            src = self.table(item, k)
            self.check_keys(src, k, _SOURCE_KEYS, required=_SOURCE_KEYS)
            strength = self.number(src["strength"], f"{k}.strength")
            if abs(strength) > 1e6:
                raise self.error(f"{k}.strength", f"expected |strength| <= 1e6, got {strength:g}")
            sources.append(
                FieldSource(
                    center=self.point(src["center"], f"{k}.center"),
                    strength=strength,
                    sigma_m=self.in_range(
                        src["sigma"], f"{k}.sigma", MIN_SIGMA_M, limits.MAX_COORD
                    ),
                )
            )
        base = self.number(table.get("base", 0.0), f"{key}.base")
        if abs(base) > 1e6:
            raise self.error(f"{key}.base", f"expected |base| <= 1e6, got {base:g}")
        return FieldSpec(name=name, sources=tuple(sources), base=base)


@dataclass(frozen=True)
class _Context:
    """What agents and groups are merged with: the raw default tables."""

    body_raw: Mapping[str, Any]
    sensor_table: Mapping[str, Any]
    comm: CommSpec


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _shoelace_area(points: tuple[tuple[float, float], ...]) -> float:
    total = 0.0
    for (x1, y1), (x2, y2) in zip(points, points[1:] + points[:1], strict=True):
        total += x1 * y2 - x2 * y1
    return 0.5 * total


def _merged(
    defaults: Mapping[str, Any], override: Mapping[str, Any], own: str, inherited: str
) -> tuple[dict[str, Any], Callable[[str], str]]:
    """Defaults updated by an override table, plus a key namer pointing at each value's origin."""
    merged = {**defaults, **override}

    def key_of(name: str) -> str:
        return f"{own}.{name}" if name in override else f"{inherited}.{name}"

    return merged, key_of


def _platform(p: _Parser, ctx: _Context, table: Mapping[str, Any], key: str) -> Members:
    """Body, sensors, enables and communication radius of an agent or group table (defaults
    merged with overrides), as members without ids yet."""
    body_override = p.table(table.get("body", {}), f"{key}.body")
    p.check_keys(body_override, f"{key}.body", _BODY_KEYS)
    body = p.body(*_merged(ctx.body_raw, body_override, f"{key}.body", "body"))
    sensor_override = p.table(table.get("sensors", {}), f"{key}.sensors")
    p.check_keys(sensor_override, f"{key}.sensors", _SENSOR_KEYS)
    base = dict(ctx.sensor_table)
    if "count" in sensor_override or "angles_deg" in sensor_override:
        # The layout (count or explicit angles) is overridden as a whole.
        base.pop("count", None)
        base.pop("angles_deg", None)
    sensors = p.sensors(*_merged(base, sensor_override, f"{key}.sensors", "sensors"))
    enable = p.enable(table["enable"], f"{key}.enable") if "enable" in table else EnableFlags()
    comm = p.table(table.get("comm", {}), f"{key}.comm")
    p.check_keys(comm, f"{key}.comm", _AGENT_COMM_KEYS)
    radius = ctx.comm.radius_m
    if "radius" in comm:
        radius = p.comm_radius(comm["radius"], f"{key}.comm.radius")
    return Members((), body, sensors, enable, radius)


def _check_id(p: _Parser, agent_id: str, key: str, first_key: dict[str, str]) -> None:
    if not _ID_PATTERN.fullmatch(agent_id):
        raise p.error(key, f"expected an id matching [A-Za-z0-9_-]{{1,64}}, got {agent_id!r}")
    if agent_id in first_key:
        raise p.error(key, f"duplicate id {agent_id!r} (first used by {first_key[agent_id]})")


def _agent(
    p: _Parser, ctx: _Context, item: object, key: str, first_key: dict[str, str]
) -> AgentSpec:
    table = p.table(item, key)
    p.check_keys(table, key, _AGENT_KEYS, required=("id", "start"))
    agent_id = p.string(table["id"], f"{key}.id")
    _check_id(p, agent_id, f"{key}.id", first_key)
    first_key[agent_id] = key
    x, y, heading = p.vector(table["start"], f"{key}.start", "x, y, heading_rad")
    goal = p.point(table["goal"], f"{key}.goal") if "goal" in table else None
    return _platform(p, ctx, table, key).agent(agent_id, (x, y, heading), goal)


def _group(
    p: _Parser, ctx: _Context, item: object, key: str, *, seen: dict[str, str], placed: Placement
) -> list[AgentSpec]:
    """Expand one ``[[groups]]`` table into agents (ids ``<prefix><1..count>``)."""
    table = p.table(item, key)
    if "pattern" not in table:
        raise p.error(f"{key}.pattern", "missing required key (circle or random)")
    pattern = p.string(table["pattern"], f"{key}.pattern")
    if pattern not in _GROUP_KEYS:
        raise p.error(f"{key}.pattern", f"unknown pattern {pattern!r} (expected circle or random)")
    p.check_keys(table, key, _GROUP_KEYS[pattern], required=_GROUP_REQUIRED[pattern])
    count = p.integer(table["count"], f"{key}.count", 1, _MAX_GROUP)
    index = key[key.index("[") + 1 : key.index("]")]
    prefix = p.string(table.get("prefix", f"g{index}-"), f"{key}.prefix")
    kit = _platform(p, ctx, table, key)
    ids = tuple(f"{prefix}{i + 1}" for i in range(count))
    for agent_id in ids:
        _check_id(p, agent_id, f"{key}.prefix", seen)
        seen[agent_id] = key
    members = dataclasses.replace(kit, ids=ids)
    if pattern == "circle":
        center = p.point(table["center"], f"{key}.center")
        return circle_group(
            members, center=center, radius_m=p.positive(table["radius"], f"{key}.radius")
        )
    w, h = placed.size
    region = (0.0, 0.0, w, h)
    if "region" in table:
        x0, y0, x1, y1 = p.vector(table["region"], f"{key}.region", "x_min, y_min, x_max, y_max")
        if not (x0 < x1 and y0 < y1):
            raise p.error(f"{key}.region", "expected x_min < x_max and y_min < y_max")
        region = (x0, y0, x1, y1)
    with_goals = p.boolean(table.get("goals", True), f"{key}.goals")
    rng = np.random.default_rng([p.seed, zlib.crc32(key.encode())])
    try:
        goals = goal_placement(placed) if with_goals else None
        return random_group(members, rng=rng, region=region, placed=placed, goals=goals)
    except PlacementError as exc:
        if exc.what == "goal":
            raise p.error(
                f"{key}.goals", f"could not place a free goal for agent {exc.agent_id!r}"
            ) from None
        raise p.error(
            f"{key}.count",
            f"could not place agent {exc.agent_id!r} without overlap in {PLACEMENT_TRIES} tries "
            "(too many agents for the free space)",
        ) from None


def parse_scenario(text: str, *, source: str, seed: int | None = None) -> Scenario:
    """Parse and validate a scenario from TOML text; ``source`` prefixes every error message.

    ``seed`` (>= 0), when given, replaces the file's ``seed`` for every draw it makes: random
    groups' placements here, and the run's sensor noise (``Scenario.seed``).
    """
    p = _Parser(source)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise p.error("", f"invalid TOML: {' '.join(str(exc).split())}") from None
    except RecursionError:  # tomllib recurses per nesting level
        raise p.error("", "invalid TOML: nested too deeply") from None
    p.check_keys(doc, "", _TOP_KEYS, required=("name",))

    name = p.string(doc["name"], "name")
    if not name.strip():
        raise p.error("name", "must not be empty")
    if len(name) > limits.MAX_NAME_LEN:
        raise p.error("name", f"expected at most {limits.MAX_NAME_LEN} characters, got {len(name)}")
    description = p.string(doc.get("description", ""), "description")
    if len(description) > limits.MAX_TEXT_LEN:
        raise p.error(
            "description",
            f"expected at most {limits.MAX_TEXT_LEN} characters, got {len(description)}",
        )
    seed = p.integer(doc.get("seed", 0) if seed is None else seed, "seed", 0)
    p.seed = seed
    world = p.world(doc)
    p.dt_s = world.dt_s

    body_table = p.table(doc.get("body", {}), "body")
    p.check_keys(body_table, "body", _BODY_KEYS)
    body_raw = {**_BODY_DEFAULTS, **body_table}
    default_body = p.body(body_raw, lambda k: f"body.{k}")

    sensor_table = p.table(doc.get("sensors", {}), "sensors")
    p.check_keys(sensor_table, "sensors", _SENSOR_KEYS)
    default_sensors = p.sensors(sensor_table, lambda k: f"sensors.{k}")
    comm = p.comm(p.table(doc.get("comm", {}), "comm"))
    ctx = _Context(body_raw=body_raw, sensor_table=sensor_table, comm=comm)

    obstacle_items = p.array(doc.get("obstacles", []), "obstacles", "an array of tables")
    p.at_most(obstacle_items, "obstacles", limits.MAX_ITEMS)
    obstacles = tuple(p.obstacle(item, f"obstacles[{i}]") for i, item in enumerate(obstacle_items))
    mover_items = p.array(doc.get("movers", []), "movers", "an array of tables")
    p.at_most(mover_items, "movers", limits.MAX_ITEMS)
    movers = tuple(
        p.mover(item, f"movers[{i}]", world.size_m) for i, item in enumerate(mover_items)
    )
    field_items = p.array(doc.get("fields", []), "fields", "an array of tables")
    fields = tuple(p.field_spec(item, f"fields[{i}]") for i, item in enumerate(field_items))
    seen_fields: dict[str, int] = {}
    for i, spec in enumerate(fields):
        if spec.name in seen_fields:
            raise p.error(
                f"fields[{i}].name",
                f"duplicate field name {spec.name!r} "
                f"(first used by fields[{seen_fields[spec.name]}])",
            )
        seen_fields[spec.name] = i

    scene = Scene(world.size_m, obstacles, movers)
    first_key: dict[str, str] = {}
    agent_items = p.array(doc.get("agents", []), "agents", "an array of tables")
    p.at_most(agent_items, "agents", limits.MAX_ITEMS)
    agents = [_agent(p, ctx, item, f"agents[{i}]", first_key) for i, item in enumerate(agent_items)]
    keys = [f"agents[{i}]" for i in range(len(agents))]
    warnings: dict[str, None] = {}  # ordered, once each (groups re-check the earlier agents)
    check_placement(scene, agents, keys, warnings=warnings, error=p.error)

    group_items = p.array(doc.get("groups", []), "groups", "an array of tables")
    placed = Placement(
        world.size_m,
        list(obstacles),
        [(a.start[0], a.start[1], a.body.radius_m) for a in agents],
        list(movers),
    )
    for g, item in enumerate(group_items):
        key = f"groups[{g}]"
        members = _group(p, ctx, item, key, seen=first_key, placed=placed)
        agents.extend(members)
        keys.extend([key] * len(members))
        p.at_most(agents, key, limits.MAX_ITEMS, what="agents in all")
        check_placement(scene, agents, keys, warnings=warnings, error=p.error)
        placed.discs = [(a.start[0], a.start[1], a.body.radius_m) for a in agents]

    scenario = Scenario(
        name=name,
        description=description,
        seed=seed,
        world=world,
        body=default_body,
        sensors=default_sensors,
        obstacles=obstacles,
        agents=tuple(agents),
        source=source,
        movers=movers,
        fields=fields,
        comm=comm,
        warnings=tuple(warnings),
    )
    _check_cells(p, scenario)
    return scenario


def _check_cells(p: _Parser, scenario: Scenario) -> None:
    """Refuse cells so small for the radii that an agent would listen to more than
    :data:`~zenfleet_protocol.cells.MAX_CELLS` of them."""
    radius = max([scenario.comm.radius_m, *(a.comm_radius_m for a in scenario.agents)])
    speed = max([0.0, *(a.body.max_wheel_speed_mps for a in scenario.agents)])
    _, exit_m = margins_for(speed, scenario.world.dt_s)
    span = CellGrid(scenario.comm_cell_m).span(radius + exit_m)
    if span > MAX_CELLS:
        key = "comm.cell" if scenario.comm.cell_m is not None else "comm.radius"
        raise p.error(
            key,
            f"cells of {fmt(scenario.comm_cell_m)} m for a radius of {fmt(radius)} m: an agent "
            f"would listen to up to {span} cells, more than {MAX_CELLS} (larger cells)",
        )
