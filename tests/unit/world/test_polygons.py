from __future__ import annotations

import math

import numpy as np
import pytest

from zenfleet_world.polygons import self_crossing


@pytest.mark.parametrize(
    "points",
    [
        [(0, 0), (1, 0), (0, 1)],
        [(0, 0), (2, 0), (2, 2), (0, 2)],
        [(0, 0), (2, 0), (2, 2), (1, 0.5), (0, 2)],  # concave (a notch)
        [(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)],  # a U
        [(0, 0), (2, 0), (2, 0), (2, 2), (0, 2)],  # a repeated point adds no edge
        [(math.cos(a), math.sin(a)) for a in np.linspace(0, 2 * math.pi, 4096, endpoint=False)],
    ],
    ids=["triangle", "square", "notch", "u", "repeat", "circle-4096"],
)
def test_simple_polygons_do_not_cross(points: list[tuple[float, float]]) -> None:
    assert self_crossing(points) is None
    assert self_crossing(points[::-1]) is None  # either winding


@pytest.mark.parametrize(
    ("points", "edges"),
    [
        ([(0, 0), (2, 2), (2, 0), (0, 3)], (0, 2)),  # an asymmetric bowtie
        ([(0, 0), (2, 0), (2, 2), (1, 0), (0, 2)], (0, 2)),  # a vertex on another edge
        ([(0, 0), (4, 0), (4, 1), (3, 0), (1, 0), (1, 1)], (0, 2)),  # collinear overlap
    ],
    ids=["bowtie", "touching-vertex", "collinear"],
)
def test_crossings_are_found(points: list[tuple[float, float]], edges: tuple[int, int]) -> None:
    assert self_crossing(points) == edges


Point = tuple[float, float]


def _reference(points: list[Point]) -> tuple[int, int] | None:
    """Every pair of edges, one by one (no repeated points in the inputs below)."""

    def turn(a: Point, b: Point, c: Point) -> float:
        return float(np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])))

    def boxes_meet(a: Point, b: Point, c: Point, d: Point) -> bool:
        return all(
            min(a[k], b[k]) <= max(c[k], d[k]) and min(c[k], d[k]) <= max(a[k], b[k])
            for k in (0, 1)
        )

    n = len(points)
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            a, b, c, d = points[i], points[(i + 1) % n], points[j], points[(j + 1) % n]
            if (
                turn(a, b, c) * turn(a, b, d) <= 0
                and turn(c, d, a) * turn(c, d, b) <= 0
                and boxes_meet(a, b, c, d)
            ):
                return i, j
    return None


def test_it_agrees_with_every_pair_compared_one_by_one() -> None:
    rng = np.random.default_rng(7)
    found = 0
    for _ in range(300):
        n = int(rng.integers(4, 12))
        points = [(float(x), float(y)) for x, y in rng.integers(0, 6, size=(n, 2))]
        if any(points[k] == points[k - 1] for k in range(n)):
            continue
        expected = _reference(points)
        found += expected is not None
        assert self_crossing(points) == expected, points
    assert found > 50  # integer grids: plenty of crossings and touchings among them
