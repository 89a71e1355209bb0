"""Static geometry of a scenario as numpy arrays, plus vectorized distance queries.

Built once per scenario by :func:`build_geometry`; physics and sensors only read it. Every
array is read-only. Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

from zenfleet_world.scenario import CircleObstacle, PolygonObstacle, Scenario, SegmentObstacle
from zenfleet_world.spatial import Grid

__all__ = [
    "DENSE_PAIRS_MAX",
    "WALL_LABEL",
    "FloatArray",
    "Geometry",
    "IntArray",
    "Proximity",
    "build_geometry",
    "close_discs",
    "close_segments",
    "inside_polygons",
    "is_small",
    "point_segment_distances",
    "polygon_signed_distances",
    "proximity",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]

#: Label of the four arena border walls.
WALL_LABEL = "wall"


#: Extra dilation (m) of the sense grids beyond their reach, so that a candidate the culling
#: tests keep (they allow a 1e-9 m rounding margin) is always in the looked-up cell.
SENSE_GRID_SLACK_M: Final = 1e-6


def _obstacle_label(index: int) -> str:
    return f"obstacle:{index}"


def _frozen(array: npt.ArrayLike, shape_tail: tuple[int, ...]) -> FloatArray:
    """A read-only float64 copy of shape (-1, *shape_tail)."""
    out: FloatArray = np.array(array, dtype=np.float64).reshape((-1, *shape_tail))
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class Geometry:
    """Static obstacles of one scenario (read-only arrays, metres).

    - ``circles`` (K, 3): ``[x, y, r]`` of every circle obstacle; ``circle_labels`` (K).
    - ``segments`` (M, 4): ``[x1, y1, x2, y2]``: first the ``n_walls`` arena border walls (4
      counter-clockwise from the origin, or 0 when ``world.border`` is false), then the
      segment obstacles, then every polygon's edges
      (polygon by polygon, so the last ``len(polygon_edges)`` rows equal ``polygon_edges``);
      ``segment_labels`` (M) names what each row belongs to.
    - ``polygons``: vertex array (P_i, 2) of each polygon; ``polygon_labels``.
    - ``polygon_edges`` (E, 4): edges of all polygons; polygon p's edges start at row
      ``polygon_edge_starts[p]`` (shape (n_polygons,)).

    Labels are ``"wall"`` or ``"obstacle:<i>"`` with i the obstacle's index in the scenario.
    ``cell_m`` is the edge of the culling grids ``circle_grid``, ``segment_grid`` and
    ``polygon_grid`` (bounding boxes of each kind, see :class:`zenfleet_world.spatial.Grid`).
    """

    size_m: tuple[float, float]
    circles: FloatArray
    circle_labels: tuple[str, ...]
    segments: FloatArray
    segment_labels: tuple[str, ...]
    polygons: tuple[FloatArray, ...]
    polygon_labels: tuple[str, ...]
    polygon_edges: FloatArray
    polygon_edge_starts: IntArray
    n_walls: int = 4
    cell_m: float = 2.0
    circle_grid: Grid = field(init=False, repr=False)
    segment_grid: Grid = field(init=False, repr=False)
    polygon_grid: Grid = field(init=False, repr=False)
    polygon_edge_counts: IntArray = field(init=False, repr=False)
    segment_discs: FloatArray = field(init=False, repr=False)
    #: (M,) +1 / −1 for an edge of a convex polygon whose interior lies left / right of the
    #: edge's direction, 0 for a two-sided segment (walls, thin walls, non-convex polygons).
    segment_side: FloatArray = field(init=False, repr=False)
    #: Grids of circles and segments dilated by ``sense_reach_m`` (plus a slack far above the
    #: culling tests' rounding margin), and of polygons dilated by ``body_radius_m`` (the
    #: largest body radius): one cell lookup per body centre finds every candidate within that
    #: reach (see Grid.query_points).
    sense_reach_m: float = 0.0
    body_radius_m: float = 0.0
    #: (M,) each segment's direction ``(x2 − x1, y2 − y1)`` and squared length (1 where 0).
    segment_dx: FloatArray = field(init=False, repr=False)
    segment_dy: FloatArray = field(init=False, repr=False)
    segment_safe_length2: FloatArray = field(init=False, repr=False)
    circle_sense_grid: Grid = field(init=False, repr=False)
    segment_sense_grid: Grid = field(init=False, repr=False)
    polygon_rim_grid: Grid = field(init=False, repr=False)
    #: Tables other modules derive from this geometry alone, built on first use and kept with
    #: it (the geometry never changes), by the deriving module's name.
    derived: dict[str, object] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        # Culling grids, built once per scenario (see zenfleet_world.spatial).
        c = self.circles
        object.__setattr__(
            self,
            "circle_grid",
            Grid(c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3], cell_m=self.cell_m),
        )
        s = self.segments
        object.__setattr__(
            self,
            "segment_grid",
            Grid(
                np.minimum(s[:, 0:2], s[:, 2:4]),
                np.maximum(s[:, 0:2], s[:, 2:4]),
                cell_m=self.cell_m,
            ),
        )
        lo = np.array([p.min(axis=0) for p in self.polygons]).reshape(-1, 2)
        hi = np.array([p.max(axis=0) for p in self.polygons]).reshape(-1, 2)
        object.__setattr__(self, "polygon_grid", Grid(lo, hi, cell_m=self.cell_m))
        counts = np.array([len(p) for p in self.polygons], dtype=np.intp)
        object.__setattr__(self, "polygon_edge_counts", counts)
        sdx = np.ascontiguousarray(s[:, 2] - s[:, 0])
        sdy = np.ascontiguousarray(s[:, 3] - s[:, 1])
        length2 = sdx * sdx + sdy * sdy
        object.__setattr__(self, "segment_dx", sdx)
        object.__setattr__(self, "segment_dy", sdy)
        object.__setattr__(self, "segment_safe_length2", np.where(length2 > 0.0, length2, 1.0))
        # Bounding disc of each segment: midpoint, half length (for cone culling).
        mid = 0.5 * (s[:, 0:2] + s[:, 2:4])
        half = 0.5 * np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
        object.__setattr__(self, "segment_discs", np.column_stack([mid, half]).reshape(-1, 3))
        side = np.zeros(len(s))
        offset = len(s) - len(self.polygon_edges)
        for start, poly in zip(self.polygon_edge_starts.tolist(), self.polygons, strict=True):
            sign = _convex_orientation(poly)
            side[offset + start : offset + start + len(poly)] = sign
        side.flags.writeable = False
        object.__setattr__(self, "segment_side", side)
        r = self.sense_reach_m + SENSE_GRID_SLACK_M
        rp = self.body_radius_m + SENSE_GRID_SLACK_M
        object.__setattr__(self, "polygon_rim_grid", Grid(lo - rp, hi + rp, cell_m=self.cell_m))
        object.__setattr__(
            self,
            "circle_sense_grid",
            Grid(c[:, :2] - c[:, 2:3] - r, c[:, :2] + c[:, 2:3] + r, cell_m=self.cell_m),
        )
        object.__setattr__(
            self,
            "segment_sense_grid",
            Grid(
                np.minimum(s[:, 0:2], s[:, 2:4]) - r,
                np.maximum(s[:, 0:2], s[:, 2:4]) + r,
                cell_m=self.cell_m,
            ),
        )

    @property
    def free_segments(self) -> FloatArray:
        """(M0, 4) walls and segment obstacles, i.e. ``segments`` without the polygon edges."""
        return self.segments[: len(self.segments) - len(self.polygon_edges)]

    @property
    def free_segment_labels(self) -> tuple[str, ...]:
        """Labels of :attr:`free_segments`."""
        return self.segment_labels[: len(self.segments) - len(self.polygon_edges)]


def build_geometry(scenario: Scenario) -> Geometry:
    """Arrays of the scenario's arena walls and static obstacles."""
    w, h = scenario.world.size_m
    corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
    walls = [(*corners[i], *corners[(i + 1) % 4]) for i in range(4)]
    if not scenario.world.border:
        walls = []
    circles: list[tuple[float, float, float]] = []
    circle_labels: list[str] = []
    free: list[tuple[float, float, float, float]] = list(walls)
    free_labels: list[str] = [WALL_LABEL] * len(walls)
    polygons: list[FloatArray] = []
    polygon_labels: list[str] = []
    edges: list[tuple[float, float, float, float]] = []
    edge_labels: list[str] = []
    starts: list[int] = []
    for index, obstacle in enumerate(scenario.obstacles):
        label = _obstacle_label(index)
        if isinstance(obstacle, CircleObstacle):
            circles.append((*obstacle.center, obstacle.radius_m))
            circle_labels.append(label)
        elif isinstance(obstacle, SegmentObstacle):
            free.append((*obstacle.start, *obstacle.end))
            free_labels.append(label)
        elif isinstance(obstacle, PolygonObstacle):
            pts = obstacle.points
            starts.append(len(edges))
            edges.extend((*pts[k], *pts[(k + 1) % len(pts)]) for k in range(len(pts)))
            edge_labels.extend([label] * len(pts))
            polygons.append(_frozen(pts, (2,)))
            polygon_labels.append(label)
    start_array = np.array(starts, dtype=np.intp)
    start_array.flags.writeable = False
    return Geometry(
        size_m=(w, h),
        circles=_frozen(circles, (3,)),
        circle_labels=tuple(circle_labels),
        segments=_frozen(free + edges, (4,)),
        segment_labels=tuple(free_labels + edge_labels),
        polygons=tuple(polygons),
        polygon_labels=tuple(polygon_labels),
        polygon_edges=_frozen(edges, (4,)),
        polygon_edge_starts=start_array,
        n_walls=len(walls),
        cell_m=_cell_size(scenario),
        sense_reach_m=_sense_reach(scenario),
        body_radius_m=max([scenario.body.radius_m] + [a.body.radius_m for a in scenario.agents]),
    )


