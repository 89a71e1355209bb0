"""Whether a polygon's outline crosses itself (pure, vectorized): the scenario loader refuses
such a polygon, whose inside the physics and the sensors could not agree on."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

#: Edge pairs compared at once (rows × all edges), to bound memory for 4096-point polygons.
_ROWS = 256


def _orient(
    a: npt.NDArray[np.complex128], b: npt.NDArray[np.complex128], c: npt.NDArray[np.complex128]
) -> npt.NDArray[np.float64]:
    """The sign of the turn a → b → c (points x + iy; > 0 left, < 0 right, 0 collinear)."""
    return np.sign(((b - a).conj() * (c - a)).imag)


def self_crossing(points: Sequence[tuple[float, float]]) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of edges that meet although they are not neighbours (edge
    i runs from point i to point i + 1, the last back to point 0), else None. Touching counts:
    a vertex on another edge, or collinear edges that overlap. A point repeating the one
    before it adds no edge (the indices are still the given points')."""
    given = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    kept = np.flatnonzero(np.any(given != np.roll(given, 1, axis=0), axis=1))
    p = given[kept]
    n = len(p)
    if n < 4:
        return None  # a triangle's edges are all neighbours
    start_pts = p[:, 0] + 1j * p[:, 1]  # edge k: start_pts[k] → end_pts[k]
    end_pts = np.roll(start_pts, -1)
    index = np.arange(n)
    for start in range(0, n, _ROWS):
        rows = slice(start, min(n, start + _ROWS))
        a, b = start_pts[rows, None], end_pts[rows, None]
        o1 = _orient(a, b, start_pts)
        o2 = _orient(a, b, end_pts)
        o3 = _orient(start_pts, end_pts, a)
        o4 = _orient(start_pts, end_pts, b)
        boxes = np.ones(o1.shape, dtype=bool)
        for part in (np.real, np.imag):
            lo, hi = np.minimum(part(a), part(b)), np.maximum(part(a), part(b))
            lo_all = np.minimum(part(start_pts), part(end_pts))
            hi_all = np.maximum(part(start_pts), part(end_pts))
            boxes &= (lo <= hi_all) & (lo_all <= hi)
        i = index[rows, None]
        apart = (index[None, :] > i + 1) & ~((i == 0) & (index[None, :] == n - 1))
        meet = (o1 * o2 <= 0) & (o3 * o4 <= 0) & boxes & apart
        hits = np.argwhere(meet)
        if len(hits):
            row, col = hits[0]
            return int(kept[start + row]), int(kept[col])
    return None
