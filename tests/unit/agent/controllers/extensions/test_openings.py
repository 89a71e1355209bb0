"""The openings completion (controllers/extensions/openings.py): free cones certify a gap in a wall,
footprints merge into one opening, and the manoeuvre's phases."""

from __future__ import annotations

import math
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from zenfleet_agent.controllers.extensions.openings import (
    TRIED_KEPT,
    Footprint,
    OpeningParams,
    OpeningState,
    footprints,
    merge,
    opening_step,
    opening_target,
    ring_geometry,
)
from zenfleet_agent.controllers.paper.l1_avoidance import ring_points

PARAMS = OpeningParams()
ANGLES = [2.0 * math.pi * i / 16 for i in range(16)]  # sensor 0 ahead, counter-clockwise
FOV = math.radians(20.0)
RANGE = 2.0
RADIUS = 0.2
GEOMETRY = ring_geometry(ANGLES, fov_rad=FOV, params=PARAMS)


def ring(**readings: float) -> list[float]:
    """Sixteen readings, nothing seen except ``s<i>=r``."""
    ranges = [RANGE] * 16
    for key, value in readings.items():
        ranges[int(key[1:])] = value
    return ranges


def found(
    ranges: list[float], pose: tuple[float, float, float] = (0.0, 0.0, 0.0), **others: Any
) -> list[Footprint]:
    ring = ring_points(ranges, ANGLES, pose=pose, radius_m=RADIUS, range_m=RANGE)
    return footprints(
        ranges,
        ring=ring,
        geometry=GEOMETRY,
        pose=pose,
        radius_m=RADIUS,
        range_m=RANGE,
        params=PARAMS,
        **others,
    )


def test_a_free_cone_between_two_echoes_certifies_its_footprint_on_their_line() -> None:
    # Sensor 0 (ahead) sees nothing, its neighbours at ±22.5° see a wall 0.9 m out.
    (fp,) = found(ring(s1=0.9, s15=0.9))
    assert abs(fp.n - 1.0) < 1e-9  # the line is square ahead, its normal points away
    depth = (RADIUS + 0.9) * math.cos(ANGLES[1])  # where the flank echoes lie, ahead
    half = (depth - RADIUS) * math.tan(0.5 * FOV * PARAMS.cone_fraction)
    for end in (fp.start, fp.end):
        assert math.isclose(end.real, depth, abs_tol=1e-9)
    assert math.isclose(abs(fp.end.imag - fp.start.imag), 2.0 * half, rel_tol=1e-9)
    assert math.isclose(fp.start.imag + fp.end.imag, 0.0, abs_tol=1e-9)


def test_the_flanks_may_lie_further_round_the_ring() -> None:
    # Three free cones ahead (sensors 15, 0, 1), the wall seen by sensors 2 and 14: each free
    # cone has a footprint on the same line.
    fps = found(ring(s2=0.5, s14=0.5))
    assert len(fps) == 3
    assert all(abs(fp.n - 1.0) < 1e-9 for fp in fps)


def test_no_footprint_without_an_echo_on_both_sides_or_with_a_short_reading() -> None:
    assert found(ring(s1=0.9)) == []  # one side only
    assert found(ring()) == []  # nothing at all
    # The middle cone sees something just beyond the flanks: not free through the line.
    assert found(ring(s0=1.0, s1=0.9, s15=0.9)) == []
    # Seen far enough beyond the line, it is free up to the line.
    assert len(found(ring(s0=1.5, s1=0.9, s15=0.9))) == 1
    # Flanks beyond flank_max_m are no wall to look through.
    assert found(ring(s1=1.5, s15=1.5)) == []


def test_flanks_are_looked_for_round_the_ring_within_the_limit_nearest_first() -> None:
    orders = GEOMETRY.orders  # 22.5° apart, within 70°: three a side
    assert PARAMS.flank_max_rad == math.radians(70.0)
    assert orders[0] == ((15, 14, 13), (1, 2, 3))
    assert orders[15] == ((14, 13, 12), (0, 1, 2))
    # An uneven ring: the list stops at the first sensor beyond the limit.
    uneven = [0.0, math.radians(30.0), math.radians(120.0), math.radians(200.0)]
    assert ring_geometry(uneven, fov_rad=FOV, params=PARAMS).orders == (
        ((), (1,)),
        ((0,), ()),
        ((), ()),
        ((), ()),
    )


