"""Seeded scenario families: the classic failure cases of potential-field navigation.

Every generator takes a seed (and its family's parameters) and returns a validated
:class:`~zenfleet_world.scenario.Scenario`: the scene is written as scenario TOML and parsed,
so it passes the same checks as a file. Robots are the default body (radius 0.2 m, so one
diameter D = 0.4 m) with a 16-sensor ring of 2 m range. The seed jitters starts, goals and
obstacles with ``numpy.random.default_rng(seed)`` and becomes the scenario's seed.

Families: ``gap`` (two discs closing a wall, gap of ``width_d`` diameters; a robot may also
go round them), ``wallgap`` (a gap of ``width_d`` diameters in a wall across the arena: the
only way through), ``corridor``
(L-bend of ``width_d`` diameters), ``wall`` (a wall in front of the goal), ``utrap``,
``goalnear`` (goal 0.1 m from an obstacle's surface), ``clutter`` (random discs, gaps of at
least 2 D), ``crossing`` (one non-reactive mover), ``movers`` (four non-reactive movers),
``swap`` (head-on swap of two reactive robots), ``circle`` (N robots swap across a circle).
Movers are agents with ``enable = { oa = false }`` driving to their own goals.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from zenfleet_world.scenario import Scenario, parse_scenario

D = 0.4  # robot diameter of the families (m)
R = D / 2

Generator = Callable[[int], Scenario]


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def scene(
    name: str,
    *,
    seed: int,
    size: tuple[float, float],
    duration_s: float,
    obstacles: list[dict[str, Any]],
    agents: list[dict[str, Any]],
    description: str = "",
    sensors: Mapping[str, Any] | None = None,
) -> Scenario:
    """A scenario from plain values, through the TOML parser (so it is validated)."""
    lines = [
        f"name = {_toml_value(name)}",
        f"description = {_toml_value(description or name)}",
        f"seed = {seed}",
        "[world]",
        f"size = {_toml_value(list(size))}",
        "dt = 0.05",
        f"duration = {_toml_value(float(duration_s))}",
        "[body]",
        f"radius = {R}",
        "wheel_base = 0.3",
        "max_wheel_speed = 0.5",
        "[sensors]",
        "count = 16",
        "range = 2.0",
        "fov_deg = 20.0",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in (sensors or {}).items()]
    for obstacle in obstacles:
        lines.append("[[obstacles]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in obstacle.items()]
    for agent in agents:
        lines.append("[[agents]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in agent.items()]
    return parse_scenario("\n".join(lines) + "\n", source=f"family:{name}")


def _circle(x: float, y: float, r: float) -> dict[str, Any]:
    return {"type": "circle", "center": [x, y], "radius": r}


def _wall(x1: float, y1: float, x2: float, y2: float) -> dict[str, Any]:
    return {"type": "segment", "start": [x1, y1], "end": [x2, y2]}


def _robot(
    agent_id: str, start: tuple[float, float, float], goal: tuple[float, float], **extra: Any
) -> dict[str, Any]:
    return {"id": agent_id, "start": list(start), "goal": list(goal), **extra}


def _mover(
    agent_id: str, start: tuple[float, float, float], goal: tuple[float, float], speed: float
) -> dict[str, Any]:
    return _robot(
        agent_id, start, goal, enable={"oa": False}, body={"max_wheel_speed": speed / 0.8}
    )


def gap(seed: int, width_d: float = 1.5) -> Scenario:
    """Two discs (radius 0.5 m) with a gap of ``width_d`` diameters on the straight line
    from start to goal: summed repulsion closes such gaps for classic potential fields."""
    rng = np.random.default_rng(seed)
    w, h = 10.0, 6.0
    yc = 3.0 + rng.uniform(-0.2, 0.2)
    half = width_d * D / 2
    r = 0.5
    obstacles = [_circle(5.0, yc - half - r, r), _circle(5.0, yc + half + r, r)]
    start = (1.0, yc + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
    goal = (9.0, yc + rng.uniform(-0.3, 0.3))
    return scene(
        f"gap-{width_d:g}D",
        seed=seed,
        size=(w, h),
        duration_s=60.0,
        obstacles=obstacles,
        agents=[_robot("r1", start, goal)],
    )


def wallgap(seed: int, width_d: float = 1.5) -> Scenario:
    """A wall across the whole arena at x = 5 m with one gap of ``width_d`` diameters: unlike
    ``gap`` there is no way round, the robot must pass the gap."""
    rng = np.random.default_rng(seed)
    half = width_d * D / 2
    yc = 3.0 + rng.uniform(-0.2, 0.2)
    obstacles = [_wall(5.0, 0.0, 5.0, yc - half), _wall(5.0, yc + half, 5.0, 6.0)]
    start = (1.0, 3.0 + rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3))
    goal = (9.0, 3.0 + rng.uniform(-0.5, 0.5))
    return scene(
        f"wallgap-{width_d:g}D",
        seed=seed,
        size=(10.0, 6.0),
        duration_s=60.0,
        obstacles=obstacles,
        agents=[_robot("r1", start, goal)],
    )


def corridor(seed: int, width_d: float = 1.75) -> Scenario:
    """An L-bend corridor ``width_d`` diameters wide: east for 5 m, then north for 4 m."""
    rng = np.random.default_rng(seed)
    half = width_d * D / 2
    yc, xc = 1.2, 6.0
    obstacles = [
        _wall(0.0, yc - half, xc + half, yc - half),
        _wall(xc + half, yc - half, xc + half, 7.0),
        _wall(0.0, yc + half, xc - half, yc + half),
        _wall(xc - half, yc + half, xc - half, 7.0),
    ]
    lateral = rng.uniform(-0.3, 0.3) * (half - R)
    start = (0.8 + rng.uniform(0.0, 0.4), yc + lateral, rng.uniform(-0.2, 0.2))
    goal = (xc, 6.2)
    return scene(
        f"corridor-{width_d:g}D",
        seed=seed,
        size=(8.0, 7.0),
        duration_s=90.0,
        obstacles=obstacles,
        agents=[_robot("r1", start, goal)],
    )


def wall(seed: int) -> Scenario:
    """A 2.5 m wall square in front of the goal, 1.5 m before it."""
    rng = np.random.default_rng(seed)
    yc = 3.0 + rng.uniform(-0.3, 0.3)
    obstacles = [_wall(5.0, yc - 1.25, 5.0, yc + 1.25)]
    start = (1.5, yc + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
    goal = (6.5, yc + rng.uniform(-0.3, 0.3))
    return scene(
        "wall",
        seed=seed,
        size=(9.0, 6.0),
        duration_s=60.0,
        obstacles=obstacles,
        agents=[_robot("r1", start, goal)],
    )


def utrap(seed: int) -> Scenario:
    """A U of walls open toward the robot, goal straight behind it: the classic local minimum."""
    rng = np.random.default_rng(seed)
    yc = 3.0 + rng.uniform(-0.2, 0.2)
    obstacles = [
        _wall(6.0, yc - 1.0, 6.0, yc + 1.0),
        _wall(4.5, yc - 1.0, 6.0, yc - 1.0),
        _wall(4.5, yc + 1.0, 6.0, yc + 1.0),
    ]
    start = (2.0, yc + rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
    goal = (8.0, yc)
    return scene(
        "utrap",
        seed=seed,
        size=(10.0, 6.0),
        duration_s=60.0,
        obstacles=obstacles,
        agents=[_robot("r1", start, goal)],
    )


def goalnear(seed: int) -> Scenario:
    """The goal 0.1 m from a disc's surface (robot at the goal: 0.1 m clearance)."""
    rng = np.random.default_rng(seed)
    cx, cy, r = 6.0, 3.0, 0.4
    angle = rng.uniform(-math.pi, math.pi)
    reach = r + R + 0.1
    goal = (cx + reach * math.cos(angle), cy + reach * math.sin(angle))
    start = (1.5, 3.0 + rng.uniform(-1.0, 1.0), rng.uniform(-0.3, 0.3))
    return scene(
        "goalnear",
        seed=seed,
        size=(9.0, 6.0),
        duration_s=60.0,
        obstacles=[_circle(cx, cy, r)],
        agents=[_robot("r1", start, goal)],
    )


