"""Layer 1: obstacle avoidance (paper §3.2, eq. 11–18), plus the completions it needs.

Convention (docs/controller.md): θ_obs is the world direction of −F (from the robot toward the
obstacles), θ = wrap(φ − θ_obs) the *relative angle* (eq. 12). θ = 0: obstacle dead ahead;
θ = ±π/2: obstacle abeam. The layer steers θ to its target θ* = s·(π/2 + β) where s = ±1 is
the passing side (s = +1 keeps the obstacle on the robot's right) and β ≥ 0 the clearance
floor's outward bias. Forces are used as unit vectors in eq. 15–17: their magnitudes cancel
in eq. 17 except through the controller's memory, and |F| changes by orders of magnitude as
d shrinks, which would make that memory meaningless.

Completions measured on the prototype (issue 8) and kept here:
- *swept-path gating*: only points inside the body-width path ahead (plus a soft margin)
  push, so the robot can pass 1.5-diameter gaps instead of being repelled by both sides;
- *clearance floor*: any point nearer than ``floor_m`` (not behind) pushes regardless of the
  gate and raises the weight A, else A depends only on the angle and the robot grazes;
- a short *point memory* (world frame) so a reading lost to dropout or a dead sensor does not
  make an obstacle seen a moment ago vanish.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from zenfleet_agent.controller import wrap_angle
from zenfleet_agent.paper_layers.l0_motion import lyapunov_step
from zenfleet_agent.paper_layers.prediction import PredictionParams, Tracks, predict

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class AvoidanceParams:
    """Tuning of L1 (distances are from the robot's rim, m; gains 1/s)."""

    k_rep: float = 1.0  # "A" of eq. 11 (renamed: A is the arbitration weight of eq. 26)
    D_r_per_s: float = 4.0  # eq. 16
    D_phi_per_s: float = 4.0
    lateral_margin_m: float = 0.02  # the swept path is radius + margin wide on each side
    lateral_fade_m: float = 0.05  # gate falls linearly to 0 over this much more
    near_m: float = 0.5  # full weight ahead up to here
    influence_m: float = 1.3  # no weight ahead beyond here
    floor_m: float = 0.12  # clearance floor
    centre_m: float = 0.3  # both sides nearer than this: a corridor, centre in it
    centre_gain_per_m: float = 1.5  # Δφ_centre per metre of imbalance
    centre_max_rad: float = 0.35
    centre_deadband_m: float = 0.0  # |imbalance| below this does not steer (soft threshold)
    corridor_ahead_m: float = 0.3
    centre_window_m: float = 0.8
    floor_bias_rad: float = math.radians(35.0)  # β at contact
    min_distance_m: float = 0.01  # d floor in 1/d² (a touching sensor reads 0)
    memory_ticks: int = 8  # how many past ticks of points are kept
    side_release_ticks: int = 20  # free ticks before the passing side is forgotten
    side_switch_rad: float = 0.35  # re-choose the side once the obstacle is this far across
    u_limit: float = 2.0  # |u| of eq. 16 in units of (1 + dt·D)/dt: anti-wind-up
    prediction: PredictionParams = field(default_factory=PredictionParams)


@dataclass(frozen=True, slots=True)
class AvoidanceState:
    """L1 memory: eq. 16's u and e of the last tick, the last unit force (whose measured rate of
    change is the realised u^(k-1), as L0 uses the measured wheels), the latched side and the
    point memory."""

    u_r: float = 0.0
    u_phi: float = 0.0
    e_r: float = 0.0
    e_phi: float = 0.0
    f_r: float = 0.0  # unit force components of the last tick (cos θ, sin θ)
    f_phi: float = 0.0
    side: int = 0  # +1, -1, or 0 = not engaged
    free_ticks: int = 0
    points: FloatArray | None = None  # (K, S, 2) world-frame points of the last K ticks
    valid: BoolArray | None = None  # (K, S)
    slot: int = 0
    tracks: Tracks | None = None


@dataclass(frozen=True, slots=True)
class AvoidanceOutput:
    """What L1 hands to arbitration and speed control.

    ``engaged``: something pushes; ``theta`` the relative angle of eq. 12; ``dphi`` Δφ_OA;
    ``floor`` in [0, 1], how deep the nearest point is inside the clearance floor;
    ``d_ahead_m`` the nearest point in the swept path ahead (inf if none); ``force`` |F|;
    ``threat`` in [0, 1] the largest gate weight among the points (how much they are in the
    way), which scales the angle-based weight A; ``dphi_centre`` the corridor-centring turn
    (a completion: 0 unless obstacles are near on both sides).
    """

    engaged: bool
    theta: float
    dphi: float
    floor: float
    d_ahead_m: float
    force: float
    side: int
    threat: float = 0.0
    dphi_centre: float = 0.0


def sensed_points(
    ranges_m: FloatArray,
    angles_rad: FloatArray,
    *,
    pose: tuple[float, float, float],
    radius_m: float,
    range_m: float,
) -> tuple[FloatArray, BoolArray]:
    """Obstacle points of eq. 11 from range readings: (S, 2) world points and (S,) validity.

    Sensor i sits on the rim at ``angles_rad[i]`` from the heading; an echo at ``ranges_m[i]``
    lies that far out along the sensor's axis. A reading at (or beyond) the range, or not
    finite, sees nothing.
    """
    x, y, phi = pose
    mount = phi + angles_rad
    reach = radius_m + np.where(np.isfinite(ranges_m), ranges_m, range_m)
    pts = np.empty((len(angles_rad), 2))
    pts[:, 0] = x + reach * np.cos(mount)
    pts[:, 1] = y + reach * np.sin(mount)
    valid: BoolArray = np.isfinite(ranges_m) & (ranges_m < range_m * (1.0 - 1e-9))
    return pts, valid


def repulsive_force(
    rel: FloatArray, d_m: FloatArray, weight: FloatArray, k_rep: float
) -> FloatArray:
    """Eq. 11 summed: F = Σ −w·k/d² r̂, r̂ the unit vector from the robot to each point.

    ``rel`` (P, 2) point minus robot centre, ``d_m`` (P,) distance used in 1/d², ``weight``
    (P,) the gate in [0, 1]. Returns F as (2,).
    """
    norm = np.hypot(rel[:, 0], rel[:, 1])
    norm = np.where(norm > 0.0, norm, 1.0)
    scale = -weight * k_rep / (d_m * d_m) / norm
    out: FloatArray = np.array([np.dot(scale, rel[:, 0]), np.dot(scale, rel[:, 1])])
    return out


def decompose_force(f_x: float, f_y: float, phi_rad: float) -> tuple[float, float, float, float]:
    """Eq. 12: (|F|, θ, F_r, F_φ) with θ_obs = atan2(−F), θ = wrap(φ − θ_obs)."""
    magnitude = math.hypot(f_x, f_y)
    theta_obs = math.atan2(-f_y, -f_x)
    theta = wrap_angle(phi_rad - theta_obs)
    return magnitude, theta, magnitude * math.cos(theta), magnitude * math.sin(theta)


def force_errors(theta_rad: float, target_rad: float) -> tuple[float, float]:
    """Eq. 15 / eq. 22 on unit forces: e = (cos θ*, sin θ*) − (cos θ, sin θ).

    OA: θ* = ±π/2 gives F_r^ref = 0 (the paper's aim), F_φ^ref = ±|F|. DTG: θ* = 0 gives
    G_r^ref = |F|, G_φ^ref = 0.
    """
    return (math.cos(target_rad) - math.cos(theta_rad), math.sin(target_rad) - math.sin(theta_rad))


def desired_relative_angle(u_r: float, u_phi: float, theta_now_rad: float) -> float:
    """Eq. 17 / eq. 24: θ^des = atan(−u_r/u_φ), on the branch nearest the current θ.

    From eq. 13/21 the force moves along (−sin θ, cos θ)·θ̇, so the ratio fixes θ only modulo
    π. Taking the branch nearest ``theta_now_rad`` turns the robot the short way; the other
    branch would turn it into the obstacle (or away from the goal) when the target is behind.
    """
    if u_r == 0.0 and u_phi == 0.0:
        return theta_now_rad
    base = math.atan2(-u_r, u_phi)  # one branch; the other is base ± π
    other = wrap_angle(base + math.pi)
    if abs(wrap_angle(base - theta_now_rad)) <= abs(wrap_angle(other - theta_now_rad)):
        return base
    return other


def orientation_change(theta_desired_rad: float, theta_now_rad: float) -> float:
    """Eq. 18 / eq. 25 in the convention that makes eq. 26 hold: Δφ = wrap(θ^des − θ).

    θ = φ − θ_obs, so turning the heading by Δφ moves θ by Δφ to θ^des. (The paper's
    Δφ = φ − θ^des has the opposite sign and mixes an absolute with a relative angle.)
    """
    return wrap_angle(theta_desired_rad - theta_now_rad)


def swept_gate(
    x_r: FloatArray, y_r: FloatArray, d_m: FloatArray, *, radius_m: float, params: AvoidanceParams
) -> tuple[FloatArray, FloatArray]:
    """Weights (P,) in [0, 1] of each point (robot frame x_r ahead, y_r left; d from the rim).

    Returns ``(path, floor)``. ``path`` is 1 inside the body-width path ahead and nearer than
    ``near_m``, falling linearly to 0 over ``lateral_fade_m`` beside the path and from
    ``near_m`` to ``influence_m`` ahead. ``floor`` is 1 for points nearer than ``floor_m``
    that are not behind the robot's centre.
    """
    half = radius_m + params.lateral_margin_m
    lateral = np.clip(1.0 - (np.abs(y_r) - half) / params.lateral_fade_m, 0.0, 1.0)
    reach = np.clip((params.influence_m - d_m) / (params.influence_m - params.near_m), 0.0, 1.0)
    path: FloatArray = np.where(x_r > 0.0, lateral * reach, 0.0)
    floor: FloatArray = ((d_m < params.floor_m) & (x_r > -0.25 * radius_m)).astype(np.float64)
    return path, floor


def choose_side(theta_obs_rad: float, goal_bearing_rad: float | None, theta_rad: float) -> int:
    """Passing side s when an obstacle engages: the tangent heading θ_obs + s·π/2 nearer the
    goal (or, without a goal, the side the robot already turns to)."""
    if goal_bearing_rad is None:
        return 1 if theta_rad >= 0.0 else -1
    left = abs(wrap_angle(theta_obs_rad + math.pi / 2.0 - goal_bearing_rad))
    right = abs(wrap_angle(theta_obs_rad - math.pi / 2.0 - goal_bearing_rad))
    return 1 if left <= right else -1


def limit_norm(u_r: float, u_phi: float, bound: float) -> tuple[float, float]:
    """Anti-wind-up for eq. 16/23: scale (u_r, u_φ) down to norm ``bound``, keeping its
    direction (which is all eq. 17 uses)."""
    norm = math.hypot(u_r, u_phi)
    if norm > bound > 0.0:
        return (u_r * bound / norm, u_phi * bound / norm)
    return (u_r, u_phi)


def remember(
    state: AvoidanceState, pts: FloatArray, valid: BoolArray, memory_ticks: int
) -> tuple[FloatArray, BoolArray, int]:
    """The point memory with this tick's points written into the oldest slot."""
    if state.points is None or state.valid is None or state.points.shape[1] != len(pts):
        points = np.zeros((memory_ticks, len(pts), 2))
        ok = np.zeros((memory_ticks, len(pts)), dtype=np.bool_)
        slot = 0
    else:
        points, ok, slot = state.points.copy(), state.valid.copy(), state.slot
    points[slot] = pts
    ok[slot] = valid
    return points, ok, (slot + 1) % memory_ticks


def avoidance_step(
    state: AvoidanceState,
    *,
    pts: FloatArray,
    valid: BoolArray,
    pose: tuple[float, float, float],
    radius_m: float,
    goal_bearing_rad: float | None,
    goal_distance_m: float | None,
    dt_s: float,
    params: AvoidanceParams,
) -> tuple[AvoidanceState, AvoidanceOutput]:
    """One tick of L1 from this tick's sensed points (see :func:`sensed_points`)."""
    x, y, phi = pose
    memory, memory_ok, slot = remember(state, pts, valid, params.memory_ticks)
    flat = memory.reshape(-1, 2)[memory_ok.reshape(-1)]
    tracks = state.tracks
    if params.prediction.horizons_s:
        tracks, ahead_pts = predict(tracks, pts, valid, dt_s=dt_s, params=params.prediction)
        flat = np.concatenate([flat, ahead_pts], axis=0)
    rel = flat - np.array([x, y])
    c, s = math.cos(phi), math.sin(phi)
    x_r = rel[:, 0] * c + rel[:, 1] * s
    y_r = -rel[:, 0] * s + rel[:, 1] * c
    dist = np.hypot(rel[:, 0], rel[:, 1])
    d = np.maximum(dist - radius_m, params.min_distance_m)
    path, floor_gate = swept_gate(x_r, y_r, d, radius_m=radius_m, params=params)
    if goal_distance_m is not None:
        # What lies beyond the goal cannot be in the way (goal next to an obstacle).
        path = np.where(dist > goal_distance_m + radius_m, 0.0, path)
    in_path = (x_r > 0.0) & (np.abs(y_r) < radius_m + 0.5 * params.lateral_margin_m)
    d_ahead = float(np.min(d[in_path])) if np.any(in_path) else math.inf
    near = (x_r > -0.25 * radius_m) & (d < params.floor_m)
    d_near = float(np.min(d[near])) if np.any(near) else math.inf
    floor = 0.0 if math.isinf(d_near) else min(1.0, (params.floor_m - d_near) / params.floor_m)
    dphi_centre = 0.0
    beside = np.abs(x_r) < radius_m
    left, right = beside & (y_r > 0.0), beside & (y_r < 0.0)
    if np.any(left) and np.any(right):
        d_left, d_right = float(np.min(d[left])), float(np.min(d[right]))
        if max(d_left, d_right) < params.centre_m:
            # A corridor: steer toward its middle and along it (the mean distance of each
            # side's points in a window ahead also sees the heading error), and the walls no
            # longer count as "near".
            window = (
                (x_r > -radius_m) & (x_r < params.centre_window_m) & (d < 2.0 * params.centre_m)
            )
            wl, wr = window & (y_r > 0.0), window & (y_r < 0.0)
            imbalance = d_left - d_right
            if np.any(wl) and np.any(wr):
                imbalance += float(np.mean(d[wl])) - float(np.mean(d[wr]))
            # Soft threshold: continuous, but a nearly centred robot is not nudged each tick.
            imbalance = math.copysign(
                max(0.0, abs(imbalance) - params.centre_deadband_m), imbalance
            )
            dphi_centre = float(
                np.clip(
                    params.centre_gain_per_m * imbalance,
                    -params.centre_max_rad,
                    params.centre_max_rad,
                )
            )
            floor = 0.0
            floor_gate = np.zeros_like(floor_gate)
            # Wall points ahead are "in the way" only because of the heading error that
            # centring corrects; in a corridor only what is close ahead steers.
            path = np.where(d < params.corridor_ahead_m, path, 0.0)
    if not (np.any(path > 0.0) or np.any(floor_gate > 0.0)):
        gate = path  # nothing in the way: disengaged
    else:
        # The gates decide *whether* L1 acts (and A); the direction of the force is the
        # paper's eq. 11 over every point ahead within reach, so that a wall's normal comes
        # from its nearest point rather than from where the swept path meets it.
        gate = ((x_r > 0.0) & (d < params.influence_m)).astype(np.float64)
    if not np.any(gate > 0.0):
        free = state.free_ticks + 1
        side = 0 if free >= params.side_release_ticks else state.side
        out = AvoidanceOutput(False, 0.0, 0.0, 0.0, d_ahead, 0.0, side, 0.0, dphi_centre)
        return (
            AvoidanceState(
                points=memory,
                valid=memory_ok,
                slot=slot,
                free_ticks=free,
                side=side,
                tracks=tracks,
            ),
            out,
        )
    f = repulsive_force(rel, d, gate, params.k_rep)
    magnitude, theta, _, _ = decompose_force(float(f[0]), float(f[1]), phi)
    theta_obs = wrap_angle(phi - theta)
    side = state.side
    fresh = side == 0  # eq. 16 memory restarts with each engagement
    if side == 0 or side * theta < -params.side_switch_rad:
        # New engagement, or the obstacle now lies clearly on the other side than the one
        # latched (a different obstacle): choose again. The dead band is the anti-dither.
        side = choose_side(theta_obs, goal_bearing_rad, theta)
        fresh = True
    target = side * (math.pi / 2.0 + params.floor_bias_rad * floor)
    e_r, e_phi = force_errors(theta, target)
    f_r, f_phi = math.cos(theta), math.sin(theta)
    # u^(k-1) of eq. 16 is the realised rate of the force (eq. 14: Ḟ = u), measured from the
    # last two ticks: the incremental law then has no memory to wind up.
    u_r = lyapunov_step(
        0.0 if fresh else (f_r - state.f_r) / dt_s,
        e_r,
        0.0 if fresh else state.e_r,
        gain_per_s=params.D_r_per_s,
        dt_s=dt_s,
    )
    u_phi = lyapunov_step(
        0.0 if fresh else (f_phi - state.f_phi) / dt_s,
        e_phi,
        0.0 if fresh else state.e_phi,
        gain_per_s=params.D_phi_per_s,
        dt_s=dt_s,
    )
    u_r, u_phi = limit_norm(u_r, u_phi, params.u_limit * (1.0 / dt_s + params.D_r_per_s))
    theta_des = desired_relative_angle(u_r, u_phi, theta)
    dphi = orientation_change(theta_des, theta)
    new_state = AvoidanceState(
        u_r=u_r,
        u_phi=u_phi,
        e_r=e_r,
        e_phi=e_phi,
        f_r=f_r,
        f_phi=f_phi,
        side=side,
        free_ticks=0,
        points=memory,
        valid=memory_ok,
        slot=slot,
        tracks=tracks,
    )
    threat = float(np.max(path)) if len(path) else 0.0
    return new_state, AvoidanceOutput(
        True, theta, dphi, floor, d_ahead, magnitude, side, threat, dphi_centre
    )
