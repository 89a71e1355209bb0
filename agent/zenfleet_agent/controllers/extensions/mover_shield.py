"""Mover shield: the wheel command checked against non-yielding movers (beyond the paper).

The paper's L1 reacts to where obstacles *are*; an agent that does not avoid (its broadcast
``enables.oa`` is off, like the paper's MO1–MO4) and crosses the robot's path hits it while L1
turns away from its current echoes — often *along* the mover's way, since the echoes lie to
one side of the path it is about to sweep. Layer 6 tells the robot where such movers are and
how fast they go (:mod:`zenfleet_agent.comms.neighbours`), so the command of the composed
controller is checked before it is sent:

1. the robot's exact arc for the command (constant v, ω, eq. 1) and each mover's straight
   constant-velocity path are sampled every ``step_s`` over ``horizon_s``; the command is
   kept when the gap between the discs stays at least ``margin_m`` — the common case, and
   then nothing else happens;
2. otherwise a small set of commands (the nominal one, plus speeds ``speeds`` × the wheel
   limit combined with ``turns`` turn rates across the feasible range, wheel limits kept) is
   checked the same way, and also against this tick's echoes over the first second (so the
   shield never steers into what the sensors see), and the feasible command nearest the
   nominal one (speed error² + ``turn_weight`` · rim-speed error²) is sent; if none keeps the
   margin, the one with the largest gap.

Reactive neighbours are left to L1 (both sides avoid; a shield on both would make them yield
to each other — the circle swap, seeds 0–9: 57/60 robots home instead of 59/60). With no
non-yielding mover within ``range_m`` the function returns the command unchanged without any
arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zenfleet_agent.comms.neighbours import Neighbour, non_yielding_movers

__all__ = ["ShieldParams", "shield"]


@dataclass(frozen=True, slots=True)
class ShieldParams:
    """Horizon and sampling (s), gaps and ranges (m), the candidate grid and its cost."""

    horizon_s: float = 2.5
    step_s: float = 0.1
    margin_m: float = 0.08
    min_speed_mps: float = 0.05
    range_m: float = 3.0
    speeds: tuple[float, ...] = (-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)
    turns: int = 9
    turn_weight: float = 0.3
    echo_horizon_s: float = 1.0


def movers_near(
    neighbours: Sequence[Neighbour], *, x: float, y: float, params: ShieldParams
) -> list[Neighbour]:
    """The non-yielding neighbours within ``range_m`` moving at ``min_speed_mps`` or more."""
    return non_yielding_movers(
        neighbours, x_m=x, y_m=y, range_m=params.range_m, min_speed_mps=params.min_speed_mps
    )


def _arcs(
    v: np.ndarray, w: np.ndarray, t: np.ndarray, pose: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1's exact arcs from ``pose`` for commands (v, ω) (a straight line where ω = 0),
    sampled at times ``t``: (x, y), each (commands, samples)."""
    x, y, phi = pose
    turning = np.abs(w) > 1e-9
    w_safe = np.where(turning, w, 1.0)[:, None]
    heading = phi + w[:, None] * t
    arc_x = (v[:, None] / w_safe) * (np.sin(heading) - math.sin(phi))
    arc_y = -(v[:, None] / w_safe) * (np.cos(heading) - math.cos(phi))
    line = v[:, None] * t
    rx = x + np.where(turning[:, None], arc_x, line * math.cos(phi))
    ry = y + np.where(turning[:, None], arc_y, line * math.sin(phi))
    return rx, ry


def _mover_gaps(
    rx: np.ndarray, ry: np.ndarray, t: np.ndarray, movers: Sequence[Neighbour], radius_m: float
) -> np.ndarray:
    """The least gap (m, rim to rim) per command between the robot's sampled path and every
    mover's constant-velocity one."""
    gap = np.full(rx.shape[0], np.inf)
    for m in movers:
        mx, my = m.x_m + m.vx_mps * t, m.y_m + m.vy_mps * t
        d = np.hypot(rx - mx, ry - my).min(axis=1) - (radius_m + m.radius_m)
        gap = np.minimum(gap, d)
    return gap


def shield(
    wheels_mps: tuple[float, float],
    *,
    pose: tuple[float, float, float],
    radius_m: float,
    wheel_base_m: float,
    max_wheel_speed_mps: float,
    neighbours: Sequence[Neighbour],
    echoes: Sequence[complex | None],
    params: ShieldParams,
) -> tuple[tuple[float, float], bool]:
    """``(wheels (vR, vL) m/s, whether the shield replaced the command)``; see the module
    docstring. ``echoes``: this tick's ring of sensed points (x + iy, world frame; None where a
    sensor sees nothing)."""
    x, y = pose[0], pose[1]
    movers = movers_near(neighbours, x=x, y=y, params=params)
    if not movers:
        return wheels_mps, False
    base = wheel_base_m
    vmax = max_wheel_speed_mps
    v_nom = 0.5 * (wheels_mps[0] + wheels_mps[1])
    w_nom = (wheels_mps[0] - wheels_mps[1]) / base
    t = params.step_s * np.arange(1, max(1, round(params.horizon_s / params.step_s)) + 1)
    # The nominal command alone first: in the common case it keeps the margin and the grid
    # below is never built (the same arithmetic per command, so the same gaps to the bit).
    nominal = np.array([v_nom]), np.array([w_nom])
    if _mover_gaps(*_arcs(*nominal, t, pose), t, movers, radius_m)[0] >= params.margin_m:
        return wheels_mps, False
    w_max = 2.0 * vmax / base
    grid_v, grid_w = np.meshgrid(
        np.array([f * vmax for f in params.speeds]),
        np.linspace(-w_max, w_max, params.turns),
        indexing="ij",
    )
    v = np.concatenate([[v_nom], grid_v.ravel()])
    w = np.concatenate([[w_nom], grid_w.ravel()])
    feasible = np.abs(v) + 0.5 * np.abs(w) * base <= vmax * (1.0 + 1e-9)
    feasible[0] = True  # the nominal command, whatever it is
    v, w = v[feasible], w[feasible]
    rx, ry = _arcs(v, w, t, pose)
    gap = _mover_gaps(rx, ry, t, movers, radius_m)
    seen_points = [p for p in echoes if p is not None]
    if seen_points:
        points = np.asarray(seen_points, dtype=np.complex128)
        soon = t <= params.echo_horizon_s
        dx = rx[:, soon, None] - points.real
        dy = ry[:, soon, None] - points.imag
        # Echoes are where something is now: they need only half the margin, and count only
        # over the first second (a second at most before the next check).
        seen = np.sqrt(dx * dx + dy * dy).min(axis=(1, 2)) - radius_m + 0.5 * params.margin_m
        gap = np.minimum(gap, seen)
    free = gap >= params.margin_m
    if free.any():
        rim = 0.5 * base
        cost = (v - v_nom) ** 2 + params.turn_weight * ((w - w_nom) * rim) ** 2
        k = int(np.argmin(np.where(free, cost, np.inf)))
    else:
        k = int(np.argmax(gap))
    if k == 0:
        return wheels_mps, False
    v_k, w_k = float(v[k]), float(w[k])
    half = 0.5 * w_k * base
    return (v_k + half, v_k - half), True
