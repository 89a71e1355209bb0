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