def clutter(seed: int, gap_d: float = 2.0, count: int = 14) -> Scenario:
    """Random discs (radius 0.2–0.45 m) with surface gaps of at least ``gap_d`` diameters."""
    rng = np.random.default_rng(seed)
    w, h = 10.0, 6.0
    start, goal = (0.8, 3.0 + rng.uniform(-1.5, 1.5), 0.0), (9.2, 3.0 + rng.uniform(-1.5, 1.5))
    discs: list[tuple[float, float, float]] = []
    min_gap = gap_d * D
    for _ in range(400):
        if len(discs) >= count:
            break
        r = rng.uniform(0.2, 0.45)
        x, y = rng.uniform(2.0, 8.0), rng.uniform(r, h - r)
        if y - r < min_gap or h - (y + r) < min_gap:
            continue  # keep a full gap to the arena walls too
        if any(math.hypot(x - a, y - b) - r - c < min_gap for a, b, c in discs):
            continue
        discs.append((x, y, r))
    return scene(
        f"clutter-{gap_d:g}D",
        seed=seed,
        size=(w, h),
        duration_s=90.0,
        obstacles=[_circle(*d) for d in discs],
        agents=[_robot("r1", start, goal)],
    )


def crossing(seed: int) -> Scenario:
    """One non-reactive mover crosses the robot's path near its middle."""
    rng = np.random.default_rng(seed)
    mx = 5.0 + rng.uniform(-1.0, 1.0)
    up = bool(rng.integers(0, 2))
    y0, y1 = (
        (5.0 - 3.6 - rng.uniform(0.0, 1.0), 9.5) if up else (5.0 + 3.6 + rng.uniform(0.0, 1.0), 0.5)
    )
    agents = [
        _robot("r1", (0.8, 5.0, 0.0), (9.2, 5.0)),
        _mover(
            "m1",
            (mx, max(0.5, min(9.5, y0)), math.pi / 2 if up else -math.pi / 2),
            (mx, y1),
            rng.uniform(0.25, 0.4),
        ),
    ]
    return scene(
        "crossing", seed=seed, size=(10.0, 10.0), duration_s=60.0, obstacles=[], agents=agents
    )


