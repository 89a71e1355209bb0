"""Velocity-aware avoidance from successive readings — beyond the paper (issue 8).

The paper's L1 reacts to where obstacles *are*; a mover crossing the robot's path from the
side hits it while it creeps. Here the echoes of one tick are grouped into clusters (adjacent
sensors whose points lie within ``join_m`` of each other), a cluster no wider than
``max_width_m`` (a body, not a wall) is matched to the nearest cluster of the last tick, and
its centroid velocity is smoothed over ticks. A cluster faster than ``min_speed_mps`` is a
mover: its points are also placed where it will be after each of ``horizons_s``, and L1
avoids those predicted points like any other; with ``horizons_s = ()`` the layer is the
paper's alone.

Known weakness (measured, docs/benchmarks.md "Why clutter fails"): static scenery *does* look
like it moves here — an echo is placed on its sensor's axis, so the echo of a static surface
slides with the robot — and in static clutter ~80 % of the clusters pass as movers
(``benchmarks/prediction_phantoms.py``). So it is off in ``paper`` since 2026-12-18
(``AvoidanceParams.prediction`` has no horizons): where the movers are agents, their own
broadcast states do this without phantoms (:mod:`.neighbour_prediction`). It stays for movers
that broadcast nothing.

Plain Python floats throughout: a ring has at most a few dozen echoes, where numpy's per-call
cost dominates. A world point is a ``complex`` x + iy (as in :mod:`.l1_avoidance`); distances
between points are ``math.dist`` of their coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

#: One entry per sensor in ring order: the world point of its echo, or None (nothing seen).
Ring = Sequence[complex | None]


@dataclass(frozen=True, slots=True)
class PredictionParams:
    horizons_s: tuple[float, ...] = (0.5, 1.0, 1.5)
    join_m: float = 0.3
    max_width_m: float = 0.8
    match_m: float = 0.3
    smoothing: float = 0.25  # weight of the newest velocity sample
    min_speed_mps: float = 0.12
    max_speed_mps: float = 1.5


class Tracks(NamedTuple):
    """Last tick's clusters: centroids (x, y) in m and smoothed velocities (vx, vy) in m/s,
    one pair per cluster. Immutable; a ``NamedTuple`` because it is built every tick."""

    centroids: tuple[tuple[float, float], ...]
    velocities: tuple[tuple[float, float], ...]


XY = tuple[float, float]


def clusters(points: Sequence[XY | None], join_m: float) -> list[list[XY]]:
    """The echoes (x, y) of each run of adjacent sensors (ring order, wrapping from the last
    sensor to the first) whose points lie within ``join_m`` of their neighbour's, in sensor
    order. ``points`` has one entry per sensor, None where it sees nothing."""
    dist = math.dist
    n = len(points)
    runs: list[list[XY]] = []
    first = last = -2  # sensor index of the first run's first echo, of the last echo
    for i, p in enumerate(points):
        if p is None:
            continue
        if i == last + 1 and dist(runs[-1][-1], p) <= join_m:
            runs[-1].append(p)
        else:
            runs.append([p])
            if first < 0:
                first = i
        last = i
    if len(runs) > 1 and last == n - 1 and first == 0 and dist(runs[-1][-1], runs[0][0]) <= join_m:
        runs[0] = runs.pop() + runs[0]
    return runs


def predict(
    tracks: Tracks | None,
    ring: Ring,
    *,
    dt_s: float,
    params: PredictionParams,
) -> tuple[Tracks, list[complex]]:
    """Update the tracks with this tick's echoes; return them and the predicted points, in
    cluster order, per cluster every horizon in turn over its members."""
    dist = math.dist
    prev_c = tracks.centroids if tracks is not None else ()
    prev_v = tracks.velocities if tracks is not None else ()
    centroids: list[XY] = []
    velocities: list[XY] = []
    predicted: list[complex] = []
    a = params.smoothing
    reach = params.match_m * (1.0 + 1e-9)
    points = [None if p is None else (p.real, p.imag) for p in ring]
    for member in clusters(points, params.join_m):
        # The centroid, summed left to right (the same on every Python version).
        sx = sy = 0.0
        for px, py in member:
            sx += px
            sy += py
        n = len(member)
        cx, cy = sx / n, sy / n
        centroids.append((cx, cy))
        if not prev_c or dist(member[0], member[-1]) > params.max_width_m:
            velocities.append((0.0, 0.0))
            continue
        # The nearest track (the first of equals) if within match_m. A track farther than
        # `reach` along x or y is farther than match_m (math.dist is faithful to far better
        # than that margin), so it can be neither.
        j, nearest = -1, math.inf
        for k, (tx, ty) in enumerate(prev_c):
            if -reach < tx - cx < reach and -reach < ty - cy < reach:
                d_k = dist((tx, ty), (cx, cy))
                if d_k < nearest:
                    j, nearest = k, d_k
        if nearest > params.match_m:
            velocities.append((0.0, 0.0))
            continue
        vx = a * (cx - prev_c[j][0]) / dt_s + (1.0 - a) * prev_v[j][0]
        vy = a * (cy - prev_c[j][1]) / dt_s + (1.0 - a) * prev_v[j][1]
        speed = math.hypot(vx, vy)
        if speed > params.max_speed_mps:
            vx, vy = vx * params.max_speed_mps / speed, vy * params.max_speed_mps / speed
            speed = params.max_speed_mps
        velocities.append((vx, vy))
        if speed >= params.min_speed_mps:
            predicted += [
                complex(p[0] + vx * h, p[1] + vy * h) for h in params.horizons_s for p in member
            ]
    return Tracks(tuple(centroids), tuple(velocities)), predicted
