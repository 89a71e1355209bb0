"""Openings in a wall: finding a gap the body fits through and driving through it (beyond the
paper).

The paper's L1 and L2 are purely reactive: a robot that meets a wall between it and its goal
follows the wall, and passes a narrow opening in it without turning in (the goal pulls it
toward the wall, L1 holds it off, and by the time the opening is abeam there is no room left
to turn). A range cone sees through an opening only when the opening is wider than the cone
there, so from afar a 1.5-diameter gap is invisible and the robot is already following the
wall when it sees it (docs/benchmarks.md "A gap in a wall").

This completion uses only what the sensors *certify*: a sensor whose two neighbours in the
ring both see an echo (the *flanks*, nearer than ``flank_max_m``) while it sees nothing, or
sees something at least ``depth_m`` beyond the line through the flanks' echoes, proves that
its whole cone is free where it crosses that line. The cone's footprint on the line is an
interval of free wall line, in the world frame (the pose is known). Footprints of successive
ticks and sensors on the same line are merged into one opening (an interval of a line); when
the interval is as wide as the body plus ``side_margin_m`` a side, the goal lies beyond the
line, the robot before it and L1 is engaged (the wall is in the way), the robot drives
through: first to a point ``approach_m`` before the opening's centre (so it faces the opening
square on), then to a point ``through_m`` beyond it. L1 keeps running throughout (it threads
the edges as a passage, and the clearance floor still guards the body); the interval and so
the centre keep growing as more of the opening is certified. While the robot turns toward
the opening in place, the controller lets L1 not steer and drives no speed (turning in place
moves no part of a disc-shaped body), and L1 threads the opening as a passage the caller
vouches for (``avoidance_step(passage=True)``). A manoeuvre that takes longer than
``timeout_s``, or comes no ``progress_m`` nearer to its point for ``stall_s`` (L1 holds it
off: not an opening for this body), is abandoned and its opening not tried again. An echo on
another agent heard over Layer 6 is no wall: a cone it flanks certifies nothing.

Everything here is pure and scalar (a ring gives at most a few candidates per tick): world
points are ``complex`` x + iy as in :mod:`.l1_avoidance`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

__all__ = [
    "Footprint",
    "OpeningParams",
    "OpeningState",
    "RingGeometry",
    "footprints",
    "merge",
    "opening_step",
    "opening_target",
    "ring_geometry",
]


@dataclass(frozen=True, slots=True)
class OpeningParams:
    """Distances in m (readings from the rim), times in s, angles in rad."""

    flank_max_m: float = 1.2  # both flanks' echoes nearer than this: a wall to look through
    depth_m: float = 0.3  # a free cone reads nothing, or at least this beyond the wall line
    grazing_rad: float = math.radians(65.0)  # cone edges meeting the line flatter: no footprint
    # The part of the cone taken as certified free: a simulated cone is sampled by rays (the
    # default 3, at 0 and ±fov/3), a real one is weaker at its edges.
    cone_fraction: float = 0.6
    flank_max_rad: float = math.radians(70.0)  # flanks this far round the ring at most
    merge_angle_rad: float = math.radians(15.0)  # footprints on lines within this ...
    merge_offset_m: float = 0.1  # ... and this far apart belong to the same opening
    join_m: float = 0.05  # intervals this far apart (or overlapping) join
    side_margin_m: float = 0.03  # the interval must be 2·(radius + this) wide to go through
    approach_m: float = 0.45  # the approach point, before the line
    through_m: float = 0.45  # the point driven to through the opening, beyond the line
    reached_m: float = 0.12  # the approach point is reached within this
    square_rad: float = math.radians(30.0)  # heading within this of the normal: aligned
    timeout_s: float = 15.0  # a manoeuvre not done by then is abandoned, and one that has
    stall_s: float = 3.0  # come no nearer by progress_m to where it drives for this long
    progress_m: float = 0.05
    tried_m: float = 0.3  # an abandoned opening: no other one within this is tried
    agent_margin_m: float = 0.15  # an echo this near another agent's disc lies on it


#: How many abandoned openings a state remembers.
TRIED_KEPT = 16


class Footprint(NamedTuple):
    """A free cone's footprint on a wall line: the line through the flank echoes (a point on
    it, its unit direction ``u`` and unit normal ``n`` pointing away from the robot), the
    footprint's ends on it and the farther flank's reading (m, smaller is more accurate)."""

    origin: complex
    u: complex
    n: complex
    start: complex
    end: complex
    flank_m: float


class OpeningState(NamedTuple):
    """The opening being watched: its line (origin, u, n), the certified free interval
    [lo, hi] along u from the origin (m), the flank reading it was last refined with, the
    phase (0 watching, 1 approaching, 2 going through), when the manoeuvre began and its
    progress, and the centres of abandoned openings."""

    origin: complex = 0j
    u: complex = 1 + 0j
    n: complex = 1j
    lo: float = 0.0
    hi: float = 0.0
    flank_m: float = math.inf
    seen: bool = False
    phase: int = 0
    t_start_s: float = 0.0
    best_m: float = math.inf  # the nearest the robot came to the point it drives to ...
    t_best_s: float = 0.0  # ... and when
    tried: tuple[complex, ...] = ()


def _dot(a: complex, b: complex) -> float:
    return a.real * b.real + a.imag * b.imag


class RingGeometry(NamedTuple):
    """What :func:`footprints` needs of a platform's ring, constant for it (built once by
    :func:`ring_geometry`): per sensor, the sensors that may flank it (those before it and
    those after it round the ring, nearest first), the unit vector of its mount and those of
    its certified cone's two edges, all in the robot frame (x ahead, y left)."""

    orders: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]
    mounts: tuple[complex, ...]
    edges: tuple[tuple[complex, complex], ...]


