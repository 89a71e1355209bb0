"""Kinematics of differential-drive bodies (paper eq. 1) and contact handling, vectorized.

Poses are (N, 3) arrays ``[x_m, y_m, heading_rad]``; wheel commands are (N, 2) arrays
``[vR, vL]`` of wheel surface speeds in m/s. Bodies are discs.

Contact model: a body moves along its exact eq. 1 arc until its next position would overlap a
static obstacle or another body, then stops at contact (it never overlaps). A move that makes
an existing overlap no worse (e.g. leaving it) is allowed, so a body that starts overlapping
something (a respawn, a later mover) can escape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from zenfleet_world.geometry import (
    BoolArray,
    FloatArray,
    Geometry,
    IntArray,
    Proximity,
    close_discs,
    close_segments,
)
from zenfleet_world.spatial import Grid, neighbour_pairs

__all__ = [
    "StepResult",
    "clamp_wheels",
    "integrate_unicycle",
    "step_bodies",
    "wrap_angle",
]

#: |ω·dt| below which the straight-line limit of the arc is used.
_STRAIGHT_EPS: Final = 1e-9
#: Contact search inside a substep: rounds of evenly spaced samples, each round narrowing the
#: bracket to 1/(samples + 1): 3 rounds of 16 -> 1/4913 of a substep (<= r/2: < 0.05 mm).
_SEARCH_ROUNDS: Final = 3
_SEARCH_SAMPLES: Final = 16
#: Largest fraction of its radius a body may move in one substep.
_SUBSTEP_FRACTION: Final = 0.5

_TWO_PI: Final = 2.0 * math.pi
#: Up to this many bodies, candidate body pairs come from a dense distance table, not cell
#: bins (measured 2026-12-18, tuned malloc: 157 vs 233 µs at 128 bodies, 270 vs 242 µs at 192).
_DENSE_PAIRS_MAX: Final = 160
#: Up to this many (moving body, static object) pairs, static candidates come from dense
#: distance tables instead of the bins of :func:`_static_bins` (measured 2026-12-18 against
#: 584 objects: 162 vs 204 µs at 8176 pairs, 192 vs 206 µs at 11 680, 239 vs 205 at 17 520).
_DENSE_STATIC_MAX: Final = 12288
#: No extra discs.
_NO_DISCS: Final = np.zeros((0, 3))
#: Dilation of the static bins beyond the largest reach (far above rounding), and its minimum.
_BINS_SLACK_M: Final = 1e-6
_BINS_MIN_M: Final = 1.0 / 64.0
#: A body reaching further than this many times the mean reach is culled apart (see
#: :func:`_typical_reach`).
_FAR_FACTOR: Final = 4.0


class _GeometryMemo:
    """What a step derives from an (immutable) geometry alone, kept across steps: the object
    rows of :func:`_object_table` and the bins of :func:`_static_bins` per dilation."""

    def __init__(self) -> None:
        self.table: FloatArray | None = None
        self.bins: dict[float, Grid] = {}


def _memo(geometry: Geometry) -> _GeometryMemo:
    """This module's tables of ``geometry``, kept in ``geometry.derived``."""
    memo = geometry.derived.get(__name__)
    if not isinstance(memo, _GeometryMemo):
        memo = _GeometryMemo()
        geometry.derived[__name__] = memo
    return memo


def wrap_angle(angle_rad: FloatArray) -> FloatArray:
    """Angles wrapped to [-π, π) (same shape)."""
    wrapped = np.mod(angle_rad + math.pi, _TWO_PI) - math.pi
    # np.mod may round up to exactly 2π for tiny negative inputs, giving +π.
    out: FloatArray = np.where(wrapped >= math.pi, wrapped - _TWO_PI, wrapped)
    return out


