"""Velocity-aware avoidance from Layer 6: where the moving neighbours will be (beyond the paper).

The paper's L1 reacts to where obstacles *are*. The other agents broadcast their states
(:mod:`zenfleet_agent.comms.neighbours`), so a robot knows where each moving neighbour is and how
fast it goes. For every neighbour moving at ``min_speed_mps`` or more, this layer places the
points of its disc nearest the robot where the neighbour will be, *relative to the robot*,
after each of ``horizons_s`` (both at constant velocity: the disc moves by (v_neighbour −
v_robot)·h from where it is now), and L1 avoids those points like any echo. Relative, because
L1 reacts to points around the robot's current pose: what matters is how near the neighbour
comes to the robot, not where it will be in the world (measured: the circle swap, seeds 0–9,
60/60 robots home against 56/60 with the neighbour's own velocity at the same horizons).
The points lie on the neighbour's near rim, as its echoes would: one on the line between the
centres and ``flank_points`` more on each side, ``flank_rad`` apart around the rim.

This replaces tracking echoes from successive readings (:mod:`.prediction`), which sees
static scenery move (an echo is placed on its sensor's axis, so the echo of a static surface
slides with the robot; docs/benchmarks.md "Why clutter fails"). A neighbour is what it
broadcast itself: no world truth is used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from zenfleet_agent.comms.neighbours import Neighbour

__all__ = ["NeighbourPredictionParams", "predicted_points"]


@dataclass(frozen=True, slots=True)
class NeighbourPredictionParams:
    """Horizons (s), the speed below which a neighbour is left to the sensors (m/s), the range
    beyond which it is ignored (m, centre to centre at the horizon), and the rim sampling."""

    horizons_s: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0, 2.5)
    min_speed_mps: float = 0.12
    range_m: float = 2.5
    flank_points: int = 1
    flank_rad: float = math.radians(35.0)


def predicted_points(
    neighbours: Sequence[Neighbour],
    *,
    x_m: float,
    y_m: float,
    params: NeighbourPredictionParams,
    robot_velocity_mps: tuple[float, float],
) -> list[complex]:
    """World points (x + iy) of the moving neighbours' near rims at each horizon, per
    neighbour (in the given order) every horizon in turn, centre point then flanks
    (−1, +1, −2, +2, …). ``(x_m, y_m)`` is the robot's centre and ``robot_velocity_mps`` its
    world velocity (m/s); a neighbour counts while its moved centre is within ``range_m``.
    A neighbour on the robot's own centre has no near side and is skipped."""
    out: list[complex] = []
    cos, sin, atan2 = math.cos, math.sin, math.atan2
    reach = params.range_m
    offsets = [0.0]
    for k in range(1, params.flank_points + 1):
        offsets += [-k * params.flank_rad, k * params.flank_rad]
    rvx, rvy = robot_velocity_mps
    for n in neighbours:
        if math.hypot(n.vx_mps, n.vy_mps) < params.min_speed_mps:
            continue
        vx, vy = n.vx_mps - rvx, n.vy_mps - rvy
        for h in params.horizons_s:
            cx, cy = n.x_m + vx * h, n.y_m + vy * h
            dx, dy = x_m - cx, y_m - cy
            if not (0.0 < math.hypot(dx, dy) <= reach):
                continue
            toward = atan2(dy, dx)  # from the neighbour's centre toward the robot
            r = n.radius_m
            out += [complex(cx + r * cos(toward + o), cy + r * sin(toward + o)) for o in offsets]
    return out
