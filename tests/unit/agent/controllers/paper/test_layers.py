"""Each equation of the paper's layers on its own (docs/controller.md maps them)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_agent.controllers.extensions import prediction
from zenfleet_agent.controllers.paper import arbitration, l0_motion, l1_avoidance, l2_goal

DT = 0.05
L = 0.3
finite = st.floats(-5.0, 5.0, allow_nan=False)


@pytest.mark.parametrize(("gain", "plant"), [(8.0, 2.0), (8.0, L), (4.0, 1.0)])
def test_eq9_drives_sigma_to_zero_at_rate_d(gain: float, plant: float) -> None:
    # Plant of eq. 7 in discrete time: sigma^(k+1) = sigma^k - (dt / plant_gain) u^k.
    sigma, sigma_prev, u = 1.0, 0.0, 0.0
    ratios = []
    for k in range(10):
        u = l0_motion.lyapunov_step(
            u, sigma, sigma_prev if k else 0.0, gain_per_s=gain, dt_s=DT, plant_gain=plant
        )
        if k == 0:
            u = (plant / DT) * (1 + DT * gain) * sigma  # from rest, as the controller starts
        sigma_prev, sigma = sigma, sigma - (DT / plant) * u
        ratios.append(sigma / sigma_prev)
    assert ratios[1:] == pytest.approx([1 - DT * gain] * 9)


@pytest.mark.parametrize("dt", [0.125, 0.3, 0.8])
def test_eq9_is_deadbeat_where_dt_times_d_would_exceed_one(dt: float) -> None:
    # (1 - dt·D) with D = 8/s: 0 at dt 0.125 s, -1.4 at 0.3 s (it grew), -5.4 at 0.8 s.
    sigma, sigma_prev, u = 1.0, 1.0, 0.0
    for _ in range(5):
        u, sigma_prev = (
            l0_motion.lyapunov_step(u, sigma, sigma_prev, gain_per_s=8.0, dt_s=dt, plant_gain=L),
            sigma,
        )
        sigma -= (dt / L) * u
    assert abs(sigma) < 1e-9


def test_eq9_without_the_plant_gain_is_unstable_for_the_heading_loop() -> None:
    # The prototype's finding: u2 += (1/dt)(...) instead of (L/dt)(...) diverges (root ~ -2.96).
    sigma, sigma_prev, u = 0.1, 0.1, 0.0
    for _ in range(40):
        u, sigma_prev = (
            l0_motion.lyapunov_step(u, sigma, sigma_prev, gain_per_s=8.0, dt_s=DT),
            sigma,
        )
        sigma -= (DT / L) * u
    assert abs(sigma) > 10.0


@given(finite, finite)
def test_eq10_inverts_eq6(v_right: float, v_left: float) -> None:
    u1, u2 = l0_motion.controls_from_wheels(v_right, v_left)
    assert l0_motion.wheels_from_controls(u1, u2) == pytest.approx((v_right, v_left))


@given(finite, finite)
def test_saturation_keeps_the_curvature(v_right: float, v_left: float) -> None:
    r, left = l0_motion.saturate_wheels(v_right, v_left, max_wheel_speed_mps=0.5)
    assert max(abs(r), abs(left)) <= 0.5 + 1e-12
    # The same direction of (vR, vL): v/omega (the arc) is unchanged.
    assert r * v_left == pytest.approx(left * v_right, abs=1e-9)


def test_saturation_stops_on_non_finite_input() -> None:
    assert l0_motion.saturate_wheels(math.nan, 0.1, max_wheel_speed_mps=0.5) == (0.0, 0.0)


@given(finite, finite, st.floats(-math.pi, math.pi))
def test_eq4_projects_on_the_heading_axes(e_x: float, e_y: float, phi: float) -> None:
    e_r, e_phi = l0_motion.project_errors(e_x, e_y, phi)
    assert math.hypot(e_r, e_phi) == pytest.approx(math.hypot(e_x, e_y), abs=1e-9)
    assert e_r == pytest.approx(e_x * math.cos(phi) + e_y * math.sin(phi), abs=1e-9)


def test_eq2_advances_the_reference_along_phi_ref() -> None:
    x, y = l0_motion.advance_reference(1.0, 2.0, v_ref_mps=0.4, phi_ref_rad=math.pi / 2, dt_s=DT)
    assert (x, y) == pytest.approx((1.0, 2.02))


@given(st.floats(-2.5, 2.5))
def test_l0_lyapunov_function_does_not_increase_nominally(heading_error: float) -> None:
    # Turn in place toward a fixed phi_ref, wheels applied as commanded (no saturation hit for
    # these gains as long as the errors are the nominal ones of one tick): gamma = sigma^2/2.
    params = l0_motion.MotionParams(D_phi_per_s=4.0)
    state = l0_motion.initial_motion_state(0.0, 0.0)
    phi, wheels = 0.0, (0.0, 0.0)
    gammas = []
    for _ in range(60):
        state, (_u1, u2) = l0_motion.motion_step(
            state,
            pose=(0.0, 0.0, phi),
            applied_wheels_mps=wheels,
            v_ref_mps=0.0,
            phi_ref_rad=heading_error,
            wheel_base_m=L,
            dt_s=DT,
            params=params,
        )
        gammas.append(state.sigma_phi_prev**2 / 2)
        wheels = l0_motion.wheels_from_controls(0.0, u2)
        phi += (wheels[0] - wheels[1]) / L * DT
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(gammas))
    assert gammas[-1] < 1e-6


def test_eq11_repulsion_points_away_from_the_obstacle() -> None:
    f = l1_avoidance.repulsive_force([l1_avoidance.repulsion(1 + 0j, 0.5, 1.0, k_rep=1.0)])
    assert f[0] == pytest.approx(-4.0) and f[1] == pytest.approx(0.0)


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_eq11_sums_in_the_order_of_the_vectorised_form(data: st.DataObject) -> None:
    # The order of OpenBLAS's plain ddot, which numpy's dot used where the vectorised form was
    # recorded (bench JSON identity): two accumulators, term i on (i // 2) % 2, pairs (i, i+2)
    # added first, the tail (beyond the last multiple of 4) on the first. Written out by index
    # here, not compared with np.dot: OpenBLAS picks its kernel by CPU, and an FMA kernel
    # rounds differently (seen on a Haswell-class box, 2026-12-18).
    count = data.draw(st.integers(1, 150))
    coords = st.floats(-3.0, 3.0).filter(lambda v: v == 0.0 or abs(v) > 1e-3)  # no overflow
    rel = data.draw(st.lists(st.tuples(coords, coords), min_size=count, max_size=count))
    d = data.draw(st.lists(st.floats(0.01, 2.0), min_size=count, max_size=count))
    pushes = data.draw(st.lists(st.booleans(), min_size=count, max_size=count))
    terms = [
        l1_avoidance.repulsion(complex(*r), di, math.hypot(*r), k_rep=1.5) if p else 0j
        for r, di, p in zip(rel, d, pushes, strict=True)
        if math.hypot(*r) > 0.0 or not p
    ]
    n4 = len(terms) - len(terms) % 4
    acc = [[0.0, 0.0], [0.0, 0.0]]  # (x, y) of the two accumulators
    for j in range(0, n4, 4):
        for k in (0, 1):
            pair = terms[j + k] + terms[j + k + 2]
            acc[k][0] += pair.real
            acc[k][1] += pair.imag
    for t in terms[n4:]:
        acc[0][0] += t.real
        acc[0][1] += t.imag
    want = (acc[0][0] + acc[1][0], acc[0][1] + acc[1][1])
    assert l1_avoidance.repulsive_force(terms) == want
    exact = (math.fsum(t.real for t in terms), math.fsum(t.imag for t in terms))
    scale = sum(abs(t.real) + abs(t.imag) for t in terms)
    assert want == pytest.approx(exact, abs=1e-12 * scale + 1e-300)


@given(st.lists(st.floats(0.0, 3.0), max_size=300))
def test_pairwise_sum_is_numpys(values: list[float]) -> None:
    assert l1_avoidance.pairwise_sum(values) == float(np.add.reduce(np.array(values, dtype=float)))


@given(
    st.lists(st.floats(0.0, 2.5) | st.just(math.inf) | st.just(math.nan), min_size=16, max_size=16),
    st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), st.floats(-10.0, 10.0)),
)
def test_ring_points_are_the_sensed_points(
    ranges: list[float], pose: tuple[float, float, float]
) -> None:
    angles = np.array([2 * math.pi * i / 16 for i in range(16)])
    pts, valid = l1_avoidance.sensed_points(
        np.array(ranges), angles, pose=pose, radius_m=0.2, range_m=2.0
    )
    ring = l1_avoidance.ring_points(ranges, angles.tolist(), pose=pose, radius_m=0.2, range_m=2.0)
    assert [p is not None for p in ring] == valid.tolist()
    assert [(p.real, p.imag) for p in ring if p is not None] == [
        tuple(q) for q in pts[valid].tolist()
    ]


def test_eq12_obstacle_dead_ahead_has_theta_zero() -> None:
    magnitude, theta, f_r, f_phi = l1_avoidance.decompose_force(-4.0, 0.0, 0.0)
    assert (magnitude, theta, f_r) == pytest.approx((4.0, 0.0, 4.0))
    assert f_phi == pytest.approx(0.0)
    _, theta_left, _, _ = l1_avoidance.decompose_force(0.0, -1.0, 0.0)  # obstacle on the left
    assert theta_left == pytest.approx(-math.pi / 2)


@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-math.pi, math.pi))
def test_eq17_takes_the_branch_nearest_the_current_angle(
    u_r: float, u_phi: float, now: float
) -> None:
    got = l1_avoidance.desired_relative_angle(u_r, u_phi, now)
    if u_r == 0.0 and u_phi == 0.0:
        assert got == now
        return
    # It solves u_r / u_phi = -tan(theta) ...
    assert -math.sin(got) * u_phi == pytest.approx(math.cos(got) * u_r, abs=1e-9)
    # ... on the branch within pi/2 of the current angle.
    assert abs(l1_avoidance.wrap_angle(got - now)) <= math.pi / 2 + 1e-9


def test_eq18_orientation_change_moves_theta_to_the_target() -> None:
    assert l1_avoidance.orientation_change(1.0, 0.25) == pytest.approx(0.75)
    assert l1_avoidance.orientation_change(-3.0, 3.0) == pytest.approx(2 * math.pi - 6.0)


def _obstacle_at(bearing_rad: float, distance_m: float) -> list[complex | None]:
    return [complex(distance_m * math.cos(bearing_rad), distance_m * math.sin(bearing_rad))]


def _l1_tick(
    ring: Sequence[complex | None],
    *,
    heading: float = 0.0,
    goal_bearing: float | None = 0.0,
    passage: bool = False,
    **params: float,
) -> l1_avoidance.AvoidanceOutput:
    """One L1 tick from rest of a robot of radius 0.2 m at (0, 0) heading ``heading``."""
    _, out = l1_avoidance.avoidance_step(
        l1_avoidance.AvoidanceState(),
        ring=ring,
        pose=(0.0, 0.0, heading),
        radius_m=0.2,
        goal_bearing_rad=goal_bearing,
        goal_distance_m=None,
        dt_s=DT,
        params=l1_avoidance.AvoidanceParams(**params),
        passage=passage,
    )
    return out


def test_a_vouched_passage_is_threaded_with_the_bodys_own_width() -> None:
    # Edges 0.6 m ahead, 0.26 m either side (a 1.5 D opening whose echoes, placed on their
    # sensors' axes, look 4 cm narrower than it is): inside the narrow path's fade (0.22 +
    # 0.05 m), so they push; vouched for (an opening certified free) they lie outside the
    # body's width and its fade and do not.
    edges: list[complex | None] = [0.6 + 0.26j, 0.6 - 0.26j]
    assert _l1_tick(edges).engaged
    vouched = _l1_tick(edges, passage=True)
    assert not vouched.engaged and vouched.threat == 0.0
    # An edge inside the body's width still pushes, vouched or not.
    assert _l1_tick([0.6 + 0.18j, 0.6 - 0.3j], passage=True).engaged


def _oa(
    bearing: float, distance: float = 0.6, goal_bearing: float | None = 0.0
) -> l1_avoidance.AvoidanceOutput:
    return _l1_tick(_obstacle_at(bearing, distance), goal_bearing=goal_bearing)


def test_an_obstacle_dead_ahead_gives_a_1_and_turns_the_robot_away() -> None:
    out = _oa(0.0)
    assert out.engaged and out.theta == pytest.approx(0.0)
    assert arbitration.obstacle_weight(out.theta, threat=out.threat, floor=out.floor) == 1.0
    assert abs(out.dphi) > 0.3  # a real turn, to the latched side
    assert math.copysign(1.0, out.dphi) == out.side


def test_an_obstacle_abeam_gives_a_0() -> None:
    out = _oa(math.pi / 2, distance=0.5)
    weight = arbitration.obstacle_weight(out.theta, threat=out.threat, floor=out.floor)
    assert weight == 0.0


def _floor(distance_from_rim_m: float, **params: float) -> l1_avoidance.AvoidanceOutput:
    # A point 69° off the heading: ahead (it pushes) and, from 0.1 m out, beside a swept
    # path 2 cm wider than the body and its constant fade (no gate), so only the clearance
    # floor can engage L1.
    params = {"lateral_margin_m": 0.02, "lateral_fade_per_m": 0.0, **params}
    return _l1_tick(_obstacle_at(1.2, 0.2 + distance_from_rim_m), **params)


def _passage(points: list[complex], **params: float) -> l1_avoidance.AvoidanceOutput:
    return _l1_tick(points, floor_m=0.0, **params)


def test_the_wide_swept_path_keeps_a_berth_but_threads_a_passage_the_narrow_one_clears() -> None:
    # 0.6 m ahead, 0.28 m off the axis: inside the wide path (0.2 + 0.1 m) but beyond the
    # narrow one and its fade (0.2 + 0.02 + 0.05 m).
    left, right = complex(0.6, 0.28), complex(0.6, -0.28)
    assert _passage([left]).engaged  # one edge only: an obstacle to keep a berth from
    assert _passage([right]).engaged
    assert not _passage([left, right]).engaged  # both edges: a passage, threaded
    # Without the switch the wide path does not enter it.
    assert _passage([left, right], passage_margin_m=0.1).engaged
    # Something in the narrow path still counts inside a passage.
    assert _passage([left, right, complex(0.6, 0.05)]).engaged


def test_the_fade_beside_the_path_widens_ahead_so_the_gate_is_gentle_in_the_heading() -> None:
    # A point 1 m ahead, 0.36 m off the axis: 6 cm beyond the swept path (0.2 + 0.1 m).
    def threat(heading: float, **params: float) -> float:
        return _l1_tick([complex(1.0, 0.36)], heading=heading, floor_m=0.0, **params).threat

    # The fade is 0.05 + 0.2 m there: the gate is (1 − 0.06/0.25)·reach, reach (1.3 − d)/0.8.
    d = abs(complex(1.0, 0.36)) - 0.2
    assert threat(0.0) == pytest.approx(0.76 * (1.3 - d) / 0.8)
    assert threat(0.0, lateral_fade_per_m=0.0) == 0.0  # the constant 5 cm fade: outside
    # Turning toward the point by 0.04 rad raises the gate by at most 0.04 / 0.2 (plus the
    # reach term's drift): with the constant fade it jumped from 0 to 0.6 of its reach.
    assert threat(0.04) - threat(0.0) < 0.04 / 0.2
    assert threat(0.04, lateral_fade_per_m=0.0) > 0.5 * (1.3 - d) / 0.8


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(st.none(), st.complex_numbers(max_magnitude=2.5, allow_nan=False)),
        min_size=1,
        max_size=16,
    ),
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
    st.one_of(st.none(), st.floats(0.0, 3.0)),
    st.booleans(),
)
def test_threat_at_another_heading_is_the_steps_threat_there(
    ring: list[complex | None],
    heading: float,
    other: float,
    goal_distance: float | None,
    passage: bool,
) -> None:
    def step(phi: float) -> l1_avoidance.AvoidanceOutput:
        return l1_avoidance.avoidance_step(
            l1_avoidance.AvoidanceState(),
            ring=ring,
            pose=(0.0, 0.0, phi),
            radius_m=0.2,
            goal_bearing_rad=0.0,
            goal_distance_m=goal_distance,
            dt_s=DT,
            params=l1_avoidance.AvoidanceParams(),
            passage=passage,
        )[1]

    here = step(heading)
    for phi in (heading, other):
        threat = l1_avoidance.threat_at(
            here.points,
            pose=(0.0, 0.0, phi),
            radius_m=0.2,
            goal_distance_m=goal_distance,
            params=l1_avoidance.AvoidanceParams(),
            passage=passage,
        )
        assert threat == step(phi).threat


def test_straddled_needs_passage_edges_ahead_on_both_sides_within_reach() -> None:
    def straddled(points: list[complex], beyond_m: float = math.inf) -> bool:
        return l1_avoidance.straddled(
            points, 0j, 1 + 0j, inner_m=0.27, outer_m=0.35, reach_m=1.5, beyond_m=beyond_m
        )

    assert straddled([0.6 + 0.28j, 0.6 - 0.3j])
    assert not straddled([0.6 + 0.28j, 0.6 + 0.3j])  # one side
    assert not straddled([0.6 + 0.28j, -0.6 - 0.3j])  # one edge behind
    assert not straddled([0.6 + 0.28j, 0.6 - 0.36j])  # outside the wide band
    assert not straddled([0.6 + 0.28j, 0.6 - 0.2j])  # inside the narrow path: not an edge
    assert not straddled([1.6 + 0.28j, 1.6 - 0.3j])  # beyond reach
    assert not straddled([0.6 + 0.28j, 0.6 - 0.3j], beyond_m=0.5)  # beyond the goal


def test_the_clearance_floor_depth_is_linear_from_floor_m_to_floor_full_m() -> None:
    # Default (floor_full_m = 0): depth (floor_m - d) / floor_m, 1 only at contact.
    assert _floor(0.06).floor == pytest.approx(0.5)
    assert _floor(0.06).engaged
    assert not _floor(0.13).engaged and _floor(0.13).floor == 0.0
    # floor_full_m: the depth reaches 1 there and stays 1 inside it.
    stiff = {"floor_m": 0.18, "floor_full_m": 0.1}
    assert _floor(0.14, **stiff).floor == pytest.approx(0.5)
    assert _floor(0.1, **stiff).floor == pytest.approx(1.0)
    assert _floor(0.05, **stiff).floor == 1.0
    assert not _floor(0.19, **stiff).engaged
    # The depth is A's lower bound, and it tilts the target outward: a point on the left
    # (θ < 0 in the convention) turns the robot right.
    out = _floor(0.1, **stiff)
    assert out.engaged and out.threat == 0.0
    assert arbitration.obstacle_weight(out.theta, threat=out.threat, floor=out.floor) == 1.0
    assert out.dphi < 0.0


def _walls(heading_error: float, offset: float, half_width: float = 0.35) -> list[complex]:
    """Points every 5 cm along the two walls of a straight corridor along x (y = ±half_width),
    seen from a robot at (0, offset) heading ``heading_error`` off the corridor's axis; in the
    robot's frame (pose (0, 0, 0))."""
    rot = complex(math.cos(heading_error), -math.sin(heading_error))
    return [
        (complex(0.05 * k, side * half_width) - 1j * offset) * rot
        for k in range(-6, 20)
        for side in (1.0, -1.0)
    ]


