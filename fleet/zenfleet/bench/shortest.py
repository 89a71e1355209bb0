"""The shortest collision-free path of a disc robot: 8-connected grid A* on the inflated map.

Cells whose centre is closer than the robot's radius to a static obstacle or the arena wall are
blocked (moving bodies are ignored). The path runs from the start to the goal cell; its
length in metres is the reference for the ``shortest_ratio`` metric. Resolution 0.05 m
(a path may be up to one cell diagonal shorter or longer than the continuous optimum).
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from zenfleet_world.geometry import Geometry, point_segment_distances, polygon_signed_distances

FloatArray = np.ndarray


#: The A* grid's cells at most (a 1e6 m arena at 5 cm would need petabytes): 50 x 50 m at the
#: default 5 cm cells, larger arenas get coarser (still square) cells.
MAX_CELLS = 1_000_000
#: Grid points whose clearance is computed at once (its arrays are points x obstacles).
_CLEARANCE_BLOCK = 1 << 14


def static_clearance(geometry: Geometry, xy: FloatArray) -> FloatArray:
    """Distance (m) from each point (P, 2) to the nearest static obstacle or wall (P,);
    negative inside a circle or polygon."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    best = np.full(len(xy), np.inf)
    if len(geometry.circles):
        c = geometry.circles
        d = np.hypot(xy[:, None, 0] - c[None, :, 0], xy[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
        best = np.minimum(best, d.min(axis=1))
    if len(geometry.free_segments):
        best = np.minimum(best, point_segment_distances(xy, geometry.free_segments).min(axis=1))
    if len(geometry.polygons):
        best = np.minimum(best, polygon_signed_distances(geometry, xy).min(axis=1))
    out: FloatArray = best
    return out


def shortest_path_m(
    geometry: Geometry,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    radius_m: float,
    cell_m: float = 0.05,
) -> float | None:
    """Length (m) of the shortest 8-connected grid path from start to goal for a disc of
    ``radius_m``, or None when the goal is unreachable. Start and goal cells are always free
    (the robot is there). The cells are ``cell_m`` wide, or wider in an arena that would need
    more than ``MAX_CELLS`` of them (but never wider than the arena's narrower side).
    """
    w, h = geometry.size_m
    cell_m = min(max(cell_m, math.sqrt(w * h / MAX_CELLS)), w, h)
    nx, ny = max(1, int(w / cell_m)), max(1, int(h / cell_m))
    xs = (np.arange(nx) + 0.5) * cell_m
    ys = (np.arange(ny) + 0.5) * cell_m
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    points = np.stack([gx.ravel(), gy.ravel()], axis=1)
    clear = np.concatenate(
        [
            static_clearance(geometry, points[i : i + _CLEARANCE_BLOCK])
            for i in range(0, len(points), _CLEARANCE_BLOCK)
        ]
    ).reshape(nx, ny)
    free = clear >= radius_m

    def cell(p: tuple[float, float]) -> tuple[int, int]:
        return (min(nx - 1, max(0, int(p[0] / cell_m))), min(ny - 1, max(0, int(p[1] / cell_m))))

    s, g = cell(start), cell(goal)
    free[s] = free[g] = True
    steps = [(dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    best = {s: 0.0}
    frontier = [(math.dist(s, g), 0.0, s)]
    while frontier:
        _, cost, node = heapq.heappop(frontier)
        if node == g:
            return cost * cell_m
        if cost > best.get(node, math.inf):
            continue
        for dx, dy, step in steps:
            nxt = (node[0] + dx, node[1] + dy)
            if not (0 <= nxt[0] < nx and 0 <= nxt[1] < ny) or not free[nxt]:
                continue
            if dx and dy and not (free[node[0] + dx, node[1]] and free[node[0], node[1] + dy]):
                continue  # no corner cutting
            new = cost + step
            if new < best.get(nxt, math.inf):
                best[nxt] = new
                heapq.heappush(frontier, (new + math.dist(nxt, g), new, nxt))
    return None
