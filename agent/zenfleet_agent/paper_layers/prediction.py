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
    """Update the tracks with this tick's points; return them and the predicted points (P, 2)."""
    groups = [g for g in clusters(pts, valid, params.join_m) if len(g)]
    centroids = np.zeros((len(groups), 2))
    velocities = np.zeros((len(groups), 2))
    predicted: list[FloatArray] = []
    for k, g in enumerate(groups):
        member = pts[g]
        centroids[k] = member.mean(axis=0)
        if float(np.hypot(*(member[-1] - member[0]))) > params.max_width_m:
            continue
        if tracks is None or len(tracks.centroids) == 0:
            continue
        gap = np.hypot(*(tracks.centroids - centroids[k]).T)
        j = int(np.argmin(gap))
        if gap[j] > params.match_m:
            continue
        sample = (centroids[k] - tracks.centroids[j]) / dt_s
        v = params.smoothing * sample + (1.0 - params.smoothing) * tracks.velocities[j]
        speed = float(np.hypot(*v))
        if speed > params.max_speed_mps:
            v = v * (params.max_speed_mps / speed)
            speed = params.max_speed_mps
        velocities[k] = v
        if speed >= params.min_speed_mps:
            predicted.extend(member + v * h for h in params.horizons_s)
    out = np.concatenate(predicted, axis=0) if predicted else np.zeros((0, 2))
    return Tracks(centroids, velocities), out