def _fit(points: list[complex]) -> tuple[float, float] | None:
    return l1_avoidance.corridor_fit(
        points, 0j, 1 + 0j, radius_m=0.2, window_m=0.8, lateral_m=0.8, max_rms_m=0.04
    )


@pytest.mark.parametrize(("heading_error", "offset"), [(0.0, 0.0), (0.1, 0.05), (-0.2, -0.08)])
def test_the_corridor_fit_finds_the_mid_line(heading_error: float, offset: float) -> None:
    fit = _fit(_walls(heading_error, offset))
    assert fit is not None
    slope, mid = fit
    # The axis lies heading_error to the right of a robot turned left by it: slope −tan.
    assert slope == pytest.approx(-math.tan(heading_error), abs=1e-9)
    # The mid-line passes y = 0 of the corridor, i.e. −offset from the robot, across.
    assert mid == pytest.approx(-offset / math.cos(heading_error), abs=1e-9)


def test_the_corridor_fit_refuses_what_is_not_two_straight_walls() -> None:
    walls = _walls(0.0, 0.0)
    left_only = [p for p in walls if p.imag > 0.0]
    assert _fit(left_only) is None
    two_a_side = [p for p in walls if 0.0 <= p.real < 0.1]  # in the window, 2 per side
    assert len(two_a_side) == 4 and _fit(two_a_side) is None
    assert _fit([*two_a_side, 0.1 + 0.35j, 0.1 - 0.35j]) is not None  # 3 a side: a fit
    corner = walls + [complex(0.5, 0.35 + 0.05 * k) for k in range(1, 9)]  # a wall turning away
    assert _fit(corner) is None
    assert (
        l1_avoidance.corridor_fit(
            walls, 0j, 1 + 0j, radius_m=0.2, window_m=0.8, lateral_m=0.8, max_rms_m=-1.0
        )
        is None
    )


