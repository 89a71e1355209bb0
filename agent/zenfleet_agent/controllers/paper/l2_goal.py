"""Layer 2: drive toward goal (paper §3.3, eq. 19–25).

The attractive force F_atr = B·d²·r̂ (eq. 19) is decomposed along and across the heading
(eq. 20) with θ' = wrap(φ − θ_atr); the references G_r^ref = |F|, G_φ^ref = 0 (θ' = 0, heading
at the goal) give the errors of eq. 22 and the discrete controller of eq. 23, whose output
fixes the desired relative angle (eq. 24, branch nearest the current θ') and the orientation
change Δφ_DTG = wrap(θ'^des − θ') (eq. 25 in the convention of eq. 26). As in L1 the force
enters eq. 22–24 as a unit vector; its magnitude B·d² is reported for telemetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from zenfleet_agent.controllers.contract import wrap_angle
from zenfleet_agent.controllers.paper.l0_motion import lyapunov_step
from zenfleet_agent.controllers.paper.l1_avoidance import (
    decompose_force,
    desired_relative_angle,
    force_errors,
    limit_norm,
    orientation_change,
)


@dataclass(frozen=True, slots=True)
class GoalParams:
    k_att: float = 1.0  # "B" of eq. 19 (renamed: B is the arbitration weight of eq. 26)
    D_r_per_s: float = 4.0  # eq. 23
    D_phi_per_s: float = 4.0
    u_limit: float = 2.0  # anti-wind-up, as in L1


class GoalState(NamedTuple):
    """Eq. 23's u^(k-1) and e^(k-1); ``active`` is False until the first step (and after a
    reset), so the memory starts from rest. Immutable; a ``NamedTuple`` because it is built
    every tick (see :class:`~zenfleet_agent.controllers.paper.l0_motion.MotionState`)."""

    u_r: float = 0.0
    u_phi: float = 0.0
    e_r: float = 0.0
    e_phi: float = 0.0
    g_r: float = 0.0  # unit force components of the last tick: their rate is u^(k-1)
    g_phi: float = 0.0
    active: bool = False


def attractive_force(
    x_m: float, y_m: float, goal: tuple[float, float], k_att: float
) -> tuple[float, float]:
    """Eq. 19: F_atr = B·d²·r̂ with r̂ from the robot to the goal; returns (F_x, F_y)."""
    dx, dy = goal[0] - x_m, goal[1] - y_m
    d = math.hypot(dx, dy)
    return (k_att * d * dx, k_att * d * dy)  # B d² · (dx, dy)/d


def goal_step(
    state: GoalState,
    *,
    pose: tuple[float, float, float],
    goal: tuple[float, float],
    dt_s: float,
    params: GoalParams,
) -> tuple[GoalState, float, float]:
    """One tick of L2: returns (state, Δφ_DTG, θ') with θ' the current relative angle.

    The kernel's ``goal_step`` (``_l1_kernel.c``, the switch of
    :data:`~zenfleet_agent.paper_layers.compiled.KERNEL`) does the same IEEE operations
    in the same order when it is built; the code below is the reference and the fallback."""
    x, y, phi = pose
    f_x, f_y = attractive_force(x, y, goal, params.k_att)
    if f_x == 0.0 and f_y == 0.0:
        return GoalState(), 0.0, 0.0
    # decompose_force works with the direction of −F; the goal direction is +F.
    _, theta_rep, _, _ = decompose_force(-f_x, -f_y, phi)
    theta = wrap_angle(theta_rep)  # θ' = φ − θ_atr
    e_r, e_phi = force_errors(theta, 0.0)
    g_r, g_phi = math.cos(theta), math.sin(theta)
    # As in L1: u^(k-1) is the realised rate of the (unit) force, measured over the last tick.
    if state.active:
        u_r_prev, u_phi_prev = (g_r - state.g_r) / dt_s, (g_phi - state.g_phi) / dt_s
        e_r_prev, e_phi_prev = state.e_r, state.e_phi
    else:
        u_r_prev = u_phi_prev = e_r_prev = e_phi_prev = 0.0
    u_r = lyapunov_step(u_r_prev, e_r, e_r_prev, gain_per_s=params.D_r_per_s, dt_s=dt_s)
    u_phi = lyapunov_step(u_phi_prev, e_phi, e_phi_prev, gain_per_s=params.D_phi_per_s, dt_s=dt_s)
    u_r, u_phi = limit_norm(u_r, u_phi, params.u_limit * (1.0 / dt_s + params.D_r_per_s))
    theta_des = desired_relative_angle(u_r, u_phi, theta)
    return (
        GoalState(u_r=u_r, u_phi=u_phi, e_r=e_r, e_phi=e_phi, g_r=g_r, g_phi=g_phi, active=True),
        orientation_change(theta_des, theta),
        theta,
    )
