"""Giving way to non-yielding movers: the course L2 aims along when the straight one meets one."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_agent.comms.neighbours import Neighbour
from zenfleet_agent.controllers.extensions.give_way import (
    GiveWay,
    GiveWayParams,
    _closest,
    give_way,
    give_way_movers,
    give_way_plan,
    off_movers,
)

PARAMS = GiveWayParams()
PLAN = give_way_plan(PARAMS)
RADIUS_M = 0.2
CRUISE_MPS = 0.4


def mover(x: float, y: float, vx: float, vy: float, *, yields: bool = False) -> Neighbour:
    return Neighbour("m1", x, y, vx, vy, 0.2, yields)


def way_for(
    movers: list[Neighbour],
    *,
    goal: tuple[float, float] = (5.0, 0.0),
    side: int = 0,
    kept: tuple[float, float] | None = None,
    params: GiveWayParams = PARAMS,
) -> GiveWay:
    """The course for a robot at the origin cruising toward ``goal``."""
    return give_way(
        movers,
        x_m=0.0,
        y_m=0.0,
        goal=goal,
        speed_mps=CRUISE_MPS,
        radius_m=RADIUS_M,
        side=side,
        plan=give_way_plan(params),
        params=params,
        kept=kept,
    )


def course_gap_m(
    start: tuple[float, float], aim: tuple[float, float], speed_mps: float, m: Neighbour
) -> tuple[float, float]:
    """Independent check, sampled every 1 ms over the horizon: (the least rim-to-rim gap to
    ``m`` of a robot holding ``speed_mps`` from ``start`` toward ``aim``, the robot's position
    along the mover's direction of travel, relative to the mover, at that moment)."""
    heading = math.atan2(aim[1] - start[1], aim[0] - start[0])
    ux, uy = math.cos(heading), math.sin(heading)
    speed = math.hypot(m.vx_mps, m.vy_mps)
    least, along = math.inf, 0.0
    for k in range(round(PARAMS.horizon_s * 1000) + 1):
        t = k * 1e-3
        rx = start[0] + speed_mps * ux * t - (m.x_m + m.vx_mps * t)
        ry = start[1] + speed_mps * uy * t - (m.y_m + m.vy_mps * t)
        gap = math.hypot(rx, ry) - RADIUS_M - m.radius_m
        if gap < least:
            least, along = gap, (rx * m.vx_mps + ry * m.vy_mps) / speed
    return least, along


#: Up to four movers, (x or along, y or across, vx or v along, speed across) each.
MOVERS = st.lists(
    st.tuples(st.floats(0.8, 3.0), st.floats(-3.0, 3.0), st.floats(-0.4, 0.4), st.floats(0.1, 0.4)),
    min_size=1,
    max_size=4,
)


def toward_the_line(movers: list[tuple[float, float, float, float]]) -> list[Neighbour]:
    """Non-yielding movers at (x, y), each coming toward the robot's line (the x axis) at
    its speed across, so that most draws are in conflict with the straight course."""
    return [
        Neighbour(f"m{k}", x, y, vx, math.copysign(vy, -y), 0.2, False)
        for k, (x, y, vx, vy) in enumerate(movers)
    ]


def test_a_free_straight_course_is_kept() -> None:
    # Crossing well behind the robot (it is 3 m to the right and moving away).
    away = mover(2.0, -3.0, 0.0, -0.3)
    way = way_for([away])
    assert (way.side, way.aim, way.speed_mps, way.clear) == (0, None, CRUISE_MPS, True)
    nothing = way_for([])
    assert nothing.aim is None and nothing.clear


def test_a_mover_crossing_from_the_right_is_passed_behind() -> None:
    # movers seed 0 at t = 0.5 s: the robot heading east meets a mover coming north from its
    # right front, at the same moment, 2 m ahead; it used to turn left and run beside it.
    m = mover(1.6, -1.3, 0.0, 0.3)
    start = (0.0, 0.0)
    straight_gap, _ = course_gap_m(start, (5.0, 0.0), CRUISE_MPS, m)
    assert straight_gap < PARAMS.conflict_m  # a conflict as built
    way = way_for([m])
    assert way.clear and way.aim is not None
    assert way.side == -1  # right: toward where the mover comes from
    gap, along = course_gap_m(start, way.aim, way.speed_mps, m)
    assert gap >= PARAMS.conflict_m - 1e-3
    assert along < 0.0  # behind it at the closest approach
    assert math.hypot(*way.aim) <= PARAMS.aim_m + 1e-9


def test_the_latched_side_is_kept_while_it_has_a_free_course() -> None:
    m = mover(1.6, -1.3, 0.0, 0.3)
    ahead = way_for([m], side=+1)
    assert ahead.side == +1 and ahead.aim is not None and ahead.aim[1] > 0.0
    gap, _ = course_gap_m((0.0, 0.0), ahead.aim, ahead.speed_mps, m)
    assert gap >= PARAMS.conflict_m - 1e-3


def test_a_head_on_mover_is_turned_from_and_a_close_crossing_waited_for() -> None:
    head_on = mover(2.0, 0.0, -0.4, 0.0)
    dodge = way_for([head_on])
    assert dodge.clear and dodge.aim is not None and dodge.side != 0
    gap, _ = course_gap_m((0.0, 0.0), dodge.aim, dodge.speed_mps, head_on)
    assert gap >= PARAMS.conflict_m - 1e-3
    # A fast mover about to cross just ahead: slowing down (or waiting) lets it pass.
    crossing = mover(0.75, -0.8, 0.0, 0.5)
    wait = way_for([crossing])
    assert wait.clear and wait.aim is not None
    gap, along = course_gap_m((0.0, 0.0), wait.aim, wait.speed_mps, crossing)
    assert gap >= PARAMS.conflict_m - 1e-3
    assert along < 0.0


def test_only_non_yielding_movers_near_enough_and_fast_enough_are_given_way_to() -> None:
    near = mover(1.0, 0.0, 0.0, 0.3)
    kept = give_way_movers(
        [
            near,
            mover(1.0, 0.0, 0.0, 0.3, yields=True),
            mover(9.0, 0.0, 0.0, 0.3),
            mover(1.0, 0.0, 0.0, 0.01),
            mover(1.0, 0.0, 0.0, 1e300),  # a pose that jumped, or a lie: not believed
        ],
        x_m=0.0,
        y_m=0.0,
        params=PARAMS,
    )
    assert kept == [near]


def test_only_the_echoes_on_a_movers_disc_and_not_near_the_robot_are_removed() -> None:
    m = mover(1.0, 0.0, 0.0, 0.3)
    on_disc = [complex(0.8, 0.0), complex(1.0, 0.34), complex(1.2, 0.0)]
    off_disc = [complex(1.0, 0.36), complex(-1.0, 0.0)]
    ring = [*on_disc, None, *off_disc]

    def removed(movers: list[Neighbour], keep_within_m: float) -> list[complex | None]:
        return off_movers(ring, movers, centre=0j, keep_within_m=keep_within_m, margin_m=0.15)

    assert removed([m], 0.35) == [None, None, None, None, *off_disc]
    assert removed([], 0.35) == ring
    # Within keep_within_m of the robot's centre an echo stays, whatever Layer 6 says.
    assert removed([m], 0.81) == [complex(0.8, 0.0), None, None, None, *off_disc]


def test_the_course_held_is_kept_while_clear_and_nearly_as_cheap() -> None:
    m = mover(1.6, -1.3, 0.0, 0.3)
    best = way_for([m])
    assert best.course is not None
    heading, fraction = best.course
    # Half a step more to the right, clear and within the margin: kept (a weave avoided) ...
    nearby = (heading - 0.5 * PARAMS.step_rad, fraction)
    kept = way_for([m], side=best.side, kept=nearby)
    assert kept.course == nearby and kept.side == best.side
    gap, _ = course_gap_m((0.0, 0.0), kept.aim or (0.0, 0.0), kept.speed_mps, m)
    assert gap >= PARAMS.conflict_m - 1e-3
    # ... unless keeping is off, or it costs more than the margin over the best ...
    off = GiveWayParams(keep_margin_rad=None)
    assert way_for([m], side=best.side, kept=nearby, params=off).course == best.course
    wide = (heading - 4 * PARAMS.step_rad, fraction)
    assert way_for([m], side=best.side, kept=wide).course == best.course
    # ... or it meets the mover (the straight course does), or it turns 60° left, across the
    # goal from the latched right side and far dearer.
    assert way_for([m], side=best.side, kept=(0.0, 1.0)).course == best.course
    other = (math.radians(60.0), 1.0)
    assert way_for([m], side=best.side, kept=other).course == best.course
    # A straight course that is clear again ends it.
    assert way_for([mover(2.0, -3.0, 0.0, -0.3)], side=-1, kept=nearby).course is None


@settings(max_examples=300, deadline=None)
@given(
    movers=MOVERS,
    side=st.sampled_from([-1, 0, 1]),
    offset=st.floats(-0.4, 0.4),
    fraction=st.sampled_from(PARAMS.speed_fractions),
)
def test_a_kept_course_is_clear_and_costs_at_most_the_margin_more(
    movers: list[tuple[float, float, float, float]], side: int, offset: float, fraction: float
) -> None:
    # Each mover comes toward the robot's line (most draws are in conflict), and the course
    # held last tick lies near the one the search chooses now.
    neighbours = toward_the_line(movers)
    best = way_for(neighbours, side=side)
    if best.course is None:
        assert way_for(neighbours, side=side, kept=(offset, fraction)) == best
        return
    held = (best.course[0] + offset, fraction)
    way = way_for(neighbours, side=side, kept=held)
    if fraction == 0.0:
        held = (0.0, 0.0)  # waiting faces the goal (along x), as the plan's candidate does
    if way.course != held:
        assert way == best  # not kept: the search's own choice
        return
    assert way.clear and way.aim is not None
    assert way.speed_mps == fraction * CRUISE_MPS
    for n in neighbours:
        gap, _ = course_gap_m((0.0, 0.0), way.aim, way.speed_mps, n)
        assert gap >= PARAMS.conflict_m - 2e-3
    relative = [(n.x_m, n.y_m, n.vx_mps, n.vy_mps, RADIUS_M + n.radius_m) for n in neighbours]

    def cost(course: tuple[float, float]) -> float:
        heading, share = course
        speed = share * CRUISE_MPS
        behind = _closest(
            speed * math.cos(heading), speed * math.sin(heading), relative, PARAMS.horizon_s
        )[1]
        turn = abs(math.remainder(heading, math.tau))  # the goal lies along +x
        slower = PARAMS.slow_cost_rad * (1.0 - share)
        return turn + slower - (PARAMS.behind_bonus_rad if behind else 0.0)

    assert PARAMS.keep_margin_rad is not None
    assert cost(held) <= cost(best.course) + PARAMS.keep_margin_rad + 1e-9
    # On the latched side, unless the search found nothing clear there either.
    assert way.side * side >= 0 or best.side * side < 0


@settings(max_examples=200, deadline=None)
@given(
    movers=MOVERS,
    bearing=st.floats(-math.pi, math.pi),
    distance=st.floats(0.5, 8.0),
    side=st.sampled_from([-1, 0, 1]),
)
def test_a_clear_course_keeps_its_gap_to_every_mover(
    movers: list[tuple[float, float, float, float]], bearing: float, distance: float, side: int
) -> None:
    # Movers ahead of the robot (in the goal's frame) coming toward its line, so that most
    # draws are in conflict and a course is chosen (a random layout rarely is: 8 of 200).
    c, s = math.cos(bearing), math.sin(bearing)
    neighbours = []
    for k, (along, across, v_along, speed_across) in enumerate(movers):
        v_across = math.copysign(speed_across, -across)
        neighbours.append(
            Neighbour(
                f"m{k}",
                along * c - across * s,
                along * s + across * c,
                v_along * c - v_across * s,
                v_along * s + v_across * c,
                0.2,
                False,
            )
        )
    way = way_for(neighbours, goal=(distance * c, distance * s), side=side)
    assert way.side in (-1, 0, 1)
    assert 0.0 <= way.speed_mps <= CRUISE_MPS
    if way.aim is None:
        return
    assert math.isfinite(way.aim[0]) and math.isfinite(way.aim[1])
    assert math.hypot(*way.aim) <= min(PARAMS.aim_m, distance) + 1e-9
    assert way.clear
    for n in neighbours:
        gap, _ = course_gap_m((0.0, 0.0), way.aim, way.speed_mps, n)
        assert gap >= PARAMS.conflict_m - 2e-3


def exhaustive(
    movers: list[Neighbour], *, goal: tuple[float, float], side: int
) -> tuple[int, float, float] | None:
    """Reference of the choice, every candidate tried (the same closed-form gap as the layer:
    what is checked here is the pruned, ordered search): (side, heading, speed) of the clear
    candidate of least cost, ties to the first in the plan's order (each speed in turn, its
    turns from the least, left first), the latched side's candidates before the other's."""
    bearing = math.atan2(goal[1], goal[0])
    relative = [(m.x_m, m.y_m, m.vx_mps, m.vy_mps, RADIUS_M + m.radius_m) for m in movers]
    best: tuple[float, int, float, float] | None = None
    steps = int(PARAMS.max_turn_rad / PARAMS.step_rad + 1e-9)
    for fraction in PARAMS.speed_fractions:
        turns = (0,) if fraction == 0.0 else range(0 if fraction < 1.0 else 1, steps + 1)
        for k in turns:
            for s in (1, -1) if k else (0,):
                heading = bearing + s * k * PARAMS.step_rad
                speed = fraction * CRUISE_MPS
                vx, vy = speed * math.cos(heading), speed * math.sin(heading)
                gap, behind = _closest(vx, vy, relative, PARAMS.horizon_s)
                if gap < PARAMS.conflict_m:
                    continue
                cost = k * PARAMS.step_rad + PARAMS.slow_cost_rad * (1.0 - fraction)
                cost -= PARAMS.behind_bonus_rad if behind else 0.0
                cost += 1000.0 if s * side < 0 else 0.0
                if best is None or cost < best[0]:
                    best = (cost, s, heading, speed)
    return None if best is None else best[1:]


@settings(max_examples=300, deadline=None)
@given(
    movers=MOVERS,
    side=st.sampled_from([-1, 0, 1]),
)
def test_the_pruned_search_chooses_what_trying_every_candidate_does(
    movers: list[tuple[float, float, float, float]], side: int
) -> None:
    # Each mover comes toward the robot's line, so most draws are in conflict.
    neighbours = toward_the_line(movers)
    goal = (5.0, 0.0)
    way = way_for(neighbours, goal=goal, side=side)
    relative = [(n.x_m, n.y_m, n.vx_mps, n.vy_mps, RADIUS_M + n.radius_m) for n in neighbours]
    if _closest(CRUISE_MPS, 0.0, relative, PARAMS.horizon_s)[0] >= PARAMS.conflict_m:
        assert way == (0, None, CRUISE_MPS, True, None)
        return
    expected = exhaustive(neighbours, goal=goal, side=side)
    if expected is None:
        assert way == (side, None, CRUISE_MPS, False, None)
        return
    chosen_side, heading, speed = expected
    reach = min(PARAMS.aim_m, 5.0)
    assert way == (
        chosen_side,
        (reach * math.cos(heading), reach * math.sin(heading)),
        speed,
        True,
        (heading, speed / CRUISE_MPS),
    )