def movers(seed: int) -> Scenario:
    """Four non-reactive movers cross the robot's path one after another (paper §4.2)."""
    rng = np.random.default_rng(seed)
    agents = [_robot("r1", (0.7, 5.0, 0.0), (9.3, 5.0))]
    for k, x in enumerate((2.6, 4.3, 6.0, 7.7)):
        up = k % 2 == 0
        speed = rng.uniform(0.25, 0.4)
        # Time the mover to reach y = 5 about when the robot (0.4 m/s) reaches its x.
        arrive_s = (x - 0.7) / 0.4 + rng.uniform(-2.0, 2.0)
        dist = min(4.5, max(1.0, speed * arrive_s))
        y0 = 5.0 - dist if up else 5.0 + dist
        y1 = 9.5 if up else 0.5
        agents.append(
            _mover(
                f"m{k + 1}",
                (x + rng.uniform(-0.3, 0.3), y0, math.pi / 2 if up else -math.pi / 2),
                (x, y1),
                speed,
            )
        )
    return scene(
        "movers", seed=seed, size=(10.0, 10.0), duration_s=60.0, obstacles=[], agents=agents
    )


def swap(seed: int) -> Scenario:
    """Two reactive robots swap places head-on."""
    rng = np.random.default_rng(seed)
    dy = rng.uniform(-0.1, 0.1)
    agents = [
        _robot("r1", (1.0, 3.0 + dy, 0.0), (9.0, 3.0 + dy)),
        _robot("r2", (9.0, 3.0 - dy, math.pi), (1.0, 3.0 - dy)),
    ]
    return scene("swap", seed=seed, size=(10.0, 6.0), duration_s=60.0, obstacles=[], agents=agents)


def circle(seed: int, n: int = 6) -> Scenario:
    """``n`` reactive robots on a 3.5 m circle, each going to the antipodal point."""
    rng = np.random.default_rng(seed)
    offset = rng.uniform(0.0, 2.0 * math.pi)
    agents = []
    for k in range(n):
        a = offset + 2.0 * math.pi * k / n
        sx, sy = 5.0 + 3.5 * math.cos(a), 5.0 + 3.5 * math.sin(a)
        gx, gy = 5.0 - 3.5 * math.cos(a), 5.0 - 3.5 * math.sin(a)
        agents.append(_robot(f"c{k}", (sx, sy, a + math.pi), (gx, gy)))
    return scene(
        f"circle-{n}", seed=seed, size=(10.0, 10.0), duration_s=90.0, obstacles=[], agents=agents
    )


FAMILIES: dict[str, Generator] = {
    "gap": gap,
    "wallgap": wallgap,
    "corridor": corridor,
    "corridor15": lambda seed: corridor(seed, width_d=1.5),
    "wall": wall,
    "utrap": utrap,
    "goalnear": goalnear,
    "clutter": clutter,
    "crossing": crossing,
    "movers": movers,
    "swap": swap,
    "circle": circle,
}
