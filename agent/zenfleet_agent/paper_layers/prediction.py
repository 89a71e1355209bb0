"""Velocity-aware avoidance from successive readings — beyond the paper (issue 8).

The paper's L1 reacts to where obstacles *are*; a mover crossing the robot's path from the
side hits it while it creeps. Here the echoes of one tick are grouped into clusters (adjacent
sensors whose points lie within ``join_m`` of each other), a cluster no wider than
``max_width_m`` (a body, not a wall) is matched to the nearest cluster of the last tick, and
its centroid velocity is smoothed over ticks. A cluster faster than ``min_speed_mps`` is a
mover: its points are also placed where it will be after each of ``horizons_s``, and L1
avoids those predicted points like any other. Static scenery does not move, so apart from
centroid jitter it adds nothing; with ``horizons_s = ()`` the layer is the paper's alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class PredictionParams:
    horizons_s: tuple[float, ...] = (0.5, 1.0, 1.5)
    join_m: float = 0.3
    max_width_m: float = 0.8
    match_m: float = 0.3
    smoothing: float = 0.25  # weight of the newest velocity sample
    min_speed_mps: float = 0.12
    max_speed_mps: float = 1.5


@dataclass(frozen=True, slots=True)
class Tracks:
    """Last tick's clusters: centroids (C, 2) and smoothed velocities (C, 2), m and m/s."""

    centroids: FloatArray
    velocities: FloatArray


def clusters(pts: FloatArray, valid: BoolArray, join_m: float) -> list[npt.NDArray[np.intp]]:
    """Index arrays of runs of adjacent valid sensors (ring order) with points within join_m."""
    n = len(pts)
    idx = np.nonzero(valid)[0]
    if len(idx) == 0:
        return []
    runs: list[list[int]] = [[int(idx[0])]]
    for i in idx[1:]:
        prev = runs[-1][-1]
        if i == prev + 1 and math.dist(pts[prev], pts[i]) <= join_m:
            runs[-1].append(int(i))
        else:
            runs.append([int(i)])
    wraps = len(runs) > 1 and runs[-1][-1] == n - 1 and runs[0][0] == 0
    if wraps and math.dist(pts[n - 1], pts[0]) <= join_m:
        runs[0] = runs.pop() + runs[0]
    return [np.array(r, dtype=np.intp) for r in runs]


def predict(
    tracks: Tracks | None,
    pts: FloatArray,
    valid: BoolArray,
    *,
    dt_s: float,
    params: PredictionParams,
) -> tuple[Tracks, FloatArray]:
    """Update the tracks with this tick's points; return them and the predicted points (P, 2).

    Plain Python floats: a ring has at most a few dozen echoes, where numpy's per-call cost
    dominates (this keeps the controller step short).
    """
    xy = pts.tolist()
    groups = clusters(pts, valid, params.join_m)
    prev_c = tracks.centroids.tolist() if tracks is not None else []
    prev_v = tracks.velocities.tolist() if tracks is not None else []
    centroids: list[list[float]] = []
    velocities: list[list[float]] = []
    predicted: list[list[float]] = []
    for g in groups:
        member = [xy[int(i)] for i in g]
        n = len(member)
        cx = sum(p[0] for p in member) / n
        cy = sum(p[1] for p in member) / n
        centroids.append([cx, cy])
        velocities.append([0.0, 0.0])
        if math.dist(member[0], member[-1]) > params.max_width_m or not prev_c:
            continue
        j = min(range(len(prev_c)), key=lambda k: math.dist(prev_c[k], (cx, cy)))
        if math.dist(prev_c[j], (cx, cy)) > params.match_m:
            continue
        a = params.smoothing
        vx = a * (cx - prev_c[j][0]) / dt_s + (1.0 - a) * prev_v[j][0]
        vy = a * (cy - prev_c[j][1]) / dt_s + (1.0 - a) * prev_v[j][1]
        speed = math.hypot(vx, vy)
        if speed > params.max_speed_mps:
            vx, vy = vx * params.max_speed_mps / speed, vy * params.max_speed_mps / speed
            speed = params.max_speed_mps
        velocities[-1] = [vx, vy]
        if speed >= params.min_speed_mps:
            predicted += [[p[0] + vx * h, p[1] + vy * h] for h in params.horizons_s for p in member]
    out = np.array(predicted, dtype=np.float64).reshape(-1, 2)
    c = np.array(centroids, dtype=np.float64).reshape(-1, 2)
    v = np.array(velocities, dtype=np.float64).reshape(-1, 2)
    return Tracks(c, v), out
