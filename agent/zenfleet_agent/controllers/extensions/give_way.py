"""Give way to non-yielding movers: L2's aim turned to a conflict-free course (beyond the paper).

The paper's L1 turns away from where a mover's echoes are (and, with the Layer-6 foresight,
from where they will be). A mover that crosses the robot's way does not stop being in the way
when the robot turns *along* its path: measured in ``movers`` seed 0, the robot turned left
ahead of a mover crossing from its right, then ran beside it for 16 s, pushed on by each new
prediction, until the arena wall stopped the mover (40 s to the goal where apf took 26 s).

A non-yielding mover (one whose broadcast ``enables.oa`` is off,
:mod:`zenfleet_agent.comms.neighbours`) keeps its velocity, so the courses the robot can hold
without meeting it are known in advance. Each tick, with such movers within ``range_m``:

1. the straight course to the goal at ``speed_mps`` is checked against each mover's
   constant-velocity path over ``horizon_s`` (closed-form closest approach of two discs); if it
   keeps ``conflict_m`` (rim to rim) from all of them, nothing happens;
2. otherwise the candidate courses of :func:`give_way_plan` are checked the same way: headings
   ``step_rad`` apart up to ``max_turn_rad`` either side of the goal's, at each of
   ``speed_fractions`` of the cruise speed (0: wait). The clear one of least cost wins: its
   turn, plus ``slow_cost_rad`` × the speed fraction given up, less ``behind_bonus_rad`` if it
   passes *behind* the mover it comes nearest (crosses its path after it) — a robot that
   passes ahead must outrun the mover, one that passes behind only has to wait for it;
3. the side chosen (left or right of the goal) is latched while the straight course stays in
   conflict, so the course does not jump between passing ahead and behind;
4. the course held last tick (its world heading and speed) is kept while it stays clear and
   costs at most ``keep_margin_rad`` more than the best candidate: as the movers move the
   best candidate moves by a step now and then, and the robot weaved after it.

The aim is a point ``aim_m`` along that heading (nearer when the goal is): L2 drives to it at
the chosen speed and L1 takes its bearing as the goal's. While the course is clear the
controller drops those movers' echoes from L1 (:func:`off_movers`, except the ones near the
rim), and the shield (:mod:`.mover_shield`) still checks the command. Reactive neighbours are
left to L1 (both avoid). Everything here is pure and scalar: a handful of movers, 75
candidates with the defaults, tried cheapest first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from zenfleet_agent.comms.neighbours import Neighbour, non_yielding_movers
from zenfleet_agent.controllers.contract import wrap_angle

__all__ = [
    "Candidate",
    "GiveWay",
    "GiveWayParams",
    "course_cost",
    "give_way",
    "give_way_movers",
    "give_way_plan",
    "off_movers",
]


@dataclass(frozen=True, slots=True)
class GiveWayParams:
    """Distances in m (gaps rim to rim), times in s, angles in rad, speeds in m/s."""

    horizon_s: float = 5.0
    conflict_m: float = 0.3
    range_m: float = 4.0
    min_speed_mps: float = 0.05
    # A broadcast velocity above this is not believed (no robot here is that fast; a pose that
    # jumped, or a lie): such a neighbour is left to L1 and the shield.
    max_speed_mps: float = 10.0
    step_rad: float = math.radians(7.5)
    max_turn_rad: float = math.radians(90.0)
    behind_bonus_rad: float = math.radians(30.0)
    aim_m: float = 1.5
    # Slower courses too (fractions of the cruise speed; 0 waits where the robot is), each
    # costing ``slow_cost_rad`` × the speed given up, as a turn of that angle would.
    speed_fractions: tuple[float, ...] = (1.0, 0.6, 0.3, 0.0)
    slow_cost_rad: float = math.radians(90.0)
    # An echo this near a mover's disc (its broadcast centre and radius) is that mover's, and
    # L1 need not turn from it on a clear course, unless it is this near the robot's rim (a
    # broadcast can be wrong; passing behind a mover keeps conflict_m from it anyway).
    echo_margin_m: float = 0.15
    echo_keep_m: float = 0.15
    # Hysteresis on the course: last tick's is kept unless a candidate is cheaper by more
    # than this (one heading step; None: never kept). Movers seeds 0-9: 0.7 -> 0.4 median
    # turn flips per m.
    keep_margin_rad: float | None = math.radians(7.5)


def give_way_movers(
    neighbours: Sequence[Neighbour], *, x_m: float, y_m: float, params: GiveWayParams
) -> list[Neighbour]:
    """The non-yielding neighbours within ``range_m`` moving at ``min_speed_mps`` up to
    ``max_speed_mps``."""
    return non_yielding_movers(
        neighbours,
        x_m=x_m,
        y_m=y_m,
        range_m=params.range_m,
        min_speed_mps=params.min_speed_mps,
        max_speed_mps=params.max_speed_mps,
    )


def _closest(
    vx: float,
    vy: float,
    movers: Sequence[tuple[float, float, float, float, float]],
    horizon_s: float,
) -> tuple[float, bool]:
    """(the least rim-to-rim gap to any mover over the horizon, whether the robot is behind
    the mover it comes nearest at that moment) for the robot moving at ``(vx, vy)``;
    ``movers``: (dx, dy, vx, vy, radius sum) relative to the robot's centre."""
    least, behind = math.inf, True
    for dx, dy, mvx, mvy, reach in movers:
        wx, wy = mvx - vx, mvy - vy
        ww = wx * wx + wy * wy
        t = 0.0 if ww < 1e-12 else min(max(-(dx * wx + dy * wy) / ww, 0.0), horizon_s)
        rx, ry = dx + wx * t, dy + wy * t
        gap = math.hypot(rx, ry) - reach
        if gap < least:
            # Behind: the robot (at −r relative) lies against the mover's direction of travel.
            least, behind = gap, (-rx * mvx - ry * mvy) < 0.0
    return least, behind


