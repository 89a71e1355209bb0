"""Behaviour arbitration (paper §3.4, eq. 26–27), speed shaping and φ_ref smoothing.

Eq. 26: φ_ref = φ + A²·Δφ_OA + B²·Δφ_DTG with A + B = 1. Eq. 27 fixes A only at its ends
(A = 1 when the angle ψ between the velocity and the repulsive force is π, A = 0 for
ψ ≤ π/2). With θ = φ − θ_obs (L1), ψ = π − |θ|. We fill in the middle with the geometry of
the paper's Fig. 5: an obstacle point at distance ρ is *in the way* when it lies in the
body-width path ahead, i.e. when |θ| < asin((radius + margin)/ρ); L1's gate is 1 there,
falls linearly beside the path and with distance (``threat``), and

    A = max(threat · cos⁺θ_path, floor)   with cos⁺θ_path = 1 inside the path,

so A = 1 dead ahead, A = 0 abeam (ψ = π/2) and beyond, and the band of angles that counts
widens as the obstacle comes nearer. The clearance floor raises A to at least its depth so
that a near obstacle beside the robot still wins.

:func:`arbitration_step` (``paper``'s whole tick of these) also exists compiled
(``_l1_kernel.c``'s ``arbitration_step``, the same IEEE operations in the same order): the
code here is the reference, tests/unit/agent/test_l1_kernel.py proves the two equal to the bit.
"""

from __future__ import annotations

import math

from zenfleet_agent.controllers.contract import wrap_angle


def threat_counts(theta_rad: float) -> bool:
    """Whether eq. 27's A weighs L1's threat at all: the force is not abeam or behind
    (|θ| < π/2)."""
    return abs(theta_rad) < math.pi / 2.0


def obstacle_weight(theta_rad: float, *, threat: float = 1.0, floor: float = 0.0) -> float:
    """Eq. 27: A in [0, 1]. 0 when the force is abeam or behind (:func:`threat_counts`);
    otherwise ``threat`` (L1's gate: how much the obstacle lies in the swept path, 1 dead
    ahead and near), and at least the clearance-floor depth ``floor``."""
    ahead = threat if threat_counts(theta_rad) else 0.0
    return min(1.0, max(0.0, ahead, floor))


def arbitrate(phi_rad: float, A: float, dphi_oa: float, dphi_dtg: float) -> float:
    """Eq. 26: φ_ref = φ + A²Δφ_OA + B²Δφ_DTG, B = 1 − A (not wrapped: see smooth_heading)."""
    B = 1.0 - A
    return phi_rad + A * A * dphi_oa + B * B * dphi_dtg


def smooth_heading(previous_rad: float | None, target_rad: float, alpha: float) -> float:
    """First-order smoothing of φ_ref along the shorter arc, result wrapped to [-π, π).

    A 16-cone ring quantises obstacle bearings; without smoothing φ_ref jumps by a cone
    width and the heading locks into spinning (prototype, issue 8).
    """
    if previous_rad is None:
        return wrap_angle(target_rad)
    return wrap_angle(previous_rad + alpha * wrap_angle(target_rad - previous_rad))


def speed_reference(
    *,
    cruise_mps: float,
    heading_error_rad: float,
    goal_distance_m: float | None,
    goal_gain_per_s: float,
    d_ahead_m: float,
    slow_m: float,
    stop_m: float,
    min_fraction: float,
) -> float:
    """v_ref: cruise, less when turning (0 beyond ±90°), near the goal and near obstacles.

    The paper suggests (§3.4) decelerating when an obstacle is detected; here the speed falls
    linearly from ``slow_m`` to ``min_fraction`` of cruise at ``stop_m`` in front, and to 0
    inside ``stop_m``, so the robot never drives into what it sees ahead.
    """
    v = cruise_mps * max(0.0, math.cos(heading_error_rad))
    if goal_distance_m is not None:
        v = min(v, goal_gain_per_s * goal_distance_m)
    if d_ahead_m <= stop_m:
        return 0.0
    if d_ahead_m < slow_m:
        v *= min_fraction + (1.0 - min_fraction) * (d_ahead_m - stop_m) / (slow_m - stop_m)
    return max(0.0, v)


def arbitration_step(  # noqa: PLR0917 - called with the kernel's positional arguments
    engaged: bool,
    theta_rad: float,
    threat: float,
    floor: float,
    dphi_oa: float,
    dphi_centre: float,
    dphi_dtg: float,
    phi_rad: float,
    previous_weight: float,
    previous_phi_ref_rad: float | None,
    weight_release_per_tick: float,
    urgent_floor: float,
    heading_smoothing: float,
    heading_rate_rad_per_s: float,
    dt_s: float,
    cruise_mps: float,
    max_wheel_speed_mps: float,
    goal_distance_m: float | None,
    goal_gain_per_s: float,
    d_ahead_m: float,
    slow_m: float,
    stop_m: float,
    min_fraction: float,
) -> tuple[float, float, float, float]:
    """One tick of ``paper``'s arbitration from L1's output (``engaged``, θ, threat, floor,
    Δφ_OA, Δφ_centre) and L2's Δφ_DTG: (A, φ_ref, v_ref, v_safe), the pure-Python reference.

    A is eq. 27's weight (:func:`obstacle_weight`, 0 when L1 does not engage), released by at
    most ``weight_release_per_tick`` from the last tick's unless the floor is deeper than
    ``urgent_floor``; φ_ref is eq. 26 (:func:`arbitrate`) plus the corridor turn, smoothed
    (:func:`smooth_heading`) and rate-limited (not when urgent); v_ref the
    :func:`speed_reference` at ``cruise_mps`` and v_safe its hard cap (the full wheel speed,
    straight ahead, no goal). The kernel's ``arbitration_step`` (``_l1_kernel.c``) does the same
    IEEE operations in the same order.
    """
    A = obstacle_weight(theta_rad, threat=threat, floor=floor) if engaged else 0.0
    urgent = floor > urgent_floor
    if not urgent:
        A = max(A, previous_weight - weight_release_per_tick)
    raw = arbitrate(phi_rad, A, dphi_oa, dphi_dtg) + dphi_centre
    phi_ref = smooth_heading(previous_phi_ref_rad, raw, heading_smoothing)
    if previous_phi_ref_rad is not None and math.isfinite(heading_rate_rad_per_s) and not urgent:
        step = heading_rate_rad_per_s * dt_s
        turn = min(step, max(-step, wrap_angle(phi_ref - previous_phi_ref_rad)))
        phi_ref = wrap_angle(previous_phi_ref_rad + turn)
    heading_error = wrap_angle(phi_ref - phi_rad)
    v_ref = speed_reference(
        cruise_mps=cruise_mps,
        heading_error_rad=heading_error,
        goal_distance_m=goal_distance_m,
        goal_gain_per_s=goal_gain_per_s,
        d_ahead_m=d_ahead_m,
        slow_m=slow_m,
        stop_m=stop_m,
        min_fraction=min_fraction,
    )
    # The hard cap: whatever L0's memory says, never faster than the path ahead allows.
    v_safe = speed_reference(
        cruise_mps=max_wheel_speed_mps,
        heading_error_rad=0.0,
        goal_distance_m=None,
        goal_gain_per_s=goal_gain_per_s,
        d_ahead_m=d_ahead_m,
        slow_m=slow_m,
        stop_m=stop_m,
        min_fraction=min_fraction,
    )
    return A, phi_ref, v_ref, v_safe