def _corridor_tick(heading_error: float, offset: float) -> l1_avoidance.AvoidanceOutput:
    return _l1_tick(_walls(heading_error, offset), goal_bearing=0.8)


def test_in_a_corridor_the_robot_steers_to_the_mid_line_not_away_from_the_walls() -> None:
    centred = _corridor_tick(0.0, 0.0)
    assert centred.corridor and not centred.engaged and centred.dphi_centre == pytest.approx(0.0)
    # Turned left, or left of the middle: turn right (and symmetrically).
    assert _corridor_tick(0.1, 0.0).dphi_centre < -0.05
    assert _corridor_tick(0.0, 0.05).dphi_centre < -0.05
    assert _corridor_tick(-0.1, -0.05).dphi_centre > 0.1
    # Outside a corridor there is no centring.
    out = _l1_tick([p for p in _walls(0.0, 0.0) if p.imag < 0.0], goal_bearing=0.8)
    assert not out.corridor and out.dphi_centre == 0.0


def test_a_corridor_gate_grows_continuously_as_an_obstacle_ahead_comes_nearer() -> None:
    # An obstacle in the corridor, on the axis: its weight rises from 0 at corridor_ahead_m.
    threats = []
    for d in (0.29, 0.2, 0.1):
        out = _l1_tick([*_walls(0.0, 0.0), complex(0.2 + d, 0.0)])
        assert out.corridor and out.engaged
        threats.append(out.threat)
    assert threats == pytest.approx([(0.3 - d) / 0.3 for d in (0.29, 0.2, 0.1)])