def ring_geometry(
    angles_rad: Sequence[float], *, fov_rad: float, params: OpeningParams
) -> RingGeometry:
    """The ring of sensors at ``angles_rad`` (from the heading) seeing cones of ``fov_rad``:
    a sensor's flanks are looked for round the ring (i − 1, i − 2, … and i + 1, i + 2, …,
    cyclically) up to the first sensor further than ``flank_max_rad`` from it; its cone is
    certified over ``cone_fraction`` of its width."""
    count = len(angles_rad)
    orders = []
    for i in range(count):
        sides: list[tuple[int, ...]] = []
        for step in (-1, 1):
            side: list[int] = []
            for k in range(1, count):
                j = (i + step * k) % count
                apart = abs(math.remainder(angles_rad[j] - angles_rad[i], 2.0 * math.pi))
                if apart > params.flank_max_rad:
                    break
                side.append(j)
            sides.append(tuple(side))
        orders.append((sides[0], sides[1]))
    half = 0.5 * fov_rad * params.cone_fraction
    mounts = tuple(complex(math.cos(a), math.sin(a)) for a in angles_rad)
    edges = tuple(
        (
            complex(math.cos(a - half), math.sin(a - half)),
            complex(math.cos(a + half), math.sin(a + half)),
        )
        for a in angles_rad
    )
    return RingGeometry(tuple(orders), mounts, edges)


def footprints(
    ranges_m: Sequence[float],
    *,
    ring: Sequence[complex | None],
    geometry: RingGeometry,
    pose: tuple[float, float, float],
    radius_m: float,
    range_m: float,
    params: OpeningParams,
    others: Sequence[tuple[complex, float]] = (),
) -> list[Footprint]:
    """The footprints of this tick's free cones (see the module docstring), in ring order.

    ``ring`` is :func:`.l1_avoidance.ring_points` of the same readings (each sensor's echo as
    a world point, or None), ``geometry`` the ring's :func:`ring_geometry`. A reading at or
    beyond ``range_m`` (+inf too) sees nothing, a NaN or negative one is broken (no echo, and
    it certifies nothing). A sensor's flanks are the nearest sensors round the ring on either
    side (within ``flank_max_rad``) whose echoes are nearer than ``flank_max_m`` and than its
    own reading less ``depth_m``. ``others``: discs (centre x + iy, radius) of the other
    agents heard over Layer 6, widened by ``agent_margin_m``: an echo on one is no wall (an
    opening beside a robot is not one in a wall, and it moves), so a cone flanked by it has
    no footprint."""
    x, y, phi = pose
    if len(ranges_m) < 3:
        return []
    centre, heading = complex(x, y), complex(math.cos(phi), math.sin(phi))
    cos_grazing = math.cos(params.grazing_rad)
    flank_max, depth_m = params.flank_max_m, params.depth_m
    # The reference (the kernel's footprints does the same IEEE operations in the same order).
    found: list[Footprint] = []
    for i, r in enumerate(ranges_m):
        if not r >= 0.0:
            continue  # NaN or negative: a broken reading certifies nothing
        reach = r if r < range_m else range_m  # at or beyond the range (inf too): nothing
        # Flanks: the nearest echoes round the ring nearer than this cone's own by the depth
        # at least (and than flank_max_m).
        nearer = min(reach - depth_m, flank_max)
        if not nearer > 0.0:
            continue
        before, after = geometry.orders[i]
        a_j = b_j = -1
        for j in before:
            if ring[j] is not None and 0.0 <= ranges_m[j] < nearer:  # (NaN fails)
                a_j = j
                break
        if a_j < 0:
            continue
        for j in after:
            if ring[j] is not None and 0.0 <= ranges_m[j] < nearer:
                b_j = j
                break
        if b_j < 0:
            continue
        a_point, b_point = ring[a_j], ring[b_j]
        if a_point is None or b_point is None:  # (not: checked above; for the type)
            continue
        if others and any(abs(p - c) < d for p in (a_point, b_point) for c, d in others):
            continue  # bounded by another agent, not a wall
        chord = b_point - a_point
        length = abs(chord)
        if not length > 0.05:
            continue
        u = complex(chord.real / length, chord.imag / length)
        sensor = centre + radius_m * (heading * geometry.mounts[i])
        n = u * 1j
        depth = _dot(a_point - sensor, n)
        if depth < 0.0:
            n, depth = -n, -depth
        if not depth > 0.0:
            continue
        # The certified cone's edges meet the line at sensor + t·direction, t = depth / cos.
        right, left = geometry.edges[i]
        first, second = heading * right, heading * left
        c1, c2 = _dot(first, n), _dot(second, n)
        if not (c1 > cos_grazing and c2 > cos_grazing):
            continue
        t1, t2 = depth / c1, depth / c2
        if reach < max(t1, t2) + depth_m:
            continue
        flank = max(ranges_m[a_j], ranges_m[b_j])
        found.append(Footprint(a_point, u, n, sensor + t1 * first, sensor + t2 * second, flank))
    return found