def _convex_orientation(points: FloatArray) -> float:
    """+1 for a strictly convex counter-clockwise polygon, −1 clockwise, 0 if not convex."""
    d = np.roll(points, -1, axis=0) - points
    turn = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    if np.all(turn > 0.0):
        return 1.0
    if np.all(turn < 0.0):
        return -1.0
    return 0.0


def _sense_reach(scenario: Scenario) -> float:
    """Largest body radius plus largest sensor range (m): how far any body can see."""
    radii = [scenario.body.radius_m] + [a.body.radius_m for a in scenario.agents]
    ranges = [scenario.sensors.range_m] + [a.sensors.range_m for a in scenario.agents]
    return max(radii) + max(ranges)


def _cell_size(scenario: Scenario) -> float:
    """Culling cell edge: the longest sensor range (what a query spans), at least 0.5 m."""
    ranges = [scenario.sensors.range_m] + [a.sensors.range_m for a in scenario.agents]
    return max(0.5, *ranges)


#: Up to this many (body, object) pairs (objects: static circles, bodies, extra discs,
#: segments) a scene is "small": its :class:`Proximity` tables are cheaper than grid queries.
DENSE_PAIRS_MAX: Final = 32768


def is_small(geometry: Geometry, n_bodies: int, n_extra: int) -> bool:
    """Whether N bodies and ``n_extra`` extra discs make a small scene (see
    :data:`DENSE_PAIRS_MAX`)."""
    objects = len(geometry.circles) + n_bodies + n_extra + len(geometry.segments)
    return n_bodies * objects <= DENSE_PAIRS_MAX