def test_eq16_restarts_when_l1_engages_again_after_a_free_tick() -> None:
    # An obstacle ahead-left (θ < 0), the side latched to keep it on the left (s = −1); the
    # tick before was free, so its rest state holds f = (0, 0) and e = 0 (AvoidanceState).
    theta_obs = 0.5
    f_x, f_y = -math.cos(theta_obs), -math.sin(theta_obs)  # −F points at the obstacle
    limits = (1.0, 0.0, 0.6, 0.35, DT, 4.0, 4.0, 2.0)  # goal bearing, floor, β, switch, gains
    free = l1_avoidance.steer(f_x, f_y, 0.0, -1, 0.0, 0.0, 0.0, 0.0, *limits)
    assert free[2] == -1  # the latched side is kept (a new one would be +1, toward the goal)
    assert free[3:5] == pytest.approx(l1_avoidance.force_errors(free[1], -math.pi / 2))
    # The first step from rest turns away from the obstacle (right). Read as last tick's
    # force, the zeroed memory turned the robot toward it (Δφ ≈ +0.34 here).
    assert free[-1] < 0.0
    assert l1_avoidance.steer(f_x, f_y, 0.0, -1, 0.0, 0.0, 1e-300, 0.0, *limits)[-1] > 0.0


def test_the_passing_side_is_the_one_toward_the_goal() -> None:
    # Obstacle ahead, goal up-left: pass with the obstacle on the right (s = +1, turn left).
    assert _oa(0.0, goal_bearing=0.6).side == 1
    assert _oa(0.0, goal_bearing=-0.6).side == -1