def _arc(
    v: FloatArray,
    omega: FloatArray,
    phi: FloatArray,
    *,
    sin_phi: FloatArray,
    cos_phi: FloatArray,
    t: float | FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. 1 integrated exactly over ``t``: the displacement (dx, dy) and the heading φ + ωt
    (not wrapped) of bodies at speed ``v`` and turn rate ``omega`` from heading ``phi``
    (whose sine and cosine the caller passes: they serve both branches and may be reused).

    Arc: R·(sin(φ+θ) − sin φ), −R·(cos(φ+θ) − cos φ) with R = v/ω, θ = ω·t; a straight line
    where |θ| is below ``_STRAIGHT_EPS``.
    """
    theta = omega * t
    straight = np.abs(theta) < _STRAIGHT_EPS
    any_straight = bool(straight.any())
    safe_theta = np.where(straight, 1.0, theta) if any_straight else theta
    head = phi + theta
    vdt = v * t
    dx = vdt * (np.sin(head) - sin_phi) / safe_theta
    dy = vdt * (cos_phi - np.cos(head)) / safe_theta
    if any_straight:
        dx = np.where(straight, vdt * cos_phi, dx)
        dy = np.where(straight, vdt * sin_phi, dy)
    return dx, dy, head


def _integrate(
    pose: FloatArray, wheels: FloatArray, wheel_base_m: FloatArray, dt_s: float | FloatArray
) -> FloatArray:
    """:func:`integrate_unicycle` with a scalar or per-body (N,) duration."""
    v = 0.5 * (wheels[:, 0] + wheels[:, 1])
    omega = (wheels[:, 0] - wheels[:, 1]) / wheel_base_m
    phi = pose[:, 2]
    dx, dy, head = _arc(v, omega, phi, sin_phi=np.sin(phi), cos_phi=np.cos(phi), t=dt_s)
    out = np.empty_like(pose, dtype=np.float64)
    out[:, 0] = pose[:, 0] + dx
    out[:, 1] = pose[:, 1] + dy
    out[:, 2] = wrap_angle(head)
    return out


def integrate_unicycle(
    pose: FloatArray, wheels: FloatArray, wheel_base_m: FloatArray, dt_s: float
) -> FloatArray:
    """Exact solution of paper eq. 1 over ``dt_s`` for constant wheel speeds.

    pose (N, 3) ``[x, y, φ]`` (m, m, rad); wheels (N, 2) ``[vR, vL]`` (m/s); wheel_base_m (N,)
    (m). With ``v = (vR+vL)/2`` and ``ω = (vR−vL)/L`` every body moves along a circular arc
    (a straight line when ``|ω·dt| < 1e-9``). Returns the new (N, 3) poses, heading wrapped to
    [−π, π).
    """
    return _integrate(
        np.asarray(pose, dtype=np.float64),
        np.asarray(wheels, dtype=np.float64),
        np.asarray(wheel_base_m, dtype=np.float64),
        float(dt_s),
    )


class _Arcs:
    """The eq. 1 arcs of one step's bodies: the per-body terms of :func:`_integrate` computed
    once (speed, turn rate, sin and cos of the start heading), so that each evaluation at new
    times only gathers them. Elementwise the same arithmetic as :func:`_integrate`, so the
    same values, bit for bit."""

    def __init__(self, pose: FloatArray, wheels: FloatArray, wheel_base_m: FloatArray) -> None:
        self.x, self.y, self.phi = pose[:, 0], pose[:, 1], pose[:, 2]
        self.v = 0.5 * (wheels[:, 0] + wheels[:, 1])
        self.omega = (wheels[:, 0] - wheels[:, 1]) / wheel_base_m
        self.sin_phi = np.sin(self.phi)
        self.cos_phi = np.cos(self.phi)

    def _at(self, idx: IntArray | None, t: float | FloatArray) -> tuple[FloatArray, FloatArray]:
        """(M, 2) positions of bodies ``idx`` (None: every body, in order) at times ``t``
        (scalar or (M,)), and headings (not wrapped)."""
        if idx is None:
            # Every body: no gathers needed (the same values as gathering with arange).
            omega, sin_phi, cos_phi = self.omega, self.sin_phi, self.cos_phi
            phi, v, x, y = self.phi, self.v, self.x, self.y
        else:
            omega, sin_phi, cos_phi = self.omega[idx], self.sin_phi[idx], self.cos_phi[idx]
            phi, v, x, y = self.phi[idx], self.v[idx], self.x[idx], self.y[idx]
        dx, dy, head = _arc(v, omega, phi, sin_phi=sin_phi, cos_phi=cos_phi, t=t)
        out = np.empty((len(x), 2))
        out[:, 0] = x + dx
        out[:, 1] = y + dy
        return out, head

    def along(self, idx: IntArray) -> _Along:
        """The arcs of bodies ``idx`` (M,) as (M, 1) columns, to evaluate at (M, K) times."""
        return _Along(
            *(
                a[idx][:, None]
                for a in (self.x, self.y, self.phi, self.v, self.omega, self.sin_phi, self.cos_phi)
            )
        )

    def xy(self, idx: IntArray | None, t: float | FloatArray) -> FloatArray:
        """(M, 2) positions of bodies ``idx`` (None: all) at times ``t``."""
        return self._at(idx, t)[0]

    def pose(self, idx: IntArray | None, t: float | FloatArray) -> FloatArray:
        """(M, 3) poses of bodies ``idx`` (None: all) at times ``t``, heading wrapped to
        [−π, π)."""
        xy, head = self._at(idx, t)
        out = np.empty((len(xy), 3))
        out[:, :2] = xy
        out[:, 2] = wrap_angle(head)
        return out


@dataclass(frozen=True, eq=False)
class _Along:
    """Per-row arc terms (M, 1) of :class:`_Arcs` (a row per body, or per pair of a body)."""

    x: FloatArray
    y: FloatArray
    phi: FloatArray
    v: FloatArray
    omega: FloatArray
    sin_phi: FloatArray
    cos_phi: FloatArray

    def at(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions ``(x, y)`` and unwrapped headings (M, K) of each row at its times ``t``
        ((M, K), or (1, K): the same times for every row) (elementwise the arithmetic of
        :meth:`_Arcs.pose`, so the same values)."""
        dx, dy, head = _arc(
            self.v, self.omega, self.phi, sin_phi=self.sin_phi, cos_phi=self.cos_phi, t=t
        )
        return self.x + dx, self.y + dy, head

    def take(self, rows: IntArray) -> _Along:
        """The rows ``rows`` of these terms."""
        return _Along(
            self.x[rows],
            self.y[rows],
            self.phi[rows],
            self.v[rows],
            self.omega[rows],
            self.sin_phi[rows],
            self.cos_phi[rows],
        )


def clamp_wheels(wheels: FloatArray, max_wheel_speed_mps: FloatArray) -> FloatArray:
    """Limit |vR|, |vL| to each body's maximum while keeping the curvature.

    wheels (N, 2) m/s, max_wheel_speed_mps (N,) m/s -> (N, 2): both wheels of a body are scaled
    by the same factor ``min(1, max / max(|vR|, |vL|))``. A row with a non-finite entry is
    treated as a stop (0, 0).
    """
    w = np.asarray(wheels, dtype=np.float64)
    finite = np.isfinite(w)
    if not finite.all():
        w = np.where(finite.all(axis=1, keepdims=True), w, 0.0)
    limit = np.asarray(max_wheel_speed_mps, dtype=np.float64)
    peak = np.abs(w).max(axis=1) if len(w) else np.zeros(0)
    over = peak > limit
    if not over.any():
        # Nobody over the limit: every scale is 1 and w·1 == w exactly.
        return np.array(w, dtype=np.float64)
    scale = np.where(over, limit / np.where(peak > 0.0, peak, 1.0), 1.0)
    out: FloatArray = w * scale[:, None]
    return out


@dataclass(frozen=True, eq=False)
class StepResult:
    """Outcome of :func:`step_bodies`.

    ``pose`` (N, 3) new poses; ``contact`` (N,) whether each body touched something while
    moving (or was hit); ``contacts`` lists ``(i, label)`` for a static contact (geometry label)
    and ``(i, j)`` with ``i < j`` for a body pair, each at most once.
    """

    pose: FloatArray
    contact: BoolArray
    contacts: list[tuple[int, str | int]]


class _StaticPairs:
    """Candidate (body, static object) pairs of one step: discs and segments, culled by reach.

    Discs are the scenario's circles followed by the extra circles (movers); segments are the
    geometry's segments (walls, thin walls, polygon edges). ``obj`` numbers objects (discs
    first) so that ties between equal gaps resolve the same way every time.

    Every object is held as a segment ``(x0, y0) + u·(dx, dy)``, u in [0, 1], with a radius
    (see :func:`_object_table`): a disc is the segment of zero length at its centre (then
    u = ±0 and the segment distance is exactly the distance to the centre, bit for bit), a
    segment has radius 0. ``cols`` (P, 6) holds each pair's object row with the clearance
    ``rsum`` = body radius + object radius in place of the object radius: one formula for
    both kinds, fewer array operations per evaluation.
    """

    def __init__(self, body: IntArray, obj: IntArray, cols: FloatArray) -> None:
        self.body, self.obj, self.cols = body, obj, cols
        # (P, 1) column views, so that gaps at K instants broadcast.
        self.x0, self.y0 = cols[:, 0:1], cols[:, 1:2]
        self.dx, self.dy = cols[:, 2:3], cols[:, 3:4]
        self.safe, self.rsum = cols[:, 4:5], cols[:, 5:6]

    @classmethod
    def build(
        cls, table: FloatArray, radius: FloatArray, body: IntArray, obj: IntArray
    ) -> _StaticPairs:
        """Pairs of ``body`` and ``obj`` (P,), objects rows of ``table`` (see
        :func:`_object_table`), bodies of radii ``radius``."""
        cols = table[obj]
        cols[:, 5] += radius[body]
        return cls(body, obj, cols)

    def take(self, rows: IntArray) -> _StaticPairs:
        """The pairs at ``rows``, in that order."""
        return _StaticPairs(self.body[rows], self.obj[rows], self.cols[rows])

    def subset(self, bodies: BoolArray) -> tuple[_StaticPairs, IntArray]:
        """The pairs of the bodies marked in ``bodies`` (N,), and their rows in ``self``."""
        rows = np.flatnonzero(bodies[self.body])
        return self.take(rows), rows

    def gaps(self, px: FloatArray, py: FloatArray) -> FloatArray:
        """Gaps (P, K) m of every pair with its body at the K positions ``(px, py)`` (P, K);
        negative = overlap. (The arithmetic of :func:`_point_segment`, then the clearance.)"""
        rx = px - self.x0
        ry = py - self.y0
        u = rx * self.dx
        u += ry * self.dy
        u /= self.safe
        np.maximum(u, 0.0, out=u)
        np.minimum(u, 1.0, out=u)
        rx -= u * self.dx
        ry -= u * self.dy
        out: FloatArray = np.hypot(rx, ry)
        out -= self.rsum
        return out

    def blocked_bodies(self, n: int, bad: BoolArray) -> BoolArray:
        """(N,) bodies with at least one pair marked in ``bad`` (P,)."""
        out = np.zeros(n, dtype=np.bool_)
        out[self.body[bad]] = True
        return out


def _disc_rows(discs: FloatArray) -> FloatArray:
    """Rows ``[x0, y0, dx, dy, safe, r]`` (D, 6) of discs (D, 3): zero-length segments."""
    out = np.zeros((len(discs), 6))
    out[:, :2] = discs[:, :2]
    out[:, 4] = 1.0
    out[:, 5] = discs[:, 2]
    return out


def _segment_rows(segments: FloatArray) -> FloatArray:
    """Rows ``[x0, y0, dx, dy, safe, 0]`` (M, 6) of segments (M, 4), ``safe`` the squared
    length (1 where 0), as :func:`_point_segment` computes them."""
    out = np.zeros((len(segments), 6))
    out[:, :2] = segments[:, :2]
    dx = segments[:, 2] - segments[:, 0]
    dy = segments[:, 3] - segments[:, 1]
    length2 = dx * dx + dy * dy
    out[:, 2] = dx
    out[:, 3] = dy
    out[:, 4] = np.where(length2 > 0.0, length2, 1.0)
    return out


def _object_table(geometry: Geometry, extra: FloatArray) -> FloatArray:
    """(K + X + M, 6) rows of the geometry's circles, the ``extra`` discs (X, 3), then the
    geometry's segments, numbered like ``_StaticPairs.obj`` (the static rows are memoized)."""
    memo = _memo(geometry)
    if memo.table is None:
        memo.table = np.concatenate(
            [_disc_rows(geometry.circles), _segment_rows(geometry.segments)]
        )
    if len(extra) == 0:
        return memo.table
    k = len(geometry.circles)
    return np.concatenate([memo.table[:k], _disc_rows(extra), memo.table[k:]])


def _static_search(  # noqa: PLR0917 - internal
    arcs: _Arcs,
    pairs: _StaticPairs,
    gap0: FloatArray,
    hidx: IntArray,
    t0: float,
    t1: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Contact times of the H bodies ``hidx`` (sorted) that are blocked by a static pair at
    the substep's end ``t1``, each along its own arc from ``t0``: the last free sample time
    ``lo`` (H,), the poses (H, 3) there (heading wrapped), and the gaps (P,) of ``pairs``
    (the pairs of those bodies, with their gaps ``gap0`` (P, 1) at ``t0``) at the first
    blocked sample ``hi`` of their body.

    The search: rounds of evenly spaced samples, each narrowing a body's bracket to the first
    blocked sample (the same monotone assumption as bisection). A body already blocked at the
    first sample of every round (typically one pushing against what it touches) ends at
    ``lo = t0``, ``hi`` = the third such sample: those few times are the same for every body
    (all start from [t0, t1]), so they are tested first for all at once (with ``t0`` itself,
    for the poses), and only the other bodies run the full search. Both give the same
    brackets, bit for bit; every position is the same elementwise arc evaluation as
    :meth:`_Arcs.pose`.
    """
    h = len(hidx)
    row_of = np.zeros(int(hidx[-1]) + 1, dtype=np.intp)
    row_of[hidx] = np.arange(h)
    prow = row_of[pairs.body]
    along = arcs.along(hidx)
    chain = _first_samples(t0, t1)
    x, y, head = along.at(np.append(chain, t0)[None, :])
    g_chain = pairs.gaps(x[prow, :-1], y[prow, :-1])
    bad_chain = np.zeros((h, _SEARCH_ROUNDS), dtype=np.bool_)
    rows, cols = np.nonzero(_blocked(g_chain, gap0))
    bad_chain[prow[rows], cols] = True
    rest = np.flatnonzero(~bad_chain.all(axis=1))
    if len(rest) == 0:
        return np.full(h, t0), _pose_columns(x[:, -1], y[:, -1], head[:, -1]), g_chain[:, -1]
    lo = np.full(h, t0)
    hi = np.full(h, chain[-1])
    lo[rest], hi[rest] = _static_brackets(along, pairs, gap0, prow, rest, t0, t1)
    # Poses at ``lo`` and positions at ``hi`` of every body, in one evaluation.
    x, y, head = along.at(np.column_stack([lo, hi]))
    g_hi = pairs.gaps(x[prow, 1:], y[prow, 1:])[:, 0]
    return lo, _pose_columns(x[:, 0], y[:, 0], head[:, 0]), g_hi


def _static_brackets(  # noqa: PLR0917 - internal
    along: _Along,
    pairs: _StaticPairs,
    gap0: FloatArray,
    prow: IntArray,
    rest: IntArray,
    t0: float,
    t1: float,
) -> tuple[FloatArray, FloatArray]:
    """The full search of :func:`_static_search` for its bodies ``rest`` (rows of ``along``;
    ``prow`` (P,) the row of each pair's body): the final brackets ``(lo, hi)`` (R,)."""
    in_rest = np.zeros(len(along.x), dtype=np.bool_)
    in_rest[rest] = True
    rest_rows = np.flatnonzero(in_rest[prow])
    rpairs = pairs.take(rest_rows)
    r_gap0 = gap0[rest_rows]
    r_row_of = np.zeros(len(along.x), dtype=np.intp)
    r_row_of[rest] = np.arange(len(rest))
    r_prow = r_row_of[prow[rest_rows]]
    r_along = along.take(rest)
    frac = np.arange(1, _SEARCH_SAMPLES + 1) / (_SEARCH_SAMPLES + 1)
    lo = np.full(len(rest), t0)
    hi = np.full(len(rest), t1)
    k = np.arange(len(rest))
    for _ in range(_SEARCH_ROUNDS):
        # K sample times per body in one vectorized evaluation; the first blocked sample
        # brackets the contact.
        times = lo[:, None] + (hi - lo)[:, None] * frac[None, :]
        x, y, _ = r_along.at(times)
        bad_pk = _blocked(rpairs.gaps(x[r_prow], y[r_prow]), r_gap0)
        rows, cols = np.nonzero(bad_pk)
        bad_h = np.zeros((len(rest), _SEARCH_SAMPLES), dtype=np.bool_)
        bad_h[r_prow[rows], cols] = True
        any_bad = bad_h.any(axis=1)
        first = np.where(any_bad, bad_h.argmax(axis=1), _SEARCH_SAMPLES)
        new_lo = np.where(first > 0, times[k, np.maximum(first - 1, 0)], lo)
        hi = np.where(any_bad, times[k, np.minimum(first, _SEARCH_SAMPLES - 1)], hi)
        lo = new_lo
    return lo, hi


def _pose_columns(x: FloatArray, y: FloatArray, head: FloatArray) -> FloatArray:
    """(M, 3) poses from positions and unwrapped headings (M,) (heading wrapped)."""
    out = np.empty((len(x), 3))
    out[:, 0] = x
    out[:, 1] = y
    out[:, 2] = wrap_angle(head)
    return out


def _first_samples(t0: float, t1: float) -> FloatArray:
    """(rounds,) the search's bracket ends for a body (or body group) blocked at the first
    sample of every round, starting from [t0, t1]: the bracket after round r is
    [t0, out[r]] (the arithmetic of the search's sample times, so the same values)."""
    frac0 = 1.0 / (_SEARCH_SAMPLES + 1)
    out = np.empty(_SEARCH_ROUNDS)
    hi = t1
    for r in range(_SEARCH_ROUNDS):
        hi = t0 + (hi - t0) * frac0
        out[r] = hi
    return out


def _common_stop(  # noqa: PLR0917 - internal
    arcs: _Arcs,
    now: FloatArray,
    stop_all: FloatArray,
    members: IntArray,
    movable: IntArray,
    bad_pairs: IntArray,
    bad_gap0: FloatArray,
    radius: FloatArray,
    t0: float,
    t1: float,
) -> tuple[float, FloatArray | None]:
    """The common stop time in [t0, t1] of the ``movable`` bodies (each at most its own stop
    ``stop_all``) before the first contact of the ``bad_pairs`` (B, 2) (gaps ``bad_gap0`` at
    ``t0``); the other ``members`` of those pairs stay at ``now``: the last free sample time,
    and, when that is ``t0``, the movable bodies' poses (M, 3) there (else None).

    Rounds of evenly spaced common sample times narrow the bracket to the first blocked one.
    Pairs blocked at every round's first sample (bodies already pressed together) end at
    ``t0``: those few times are tested first, and the full search runs only if one is free
    (the same bracket, bit for bit).
    """
    mrow = np.zeros(len(now), dtype=np.intp)
    mrow[members] = np.arange(len(members))
    pi, pj = mrow[bad_pairs[:, 0]], mrow[bad_pairs[:, 1]]
    r_sum = (radius[bad_pairs[:, 0]] + radius[bad_pairs[:, 1]])[:, None]
    gap0 = bad_gap0[:, None]
    mov_rows = mrow[movable]
    along = arcs.along(movable)
    stop_m = stop_all[movable][:, None]
    x_now = now[members, 0][:, None]
    y_now = now[members, 1][:, None]
    all_movable = len(movable) == len(members)  # (then mov_rows is 0, 1, ...)

    def evaluate(times: FloatArray) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray]:
        """(K,) whether any pair is blocked with the movable bodies at min(own stop, t), and
        the movable bodies' positions and unwrapped headings (M, K) there."""
        stops = np.minimum(stop_m, times[None, :])
        xm, ym, head = along.at(stops)
        if all_movable:
            px, py = xm, ym
        else:
            px = np.repeat(x_now, len(times), axis=1)
            py = np.repeat(y_now, len(times), axis=1)
            px[mov_rows], py[mov_rows] = xm, ym
        gaps = np.hypot(px[pi] - px[pj], py[pi] - py[pj]) - r_sum
        out: BoolArray = np.any(_blocked(gaps, gap0), axis=0)
        return out, xm, ym, head

    # The first samples, and t0 itself (where such bodies stop: every stop is > t0).
    bad, xm, ym, head = evaluate(np.append(_first_samples(t0, t1), t0))
    if bad[:-1].all():
        return float(t0), _pose_columns(xm[:, -1], ym[:, -1], head[:, -1])
    lo_s, hi_s = float(t0), float(t1)
    frac = np.arange(1, _SEARCH_SAMPLES + 1) / (_SEARCH_SAMPLES + 1)
    for _ in range(_SEARCH_ROUNDS):
        times = lo_s + (hi_s - lo_s) * frac
        bad_k = evaluate(times)[0]
        if bad_k.any():
            first_k = int(bad_k.argmax())
            lo_s = float(times[first_k - 1]) if first_k > 0 else lo_s
            hi_s = float(times[first_k])
        else:
            lo_s = float(times[-1])
    return lo_s, None


def _point_segment(points: FloatArray, segments: FloatArray) -> FloatArray:
    """Elementwise distance (P,) from points (P, 2) to segments (P, 4)."""
    dx = segments[:, 2] - segments[:, 0]
    dy = segments[:, 3] - segments[:, 1]
    rx = points[:, 0] - segments[:, 0]
    ry = points[:, 1] - segments[:, 1]
    length2 = dx * dx + dy * dy
    u = np.minimum(
        np.maximum((rx * dx + ry * dy) / np.where(length2 > 0.0, length2, 1.0), 0.0), 1.0
    )
    out: FloatArray = np.hypot(rx - u * dx, ry - u * dy)
    return out


def _blocked(gap: FloatArray, gap0: FloatArray) -> BoolArray:
    """Overlapping, and worse than at the start of the substep (leaving an overlap is fine)."""
    out: BoolArray = (gap < 0.0) & (gap < gap0)
    return out


def _body_pairs(pose: FloatArray, reach: FloatArray, moving: BoolArray) -> IntArray:
    """Candidate body pairs (P, 2), ``i < j``, sorted, at least one moving, within reach."""
    n = len(pose)
    if n < 2:
        return np.zeros((0, 2), dtype=np.intp)
    xy = pose[:, :2]
    if n <= _DENSE_PAIRS_MAX:
        # Few bodies: one (N, N) distance table is cheaper than binning them,
        # and gives the same pairs (the bins only pre-select what this test decides).
        # Squared, with a slack far above rounding: a superset of the binned path's pairs, and
        # a pair out of reach is never blocked, so the step is the same. Outer operations on
        # contiguous columns (several times faster than broadcasting strided views).
        x = np.ascontiguousarray(xy[:, 0])
        y = np.ascontiguousarray(xy[:, 1])
        d2 = np.subtract.outer(x, x)
        d2 *= d2
        dy = np.subtract.outer(y, y)
        dy *= dy
        d2 += dy
        lim = np.add.outer(reach, reach)
        lim += 1e-9
        lim *= lim
        close = d2 <= lim
        close &= np.logical_or.outer(moving, moving)
        flat = np.flatnonzero(close)
        i = flat // n
        j = flat - i * n
        upper = i < j
        return np.column_stack([i[upper], j[upper]])
    # Cells for the typical reach; the few bodies reaching further, if any, are paired with
    # every body (so that one fast body does not widen everyone's cells).
    typical = _typical_reach(reach)
    a, b = neighbour_pairs(xy, 2.0 * typical)
    far = np.flatnonzero(reach > typical)
    if len(far):
        fa = np.repeat(far, n)
        fb = np.tile(np.arange(n), len(far))
        a, b = np.concatenate([a, fa[fa != fb]]), np.concatenate([b, fb[fa != fb]])
    keep = (moving[a] | moving[b]) & (np.hypot(*(xy[a] - xy[b]).T) <= reach[a] + reach[b])
    a, b = a[keep], b[keep]
    code = np.minimum(a, b) * n + np.maximum(a, b)
    # Without far bodies each pair comes once: sorting the codes orders the pairs (i, j)
    # lexicographically; with them, a pair can come twice.
    code = np.unique(code) if len(far) else np.sort(code)
    return np.column_stack([code // n, code % n])


def _typical_reach(reach: FloatArray) -> float:
    """The largest reach (N,) m, unless a few bodies reach much further than the mean: then
    ``_FAR_FACTOR`` × the mean (the culling treats those few apart)."""
    return min(float(reach.max()), _FAR_FACTOR * float(reach.mean()))


def _static_bins(geometry: Geometry, reach_m: float) -> tuple[Grid, float]:
    """A grid of the geometry's circles (items 0..K−1) and segments (items K..), their boxes
    dilated by at least ``reach_m`` (+ a slack far above rounding), so that one cell lookup per
    body centre (:meth:`Grid.query_points`) finds every static object within that reach.

    Built once per geometry and dilation, a power of two (a few dilations serve every step),
    with cells twice the dilation; memoized (the geometry is immutable). Returns the grid and
    its dilation.
    """
    dilation = 2.0 ** math.ceil(math.log2(max(reach_m + _BINS_SLACK_M, _BINS_MIN_M)))
    per_geometry = _memo(geometry).bins
    grid = per_geometry.get(dilation)
    if grid is None:
        c, seg = geometry.circles, geometry.segments
        lo = np.concatenate([c[:, :2] - c[:, 2:3], np.minimum(seg[:, :2], seg[:, 2:])])
        hi = np.concatenate([c[:, :2] + c[:, 2:3], np.maximum(seg[:, :2], seg[:, 2:])])
        grid = Grid(lo - dilation, hi + dilation, cell_m=2.0 * dilation)
        per_geometry[dilation] = grid
    return grid, dilation


def _static_candidates(
    geometry: Geometry, x: FloatArray, y: FloatArray, reach: FloatArray
) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """``(body, circle)`` and ``(body, segment)`` index pairs of every static object within
    ``reach`` (P,) + 1e-9 m of the points ``(x, y)`` (P,), and possibly a few a rounding's
    width further (segments compared like :func:`~zenfleet_world.geometry.close_segments`).

    Candidates of one cell lookup per point (:func:`_static_bins`), then the exact test, so
    that only pairs that could block are carried through the step's gap evaluations. The
    bins are dilated for the typical reach (:func:`_typical_reach`): the few points reaching
    further, if any, query the geometry's culling grids with their own boxes instead, so that
    one fast body does not widen everyone's candidates.
    """
    k = len(geometry.circles)
    xy = np.column_stack([x, y])
    grid, dilation = _static_bins(geometry, _typical_reach(reach))
    far = reach + _BINS_SLACK_M > dilation
    if far.any():
        ni, fi = np.flatnonzero(~far), np.flatnonzero(far)
        q, item = grid.query_points(xy[ni])
        box_lo, box_hi = xy[fi] - reach[fi, None], xy[fi] + reach[fi, None]
        q_fc, fc = geometry.circle_grid.query(box_lo, box_hi)
        q_fs, fs = geometry.segment_grid.query(box_lo, box_hi)
        q = np.concatenate([ni[q], fi[q_fc], fi[q_fs]])
        item = np.concatenate([item, fc, k + fs])
    else:
        q, item = grid.query_points(xy)
    # The exact test for both kinds at once: the object rows (circles, then segments, as the
    # bins number them) give the distance to each object's edge.
    rows = _StaticPairs(q, item, _object_table(geometry, _NO_DISCS)[item])
    near = rows.gaps(x[q][:, None], y[q][:, None])[:, 0] <= reach[q] + 2e-9
    q, item = q[near], item[near]
    is_circle = item < k
    return q[is_circle], item[is_circle], q[~is_circle], item[~is_circle] - k


def _pair_gaps(pose: FloatArray, radius: FloatArray, pairs: IntArray) -> FloatArray:
    """Gaps (P,) m between the body discs of each candidate pair."""
    i, j = pairs[:, 0], pairs[:, 1]
    out: FloatArray = np.hypot(pose[i, 0] - pose[j, 0], pose[i, 1] - pose[j, 1]) - (
        radius[i] + radius[j]
    )
    return out


def _pair_gaps_2(
    a: FloatArray, b: FloatArray, radius: FloatArray, pairs: IntArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`_pair_gaps` at poses ``a`` and at poses ``b`` (N, >= 2), in one evaluation."""
    i, j = pairs[:, 0], pairs[:, 1]
    xy = np.stack([a[:, :2], b[:, :2]], axis=1)  # (N, 2 instants, 2)
    d = xy[i] - xy[j]
    out = np.hypot(d[..., 0], d[..., 1]) - (radius[i] + radius[j])[:, None]
    return out[:, 0], out[:, 1]


def _contact_order(item: tuple[int, str | int]) -> tuple[int, int, str, int]:
    """Static contacts first (by label), then body pairs (by the other body), per body."""
    body, other = item
    if isinstance(other, str):
        return (body, 0, other, 0)
    return (body, 1, "", other)


def _first_per_body(body: IntArray, gap: FloatArray, obj: IntArray) -> tuple[IntArray, IntArray]:
    """For each body among ``body``, the row with the smallest gap (ties: smallest obj)."""
    order = np.lexsort((obj, gap, body))
    by_body = body[order]
    # The start of each body's run (np.unique(..., return_index=True) without its sort).
    first = np.flatnonzero(np.concatenate([[True], by_body[1:] != by_body[:-1]]))
    return by_body[first], order[first]


def step_bodies(  # noqa: PLR0917 - positional order of the documented API
    geometry: Geometry,
    pose: FloatArray,
    wheels: FloatArray,
    radius_m: FloatArray,
    wheel_base_m: FloatArray,
    dt_s: float,
    *,
    frozen: BoolArray | None = None,
    extra_circles: FloatArray | None = None,
    extra_labels: tuple[str, ...] = (),
    near: Proximity | None = None,
) -> StepResult:
    """Move N bodies for ``dt_s`` along their eq. 1 arcs, stopping each at contact.

    pose (N, 3), wheels (N, 2) ``[vR, vL]`` m/s (already clamped), radius_m (N,), wheel_base_m
    (N,); ``frozen`` (N,) bool marks bodies that do not move (obstacles for the others);
    ``extra_circles`` (K, 3) ``[x, y, r]`` further static discs for this step (the movers at
    this tick), named by ``extra_labels`` in contacts. ``near``: the
    :func:`~zenfleet_world.geometry.proximity` of these bodies (at ``pose``) and extra discs,
    if the caller has it (small scenes: candidate pairs come from it; the step is the same
    with or without it).

    The step is split into equal substeps so that no body moves more than half its radius in
    one (no tunnelling through zero-thickness walls). Within a substep, a body whose arc would
    overlap a static circle, segment, polygon edge or extra disc stops where it touches
    (bisection along its own arc); then bodies whose new positions would overlap are stopped at
    the common time of first contact (bisection over the substep's time), repeated until no
    pair overlaps. A body that stops stays stopped for the rest of the step. Overlap is tested
    at substep ends, so a body grazing the tip of a segment may dip into it by at most ~3 % of
    its radius mid-substep; it can never cross a wall. Only pairs within reach of a body's
    move (found in cell bins, or in dense distance tables for small scenes) are tested.
    Deterministic: no randomness, fixed order; the result does not depend on which culling
    path found the pairs (each finds a superset of the pairs that can block).
    """
    pose = np.array(pose, dtype=np.float64).reshape(-1, 3)
    n = len(pose)
    wheels = np.asarray(wheels, dtype=np.float64).reshape(n, 2)
    radius = np.asarray(radius_m, dtype=np.float64).reshape(n)
    base = np.asarray(wheel_base_m, dtype=np.float64).reshape(n)
    fixed = np.zeros(n, dtype=np.bool_) if frozen is None else np.asarray(frozen, dtype=np.bool_)
    contact = np.zeros(n, dtype=np.bool_)
    contacts: list[tuple[int, str | int]] = []
    moving = ~fixed & ((wheels[:, 0] != 0.0) | (wheels[:, 1] != 0.0))
    if n == 0 or not moving.any() or dt_s <= 0.0:
        return StepResult(pose=pose, contact=contact, contacts=contacts)

    extra = np.zeros((0, 3)) if extra_circles is None else np.asarray(extra_circles).reshape(-1, 3)
    path_m = 0.5 * np.abs(wheels[:, 0] + wheels[:, 1]) * dt_s
    reach = np.where(moving, path_m, 0.0) + radius + 1e-9
    mi = np.flatnonzero(moving)
    if near is not None and len(near.disc_d2) == n:
        # The instant's proximity tables (shared with the sensors): static circles, movers
        # and segments with one limit each, a superset of the pairs within reach (any
        # superset gives the same step: a pair out of reach is never blocked).
        k_static = near.n_static
        reach_max = float(reach.max())
        lim_disc = reach_max + float(near.disc_r.max()) + 1e-9
        lim_body = 2.0 * reach_max + 1e-9
        q_all, c_all, d2_all = near.disc_pairs(max(lim_disc, lim_body))
        is_body = (c_all >= k_static) & (c_all < k_static + n)
        static_col = ~is_body & moving[q_all] & (d2_all <= lim_disc * lim_disc)
        cb = q_all[static_col]
        c_sel = c_all[static_col]
        # Columns: static circles, then (skipping the bodies) the movers, as in
        # ``_object_table``.
        cc = np.where(c_sel < k_static, c_sel, c_sel - n)
        q_s, sg = near.segment_pairs(float(reach.max()) + 2e-9)
        seg_keep = moving[q_s]
        sb, sg = q_s[seg_keep], sg[seg_keep]
        # Body pairs i < j, either moving (row-major, so sorted as _body_pairs'), from the
        # table's (symmetric) body block with a limit of twice the largest reach.
        bi = q_all[is_body]
        bj = c_all[is_body] - k_static
        keep_b = (bi < bj) & (moving[bi] | moving[bj]) & (d2_all[is_body] <= lim_body * lim_body)
        body_pairs = np.column_stack([bi[keep_b], bj[keep_b]])
    elif len(mi) * (len(geometry.circles) + len(geometry.segments)) <= _DENSE_STATIC_MAX:
        # Small scenes: dense distance tables instead of the bins. Any superset of the
        # pairs within reach gives the same step (a pair out of reach is never blocked).
        q_c, cc = close_discs(pose[mi, 0], pose[mi, 1], reach[mi], geometry.circles)
        q_s, sg = close_segments(pose[mi, 0], pose[mi, 1], reach[mi], geometry.segments)
    else:
        q_c, cc, q_s, sg = _static_candidates(geometry, pose[mi, 0], pose[mi, 1], reach[mi])
    if near is None or len(near.disc_d2) != n:
        cb = mi[q_c]
        if len(extra):
            close = np.hypot(
                pose[mi, None, 0] - extra[None, :, 0], pose[mi, None, 1] - extra[None, :, 1]
            ) <= (reach[mi, None] + extra[None, :, 2])
            eb, ek = np.nonzero(close)
            cb = np.concatenate([cb, mi[eb]])
            cc = np.concatenate([cc, len(geometry.circles) + ek])
        sb = mi[q_s]
        body_pairs = _body_pairs(pose, reach, moving)
    n_discs = len(geometry.circles) + len(extra)
    pairs_all = _StaticPairs.build(
        _object_table(geometry, extra),
        radius,
        np.concatenate([cb, sb]),
        np.concatenate([cc, n_discs + sg]),
    )

    ratio = np.where(moving, path_m / (_SUBSTEP_FRACTION * radius), 0.0)
    n_sub = max(1, math.ceil(float(ratio.max())))

    arcs = _Arcs(pose, wheels, base)
    at = arcs.pose

    cur = pose.copy()
    active = moving.copy()
    seen_pairs: set[tuple[int, ...]] = set()
    for s in range(n_sub):
        if not active.any():
            break
        t0 = dt_s * s / n_sub
        t1 = dt_s if s == n_sub - 1 else dt_s * (s + 1) / n_sub
        idx = np.flatnonzero(active)

        # --- static obstacles: each body on its own arc --------------------------------------
        # In the first substep every moving body is active: all the pairs.
        pairs = pairs_all if s == 0 else pairs_all.subset(active)[0]
        t_stop = np.full(n, t1)
        # Poses at the substep's end, kept for the bodies that do not stop (elementwise the
        # same values as evaluating them again at their stop time t1).
        end_pose = at(None if len(idx) == n else idx, t1)
        # Gaps at the start and at the end of the substep in one evaluation (elementwise the
        # same arithmetic as evaluating each instant alone).
        both = np.repeat(cur[:, None, :2], 2, axis=1)
        both[idx, 1] = end_pose[:, :2]
        at_pairs = both[pairs.body]
        gap_both = pairs.gaps(at_pairs[..., 0], at_pairs[..., 1])
        gap0 = gap_both[:, 0]
        hit = pairs.blocked_bodies(n, _blocked(gap_both[:, 1], gap0))
        any_hit = bool(hit.any())
        if any_hit:
            static_label = np.full(n, -1, dtype=np.intp)
            hidx = np.flatnonzero(hit)
            hpairs, rows = pairs.subset(hit)
            lo_h, pose_lo, g_hi = _static_search(arcs, hpairs, gap0[rows, None], hidx, t0, t1)
            bad = _blocked(g_hi, gap0[rows])
            bodies, rows_first = _first_per_body(hpairs.body[bad], g_hi[bad], hpairs.obj[bad])
            static_label[bodies] = hpairs.obj[bad][rows_first]
            t_stop[hidx] = lo_h

        # --- body pairs: common time of first contact ----------------------------------------
        # Each moving body follows its arc up to its stop time; every other body stays put.
        stop_all = np.full(n, t0)
        stop_all[idx] = t_stop[idx]
        # Pair gaps at the substep's start, and (below, first round) at the stop poses.
        pair_gap0 = np.zeros(0)
        body_stopped = np.zeros(n, dtype=np.bool_)

        # Poses at each body's stop time; after a round only the bodies whose stop changed
        # are integrated again (the arc is elementwise, so this equals a full recompute).
        now = cur.copy()
        now[idx] = end_pose
        if any_hit:
            now[hidx] = pose_lo

        for _round in range(4 * n + 4 if len(body_pairs) else 0):
            if _round == 0:
                # Start and stop gaps in one evaluation (elementwise as ``_pair_gaps``).
                pair_gap0, gap_now = _pair_gaps_2(cur, now, radius, body_pairs)
            else:
                gap_now = _pair_gaps(now, radius, body_pairs)
            bad_mask = _blocked(gap_now, pair_gap0)
            bad_pairs = body_pairs[bad_mask]
            if len(bad_pairs) == 0:
                break
            bad_gap0 = pair_gap0[bad_mask]
            # Sorted distinct bodies of the bad pairs (np.unique, without its sort).
            member_mask = np.zeros(n, dtype=np.bool_)
            member_mask[bad_pairs.reshape(-1)] = True
            members = np.flatnonzero(member_mask)
            movable = members[stop_all[members] > t0]
            if _round >= 2 * n + 2 or len(movable) == 0:
                # Fallback that always terminates: put the offenders back where they started.
                stop_all[members] = t0
                changed = members[active[members]]
                now[changed] = at(changed, stop_all[changed])
            else:
                lo_s, pose_s = _common_stop(
                    arcs, now, stop_all, members, movable, bad_pairs, bad_gap0, radius, t0, t1
                )
                stop_all[movable] = np.minimum(stop_all[movable], lo_s)
                now[movable] = at(movable, stop_all[movable]) if pose_s is None else pose_s
            body_stopped[members] = True
            # (Distinct pairs within a round: only earlier rounds and substeps can repeat one.)
            fresh = [p for p in map(tuple, bad_pairs.tolist()) if p not in seen_pairs]
            seen_pairs.update(fresh)
            contacts.extend(fresh)

        # --- commit the substep --------------------------------------------------------------
        t_final = stop_all[idx]
        if len(idx) == n:
            cur = now
        else:
            cur[idx] = now[idx]
        # Only the bodies that hit something static and kept that stop time get a contact.
        if any_hit:
            touched = idx[(static_label[idx] >= 0) & (t_final >= t_stop[idx])]
            labels = geometry.circle_labels + tuple(extra_labels) + geometry.segment_labels
            contacts.extend(
                (i, labels[label])
                for i, label in zip(touched.tolist(), static_label[touched].tolist(), strict=True)
            )
            contact[touched] = True
        contact |= body_stopped
        if s < n_sub - 1:
            active[idx] = (t_final >= t1) & ~body_stopped[idx]

    contacts.sort(key=_contact_order)
    return StepResult(pose=cur, contact=contact, contacts=contacts)