@dataclass(frozen=True, eq=False)
class Proximity:
    """Squared distances (m²) at one instant from N body centres to everything they could
    meet, for small scenes (dense tables; see :func:`proximity`).

    ``disc_d2`` (N, K + N + X): to the centres of the K static circles, then the N bodies
    themselves (the diagonal is 0), then X extra discs (movers); ``disc_x``, ``disc_y``,
    ``disc_r`` (K + N + X,) the centres and radii of those discs; ``segment_d2`` (N, M) to the
    geometry's segments (within rounding of the true squared distance); ``n_static`` = K.
    Sensors and physics of the same instant each pick from them the pairs within their own
    reach, as supersets.
    """

    disc_d2: FloatArray
    disc_x: FloatArray
    disc_y: FloatArray
    disc_r: FloatArray
    segment_d2: FloatArray
    n_static: int
    #: The last answer of :meth:`disc_pairs` / :meth:`segment_pairs` and its limit (a
    #: superset for smaller limits), per table.
    _last: dict[str, tuple[float, IntArray, IntArray, FloatArray]] = field(
        default_factory=dict, repr=False
    )

    def disc_pairs(self, limit_m: float) -> tuple[IntArray, IntArray, FloatArray]:
        """``(body, disc, d²)`` of every entry of ``disc_d2`` <= ``limit_m``², row-major.

        The same answer whichever limits were asked before: a limit not above the previous
        one filters the previous (superset) answer instead of scanning the table again.
        """
        return self._pairs("disc", self.disc_d2, limit_m)

    def segment_pairs(self, limit_m: float) -> tuple[IntArray, IntArray]:
        """``(body, segment)`` of every entry of ``segment_d2`` <= ``limit_m``², row-major
        (answered like :meth:`disc_pairs`)."""
        rows, cols, _ = self._pairs("segment", self.segment_d2, limit_m)
        return rows, cols

    def _pairs(
        self, name: str, d2: FloatArray, limit_m: float
    ) -> tuple[IntArray, IntArray, FloatArray]:
        limit2 = limit_m * limit_m
        last = self._last.get(name)
        if last is not None and limit_m <= last[0]:
            _, rows, cols, values = last
            keep = values <= limit2
            return rows[keep], cols[keep], values[keep]
        flat = np.flatnonzero(d2 <= limit2)
        rows = flat // max(d2.shape[1], 1)
        cols = flat - rows * d2.shape[1]
        values = d2.reshape(-1)[flat]
        self._last[name] = (limit_m, rows, cols, values)
        return rows, cols, values