def test_obstacle_weight_shape() -> None:
    assert arbitration.obstacle_weight(0.0) == 1.0
    assert arbitration.obstacle_weight(math.pi / 2) == 0.0
    assert arbitration.obstacle_weight(math.pi) == 0.0
    assert arbitration.obstacle_weight(0.3, threat=0.4) == pytest.approx(0.4)
    assert arbitration.obstacle_weight(math.pi, floor=0.7) == pytest.approx(0.7)


def test_eq26_fuses_by_squared_weights() -> None:
    assert arbitration.arbitrate(0.5, 0.25, 1.0, -1.0) == pytest.approx(0.5 + 0.0625 - 0.5625)


def test_eq19_attractive_force_is_b_d_squared_toward_the_goal() -> None:
    f = l2_goal.attractive_force(0.0, 0.0, (3.0, 4.0), k_att=2.0)
    assert f == pytest.approx((2.0 * 5.0 * 3.0, 2.0 * 5.0 * 4.0))
    assert math.hypot(*f) == pytest.approx(2.0 * 25.0)


@pytest.mark.parametrize("start_heading", [-3.0, -1.0, 0.5, 2.0, 3.1])
def test_dtg_aligns_the_heading_with_the_goal(start_heading: float) -> None:
    state, phi = l2_goal.GoalState(), start_heading
    for _ in range(40):
        state, dphi, _ = l2_goal.goal_step(
            state, pose=(0.0, 0.0, phi), goal=(5.0, 5.0), dt_s=DT, params=l2_goal.GoalParams()
        )
        phi = l1_avoidance.wrap_angle(phi + dphi)
    assert phi == pytest.approx(math.pi / 4, abs=1e-3)


