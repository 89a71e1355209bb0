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

The step is plain scalar Python (a 16-sensor ring gives a few dozen points, where numpy's
per-call cost dominated): a world point is a ``complex`` x + iy, ``abs`` of a difference is the
C library's ``hypot`` (as ``np.hypot``), and the two sums that have an order (eq. 11's force,
the corridor window's means) add in the order numpy did, so the step reproduces the former
vectorised code to the last bit (tests/unit/agent/controllers/paper/test_layers.py checks
the orders).

The per-point loop (:func:`scan_points`), :func:`ring_points`, :func:`corridor_window`,
:func:`straddled` and eq. 12-18 of an engaged tick (:func:`steer`) also exist compiled
(``_l1_kernel.c``, built by hatch_build.py), doing the same IEEE operations in the same order:
the Python code here is the reference and the fallback when the kernel is not built
(``ZENFLEET_L1_KERNEL=0`` selects it too); tests/unit/agent/test_l1_kernel.py proves the two
equal to the bit. The same kernel also serves L0, L2 and the arbitration; the one switch
between it and the references is :data:`.compiled.KERNEL`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import chain
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from zenfleet_agent.controllers.contract import wrap_angle
from zenfleet_agent.controllers.extensions.prediction import PredictionParams, Ring, Tracks, predict
from zenfleet_agent.controllers.paper.l0_motion import lyapunov_step

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: The point memory: per tick slot the world points (x + iy) of that tick's echoes, in sensor
#: order.
Memory = tuple[tuple[complex, ...], ...]

#: What :func:`scan_points` finds: (d_ahead, d_near, d_left, d_right, gates, force), gates the
#: (d, gate) of the points with a positive gate, force eq. 11's (F_x, F_y) or None when no
#: point pushes.
Scan = tuple[float, float, float, float, list[tuple[float, float]], tuple[float, float] | None]


@dataclass(frozen=True, slots=True)
class AvoidanceParams:
    """Tuning of L1 (distances are from the robot's rim, m; gains 1/s)."""

    k_rep: float = 1.0  # "A" of eq. 11 (renamed: A is the arbitration weight of eq. 26)
    D_r_per_s: float = 4.0  # eq. 16
    D_phi_per_s: float = 4.0
    lateral_margin_m: float = 0.1  # the swept path is radius + margin wide on each side
    lateral_fade_m: float = 0.05  # gate falls linearly to 0 over this much more, at the robot
    # ... widened by this much per metre ahead (x_r): the gate's sensitivity to the heading,
    # x_r / fade, is then at most 1/0.2 per rad. With a constant 5 cm it was 20 per rad at
    # 1 m, and A alternated 0.8 / 0.2 tick by tick as the heading swung ±0.04 rad (a period-2
    # cycle: paper-stationary 13.8 turn flips per m, 1.8 with the widening, 2026-12-18).
    lateral_fade_per_m: float = 0.2
    near_m: float = 0.5  # full weight ahead up to here
    influence_m: float = 1.3  # no weight ahead beyond here
    floor_m: float = 0.12  # clearance floor
    floor_full_m: float = 0.0  # the floor's depth reaches 1 here (0: at contact)
    # A passage whose edges lie in the swept path's margin on both sides but outside a
    # path this much wider than the body: the narrower path is used (>= lateral: never).
    passage_margin_m: float = 0.02
    centre_m: float = 0.3  # both sides nearer than this: a corridor, centre in it
    centre_gain_per_m: float = 1.5  # Δφ_centre per metre of imbalance
    centre_max_rad: float = 0.35
    centre_deadband_m: float = 0.0  # |imbalance| below this does not steer (soft threshold)
    corridor_ahead_m: float = 0.3
    centre_window_m: float = 0.8
    # The walls of a corridor fitted as straight lines (least squares per side, points from
    # the robot's back to corridor_fit_ahead_m ahead: a longer reach takes in the far wall
    # at a bend, 0.8 m gave 0.46 flips per m in the 1.75 D corridor, 0.3 m 0.34); a fit whose
    # rms residual is below corridor_fit_rms_m steers the centring toward the mid-line
    # corridor_lookahead_m ahead, else the window means do (< 0: never fitted).
    corridor_fit_rms_m: float = 0.04
    corridor_fit_ahead_m: float = 0.3
    corridor_lookahead_m: float = 0.5
    floor_bias_rad: float = math.radians(35.0)  # β at contact
    min_distance_m: float = 0.01  # d floor in 1/d² (a touching sensor reads 0)
    memory_ticks: int = 8  # how many past ticks of points are kept
    side_release_ticks: int = 20  # free ticks before the passing side is forgotten
    side_switch_rad: float = 0.35  # re-choose the side once the obstacle is this far across
    u_limit: float = 2.0  # |u| of eq. 16 in units of (1 + dt·D)/dt: anti-wind-up
    # The echo tracker (prediction.py), off: it sees static scenery move, and the Layer-6
    # foresight (neighbour_prediction.py) replaces it where the movers are agents.
    prediction: PredictionParams = field(default_factory=lambda: PredictionParams(horizons_s=()))