def test_a_cone_flanked_by_another_agent_certifies_no_opening() -> None:
    ranges = ring(s1=0.9, s15=0.9)
    flank = (RADIUS + 0.9) * complex(math.cos(ANGLES[1]), math.sin(ANGLES[1]))
    others = [(flank + 0.1 + 0j, 0.2 + PARAMS.agent_margin_m)]  # a robot behind that echo
    assert found(ranges, others=others) == []
    far = [(flank + 2.0 + 0j, 0.35)]  # an agent elsewhere changes nothing
    assert len(found(ranges, others=far)) == 1


def test_a_step_merges_the_ticks_footprints_and_widens_the_other_agents_discs() -> None:
    ranges = ring(s1=0.9, s15=0.9)
    pose = (0.0, 0.0, 0.0)
    echoes = ring_points(ranges, ANGLES, pose=pose, radius_m=RADIUS, range_m=RANGE)

    def step(others: list[tuple[complex, float]]) -> OpeningState:
        state, via, _ = opening_step(
            OpeningState(),
            ranges_m=ranges,
            ring=echoes,
            geometry=GEOMETRY,
            pose=pose,
            goal=GOAL,
            t_s=0.0,
            obstructed=True,
            others=others,
            radius_m=RADIUS,
            range_m=RANGE,
            params=PARAMS,
        )
        assert via is None  # one cone's footprint: narrower than the body
        return state

    assert step([]).seen
    flank = echoes[1]
    assert flank is not None
    # A robot of radius 0.05 m whose rim is 0.1 m from the echo: within the widening.
    assert not step([(flank + 0.15 + 0j, 0.05)]).seen


def test_footprints_follow_the_pose() -> None:
    (fp,) = found(ring(s1=0.9, s15=0.9), pose=(1.0, 2.0, 0.5 * math.pi))
    assert abs(fp.n - 1j) < 1e-9  # facing +y: the wall is ahead in +y
    assert all(p.imag > 2.0 + RADIUS and abs(p.real - 1.0) < 0.2 for p in (fp.start, fp.end))


readings = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=0.0, max_value=2.5),
)


@given(
    st.lists(readings, min_size=16, max_size=16),
    st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-10, 10)),
)
def test_any_readings_give_finite_footprints_with_a_unit_normal_away_from_the_robot(
    ranges: list[float], pose: tuple[float, float, float]
) -> None:
    centre = complex(pose[0], pose[1])
    for fp in found(ranges, pose):
        for value in (fp.origin, fp.u, fp.n, fp.start, fp.end):
            assert math.isfinite(value.real) and math.isfinite(value.imag)
        assert math.isclose(abs(fp.n), 1.0, rel_tol=1e-9)
        middle = 0.5 * (fp.start + fp.end)
        assert (middle - centre).real * fp.n.real + (middle - centre).imag * fp.n.imag > 0.0


def footprint(lo: float, hi: float, *, x: float = 1.0, flank_m: float = 0.8) -> Footprint:
    """A footprint on the line x = ``x`` (normal +x) from y = lo to y = hi."""
    return Footprint(complex(x, 0.0), 1j, 1 + 0j, complex(x, lo), complex(x, hi), flank_m)


def test_touching_footprints_on_one_line_merge_and_others_only_replace_a_narrower_one() -> None:
    first = merge(OpeningState(), footprint(0.0, 0.2), PARAMS)
    assert first.seen and (first.lo, first.hi) == (0.0, 0.2)
    joined = merge(first, footprint(0.22, 0.4), PARAMS)  # 2 cm apart: joins
    assert (joined.lo, joined.hi) == (0.0, 0.4)
    # Apart on the same line, or on another line: a narrower one is ignored, a wider one
    # replaces it.
    assert merge(joined, footprint(1.0, 1.3), PARAMS) == joined
    assert merge(joined, footprint(0.0, 0.3, x=2.0), PARAMS) == joined
    wider = merge(joined, footprint(0.0, 0.5, x=2.0), PARAMS)
    assert (wider.origin, wider.lo, wider.hi) == (2.0 + 0j, 0.0, 0.5)
    # ... but never while the robot is driving through the one it has.
    driving = joined._replace(phase=2)
    assert merge(driving, footprint(0.0, 0.5, x=2.0), PARAMS) == driving