def test_phi_ref_smoothing_goes_the_short_way() -> None:
    assert arbitration.smooth_heading(3.0, -3.0, 0.5) == pytest.approx(
        l1_avoidance.wrap_angle(3.0 + 0.5 * (2 * math.pi - 6.0))
    )
    assert arbitration.smooth_heading(None, 7.0, 0.5) == pytest.approx(7.0 - 2 * math.pi)


def test_speed_reference_slows_near_obstacles_and_stops_inside_the_stop_distance() -> None:
    kw = {
        "cruise_mps": 0.4,
        "goal_distance_m": None,
        "goal_gain_per_s": 1.0,
        "slow_m": 0.6,
        "stop_m": 0.04,
        "min_fraction": 0.25,
    }
    assert arbitration.speed_reference(heading_error_rad=0.0, d_ahead_m=math.inf, **kw) == 0.4
    assert arbitration.speed_reference(heading_error_rad=0.0, d_ahead_m=0.03, **kw) == 0.0
    assert 0.1 <= arbitration.speed_reference(heading_error_rad=0.0, d_ahead_m=0.3, **kw) < 0.4
    assert arbitration.speed_reference(heading_error_rad=2.0, d_ahead_m=math.inf, **kw) == 0.0


def _ring(points: dict[int, tuple[float, float]]) -> list[complex | None]:
    return [complex(*points[i]) if i in points else None for i in range(16)]


