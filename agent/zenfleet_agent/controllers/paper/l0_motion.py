"""Layer 0: the low-level motion controller (paper §3.1, eq. 2–10).

Convention (docs/controller.md): world frame, angles counter-clockwise, ``wrap`` to [-π, π).
The reference point (x_ref, y_ref) moves at ``v_ref`` along ``φ_ref`` (eq. 2) and is kept
within ``max_lead_m`` of the robot, so it cannot run away while the robot is held back (by
saturation or the safety cap). Its errors are projected on the heading axes (eq. 4) and
corrected (eq. 5); the discrete Lyapunov controller (eq. 9) drives σ_r and σ_φ to zero at
rates D_r, D_φ. Eq. 9 carries the plant gains of eq. 7 (ṙ = u1/2, φ̇ = u2/L):

    u1^k = u1^(k-1) + (2/dt) ((1 + dt D_r) σ_r^k - σ_r^(k-1))
    u2^k = u2^(k-1) + (L/dt) ((1 + dt D_φ) σ_φ^k - σ_φ^(k-1))

Without them the heading loop is unstable for L = 0.3 m, dt = 0.05 s. ``u^(k-1)`` is the
*applied* control of the last step (eq. 6 of the measured wheel speeds), which makes the
incremental form free of wind-up when the wheels saturate.

:func:`motion_step` also exists compiled (``_l1_kernel.c``'s ``motion_step``, the same IEEE
operations in the same order; :func:`motion_step` calls it when :data:`.compiled.KERNEL` is
set): the code here is the reference, tests/unit/agent/test_l1_kernel.py proves the two equal
to the bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from zenfleet_agent.controllers.contract import wrap_angle


@dataclass(frozen=True, slots=True)
class MotionParams:
    """Gains of eq. 9 (1/s) and the reference point's largest lead (m)."""

    D_r_per_s: float = 8.0
    D_phi_per_s: float = 8.0
    max_lead_m: float = 0.05


class MotionState(NamedTuple):
    """Memory of L0 between ticks: the reference point and σ^(k-1).

    Built every tick, so an immutable ``NamedTuple`` (made by ``tuple.__new__``, a fraction
    of a frozen dataclass's ``__init__``); parameters stay frozen dataclasses.
    """

    x_ref_m: float
    y_ref_m: float
    sigma_r_prev: float = 0.0
    sigma_phi_prev: float = 0.0


def advance_reference(
    x_ref_m: float, y_ref_m: float, *, v_ref_mps: float, phi_ref_rad: float, dt_s: float
) -> tuple[float, float]:
    """Eq. 2 integrated over one period: ẋ_ref = v_ref cos φ_ref, ẏ_ref = v_ref sin φ_ref."""
    return (
        x_ref_m + v_ref_mps * dt_s * math.cos(phi_ref_rad),
        y_ref_m + v_ref_mps * dt_s * math.sin(phi_ref_rad),
    )


def project_errors(e_x_m: float, e_y_m: float, phi_rad: float) -> tuple[float, float]:
    """Eq. 4: position error (e_x, e_y) on the heading (e_r) and steering (e_φ) axes."""
    c, s = math.cos(phi_rad), math.sin(phi_rad)
    return (e_x_m * c + e_y_m * s, -e_x_m * s + e_y_m * c)


def corrected_errors(
    e_r_m: float, e_phi_m: float, *, phi_ref_rad: float, phi_rad: float
) -> tuple[float, float]:
    """Eq. 5: σ_r = r_ref^corr − r = e_r and σ_φ = φ_ref^corr − φ = wrap(φ_ref − φ) + e_φ.

    σ_r is the distance to go along the heading; σ_φ adds the lateral error (m, read as rad
    as in the paper: a small term) to the heading error.
    """
    return (e_r_m, wrap_angle(phi_ref_rad - phi_rad) + e_phi_m)