class AvoidanceState(NamedTuple):
    """L1 memory: eq. 16's u and e of the last tick, the last unit force (whose measured rate of
    change is the realised u^(k-1), as L0 uses the measured wheels), the latched side and the
    point memory. Immutable; a ``NamedTuple`` (built every tick: ``tuple.__new__`` costs a
    fraction of a frozen dataclass's ``__init__``)."""

    u_r: float = 0.0
    u_phi: float = 0.0
    e_r: float = 0.0
    e_phi: float = 0.0
    f_r: float = 0.0  # unit force components of the last tick (cos θ, sin θ)
    f_phi: float = 0.0
    side: int = 0  # +1, -1, or 0 = not engaged
    free_ticks: int = 0
    memory: Memory | None = None  # K slots of world-frame echo points (x + iy)
    sensors: int = 0  # ring size the memory was built for
    slot: int = 0  # the slot the next tick writes
    tracks: Tracks | None = None


class AvoidanceOutput(NamedTuple):
    """What L1 hands to arbitration and speed control (immutable, a ``NamedTuple`` as
    :class:`AvoidanceState`).

    ``engaged``: something pushes; ``theta`` the relative angle of eq. 12; ``dphi`` Δφ_OA;
    ``floor`` in [0, 1], how deep the nearest point is inside the clearance floor;
    ``d_ahead_m`` the nearest point in the swept path ahead (inf if none); ``force`` |F|;
    ``threat`` in [0, 1] the largest gate weight among the points (how much they are in the
    way), which scales the angle-based weight A; ``dphi_centre`` the corridor-centring turn
    (a completion: 0 unless obstacles are near on both sides); ``corridor`` whether they are
    (the arbitration then follows the corridor rather than the goal); ``points`` the points
    L1 weighed (world x + iy: the memory's, then the predicted ones), for :func:`threat_at`.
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
    corridor: bool = False
    points: Sequence[complex] = ()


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


def ring_points(
    ranges_m: Sequence[float],
    angles_rad: Sequence[float],
    *,
    pose: tuple[float, float, float],
    radius_m: float,
    range_m: float,
) -> list[complex | None]:
    """Obstacle points of eq. 11 from range readings, one entry per sensor in ring order: the
    world point x + iy of its echo, or None when it sees nothing.

    The same points as :func:`sensed_points` (to the bit; the scalar form the ``paper``
    controller uses): sensor i sits on the rim at ``angles_rad[i]`` from the heading, an echo at
    ``ranges_m[i]`` lies that far out along its axis; a reading at (or beyond) the range, or
    not finite, sees nothing.
    """
    x, y, phi = pose
    limit = range_m * (1.0 - 1e-9)
    cos, sin, low = math.cos, math.sin, -math.inf
    ring: list[complex | None] = []
    for r, a in zip(ranges_m, angles_rad, strict=True):
        if low < r < limit:  # finite (NaN fails every comparison) and below the range
            mount, reach = phi + a, radius_m + r
            ring.append(complex(x + reach * cos(mount), y + reach * sin(mount)))
        else:
            ring.append(None)
    return ring


def repulsion(rel: complex, d_m: float, norm: float, k_rep: float) -> complex:
    """Eq. 11 for one point: −k/d² r̂ with r̂ = rel/|rel| the unit vector from the robot toward
    the point (``rel`` = point − robot centre, x + iy; ``norm`` = abs(rel), the C library's
    hypot as np.hypot; a point on the centre counts as |rel| = 1; ``d_m`` the distance used in
    1/d²). ``avoidance_step`` computes the same expression inline.

    ``float * complex`` multiplies both components by the float, so the term's components are
    exactly the products the vectorised form computed.
    """
    return -k_rep / (d_m * d_m) / (norm if norm > 0.0 else 1.0) * rel


def repulsive_force(terms: Sequence[complex]) -> tuple[float, float]:
    """Eq. 11 summed: F = Σ −k/d² r̂ over the points, from their terms (:func:`repulsion`, 0 for
    a point that does not push). Returns (F_x, F_y).

    The terms are added in the order of the vectorised form this replaced (numpy's ``dot``
    where it was recorded, i.e. OpenBLAS's plain strided ``ddot``: two accumulators taking
    pairs of terms four at a time, the tail on the first) so that the sum is the same to the
    last bit; complex addition adds the components separately, so x and y are summed in one
    pass. The order is fixed here: numpy's ``dot`` itself is not (OpenBLAS picks its kernel
    by CPU, and an FMA kernel rounds differently).
    """
    n4 = len(terms) & -4
    first = second = 0j
    for a, b in zip(terms[0:n4:4], terms[2:n4:4], strict=True):
        first += a + b
    for a, b in zip(terms[1:n4:4], terms[3:n4:4], strict=True):
        second += a + b
    for a in terms[n4:]:
        first += a
    total = first + second
    return (total.real, total.imag)


def pairwise_sum(values: Sequence[float]) -> float:
    """Σ values in numpy's pairwise order (``np.add.reduce`` of a contiguous float64 array):
    sequential below 8 terms, eight interleaved accumulators up to 128, halves beyond."""
    n = len(values)
    if n < 8:
        total = -0.0
        for v in values:
            total += v
        return total
    if n <= 128:
        r0, r1, r2, r3, r4, r5, r6, r7 = values[:8]
        n8 = n - n % 8
        for i in range(8, n8, 8):
            r0 += values[i]
            r1 += values[i + 1]
            r2 += values[i + 2]
            r3 += values[i + 3]
            r4 += values[i + 4]
            r5 += values[i + 5]
            r6 += values[i + 6]
            r7 += values[i + 7]
        total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        for i in range(n8, n):
            total += values[i]
        return total
    half = n // 2
    half -= half % 8
    return pairwise_sum(values[:half]) + pairwise_sum(values[half:])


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


def corridor_window(
    points: Sequence[complex],
    pose: tuple[float, float, float],
    *,
    radius_m: float,
    params: AvoidanceParams,
) -> tuple[list[float], list[float]]:
    """Completion 3's window: d of the points left and right (y_r > 0, y_r < 0) between the
    robot's back (x_r > −radius) and ``centre_window_m`` ahead and nearer than 2·``centre_m``,
    in point order (the same x_r, y_r and d as :func:`avoidance_step`)."""
    x, y, phi = pose
    centre, rot = complex(x, y), complex(math.cos(phi), -math.sin(phi))
    window_x, window_d = params.centre_window_m, 2.0 * params.centre_m
    left: list[float] = []
    right: list[float] = []
    for p in points:
        rel = p - centre
        q = rel * rot
        x_r = q.real
        if x_r <= -radius_m or x_r >= window_x:
            continue
        d = max(abs(rel) - radius_m, params.min_distance_m)
        if d < window_d:
            if q.imag > 0.0:
                left.append(d)
            elif q.imag < 0.0:
                right.append(d)
    return left, right


#: What :func:`fit_walls` finds: (valid, slope, offset); valid is 1 when the walls on both
#: sides fit straight lines, slope dy_r/dx_r and offset (y_r at x_r = 0) of their mid-line.
WallFit = tuple[int, float, float]


def fit_walls(  # noqa: PLR0917 - called with the kernel's positional arguments
    points: Sequence[complex],
    centre: complex,
    rot: complex,
    radius_m: float,
    window_m: float,
    lateral_m: float,
    max_rms_m: float,
) -> WallFit:
    """The corridor's walls as two straight lines, the pure-Python reference (the kernel's
    ``fit_walls`` does the same IEEE operations in the same order).

    The points with −radius < x_r < ``window_m`` and 0 < |y_r| < ``lateral_m`` (robot frame,
    ``(p − centre) * rot`` = x_r + i y_r as in :func:`scan_points`) are split by side and each
    side fitted by least squares y_r = b + m·x_r. Valid when each side has at least 3 points
    spread along x_r and an rms residual at most ``max_rms_m`` (< 0: never valid); then the
    mid-line's slope (m_left + m_right)/2 and offset (b_left + b_right)/2."""
    if max_rms_m < 0.0:
        return 0, 0.0, 0.0
    left: list[complex] = []
    right: list[complex] = []
    for p in points:
        q = (p - centre) * rot
        x_r, y_r = q.real, q.imag
        if x_r <= -radius_m or x_r >= window_m:
            continue
        if 0.0 < y_r < lateral_m:
            left.append(q)
        elif -lateral_m < y_r < 0.0:
            right.append(q)
    slope = offset = 0.0
    for side in (left, right):
        n = len(side)
        if n < 3:
            return 0, 0.0, 0.0
        sum_x = sum_y = 0.0
        for q in side:
            sum_x += q.real
            sum_y += q.imag
        mean_x, mean_y = sum_x / n, sum_y / n
        s_xx = s_xy = 0.0
        for q in side:
            dx = q.real - mean_x
            s_xx += dx * dx
            s_xy += dx * (q.imag - mean_y)
        if not s_xx >= 1e-4:  # all at one x_r (or NaN): no line to fit
            return 0, 0.0, 0.0
        m = s_xy / s_xx
        b = mean_y - m * mean_x
        squares = 0.0
        for q in side:
            r = q.imag - b - m * q.real
            squares += r * r
        if not squares <= max_rms_m * max_rms_m * n:  # rms above max_rms_m (or NaN): no wall
            return 0, 0.0, 0.0
        slope += m
        offset += b
    return 1, 0.5 * slope, 0.5 * offset


