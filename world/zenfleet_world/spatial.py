"""A uniform grid over axis-aligned boxes, for culling candidate pairs (pure numpy).

Items (circles, segments, polygons, bodies) are binned into every cell their bounding box
touches; a query box returns every ``(query, item)`` pair whose cells meet. An item spanning
several cells can come back more than once for one query: callers reduce with ``min`` or
``any``, for which duplicates are harmless, so no de-duplication pass is paid for.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

__all__ = ["Grid", "expand", "neighbour_pairs"]

#: Upper bound on cells per axis, so that a huge arena with a small cell stays cheap.
_MAX_CELLS_PER_AXIS: Final = 512
#: Largest number of cells per axis when binning points (:func:`neighbour_pairs`).
_MAX_NEIGHBOUR_CELLS: Final = 1 << 20


def expand(starts: IntArray, counts: IntArray) -> tuple[IntArray, IntArray]:
    """CSR expansion: for each row r, ``counts[r]`` consecutive positions from ``starts[r]``.

    Returns ``(row, position)`` arrays of length ``counts.sum()``, row-major.
    """
    counts = np.asarray(counts, dtype=np.intp)
    total = int(counts.sum())
    row = np.repeat(np.arange(len(counts), dtype=np.intp), counts)
    if total == 0:
        return row, np.zeros(0, dtype=np.intp)
    # One repeat of the per-row shift instead of two gathers through ``row``.
    shift = np.asarray(starts, dtype=np.intp) - (np.cumsum(counts) - counts)
    pos = np.arange(total, dtype=np.intp) + np.repeat(shift, counts)
    return row, pos


def neighbour_pairs(xy: FloatArray, distance_m: float) -> tuple[IntArray, IntArray]:
    """Index pairs ``(a, b)``, each unordered pair of points at most once and never a point
    with itself, that include every pair of points (N, 2) within ``distance_m`` per axis.

    The points are binned into square cells of (at least) that edge, so such a pair lies in
    the same cell or in neighbouring ones; each cell is matched with itself and with the four
    neighbours after it (right; and below-left, below, below-right in the next row), so every
    neighbouring pair of cells is visited once. One sort by cell code and a few
    ``searchsorted`` calls: no grid of boxes built per step.
    """
    # A margin far above the rounding of the cell arithmetic; cells are widened (still a
    # superset) if the points are so spread out that the cell codes could overflow.
    # (Reductions and arithmetic on contiguous columns: several times faster than on the
    # strided (N, 2) view.)
    x = np.ascontiguousarray(xy[:, 0])
    y = np.ascontiguousarray(xy[:, 1])
    x0, y0 = float(x.min()), float(y.min())
    extent = max(float(x.max()) - x0, float(y.max()) - y0)
    cell = max(distance_m * (1.0 + 1e-9) + 1e-9, extent / _MAX_NEIGHBOUR_CELLS)
    cx = np.floor((x - x0) / cell).astype(np.intp)
    cy = np.floor((y - y0) / cell).astype(np.intp)
    # One empty column on each side, so that the neighbours of a row's first or last cell
    # never wrap into another row's cells.
    width = int(cx.max()) + 3
    code = cy * width + cx + 1
    # Any order by code will do (each pair is still visited once); small codes sort as
    # uint16, numpy's radix sort (several times faster than sorting intp).
    small = (int(cy.max()) + 1) * width <= 1 << 16
    order = np.argsort(code.astype(np.uint16) if small else code, kind="stable")
    sorted_code = code[order]
    n = len(xy)
    # Same cell (the points after this one) and the right neighbour: one contiguous run of
    # codes; the three cells of the next row: another.
    # (Integer codes: the first position of code c is the end of the run of codes <= c - 1,
    # so one searchsorted answers all three bounds.)
    bounds = np.searchsorted(
        sorted_code,
        np.concatenate([sorted_code + 1, sorted_code + width + 1, sorted_code + width - 2]),
        side="right",
    )
    ends = bounds[: 2 * n]
    starts = np.concatenate([np.arange(1, n + 1, dtype=np.intp), bounds[2 * n :]])
    q, pos = expand(starts, ends - starts)
    return order[q % n], order[pos]


class Grid:
    """Items given by bounding boxes ``lo``, ``hi`` (K, 2) m, binned into square cells."""

    def __init__(self, lo: FloatArray, hi: FloatArray, *, cell_m: float) -> None:
        lo = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
        hi = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
        self.size = len(lo)
        self.items: IntArray = np.zeros(0, dtype=np.intp)
        self.starts: IntArray = np.zeros(2, dtype=np.intp)
        self.origin: FloatArray = np.zeros(2)
        self.cell_m = 1.0
        self.shape = (1, 1)
        if self.size == 0:
            return
        self.origin = lo.min(axis=0)
        extent = float((hi.max(axis=0) - self.origin).max())
        self.cell_m = max(float(cell_m), extent / _MAX_CELLS_PER_AXIS, 1e-6)
        c0 = self._cells(lo)
        c1 = self._cells(hi)
        nx = int(c1[:, 0].max()) + 1
        ny = int(c1[:, 1].max()) + 1
        self.shape = (nx, ny)
        width = c1[:, 0] - c0[:, 0] + 1
        counts = width * (c1[:, 1] - c0[:, 1] + 1)
        item, local = expand(np.zeros(self.size, dtype=np.intp), counts)
        cx = c0[item, 0] + local % width[item]
        cy = c0[item, 1] + local // width[item]
        cell = cy * nx + cx
        # A stable sort of small cell codes as uint16 is numpy's radix sort: same order,
        # several times faster than the merge sort of intp.
        order = np.argsort(cell.astype(np.uint16) if nx * ny <= 1 << 16 else cell, kind="stable")
        self.items = item[order]
        self.starts = np.searchsorted(cell[order], np.arange(nx * ny + 1)).astype(np.intp)

    def _cells(self, xy: FloatArray) -> IntArray:
        out: IntArray = np.floor((xy - self.origin) / self.cell_m).astype(np.intp)
        return out

    def query_points(self, xy: FloatArray) -> tuple[IntArray, IntArray]:
        """``(query, item)`` pairs of the cell holding each point (Q, 2).

        Built on boxes dilated by R, this returns every item within R (in the box sense) of
        each point with one lookup per point, instead of a box query over several cells.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.size == 0 or len(xy) == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        nx, ny = self.shape
        cf = np.floor((xy - self.origin) / self.cell_m)
        inside = (cf[:, 0] >= 0) & (cf[:, 0] < nx) & (cf[:, 1] >= 0) & (cf[:, 1] < ny)
        c = np.where(inside[:, None], cf, 0.0).astype(np.intp)
        cell = c[:, 1] * nx + c[:, 0]
        first = self.starts[cell]
        count = np.where(inside, self.starts[cell + 1] - first, 0)
        q, pos = expand(first, count)
        return q, self.items[pos]

    def query(self, lo: FloatArray, hi: FloatArray) -> tuple[IntArray, IntArray]:
        """``(query, item)`` pairs whose cells meet, for query boxes ``lo``, ``hi`` (Q, 2)."""
        lo = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
        hi = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
        if self.size == 0 or len(lo) == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        nx, ny = self.shape
        # Clamp in float first: a box far outside the grid must not overflow the int cast.
        limit = np.array([nx - 1, ny - 1], dtype=np.float64)
        c0f = np.minimum(np.maximum(np.floor((lo - self.origin) / self.cell_m), 0.0), limit)
        c1f = np.minimum(np.maximum(np.floor((hi - self.origin) / self.cell_m), -1.0), limit)
        outside = (
            (hi[:, 0] < self.origin[0])
            | (hi[:, 1] < self.origin[1])
            | (c1f[:, 0] < c0f[:, 0])
            | (c1f[:, 1] < c0f[:, 1])
        )
        c0 = c0f.astype(np.intp)
        c1 = c1f.astype(np.intp)
        width = np.where(outside, 0, c1[:, 0] - c0[:, 0] + 1)
        counts = np.where(outside, 0, width * (c1[:, 1] - c0[:, 1] + 1))
        q, local = expand(np.zeros(len(lo), dtype=np.intp), counts)
        cell = (c0[q, 1] + local // width[q]) * nx + c0[q, 0] + local % width[q]
        first = self.starts[cell]
        n_items = self.starts[cell + 1] - first
        k, pos = expand(first, n_items)
        return q[k], self.items[pos]


def cell_size_for(reach_m: float) -> float:
    """A sensible cell edge for queries of half-width ``reach_m``."""
    return max(reach_m, 1e-3) if math.isfinite(reach_m) else 1.0