def test_clusters_join_adjacent_echoes_and_across_the_ring_seam() -> None:
    ring = [
        None if p is None else (p.real, p.imag)
        for p in _ring(
            {15: (1.0, -0.1), 0: (1.0, 0.0), 1: (1.0, 0.1), 5: (0.0, 1.0), 8: (-1.0, 0.0)}
        )
    ]
    runs = prediction.clusters(ring, join_m=0.3)
    assert runs == [[(1.0, -0.1), (1.0, 0.0), (1.0, 0.1)], [(0.0, 1.0)], [(-1.0, 0.0)]]
    # Too far apart to join: the seam stays open.
    ring[15] = (1.0, -0.5)
    assert len(prediction.clusters(ring, join_m=0.3)) == 4


def test_prediction_extrapolates_a_mover_and_not_static_scenery() -> None:
    params = prediction.PredictionParams()
    tracks, static_tracks = None, None
    for k in range(30):
        x = 1.0 + 0.05 * k  # 1 m/s along +x at dt = 0.05 s
        tracks, ahead = prediction.predict(
            tracks, _ring({0: (x, 0.0), 1: (x, 0.1)}), dt_s=DT, params=params
        )
        static_tracks, still = prediction.predict(
            static_tracks, _ring({0: (1.0, 0.0), 1: (1.0, 0.1)}), dt_s=DT, params=params
        )
    assert tracks is not None and static_tracks is not None
    assert still == [] and static_tracks.velocities == ((0.0, 0.0),)
    ((vx, vy),) = tracks.velocities
    assert vx == pytest.approx(1.0, abs=1e-3) and vy == pytest.approx(0.0, abs=1e-9)
    want = [complex(px + vx * h, py) for h in params.horizons_s for px, py in ((x, 0.0), (x, 0.1))]
    assert ahead == pytest.approx(want)