class Candidate(NamedTuple):
    """A course tried when the straight one is in conflict: ``turn_rad`` from the goal's
    bearing (its sign the side, +1 left), at ``fraction`` of the cruise speed, costing
    ``base_cost_rad`` before the bonus for passing behind; ``order`` breaks ties."""

    base_cost_rad: float
    order: int
    side: int
    turn_rad: float
    fraction: float


def course_cost(turn_rad: float, fraction: float, params: GiveWayParams) -> float:
    """A course's cost before the bonus for passing behind: its turn from the goal's bearing
    plus ``slow_cost_rad`` × the fraction of the cruise speed it gives up."""
    return abs(turn_rad) + params.slow_cost_rad * (1.0 - fraction)


def give_way_plan(params: GiveWayParams) -> tuple[Candidate, ...]:
    """Every candidate course of :func:`give_way`, cheapest first (built once per controller).

    In ``order``: each speed fraction in turn, its turns from the least, left before right;
    waiting (fraction 0) is one candidate, straight on at cruise none (it is checked first)."""
    steps = int(params.max_turn_rad / params.step_rad + 1e-9)
    out: list[Candidate] = []
    for fraction in params.speed_fractions:
        turns = (0,) if fraction == 0.0 else range(0 if fraction < 1.0 else 1, steps + 1)
        for k in turns:
            for s in (1, -1) if k else (0,):
                turn = k * params.step_rad
                cost = course_cost(turn, fraction, params)
                out.append(Candidate(cost, len(out), s, s * turn, fraction))
    return tuple(sorted(out))


class GiveWay(NamedTuple):
    """One tick of giving way: ``side`` of the goal the aim lies on (+1 left, −1 right, 0 the
    straight course; pass it back next tick), ``aim`` the point to drive to instead of the
    goal (None: the goal), ``speed_mps`` the speed to hold, ``clear`` whether the course
    taken keeps ``conflict_m`` from every mover over the horizon (False: no candidate does),
    and ``course`` the course given way on, (world heading rad, fraction of the cruise speed)
    (None: the goal's; pass it back next tick too)."""

    side: int
    aim: tuple[float, float] | None
    speed_mps: float
    clear: bool
    course: tuple[float, float] | None = None