def corridor_fit(
    points: Sequence[complex],
    centre: complex,
    rot: complex,
    *,
    radius_m: float,
    window_m: float,
    lateral_m: float,
    max_rms_m: float,
) -> tuple[float, float] | None:
    """:func:`fit_walls` (the kernel's when built): (slope, offset) of the mid-line between
    the corridor's walls, or None when they are not two straight lines."""
    valid, slope, offset = fit_walls(points, centre, rot, radius_m, window_m, lateral_m, max_rms_m)
    return (slope, offset) if valid else None


def straddled(
    points: Sequence[complex],
    centre: complex,
    rot: complex,
    *,
    inner_m: float,
    outer_m: float,
    reach_m: float,
    beyond_m: float,
) -> bool:
    """Whether points ahead (x_r > 0), nearer than ``reach_m`` to the centre and not beyond
    ``beyond_m``, lie with inner_m ≤ |y_r| < outer_m on *both* sides of the heading axis
    (``rel * rot`` = x_r + i y_r, as in :func:`scan_points`): the edges of a passage that a
    path of half-width ``inner_m`` would clear. The kernel's ``straddled`` (``_l1_kernel.c``)
    does the same, to the bit."""
    left = right = False
    for p in points:
        rel = p - centre
        q = rel * rot
        if q.real <= 0.0 or not inner_m <= abs(q.imag) < outer_m:
            continue
        if abs(rel) >= reach_m or abs(rel) > beyond_m:
            continue
        if q.imag > 0.0:
            left = True
        else:
            right = True
        if left and right:
            return True
    return False


