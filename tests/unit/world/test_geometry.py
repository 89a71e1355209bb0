"""Geometry arrays built from a scenario, and the vectorized distance queries."""

from __future__ import annotations

import numpy as np
import pytest

from zenfleet_world.geometry import (
    build_geometry,
    inside_polygons,
    point_segment_distances,
    polygon_signed_distances,
    proximity,
)
from zenfleet_world.scenario import parse_scenario

TEXT = """
name = "g"
[world]
size = [10.0, 6.0]
[[obstacles]]
type = "segment"
start = [6.0, 0.0]
end = [6.0, 3.0]
[[obstacles]]
type = "circle"
center = [4.0, 4.0]
radius = 0.5
[[obstacles]]
type = "polygon"
points = [[8.0, 4.0], [9.0, 4.0], [9.0, 5.0], [8.0, 5.0]]
[[obstacles]]
type = "polygon"
points = [[1.0, 4.0], [2.0, 4.0], [1.5, 5.0]]
"""


def test_arrays_and_labels() -> None:
    g = build_geometry(parse_scenario(TEXT, source="g.toml"))
    assert g.circles.tolist() == [[4.0, 4.0, 0.5]]
    assert g.circle_labels == ("obstacle:1",)
    assert g.segments.shape == (4 + 1 + 4 + 3, 4)
    assert g.segments[:4].tolist() == [
        [0.0, 0.0, 10.0, 0.0],
        [10.0, 0.0, 10.0, 6.0],
        [10.0, 6.0, 0.0, 6.0],
        [0.0, 6.0, 0.0, 0.0],
    ]
    assert (
        g.segment_labels
        == ("wall",) * 4 + ("obstacle:0",) + ("obstacle:2",) * 4 + ("obstacle:3",) * 3
    )
    assert g.free_segments.shape == (5, 4)
    assert g.free_segment_labels == ("wall",) * 4 + ("obstacle:0",)
    assert np.array_equal(g.segments[5:], g.polygon_edges)
    assert g.polygon_edge_starts.tolist() == [0, 4]
    assert g.polygon_labels == ("obstacle:2", "obstacle:3")
    assert [p.shape for p in g.polygons] == [(4, 2), (3, 2)]
    with pytest.raises(ValueError, match="read-only"):
        g.circles[0, 0] = 1.0


def test_queries() -> None:
    g = build_geometry(parse_scenario(TEXT, source="g.toml"))
    points = np.array([[8.5, 4.5], [1.5, 4.2], [5.0, 1.0], [8.5, 3.0]])
    assert inside_polygons(g, points).tolist() == [
        [True, False],
        [False, True],
        [False, False],
        [False, False],
    ]
    signed = polygon_signed_distances(g, points)
    assert signed[0, 0] == pytest.approx(-0.5)
    assert signed[3, 0] == pytest.approx(1.0)
    d = point_segment_distances(np.array([[5.0, 1.0], [6.0, 4.0]]), g.free_segments)
    assert d[:, 4].tolist() == pytest.approx([1.0, 1.0])
    assert d[0, :4].tolist() == pytest.approx([1.0, 5.0, 5.0, 5.0])


def test_proximity_tables_and_disc_pairs_do_not_depend_on_the_order_of_questions() -> None:
    rng = np.random.default_rng(7)
    text = 'name = "t"\n[world]\nsize = [10.0, 8.0]\n' + "".join(
        f'[[obstacles]]\ntype = "circle"\ncenter = [{x}, {y}]\nradius = 0.3\n'
        for x, y in rng.uniform(0.5, 7.5, size=(15, 2))
    )
    geometry = build_geometry(parse_scenario(text, source="t.toml"))
    xy = rng.uniform(0.0, 8.0, size=(12, 2))
    radius = np.full(12, 0.2)
    movers = np.array([[4.0, 4.0, 0.5]])
    near = proximity(geometry, xy, radius, movers)
    centres = np.concatenate([geometry.circles[:, :2], xy, movers[:, :2]])
    want = ((xy[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    assert np.allclose(near.disc_d2, want, rtol=0, atol=1e-12)
    assert near.segment_d2 == pytest.approx(point_segment_distances(xy, geometry.segments) ** 2)
    limits = [3.0, 0.5, 2.0, 5.0, 1.0, 1.0]
    answers = [near.disc_pairs(limit) for limit in limits]
    fresh = [proximity(geometry, xy, radius, movers).disc_pairs(limit) for limit in limits]
    for (r1, c1, v1), (r2, c2, v2), limit in zip(answers, fresh, limits, strict=True):
        assert r1.tolist() == r2.tolist() and c1.tolist() == c2.tolist()
        assert v1.tolist() == v2.tolist()
        assert v1.tolist() == near.disc_d2[r1, c1].tolist()
        assert np.array_equal(np.flatnonzero(near.disc_d2 <= limit * limit), r1 * 28 + c1)
    assert 0 < len(answers[1][0]) < len(answers[0][0])