def proximity(
    geometry: Geometry, xy: FloatArray, radius_m: FloatArray, extra: FloatArray
) -> Proximity:
    """:class:`Proximity` of bodies at ``xy`` (N, 2) with radii ``radius_m`` (N,) among the
    static geometry and the ``extra`` discs (X, 3) ``[x, y, r]``."""
    x = np.ascontiguousarray(xy[:, 0])
    y = np.ascontiguousarray(xy[:, 1])
    cx = np.concatenate([geometry.circles[:, 0], x, extra[:, 0]])
    cy = np.concatenate([geometry.circles[:, 1], y, extra[:, 1]])
    d2 = np.subtract.outer(x, cx)
    d2 *= d2
    dy = np.subtract.outer(y, cy)
    dy *= dy
    d2 += dy
    return Proximity(
        disc_d2=d2,
        disc_x=cx,
        disc_y=cy,
        disc_r=np.concatenate([geometry.circles[:, 2], radius_m, extra[:, 2]]),
        segment_d2=_segment_d2(x, y, geometry.segments, geometry),
        n_static=len(geometry.circles),
    )


def _segment_d2(
    x: FloatArray, y: FloatArray, segments: FloatArray, geometry: Geometry | None = None
) -> FloatArray:
    """(P, M) squared distances from points ``(x, y)`` to ``segments`` (M, 4) (the segments
    of ``geometry``, if given: its per-segment constants are reused)."""
    if geometry is None:
        sx = segments[:, 2] - segments[:, 0]
        sy = segments[:, 3] - segments[:, 1]
        length2 = sx * sx + sy * sy
        safe = np.where(length2 > 0.0, length2, 1.0)
    else:
        sx, sy, safe = geometry.segment_dx, geometry.segment_dy, geometry.segment_safe_length2
    rx = np.subtract.outer(x, segments[:, 0])
    ry = np.subtract.outer(y, segments[:, 1])
    u = rx * sx
    u += ry * sy
    u /= safe
    np.maximum(u, 0.0, out=u)
    np.minimum(u, 1.0, out=u)
    rx -= u * sx
    ry -= u * sy
    rx *= rx
    ry *= ry
    rx += ry
    return rx