def remember(state: AvoidanceState, ring: Ring, memory_ticks: int) -> tuple[Memory, int]:
    """The point memory with this tick's echoes written into the oldest slot, and the slot the
    next tick writes. A new ring size (or no memory yet) starts an empty memory. The kernel's
    ``remember`` (``_l1_kernel.c``) gives the same, and the memory's points flattened."""
    echoes = tuple([p for p in ring if p is not None])
    if state.memory is None or state.sensors != len(ring):
        slots: list[tuple[complex, ...]] = [()] * memory_ticks
        slot = 0
    else:
        slots, slot = list(state.memory), state.slot
    slots[slot] = echoes
    return tuple(slots), (slot + 1) % memory_ticks


def scan_points(  # noqa: PLR0917 - called with the kernel's positional arguments
    points: Sequence[complex],
    centre: complex,
    rot: complex,
    radius: float,
    behind_back: float,
    behind: float,
    lane: float,
    half: float,
    fade: float,
    outside: float,
    influence: float,
    span: float,
    floor_m: float,
    min_d: float,
    centre_m: float,
    close: float,
    beyond: float,
    neg_k: float,
    fade_per_m: float,
) -> Scan:
    """The per-point loop of :func:`avoidance_step` (its docstring gives the rules), the
    pure-Python reference: ``rel * rot`` = x_r + i y_r of ``rel = p − centre``; the other
    arguments are the thresholds ``avoidance_step`` derives from its parameters. The kernel's
    ``scan`` (``_l1_kernel.c``) does the same IEEE operations in the same order."""
    d_ahead = d_near = d_left = d_right = math.inf
    terms = [0j] * len(points)  # eq. 11's term of each point that pushes (x_r > 0, d < influence)
    pushing = False
    gates: list[tuple[float, float]] = []  # (d, gate) of the points with a positive gate
    for i, p in enumerate(points):
        rel = p - centre
        q = rel * rot
        x_r = q.real
        if x_r <= behind_back:
            continue  # behind the robot: in no gate, path, floor, corridor or window
        y_r = q.imag
        dist = abs(rel)  # the C library's hypot, as np.hypot
        d = dist - radius
        if d < min_d:  # noqa: PLR1730 - the hot loop: max() is a call
            d = min_d
        if x_r > 0.0:
            a_y = y_r if y_r >= 0.0 else -y_r
            if a_y < lane and d < d_ahead:
                d_ahead = d
            if d < influence:
                terms[i] = neg_k / (d * d) / dist * rel  # repulsion() (dist > 0: x_r > 0)
                pushing = True
                widen = fade_per_m * x_r  # the fade widens ahead (AvoidanceParams)
                if a_y < outside + widen and dist <= beyond:
                    lateral = 1.0 - (a_y - half) / (fade + widen)
                    if lateral > 0.0:
                        reach = (influence - d) / span
                        gate = lateral if lateral < 1.0 else 1.0
                        gates.append((d, gate * reach if reach < 1.0 else gate))
        if d < close:  # the floor and the corridor test only look this near
            if d < floor_m and x_r > behind and d < d_near:
                d_near = d
            if d < centre_m and x_r < radius:  # beside (|x_r| < radius), near enough to count
                if y_r > 0.0:
                    if d < d_left:  # noqa: PLR1730 - the hot loop: min() is a call
                        d_left = d
                elif y_r < 0.0 and d < d_right:
                    d_right = d
    force = repulsive_force(terms) if pushing else None
    return d_ahead, d_near, d_left, d_right, gates, force