def merge(state: OpeningState, footprint: Footprint, params: OpeningParams) -> OpeningState:
    """The opening with one more footprint: joined to it when on its line and touching its
    interval (the line is then replaced by the footprint's when that one was seen from
    nearer), else it replaces an opening not being driven through when wider."""
    origin, u = footprint.origin, footprint.u
    lo_new, hi_new = _dot(footprint.start - origin, u), _dot(footprint.end - origin, u)
    if hi_new < lo_new:
        lo_new, hi_new = hi_new, lo_new
    if state.seen:
        cross = state.u.real * u.imag - state.u.imag * u.real
        mid = 0.5 * (footprint.start + footprint.end)
        if (
            abs(cross) < math.sin(params.merge_angle_rad)
            and abs(_dot(mid - state.origin, state.n)) < params.merge_offset_m
            and _dot(footprint.n, state.n) > 0.0
        ):
            s1 = _dot(footprint.start - state.origin, state.u)
            s2 = _dot(footprint.end - state.origin, state.u)
            if s2 < s1:
                s1, s2 = s2, s1
            if s1 <= state.hi + params.join_m and s2 >= state.lo - params.join_m:
                lo, hi = min(state.lo, s1), max(state.hi, s2)
                if footprint.flank_m < state.flank_m:
                    # Re-project the interval's ends onto the line seen from nearer.
                    p1 = _dot(state.origin + lo * state.u - origin, u)
                    p2 = _dot(state.origin + hi * state.u - origin, u)
                    lo, hi = min(p1, p2, lo_new), max(p1, p2, hi_new)
                    return _moved(state, footprint, lo, hi)
                if lo == state.lo and hi == state.hi:
                    return state
                return _moved(state, None, lo, hi)
        if state.phase != 0 or hi_new - lo_new <= state.hi - state.lo:
            return state
    return OpeningState(
        origin, u, footprint.n, lo_new, hi_new, footprint.flank_m, True, tried=state.tried
    )


def _moved(state: OpeningState, line: Footprint | None, lo: float, hi: float) -> OpeningState:
    """``state`` with the interval [lo, hi], on ``line``'s line (and its flank reading) when
    given, else on its own (positional: ``_replace`` costs ~1 µs more, every tick)."""
    return OpeningState(
        state.origin if line is None else line.origin,
        state.u if line is None else line.u,
        state.n if line is None else line.n,
        lo,
        hi,
        state.flank_m if line is None else line.flank_m,
        True,
        state.phase,
        state.t_start_s,
        state.best_m,
        state.t_best_s,
        state.tried,
    )