def give_way(
    movers: Sequence[Neighbour],
    *,
    x_m: float,
    y_m: float,
    goal: tuple[float, float],
    speed_mps: float,
    radius_m: float,
    side: int,
    plan: Sequence[Candidate],
    params: GiveWayParams,
    kept: tuple[float, float] | None = None,
) -> GiveWay:
    """The course that gives way to ``movers`` (:func:`give_way_movers`) for a robot at
    ``(x_m, y_m)`` cruising at ``speed_mps`` toward ``goal``; see the module docstring.
    ``plan``: :func:`give_way_plan` of ``params``; ``side`` and ``kept`` last tick's ``side``
    and ``course``. The chosen course is the clear candidate of least cost (its base cost,
    less ``behind_bonus_rad`` if it passes behind, candidates on the side other than a latched
    one after all others), ties to the lower ``order``; the candidates are tried cheapest
    first and the search stops once none left can beat it. The ``kept`` course replaces it
    when it is clear, within ``max_turn_rad`` of the goal's bearing, not on the other side
    than the latched one (unless the best is: nothing on the latched side was clear), and
    costs (the same way) at most ``keep_margin_rad`` more."""
    straight = GiveWay(0, None, speed_mps, True)
    dx, dy = goal[0] - x_m, goal[1] - y_m
    distance = math.hypot(dx, dy)
    if not movers or distance < 1e-9:
        return straight
    bearing = math.atan2(dy, dx)
    relative = [
        (m.x_m - x_m, m.y_m - y_m, m.vx_mps, m.vy_mps, radius_m + m.radius_m) for m in movers
    ]
    horizon, conflict, bonus = params.horizon_s, params.conflict_m, params.behind_bonus_rad
    cos, sin = math.cos, math.sin
    ux, uy = cos(bearing), sin(bearing)
    if _closest(speed_mps * ux, speed_mps * uy, relative, horizon)[0] >= conflict:
        return straight
    best: tuple[float, int, Candidate] | None = None
    # The latched side (and straight on) first; the other side only if none of those is clear.
    for wrong_side in (False, True):
        for c in plan:
            if (c.side * side < 0) != wrong_side:
                continue
            if best is not None and c.base_cost_rad - bonus > best[0]:
                break  # sorted by base cost: nothing further can beat (or tie) the best
            speed = c.fraction * speed_mps
            heading = bearing + c.turn_rad
            gap, behind = _closest(speed * cos(heading), speed * sin(heading), relative, horizon)
            if gap < conflict:
                continue
            key = (c.base_cost_rad - (bonus if behind else 0.0), c.order, c)
            if best is None or key[:2] < best[:2]:
                best = key
        if best is not None:
            break
    if best is None:
        return GiveWay(side, None, speed_mps, False)
    chosen = best[2]
    heading, fraction, chosen_side = bearing + chosen.turn_rad, chosen.fraction, chosen.side
    if kept is not None and params.keep_margin_rad is not None:
        held = _held(kept, bearing=bearing, relative=relative, speed_mps=speed_mps, params=params)
        # Eligible as a candidate of the pass that chose the best is: on the latched side (or
        # none) unless nothing there was clear.
        eligible = held is not None and (held[1] * side >= 0 or chosen.side * side < 0)
        if held is not None and eligible and held[0] <= best[0] + params.keep_margin_rad:
            chosen_side, fraction = held[1], kept[1]
            # Waiting faces the goal, as the plan's waiting candidate does.
            heading = kept[0] if fraction > 0.0 else bearing
    reach = min(params.aim_m, distance)
    aim = (x_m + reach * cos(heading), y_m + reach * sin(heading))
    return GiveWay(chosen_side, aim, fraction * speed_mps, True, (heading, fraction))


def _held(
    course: tuple[float, float],
    *,
    bearing: float,
    relative: Sequence[tuple[float, float, float, float, float]],
    speed_mps: float,
    params: GiveWayParams,
) -> tuple[float, int] | None:
    """(cost, side) of holding ``course`` (world heading, speed fraction) with the goal at
    ``bearing``, costed as a candidate of :func:`give_way_plan` is (:func:`course_cost`;
    waiting: as the plan's waiting candidate); None when it is not clear or turns more than
    ``max_turn_rad`` from the bearing."""
    heading, fraction = course
    turn = wrap_angle(heading - bearing) if fraction > 0.0 else 0.0
    if abs(turn) > params.max_turn_rad + 1e-9:
        return None
    speed = fraction * speed_mps
    gap, behind = _closest(
        speed * math.cos(heading), speed * math.sin(heading), relative, params.horizon_s
    )
    if gap < params.conflict_m:
        return None
    cost = course_cost(turn, fraction, params)
    side = 0 if turn == 0.0 else (1 if turn > 0.0 else -1)
    return cost - (params.behind_bonus_rad if behind else 0.0), side


def off_movers(
    ring: Sequence[complex | None],
    movers: Sequence[Neighbour],
    *,
    centre: complex,
    keep_within_m: float,
    margin_m: float,
) -> list[complex | None]:
    """``ring`` (world points x + iy, None where a sensor sees nothing) with the echoes within
    ``margin_m`` of a mover's disc removed (None), except those within ``keep_within_m`` of the
    robot's ``centre``: what is that near is avoided whatever Layer 6 says is there."""
    discs = [(complex(m.x_m, m.y_m), m.radius_m + margin_m) for m in movers]
    return [
        p
        if p is None or abs(p - centre) < keep_within_m or all(abs(p - c) >= r for c, r in discs)
        else None
        for p in ring
    ]