#: What :func:`steer` finds: (|F|, θ, side, e_r, e_φ, f_r, f_φ, u_r, u_φ, Δφ_OA).
Steering = tuple[float, float, int, float, float, float, float, float, float, float]


def steer(  # noqa: PLR0917 - called with the kernel's positional arguments
    f_x: float,
    f_y: float,
    phi: float,
    side: int,
    e_r_prev: float,
    e_phi_prev: float,
    f_r_prev: float,
    f_phi_prev: float,
    goal_bearing_rad: float | None,
    floor: float,
    floor_bias_rad: float,
    side_switch_rad: float,
    dt_s: float,
    D_r_per_s: float,
    D_phi_per_s: float,
    u_limit: float,
) -> Steering:
    """Eq. 12-18 of an engaged tick of :func:`avoidance_step`, the pure-Python reference: the
    force (F_x, F_y) of eq. 11, the latched ``side`` (0: none) and eq. 16's memory of the last
    tick (e, f) give (|F|, θ, side, e_r, e_φ, f_r, f_φ, u_r, u_φ, Δφ_OA). The kernel's ``steer``
    (``_l1_kernel.c``) does the same IEEE operations in the same order."""
    magnitude, theta, _, _ = decompose_force(f_x, f_y, phi)
    theta_obs = wrap_angle(phi - theta)
    # Eq. 16's memory restarts with each engagement: a new side, or the first engaged tick
    # after a free one (its rest state holds f = (0, 0), never a unit force). Reading the
    # zeroed memory as last tick's force gave a spurious rate and a kick toward the obstacle
    # on every re-engagement (measured in the 1.75 D corridor, 2026-12-18).
    fresh = side == 0 or (f_r_prev == 0.0 and f_phi_prev == 0.0)
    if side == 0 or side * theta < -side_switch_rad:
        # New engagement, or the obstacle now lies clearly on the other side than the one
        # latched (a different obstacle): choose again. The dead band is the anti-dither.
        side = choose_side(theta_obs, goal_bearing_rad, theta)
        fresh = True
    target = side * (math.pi / 2.0 + floor_bias_rad * floor)
    e_r, e_phi = force_errors(theta, target)
    f_r, f_phi = math.cos(theta), math.sin(theta)
    # u^(k-1) of eq. 16 is the realised rate of the force (eq. 14: Ḟ = u), measured from the
    # last two ticks: the incremental law then has no memory to wind up.
    u_r = lyapunov_step(
        0.0 if fresh else (f_r - f_r_prev) / dt_s,
        e_r,
        0.0 if fresh else e_r_prev,
        gain_per_s=D_r_per_s,
        dt_s=dt_s,
    )
    u_phi = lyapunov_step(
        0.0 if fresh else (f_phi - f_phi_prev) / dt_s,
        e_phi,
        0.0 if fresh else e_phi_prev,
        gain_per_s=D_phi_per_s,
        dt_s=dt_s,
    )
    u_r, u_phi = limit_norm(u_r, u_phi, u_limit * (1.0 / dt_s + D_r_per_s))
    theta_des = desired_relative_angle(u_r, u_phi, theta)
    dphi = orientation_change(theta_des, theta)
    return magnitude, theta, side, e_r, e_phi, f_r, f_phi, u_r, u_phi, dphi


