"""The culling grid returns every item whose box meets a query box (a superset, never less)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_world.spatial import Grid, expand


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