def close_discs(
    x: FloatArray, y: FloatArray, reach: FloatArray, discs: FloatArray
) -> tuple[IntArray, IntArray]:
    """Index pairs ``(p, d)`` (row-major order) of every point ``(x[p], y[p])`` within
    ``reach[p]`` + 1e-9 m of the edge of disc ``d`` (``discs`` (D, 3) ``[x, y, r]``), compared
    squared. One dense (P, D) table: for small P·D."""
    d2 = np.subtract.outer(x, discs[:, 0])
    d2 *= d2
    dy = np.subtract.outer(y, discs[:, 1])
    dy *= dy
    d2 += dy
    lim = np.add.outer(reach, discs[:, 2])
    lim += 1e-9
    lim *= lim
    flat = np.flatnonzero(d2 <= lim)
    p = flat // len(discs)
    return p, flat - p * len(discs)


def close_segments(
    x: FloatArray, y: FloatArray, reach: FloatArray, segments: FloatArray
) -> tuple[IntArray, IntArray]:
    """Index pairs ``(p, g)`` (row-major order) of points ``(x[p], y[p])`` near segment ``g``
    (``segments`` (M, 4)): every pair within ``reach[p]`` + 1e-9 m, and possibly a few a
    rounding's width further (compared squared, 2e-9 m slack). One dense (P, M) table."""
    rx = _segment_d2(x, y, segments)
    lim = reach + 2e-9
    flat = np.flatnonzero(rx <= (lim * lim)[:, None])
    p = flat // len(segments)
    return p, flat - p * len(segments)


def point_segment_distances(points: FloatArray, segments: FloatArray) -> FloatArray:
    """Distances (m) from each point (P, 2) to each segment (M, 4): shape (P, M)."""
    a = segments[None, :, 0:2]
    d = segments[None, :, 2:4] - segments[None, :, 0:2]
    rel = points[:, None, :] - a
    length2 = np.einsum("pmk,pmk->pm", d, d)
    safe = np.where(length2 > 0.0, length2, 1.0)
    u = np.clip(np.einsum("pmk,pmk->pm", rel, d) / safe, 0.0, 1.0)
    diff = rel - u[..., None] * d
    out: FloatArray = np.sqrt(np.einsum("pmk,pmk->pm", diff, diff))
    return out


def inside_polygons(geometry: Geometry, points: FloatArray) -> BoolArray:
    """Whether each point (P, 2) lies strictly inside each polygon (even-odd): (P, n_polygons)."""
    n_poly = len(geometry.polygons)
    if n_poly == 0 or len(points) == 0:
        return np.zeros((len(points), n_poly), dtype=np.bool_)
    e = geometry.polygon_edges
    x = points[:, 0:1]
    y = points[:, 1:2]
    x1, y1, x2, y2 = e[None, :, 0], e[None, :, 1], e[None, :, 2], e[None, :, 3]
    straddles = (y1 > y) != (y2 > y)
    dy = np.where(straddles, y2 - y1, 1.0)
    crossing = straddles & (x < x1 + (y - y1) * (x2 - x1) / dy)
    counts = np.add.reduceat(crossing.astype(np.intp), geometry.polygon_edge_starts, axis=1)
    out: BoolArray = (counts % 2) == 1
    return out


def polygon_signed_distances(geometry: Geometry, points: FloatArray) -> FloatArray:
    """Signed distance (m) from each point (P, 2) to each polygon's boundary: (P, n_polygons).

    Positive outside, negative inside.
    """
    n_poly = len(geometry.polygons)
    if n_poly == 0 or len(points) == 0:
        return np.zeros((len(points), n_poly), dtype=np.float64)
    dist = point_segment_distances(points, geometry.polygon_edges)
    boundary = np.minimum.reduceat(dist, geometry.polygon_edge_starts, axis=1)
    out: FloatArray = np.where(inside_polygons(geometry, points), -boundary, boundary)
    return out