#: What :func:`gated` finds: (d_ahead, d_near, d_left, d_right, gates, force, corridor), as
#: :data:`Scan` after the passage switch, ``corridor`` whether points lie near on both sides.
Gated = tuple[
    float, float, float, float, list[tuple[float, float]], tuple[float, float] | None, bool
]


def gated(
    points: Sequence[complex],
    centre: complex,
    rot: complex,
    *,
    radius_m: float,
    goal_distance_m: float | None,
    params: AvoidanceParams,
    passage: bool,
) -> Gated:
    """The swept-path gates of ``points`` for a robot at ``centre`` heading along ``rot``
    (``rel * rot`` = x_r + i y_r, see :func:`avoidance_step`, whose rules these are): the
    per-point loop, and again on the narrow path when a passage or corridor calls for it."""
    radius, behind_back = radius_m, -radius_m
    behind = -0.25 * radius_m
    lane = radius_m + 0.5 * params.lateral_margin_m
    half, fade = radius_m + params.lateral_margin_m, params.lateral_fade_m
    outside = half + fade * (1.0 + 1e-6)  # beyond this |y_r| no gate (checked exactly below)
    influence = params.influence_m
    span = params.influence_m - params.near_m
    floor_m, min_d, centre_m = params.floor_m, params.min_distance_m, params.centre_m
    close = max(floor_m, centre_m)
    beyond = math.inf if goal_distance_m is None else goal_distance_m + radius_m
    neg_k = -params.k_rep
    args = (points, centre, rot, radius, behind_back, behind, lane, half, fade, outside)
    limits = (influence, span, floor_m, min_d, centre_m, close, beyond, neg_k)
    widening = (params.lateral_fade_per_m,)
    d_ahead, d_near, d_left, d_right, gates, force = scan_points(*args, *limits, *widening)
    # A corridor (completion 3): points near on both sides beside the robot.
    corridor = max(d_left, d_right) < centre_m
    # A passage the caller vouches for (an opening certified free, .openings) is threaded
    # with the body's own width.
    margin = 0.0 if passage else params.passage_margin_m
    narrow = radius_m + margin
    if gates and narrow < half:
        inner = narrow + fade * (1.0 + 1e-6)
        reach = radius_m + influence
        if (
            corridor
            or passage
            or straddled(
                points, centre, rot, inner_m=inner, outer_m=outside, reach_m=reach, beyond_m=beyond
            )
        ):
            # A passage the wide path would not enter but the narrow one clears (a corridor
            # is one along its length): thread it.
            lane, half = radius_m + 0.5 * margin, narrow
            args = (points, centre, rot, radius, behind_back, behind, lane, half, fade, inner)
            # The fade stays at lateral_fade_m here: widened ahead it would take in the very
            # edges the narrow path threads (and a corridor's walls, which centring handles).
            widening = (0.0,)
            d_ahead, d_near, d_left, d_right, gates, force = scan_points(*args, *limits, *widening)
    if corridor:
        # Wall points ahead are "in the way" only because of the heading error that centring
        # corrects; in a corridor only what is close ahead steers, its gate falling linearly
        # to 0 at corridor_ahead_m (a cut there made A flick between 0 and 1 each tick).
        ahead = params.corridor_ahead_m
        gates = [(d, g * (ahead - d) / ahead) for d, g in gates if d < ahead]
    return d_ahead, d_near, d_left, d_right, gates, force, corridor


