"""Where a disc may stand in a scenario: clear of the border, the obstacles, the other bodies
and the area mover paths sweep — for random groups, for dynamic joiners and for the extra
agents ``zenfleet up --agents`` adds — and the checks the loader makes of every start and goal.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from zenfleet_world.scenario.schema import (
    AgentSpec,
    CircleObstacle,
    MoverSpec,
    Obstacle,
    ScenarioError,
    SegmentObstacle,
)

__all__ = ["PLACEMENT_TRIES", "Placement", "Scene", "check_placement", "overlaps"]

#: Random draws per disc before a placement gives up.
PLACEMENT_TRIES: Final = 200


def fmt(value: float) -> str:
    """A number as the loader's messages write it."""
    return f"{value:g}"


def _segment_distance(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> float:
    """Distance (m) from point p to segment ab."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2
    u = min(1.0, max(0.0, u))
    return math.hypot(p[0] - (ax + u * dx), p[1] - (ay + u * dy))


def _inside_polygon(p: tuple[float, float], points: tuple[tuple[float, float], ...]) -> bool:
    """Even-odd rule containment."""
    x, y = p
    inside = False
    for (x1, y1), (x2, y2) in zip(points, points[1:] + points[:1], strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def overlaps(p: tuple[float, float], radius_m: float, obstacle: Obstacle) -> bool:
    """Whether a disc (centre p, radius) overlaps the obstacle (touching is allowed)."""
    if isinstance(obstacle, CircleObstacle):
        c = obstacle.center
        return math.hypot(p[0] - c[0], p[1] - c[1]) < radius_m + obstacle.radius_m
    if isinstance(obstacle, SegmentObstacle):
        return _segment_distance(p, obstacle.start, obstacle.end) < radius_m
    pts = obstacle.points
    if _inside_polygon(p, pts):
        return True
    return any(
        _segment_distance(p, a, b) < radius_m for a, b in zip(pts, pts[1:] + pts[:1], strict=True)
    )


def _mover_segments(mover: MoverSpec) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    path = list(mover.path)
    if mover.loop == "cycle" and len(path) > 1:
        path.append(path[0])
    if len(path) == 1:
        return [(path[0], path[0])]
    return list(itertools.pairwise(path))


def _on_mover_path(p: tuple[float, float], radius_m: float, mover: MoverSpec) -> bool:
    """Whether a disc overlaps the area a mover sweeps (its path widened by its radius)."""
    reach = radius_m + mover.radius_m
    return any(_segment_distance(p, a, b) < reach for a, b in _mover_segments(mover))


@dataclass(frozen=True)
class Scene:
    """What every start and goal is checked against: the arena ``size`` (m), its obstacles and
    its movers."""

    size: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    movers: tuple[MoverSpec, ...]


@dataclass
class Placement:
    """What a new disc must not overlap: the arena edge, obstacles, placed discs ``(x, y, r)``
    and the area mover paths sweep. Used for random groups and for dynamic joiners."""

    size: tuple[float, float]
    obstacles: list[Obstacle]
    discs: list[tuple[float, float, float]]
    movers: list[MoverSpec]

    def free(self, x: float, y: float, radius_m: float) -> bool:
        w, h = self.size
        if not (radius_m <= x <= w - radius_m and radius_m <= y <= h - radius_m):
            return False
        if any(overlaps((x, y), radius_m, o) for o in self.obstacles):
            return False
        if any(math.hypot(x - dx, y - dy) < radius_m + dr for dx, dy, dr in self.discs):
            return False
        return not any(_on_mover_path((x, y), radius_m, m) for m in self.movers)

    def find(
        self, rng: np.random.Generator, region: tuple[float, ...], radius_m: float
    ) -> tuple[float, float] | None:
        """A free spot drawn uniformly in ``region`` (rejection sampling), or None."""
        x0, y0, x1, y1 = region
        for _ in range(PLACEMENT_TRIES):
            x = float(rng.uniform(x0, x1))
            y = float(rng.uniform(y0, y1))
            if self.free(x, y, radius_m):
                return (x, y)
        return None


def check_placement(
    scene: Scene,
    agents: Sequence[AgentSpec],
    keys: Sequence[str],
    *,
    warnings: dict[str, None],
    error: Callable[[str, str], ScenarioError],
) -> None:
    """Starts and goals inside the arena and starts clear of each other (else ScenarioError);
    a start overlapping an obstacle or a mover, a goal the body cannot stand on for an
    obstacle, and two goals too near for both bodies, are added to ``warnings`` (one line
    each).

    ``keys[i]`` names where agent i came from (``agents[3]`` or ``groups[0]``), for messages.
    A start on an obstacle is a warning, not an error: the physics lets a body that starts
    overlapping leave (it only stops it going deeper, physics.py), and a circle group across
    a wall is a fair scenario; two agents on one another are an error. ``error(key, reason)``
    makes the message.
    """
    w, h = scene.size
    arena = f"{fmt(w)} x {fmt(h)} m arena"
    for i, agent in enumerate(agents):
        key = keys[i]
        where = f"{key}.start" if key.startswith("agents") else key
        r = agent.body.radius_m
        x, y, _ = agent.start
        if not (r <= x <= w - r and r <= y <= h - r):
            raise error(
                where,
                f"agent {agent.id!r} at ({fmt(x)}, {fmt(y)}) with radius {fmt(r)} m is not "
                f"inside the {arena}",
            )
        for k, obstacle in enumerate(scene.obstacles):
            if overlaps((x, y), r, obstacle):
                kind = obstacle.to_dict()["type"]
                warning = error(where, f"agent {agent.id!r} overlaps obstacles[{k}] ({kind})")
                warnings[str(warning)] = None
        for k, mover in enumerate(scene.movers):
            mx, my = mover.path[0]
            if math.hypot(x - mx, y - my) < r + mover.radius_m:
                warning = error(where, f"agent {agent.id!r} overlaps movers[{k}] at its start")
                warnings[str(warning)] = None
        for j, other in enumerate(agents[:i]):
            ox, oy, _ = other.start
            if math.hypot(x - ox, y - oy) < r + other.body.radius_m:
                where_j = keys[j]
                raise error(where, f"agent {agent.id!r} overlaps agent {other.id!r} ({where_j})")
        if agent.goal is not None:
            gx, gy = agent.goal
            if not (r <= gx <= w - r and r <= gy <= h - r):
                raise error(
                    f"{key}.goal" if key.startswith("agents") else key,
                    f"goal ({fmt(gx)}, {fmt(gy)}) of agent {agent.id!r} (radius {fmt(r)} m) is "
                    f"not inside the {arena}",
                )
            goal_key = f"{key}.goal" if key.startswith("agents") else key
            for k, obstacle in enumerate(scene.obstacles):
                if overlaps((gx, gy), r, obstacle):
                    kind = obstacle.to_dict()["type"]
                    warning = error(
                        goal_key,
                        f"goal ({fmt(gx)}, {fmt(gy)}) of agent {agent.id!r} overlaps "
                        f"obstacles[{k}] ({kind}): the body cannot stand there",
                    )
                    warnings[str(warning)] = None
            for other in agents[:i]:
                if other.goal is not None and math.dist(agent.goal, other.goal) < (
                    r + other.body.radius_m
                ):
                    warning = error(
                        goal_key,
                        f"goal ({fmt(gx)}, {fmt(gy)}) of agent {agent.id!r} overlaps the goal "
                        f"of agent {other.id!r}: both bodies cannot stand there at once",
                    )
                    warnings[str(warning)] = None