def lyapunov_step(
    u_prev: float,
    sigma: float,
    sigma_prev: float,
    *,
    gain_per_s: float,
    dt_s: float,
    plant_gain: float = 1.0,
) -> float:
    """The discrete controller of eq. 9 (and of eq. 16, 23), from σ_i(σ̇_i + D_i σ_i) = 0.

    ``u^k = u^(k-1) + (plant_gain/dt)((1 + dt·D) σ^k − σ^(k-1))``. For a plant
    ``σ^(k+1) = σ^k − (dt/plant_gain) u^k`` it gives ``σ^(k+1) = (1 − dt·D) σ^k``. dt·D is
    taken at most 1 (deadbeat): beyond, σ would change sign every tick, and beyond 2 grow
    (D = 8/s: any dt over 0.125 s; every shipped scenario has 0.05 s, dt·D = 0.4).
    """
    rate = min(dt_s * gain_per_s, 1.0)
    return u_prev + (plant_gain / dt_s) * ((1.0 + rate) * sigma - sigma_prev)


def controls_from_wheels(v_right_mps: float, v_left_mps: float) -> tuple[float, float]:
    """Eq. 6: u1 = vR + vL, u2 = vR − vL."""
    return (v_right_mps + v_left_mps, v_right_mps - v_left_mps)


def wheels_from_controls(u1: float, u2: float) -> tuple[float, float]:
    """Eq. 10 corrected to invert eq. 6: vR = (u1 + u2)/2, vL = (u1 − u2)/2.

    (The paper prints vL = (u2 − u1)/2, which would drive the left wheel backwards.)
    """
    return ((u1 + u2) / 2.0, (u1 - u2) / 2.0)


def saturate_wheels(
    v_right_mps: float, v_left_mps: float, *, max_wheel_speed_mps: float
) -> tuple[float, float]:
    """Scale both wheels by one factor so neither exceeds the limit: the curvature ω/v (the
    arc the robot follows) is kept, only the speed along it drops. Non-finite input stops."""
    if not (math.isfinite(v_right_mps) and math.isfinite(v_left_mps)):
        return (0.0, 0.0)
    peak = max(abs(v_right_mps), abs(v_left_mps))
    if peak > max_wheel_speed_mps:
        scale = max_wheel_speed_mps / peak
        return (v_right_mps * scale, v_left_mps * scale)
    return (v_right_mps, v_left_mps)


def initial_motion_state(x_m: float, y_m: float) -> MotionState:
    """L0 memory at rest: the reference point on the robot."""
    return MotionState(x_ref_m=x_m, y_ref_m=y_m)


def motion_step(
    state: MotionState,
    *,
    pose: tuple[float, float, float],
    applied_wheels_mps: tuple[float, float],
    v_ref_mps: float,
    phi_ref_rad: float,
    wheel_base_m: float,
    dt_s: float,
    params: MotionParams,
) -> tuple[MotionState, tuple[float, float]]:
    """One tick of L0: (v_ref, φ_ref) and the measured pose -> unsaturated (u1, u2).

    Returns the new state and the controls of eq. 9; :func:`wheels_from_controls` and
    :func:`saturate_wheels` turn them into wheel references. The kernel's ``motion_step`` runs
    instead when built (the code below is its reference and fallback).
    """
    x, y, phi = pose
    x_ref, y_ref = advance_reference(
        state.x_ref_m, state.y_ref_m, v_ref_mps=v_ref_mps, phi_ref_rad=phi_ref_rad, dt_s=dt_s
    )
    e_x, e_y = x_ref - x, y_ref - y
    lead = math.hypot(e_x, e_y)
    if lead > params.max_lead_m:
        # Re-anchor: the reference stays a short lead ahead instead of running away.
        shrink = params.max_lead_m / lead
        e_x, e_y = e_x * shrink, e_y * shrink
        x_ref, y_ref = x + e_x, y + e_y
    e_r, e_phi = project_errors(e_x, e_y, phi)
    sigma_r, sigma_phi = corrected_errors(e_r, e_phi, phi_ref_rad=phi_ref_rad, phi_rad=phi)
    u1_prev, u2_prev = controls_from_wheels(*applied_wheels_mps)
    u1 = lyapunov_step(
        u1_prev,
        sigma_r,
        state.sigma_r_prev,
        gain_per_s=params.D_r_per_s,
        dt_s=dt_s,
        plant_gain=2.0,
    )
    u2 = lyapunov_step(
        u2_prev,
        sigma_phi,
        state.sigma_phi_prev,
        gain_per_s=params.D_phi_per_s,
        dt_s=dt_s,
        plant_gain=wheel_base_m,
    )
    return MotionState(x_ref, y_ref, sigma_r, sigma_phi), (u1, u2)