def threat_at(
    points: Sequence[complex],
    *,
    pose: tuple[float, float, float],
    radius_m: float,
    goal_distance_m: float | None,
    params: AvoidanceParams,
    passage: bool = False,
) -> float:
    """The ``threat`` :func:`avoidance_step` would report for ``points`` (its output's
    ``points``) with the robot at ``pose``: the largest gate (0: none, and then L1 engages
    only through the clearance floor, if at all)."""
    x, y, phi = pose
    rot = complex(math.cos(phi), -math.sin(phi))
    gates = gated(
        points,
        complex(x, y),
        rot,
        radius_m=radius_m,
        goal_distance_m=goal_distance_m,
        params=params,
        passage=passage,
    )[4]
    # A positive gate always comes with a force (its point pushes): L1 engages with it.
    return largest_gate(gates)


def largest_gate(gates: Sequence[tuple[float, float]]) -> float:
    """``threat``: the largest of the (d, gate) ``gates``, 0 when there are none."""
    return max([g for _, g in gates]) if gates else 0.0


def avoidance_step(
    state: AvoidanceState,
    *,
    ring: Ring,
    pose: tuple[float, float, float],
    radius_m: float,
    goal_bearing_rad: float | None,
    goal_distance_m: float | None,
    dt_s: float,
    params: AvoidanceParams,
    predicted: Sequence[complex] = (),
    passage: bool = False,
) -> tuple[AvoidanceState, AvoidanceOutput]:
    """One tick of L1 from this tick's echoes (see :func:`ring_points`).

    The points are the memory's (slot order), then, with the echo tracker, its predicted
    ones, then ``predicted`` (world points x + iy from elsewhere: the Layer-6 neighbours'
    predicted rims, :mod:`.neighbour_prediction`). In the
    robot frame (x_r ahead, y_r left; d = max(distance − radius, min_distance) from the rim):

    - the *swept-path gate* of a point ahead (x_r > 0) is 1 inside the swept path
      (|y_r| < radius + lateral_margin) and nearer than ``near_m``, falling linearly to 0 over
      ``lateral_fade_m`` + ``lateral_fade_per_m``·x_r beside the path (the narrow path: over
      ``lateral_fade_m``) and from ``near_m`` to ``influence_m`` ahead; 0 beyond
      the goal (plus the radius). ``threat`` is the largest gate. When points lie in the
      margin on both sides but outside a path ``passage_margin_m`` wider than the body (a
      passage: :func:`straddled`), the tick uses that narrower path instead;
    - a point is *near* (the clearance floor) when d < ``floor_m`` and it is not behind the
      centre (x_r > −radius/4);
    - ``d_ahead_m`` is the nearest point ahead within |y_r| < radius + margin/2;
    - points beside the robot (|x_r| < radius) nearer than ``centre_m`` on both sides make a
      corridor (completion 3, see the module docstring and docs/controller.md): the narrow
      path is used, only gates nearer than ``corridor_ahead_m`` count (scaled linearly to 0
      there), and ``dphi_centre`` steers toward the mid-line (:func:`corridor_fit`, or the
      sides' imbalance when the walls are not straight);
    - L1 engages when some gate is positive or some point is near; the force (eq. 11) is then
      summed over every point ahead within ``influence_m``.
    """
    x, y, phi = pose
    memory, slot = remember(state, ring, params.memory_ticks)
    points = list(chain.from_iterable(memory))
    tracks = state.tracks
    if params.prediction.horizons_s:
        tracks, echo_predicted = predict(tracks, ring, dt_s=dt_s, params=params.prediction)
        points += echo_predicted
    points += predicted
    centre = complex(x, y)
    rot = complex(math.cos(phi), -math.sin(phi))  # rel * rot = x_r + i y_r
    d_ahead, d_near, d_left, d_right, gates, force, corridor = gated(
        points,
        centre,
        rot,
        radius_m=radius_m,
        goal_distance_m=goal_distance_m,
        params=params,
        passage=passage,
    )
    # In a corridor the walls do not count as "near" (centring keeps off them).
    near = d_near < math.inf and not corridor
    floor_m = params.floor_m
    floor = min(1.0, (floor_m - d_near) / (floor_m - params.floor_full_m)) if near else 0.0
    dphi_centre = 0.0
    if corridor:
        # Steer toward the corridor's middle and along it, and the walls no longer count as
        # "near". With both walls straight (fitted), aim at the mid-line a lookahead ahead;
        # else from the imbalance of the sides (the mean distance of each side's points in a
        # window ahead also sees the heading error).
        fit = corridor_fit(
            points,
            centre,
            rot,
            radius_m=radius_m,
            window_m=params.corridor_fit_ahead_m,
            lateral_m=radius_m + 2.0 * params.centre_m,
            max_rms_m=params.corridor_fit_rms_m,
        )
        if fit is not None:
            slope, offset = fit
            look = params.corridor_lookahead_m
            aim = math.atan2(offset + slope * look, look)
        else:
            imbalance = d_left - d_right
            left, right = corridor_window(points, pose, radius_m=radius_m, params=params)
            if left and right:
                imbalance += pairwise_sum(left) / len(left) - pairwise_sum(right) / len(right)
            # Soft threshold: continuous, but a nearly centred robot is not nudged each tick.
            imbalance = math.copysign(
                max(0.0, abs(imbalance) - params.centre_deadband_m), imbalance
            )
            aim = params.centre_gain_per_m * imbalance
        dphi_centre = min(max(aim, -params.centre_max_rad), params.centre_max_rad)
    # The gates decide *whether* L1 acts (and A); the direction of the force is the paper's
    # eq. 11 over every point ahead within reach, so that a wall's normal comes from its
    # nearest point rather than from where the swept path meets it.
    if not ((gates or near) and force is not None):
        free = state.free_ticks + 1
        side = 0 if free >= params.side_release_ticks else state.side
        out = AvoidanceOutput(
            False, 0.0, 0.0, 0.0, d_ahead, 0.0, side, 0.0, dphi_centre, corridor, points
        )
        # Positional (the fields in order; keywords cost ~1.5 µs more per tick): no memory of
        # eq. 16, the side, the free ticks, the point memory, its ring size and slot, tracks.
        rest = AvoidanceState(
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, side, free, memory, len(ring), slot, tracks
        )
        return rest, out
    f_x, f_y = force
    args_steer = (f_x, f_y, phi, state.side, state.e_r, state.e_phi, state.f_r, state.f_phi)
    limits_steer = (goal_bearing_rad, floor, params.floor_bias_rad, params.side_switch_rad)
    gains = (dt_s, params.D_r_per_s, params.D_phi_per_s, params.u_limit)
    magnitude, theta, side, e_r, e_phi, f_r, f_phi, u_r, u_phi, dphi = steer(
        *args_steer, *limits_steer, *gains
    )
    # The fields in order (u_r, u_phi, e_r, e_phi, f_r, f_phi, side, free_ticks, memory,
    # sensors, slot, tracks), positional: keywords cost ~1.5 µs more per tick.
    new_state = AvoidanceState(
        u_r, u_phi, e_r, e_phi, f_r, f_phi, side, 0, memory, len(ring), slot, tracks
    )
    threat = largest_gate(gates)
    return new_state, AvoidanceOutput(
        True, theta, dphi, floor, d_ahead, magnitude, side, threat, dphi_centre, corridor, points
    )
