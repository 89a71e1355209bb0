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
    x_lo, x_hi = np.minimum(start_pts.real, end_pts.real), np.maximum(start_pts.real, end_pts.real)
    y_lo, y_hi = np.minimum(start_pts.imag, end_pts.imag), np.maximum(start_pts.imag, end_pts.imag)
    index = np.arange(n)
    for start in range(0, n, _ROWS):
        rows = slice(start, min(n, start + _ROWS))
        i = index[rows, None]
        # Broad phase: pairs whose boxes overlap, edges apart (not neighbours, j > i).
        near = (
            (index[None, :] > i + 1)
            & ~((i == 0) & (index[None, :] == n - 1))
            & (x_lo[rows, None] <= x_hi[None, :])
            & (x_lo[None, :] <= x_hi[rows, None])
            & (y_lo[rows, None] <= y_hi[None, :])
            & (y_lo[None, :] <= y_hi[rows, None])
        )
        row, col = np.nonzero(near)  # row-major: by i, then j
        if not len(row):
            continue
        ei, ej = row + start, col
        a, b, c, d = start_pts[ei], end_pts[ei], start_pts[ej], end_pts[ej]
        meet = (_orient(a, b, c) * _orient(a, b, d) <= 0) & (
            _orient(c, d, a) * _orient(c, d, b) <= 0
        )
        hits = np.flatnonzero(meet)
        if len(hits):
            k = hits[0]
            return int(kept[ei[k]]), int(kept[ej[k]])
    return None