def test_a_footprint_seen_from_nearer_takes_over_the_line() -> None:
    far = merge(OpeningState(), footprint(0.0, 0.3, x=1.0, flank_m=1.1), PARAMS)
    near = merge(far, footprint(0.2, 0.5, x=1.05, flank_m=0.3), PARAMS)
    assert near.origin == 1.05 + 0j and near.flank_m == 0.3
    assert math.isclose(near.lo, 0.0, abs_tol=1e-12) and math.isclose(near.hi, 0.5)


#: An opening at x = 1 from y = -0.3 to 0.3, the goal beyond it.
WIDE = OpeningState(origin=1 + 0j, u=1j, n=1 + 0j, lo=-0.3, hi=0.3, flank_m=0.5, seen=True)
GOAL = (3.0, 0.0)


def target(
    state: OpeningState,
    pose: tuple[float, float, float],
    *,
    t_s: float = 0.0,
    obstructed: bool = True,
    goal: tuple[float, float] = GOAL,
) -> tuple[OpeningState, tuple[float, float] | None, bool]:
    return opening_target(
        state, pose=pose, goal=goal, t_s=t_s, obstructed=obstructed, radius_m=RADIUS, params=PARAMS
    )


def test_an_obstructed_robot_before_a_wide_opening_approaches_it_square_on() -> None:
    state, via, turn = target(WIDE, (0.0, 1.0, -0.5 * math.pi))
    assert state.phase == 1 and not turn
    assert via is not None
    assert math.isclose(via[0], 1.0 - PARAMS.approach_m) and math.isclose(via[1], 0.0)


def test_no_manoeuvre_unless_it_is_needed_and_possible() -> None:
    pose = (0.0, 1.0, 0.0)
    assert target(WIDE, pose, obstructed=False)[1] is None  # nothing in the way
    assert target(WIDE, pose, goal=(0.0, -2.0))[1] is None  # the goal is on this side
    narrow = WIDE._replace(lo=-0.2, hi=0.2)  # narrower than the body and its margins
    assert target(narrow, pose)[1] is None
    assert target(WIDE, (1.5, 0.0, 0.0))[1] is None  # already beyond
    assert target(OpeningState(), pose)[1] is None  # nothing seen
    tried = WIDE._replace(tried=(1.0 + 0.1j,))
    assert target(tried, pose)[1] is None  # this one was tried and abandoned


def test_at_the_approach_point_the_robot_turns_then_goes_through_and_forgets_it() -> None:
    approaching = WIDE._replace(phase=1)
    # At the approach point facing along the wall: through, but turn first.
    state, via, turn = target(approaching, (1.0 - PARAMS.approach_m, 0.0, 0.5 * math.pi))
    assert state.phase == 2 and turn
    assert via is not None and math.isclose(via[0], 1.0 + PARAMS.through_m)
    # Facing the opening: drive on.
    assert target(state, (0.6, 0.0, 0.1))[2] is False
    # Squarely in front of it from anywhere in its lane: straight through.
    assert target(approaching, (0.3, 0.05, 0.0))[0].phase == 2
    # The body past the line: done, the opening forgotten.
    done, via, _ = target(state, (1.0 + RADIUS + 0.05, 0.0, 0.0))
    assert via is None and not done.seen


def test_drifting_out_of_the_lane_approaches_again() -> None:
    through = WIDE._replace(phase=2)
    state, via, _ = target(through, (0.5, 0.5, 0.5 * math.pi))
    assert state.phase == 1 and via is not None and math.isclose(via[1], 0.0)


def test_a_manoeuvre_past_its_time_is_abandoned_and_not_tried_again() -> None:
    started = target(WIDE, (0.0, 1.0, 0.0), t_s=5.0)[0]
    state, via, _ = target(started, (0.0, 1.0, 0.0), t_s=5.0 + PARAMS.timeout_s + 0.1)
    assert via is None and not state.seen and state.tried == (1 + 0j,)
    again = merge(state, footprint(-0.3, 0.3), PARAMS)
    assert target(again, (0.0, 1.0, 0.0), t_s=40.0)[1] is None


def test_only_the_last_abandoned_openings_are_remembered() -> None:
    far = tuple(complex(10.0 + k, 0.0) for k in range(TRIED_KEPT))  # none near this one
    started, via, _ = target(WIDE._replace(tried=far), (0.0, 1.0, 0.0))
    assert via is not None
    abandoned = target(started, (0.0, 1.0, 0.0), t_s=PARAMS.timeout_s + 1.0)[0]
    assert abandoned.tried == (*far[1:], 1 + 0j)  # the oldest forgotten