def opening_step(
    state: OpeningState,
    *,
    ranges_m: Sequence[float],
    ring: Sequence[complex | None],
    geometry: RingGeometry,
    pose: tuple[float, float, float],
    goal: tuple[float, float],
    t_s: float,
    obstructed: bool,
    others: Sequence[tuple[complex, float]],
    radius_m: float,
    range_m: float,
    params: OpeningParams,
) -> tuple[OpeningState, tuple[float, float] | None, bool]:
    """One tick of the completion: this tick's :func:`footprints` merged into the opening,
    then :func:`opening_target` (its return). ``others``: the other agents' discs (centre,
    radius) as heard over Layer 6, widened here by ``agent_margin_m``."""
    margin = params.agent_margin_m
    widened = [(c, r + margin) for c, r in others]
    for footprint in footprints(
        ranges_m,
        ring=ring,
        geometry=geometry,
        pose=pose,
        radius_m=radius_m,
        range_m=range_m,
        params=params,
        others=widened,
    ):
        state = merge(state, footprint, params)
    return opening_target(
        state,
        pose=pose,
        goal=goal,
        t_s=t_s,
        obstructed=obstructed,
        radius_m=radius_m,
        params=params,
    )


def opening_target(
    state: OpeningState,
    *,
    pose: tuple[float, float, float],
    goal: tuple[float, float],
    t_s: float,
    obstructed: bool,
    radius_m: float,
    params: OpeningParams,
) -> tuple[OpeningState, tuple[float, float] | None, bool]:
    """The next phase, the point to drive to instead of the goal (None: the goal) and whether
    to turn toward it before driving on (going through, not yet facing the opening).

    Watching (0): the opening is wide enough, the goal lies beyond its line by more than the
    radius and the robot before it, no abandoned opening is near and ``obstructed`` (L1
    engaged) -> approaching (1), or going through (2) at once when the robot is already in
    front of the opening and squarely facing it. Approaching: drive to the approach point,
    then go through; going through: drive to the point beyond, done (watching, the opening
    forgotten) once the whole body is past the line. Past ``timeout_s``, or no nearer to the
    point driven to for ``stall_s``: abandoned."""
    if not state.seen:
        return state, None, False
    x, y, phi = pose
    position = complex(x, y)
    centre = state.origin + 0.5 * (state.lo + state.hi) * state.u
    across = _dot(position - centre, state.n)  # < 0: before the line
    if state.phase == 0:
        wide = state.hi - state.lo >= 2.0 * (radius_m + params.side_margin_m)
        beyond = _dot(complex(*goal) - centre, state.n) > radius_m
        tried = any(abs(centre - c) < params.tried_m for c in state.tried)
        if not (wide and beyond and across < -radius_m and obstructed and not tried):
            return state, None, False
        state = state._replace(phase=1, t_start_s=t_s, best_m=math.inf, t_best_s=t_s)
    if t_s - state.t_start_s > params.timeout_s:
        return _abandoned(state, centre), None, False
    along = abs(_dot(position - centre, state.u))
    room = 0.5 * (state.hi - state.lo) - radius_m  # how far off the centre the body fits
    if state.phase == 2 and across < -radius_m and along > room + params.reached_m:
        # Drifted out of the opening's lane: approach again.
        state = state._replace(phase=1, best_m=math.inf)
    facing = _dot(complex(math.cos(phi), math.sin(phi)), state.n) > math.cos(params.square_rad)
    if state.phase == 1:
        approach = centre - params.approach_m * state.n
        if not (abs(position - approach) < params.reached_m or (along < room and facing)):
            moving = _toward(state, approach, position, t_s, params)
            if moving is None:
                return _abandoned(state, centre), None, False
            return moving, (approach.real, approach.imag), False
        state = state._replace(phase=2, best_m=math.inf)
    if across > radius_m + params.side_margin_m:
        return OpeningState(tried=state.tried), None, False
    through = centre + params.through_m * state.n
    moving = _toward(state, through, position, t_s, params)
    if moving is None:
        return _abandoned(state, centre), None, False
    return moving, (through.real, through.imag), not facing and across < 0.0


def _abandoned(state: OpeningState, centre: complex) -> OpeningState:
    """Nothing watched, and ``centre`` remembered as tried (the last ``TRIED_KEPT``: a state
    built every tick stays bounded however long the robot keeps trying)."""
    return OpeningState(tried=(*state.tried, centre)[-TRIED_KEPT:])


def _toward(
    state: OpeningState, point: complex, position: complex, t_s: float, params: OpeningParams
) -> OpeningState | None:
    """The state with the progress toward ``point`` noted, or None when the robot has come no
    ``progress_m`` nearer to it for ``stall_s`` (L1 holds it off: the opening is not one)."""
    distance = abs(position - point)
    if distance < state.best_m - params.progress_m:
        return state._replace(best_m=distance, t_best_s=t_s)
    if t_s - state.t_best_s > params.stall_s:
        return None
    return state
