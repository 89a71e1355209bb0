"""The culling grid returns every item whose box meets a query box (a superset, never less)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_world.spatial import Grid, expand, neighbour_pairs


def test_expand() -> None:
    row, pos = expand(np.array([5, 0, 9]), np.array([2, 0, 3]))
    assert row.tolist() == [0, 0, 2, 2, 2]
    assert pos.tolist() == [5, 6, 9, 10, 11]


@settings(max_examples=120, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_items=st.integers(0, 60),
    n_queries=st.integers(0, 30),
    cell=st.floats(0.05, 20.0),
    spread=st.floats(0.1, 200.0),
)
def test_queries_find_every_overlapping_item(
    seed: int, n_items: int, n_queries: int, cell: float, spread: float
) -> None:
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-spread, spread, (n_items, 2))
    hi = lo + rng.uniform(0.0, spread / 3, (n_items, 2))
    grid = Grid(lo, hi, cell_m=cell)
    qlo = rng.uniform(-1.5 * spread, 1.5 * spread, (n_queries, 2))
    qhi = qlo + rng.uniform(0.0, spread / 2, (n_queries, 2))
    q, item = grid.query(qlo, qhi)
    found = set(zip(q.tolist(), item.tolist(), strict=True))
    for i in range(n_queries):
        for k in range(n_items):
            meets = np.all(lo[k] <= qhi[i]) and np.all(qlo[i] <= hi[k])
            if meets:
                assert (i, k) in found
    # query_points on a grid of boxes dilated by r finds every item within r (box sense).
    r = spread / 10
    dilated = Grid(lo - r, hi + r, cell_m=cell)
    pts = rng.uniform(-1.5 * spread, 1.5 * spread, (n_queries, 2))
    q, item = dilated.query_points(pts)
    found = set(zip(q.tolist(), item.tolist(), strict=True))
    for i in range(n_queries):
        for k in range(n_items):
            if np.all(lo[k] - r <= pts[i]) and np.all(pts[i] <= hi[k] + r):
                assert (i, k) in found


@pytest.mark.parametrize(
    ("n", "distance_m", "spread_m"),
    [(2, 1.0, 3.0), (300, 0.7, 20.0), (50, 5.0, 4.0), (200, 1e-3, 1e6)],
)
def test_neighbour_pairs_holds_every_close_pair_once_and_no_point_with_itself(
    n: int, distance_m: float, spread_m: float
) -> None:
    rng = np.random.default_rng(n)
    xy = rng.uniform(-spread_m, spread_m, (n, 2))
    xy[1] = xy[0] + 0.999999 * distance_m  # a pair just within the distance on both axes
    a, b = neighbour_pairs(xy, distance_m)
    pairs = [(min(i, j), max(i, j)) for i, j in zip(a.tolist(), b.tolist(), strict=True)]
    assert all(i != j for i, j in pairs)
    assert len(pairs) == len(set(pairs))  # each unordered pair at most once
    close = {
        (i, j)
        for i in range(n)
        for j in range(i + 1, n)
        if np.all(np.abs(xy[i] - xy[j]) <= distance_m)
    }
    assert close <= set(pairs)
    assert (0, 1) in close
    assert len(close) > 0 and len(pairs) < max(4 * len(close), 40)  # not every pair
