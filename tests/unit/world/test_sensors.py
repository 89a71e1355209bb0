"""Range sensors against an independent brute-force ray cast, and fault injection."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from zenfleet_world import sensors
from zenfleet_world.geometry import build_geometry
from zenfleet_world.scenario import (
    CircleObstacle,
    Obstacle,
    Scenario,
    SegmentObstacle,
    SensorSpec,
    parse_scenario,
)
from zenfleet_world.sensors import FaultTable, apply_faults, cast_ranges


def layout(
    count: int = 8,
    *,
    range_m: float = 2.0,
    fov_deg: float = 20.0,
    rays: int = 3,
    noise_m: float = 0.0,
    dropout: float = 0.0,
    dead: tuple[int, ...] = (),
    angles: tuple[float, ...] | None = None,
) -> SensorSpec:
    return SensorSpec(
        angles_rad=angles or tuple(2 * math.pi * i / count for i in range(count)),
        range_m=range_m,
        fov_rad=math.radians(fov_deg),
        rays_per_cone=rays,
        noise_m=noise_m,
        dropout=dropout,
        dead=dead,
    )


def random_obstacles(
    rng: np.random.Generator,
    *,
    size: tuple[float, float],
    counts: tuple[int, int, int],
    span_m: tuple[float, float, float],
) -> list[str]:
    """Scenario TOML bodies of random obstacles in a ``size`` arena: ``counts`` circles,
    segments and polygons; ``span_m`` the largest circle radius, segment extent per axis and
    triangle side. Every third polygon is clockwise, every third a non-convex arrow head."""
    (w, h), (n_circles, n_segments, n_polygons) = size, counts
    max_radius, segment_span, polygon_span = span_m
    obstacles = []
    for _ in range(n_circles):
        cx, cy = rng.uniform(0.5, w - 0.5), rng.uniform(0.5, h - 0.5)
        obstacles.append(
            f'type = "circle"\ncenter = [{cx}, {cy}]\nradius = {rng.uniform(0.05, max_radius)}'
        )
    for _ in range(n_segments):
        x1, y1 = rng.uniform(0.5, w - 0.5), rng.uniform(0.5, h - 0.5)
        x2 = x1 + rng.uniform(-segment_span, segment_span)
        y2 = y1 + rng.uniform(-segment_span, segment_span)
        obstacles.append(f'type = "segment"\nstart = [{x1}, {y1}]\nend = [{x2}, {y2}]')
    for i in range(n_polygons):
        px, py = rng.uniform(1, w - 2), rng.uniform(1, h - 2)
        pts = [
            [px, py],
            [px + rng.uniform(0.3, polygon_span), py],
            [px + 0.5, py + rng.uniform(0.3, polygon_span)],
        ]
        if i % 3 == 1:
            pts = pts[::-1]  # clockwise
        elif i % 3 == 2:  # non-convex (an arrow head), both sides kept
            pts = [[px, py], [px + 2.0, py + 1.0], [px, py + 2.0], [px + 0.8, py + 1.0]]
        obstacles.append(f'type = "polygon"\npoints = {pts}')
    return obstacles


def scene(obstacles: list[str], size: tuple[float, float] = (8.0, 6.0)) -> Scenario:
    text = f'name = "t"\n[world]\nsize = [{size[0]}, {size[1]}]\n' + "".join(
        f"[[obstacles]]\n{o}\n" for o in obstacles
    )
    return parse_scenario(text, source="t.toml")


# ---- brute force, plain Python ------------------------------------------------------------


Point = tuple[float, float]


def ray_circle(o: Point, d: Point, center: Point, r: float) -> float:
    (ox, oy), (dx, dy), (cx, cy) = o, d, center
    mx, my = ox - cx, oy - cy
    c = mx * mx + my * my - r * r
    if c <= 0.0:
        return 0.0
    b = mx * dx + my * dy
    disc = b * b - c
    if disc < 0.0:
        return math.inf
    t = -b - math.sqrt(disc)
    return t if t >= 0.0 else math.inf


def ray_segment(o: Point, d: Point, a: Point, e: Point) -> float:
    (ox, oy), (dx, dy) = o, d
    # Solve o + t d = a + u (e - a) by Cramer's rule.
    sx, sy = e[0] - a[0], e[1] - a[1]
    det = dx * (-sy) - dy * (-sx)
    if det == 0.0:
        return math.inf
    rx, ry = a[0] - ox, a[1] - oy
    t = (rx * (-sy) - ry * (-sx)) / det
    u = (dx * ry - dy * rx) / det
    return t if t >= 0.0 and 0.0 <= u <= 1.0 else math.inf


def inside(p: Point, pts: tuple[Point, ...]) -> bool:
    px, py = p
    result = False
    for k in range(len(pts)):
        (x1, y1), (x2, y2) = pts[k], pts[(k + 1) % len(pts)]
        if (y1 > py) != (y2 > py) and px < x1 + (py - y1) * (x2 - x1) / (y2 - y1):
            result = not result
    return result


def brute_force(
    scenario: Scenario,
    pose: list[list[float]],
    radius: list[float],
    layouts: list[SensorSpec],
    movers: list[tuple[float, float, float]] = (),  # type: ignore[assignment]
) -> list[list[float]]:
    w, h = scenario.world.size_m
    walls = [((0.0, 0.0), (w, 0.0)), ((w, 0.0), (w, h)), ((w, h), (0.0, h)), ((0.0, h), (0.0, 0.0))]
    obstacles: list[Obstacle] = list(scenario.obstacles)
    out = []
    for b, (x, y, phi) in enumerate(pose):
        spec = layouts[b]
        readings = []
        for angle in spec.angles_rad:
            ox = x + radius[b] * math.cos(phi + angle)
            oy = y + radius[b] * math.sin(phi + angle)
            o = (ox, oy)
            best = math.inf
            for k in range(spec.rays_per_cone):
                off = spec.fov_rad * ((k + 0.5) / spec.rays_per_cone - 0.5)
                d = (math.cos(phi + angle + off), math.sin(phi + angle + off))
                for a, e in walls:
                    best = min(best, ray_segment(o, d, a, e))
                for obstacle in obstacles:
                    if isinstance(obstacle, CircleObstacle):
                        best = min(best, ray_circle(o, d, obstacle.center, obstacle.radius_m))
                    elif isinstance(obstacle, SegmentObstacle):
                        best = min(best, ray_segment(o, d, obstacle.start, obstacle.end))
                    else:
                        pts = obstacle.points
                        if inside(o, pts):
                            best = 0.0
                        for i in range(len(pts)):
                            best = min(best, ray_segment(o, d, pts[i], pts[(i + 1) % len(pts)]))
                for j, (xj, yj, _) in enumerate(pose):
                    if j != b:
                        best = min(best, ray_circle(o, d, (xj, yj), radius[j]))
                for mx, my, mr in movers:
                    best = min(best, ray_circle(o, d, (mx, my), mr))
            readings.append(min(best, spec.range_m))
        out.append(readings)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_matches_brute_force_on_random_scenes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(3):
        cx, cy = rng.uniform(1, 7), rng.uniform(1, 5)
        obstacles.append(
            f'type = "circle"\ncenter = [{cx}, {cy}]\nradius = {rng.uniform(0.2, 0.8)}'
        )
    for _ in range(2):
        (x1, y1), (x2, y2) = rng.uniform(0.5, 5.5, size=(2, 2))
        obstacles.append(f'type = "segment"\nstart = [{x1}, {y1}]\nend = [{x2}, {y2}]')
    px, py = rng.uniform(2, 6), rng.uniform(2, 4)
    triangle = f"[[{px}, {py}], [{px + 1.0}, {py + 0.2}], [{px + 0.3}, {py + 1.1}]]"
    obstacles.append(f'type = "polygon"\npoints = {triangle}')
    scenario = scene(obstacles)
    n = 5
    pose = np.column_stack(
        [rng.uniform(0.3, 7.7, n), rng.uniform(0.3, 5.7, n), rng.uniform(-math.pi, math.pi, n)]
    )
    pose[0, :2] = (px + 0.4, py + 0.4)  # a rim inside the polygon at least sometimes
    radius = rng.uniform(0.15, 0.3, n)
    layouts = [
        layout(
            int(rng.integers(1, 12)),
            range_m=float(rng.uniform(0.5, 4.0)),
            fov_deg=float(rng.uniform(1.0, 90.0)),
            rays=int(rng.integers(1, 6)),
        )
        for _ in range(n)
    ]
    got = cast_ranges(build_geometry(scenario), pose, radius, layouts)
    want = brute_force(scenario, pose.tolist(), radius.tolist(), layouts)
    assert [g.shape for g in got] == [(spec.count,) for spec in layouts]
    for g, w in zip(got, want, strict=True):
        assert g.tolist() == pytest.approx(w, abs=1e-9)


@pytest.mark.parametrize("gridded", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_culled_cast_matches_brute_force_in_a_crowded_scene(
    seed: int, gridded: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Many obstacles, bodies and movers in a large arena: the grid culling drops nothing.
    ``gridded``: bodies and movers found through the per-tick grid (the path of crowds)
    instead of the dense table of a few bodies."""
    if gridded:
        monkeypatch.setattr(sensors, "_DENSE_DISCS_MAX", 0)
    rng = np.random.default_rng(100 + seed)
    size = (24.0, 18.0)
    obstacles = random_obstacles(rng, size=size, counts=(60, 20, 12), span_m=(1.5, 6.0, 3.0))
    scenario = scene(obstacles, size=size)
    n = 40
    pose = np.column_stack(
        [rng.uniform(0.3, 23.7, n), rng.uniform(0.3, 17.7, n), rng.uniform(-4, 4, n)]
    )
    radius = rng.uniform(0.1, 0.4, n)
    movers = [(float(rng.uniform(0, 24)), float(rng.uniform(0, 18)), 0.3) for _ in range(6)]
    layouts = [
        layout(
            int(rng.integers(1, 20)),
            range_m=float(rng.uniform(0.3, 5.0)),
            fov_deg=float(rng.uniform(1.0, 120.0)),
            rays=int(rng.integers(1, 5)),
        )
        for _ in range(n)
    ]
    got = cast_ranges(
        build_geometry(scenario), pose, radius, layouts, extra_circles=np.array(movers)
    )
    want = brute_force(scenario, pose.tolist(), radius.tolist(), layouts, movers)
    hits = 0
    for g, w, spec in zip(got, want, layouts, strict=True):
        assert g.tolist() == pytest.approx(w, abs=1e-9)
        hits += sum(1 for r in w if r < spec.range_m)
    assert hits > 50  # the scene is crowded enough to test the culling


@pytest.mark.parametrize("seed", range(4))
def test_dense_and_culled_casts_agree_bit_for_bit_and_match_brute_force(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Bodies sharing one ring shape (S sensors of R rays; ranges, cones and angles differ)
    take the small-scene dense path; forced through the culled path they read the same bytes,
    and both match the brute force (circles, segments, convex and non-convex polygons, bodies
    touching each other and obstacles, movers)."""
    rng = np.random.default_rng(300 + seed)
    size = (12.0, 9.0)
    obstacles = random_obstacles(rng, size=size, counts=(25, 8, 6), span_m=(1.0, 3.0, 2.0))
    scenario = scene(obstacles, size=size)
    geometry = build_geometry(scenario)
    n = 30
    pose = np.column_stack(
        [rng.uniform(0.3, 11.7, n), rng.uniform(0.3, 8.7, n), rng.uniform(-4, 4, n)]
    )
    pose[1, :2] = pose[0, :2] + (0.45, 0.0)  # bodies 0 and 1 touch (radius 0.25 and 0.2)
    radius = rng.uniform(0.1, 0.3, n)
    radius[:2] = (0.25, 0.2)
    count, rays = int(rng.integers(3, 12)), int(rng.integers(1, 4))
    layouts = [
        layout(
            count,
            range_m=float(rng.uniform(0.3, 3.0)),
            fov_deg=float(rng.uniform(0.0, 120.0)),
            rays=rays,
            angles=tuple(float(a) for a in rng.uniform(-math.pi, math.pi, count))
            if b % 2
            else None,
        )
        for b in range(n)
    ]
    movers = np.column_stack([rng.uniform(0, 12, 3), rng.uniform(0, 9, 3), [0.2, 0.3, 0.45]])
    monkeypatch.setattr(sensors, "_FORCE_DENSE", True)
    dense = cast_ranges(geometry, pose, radius, layouts, extra_circles=movers)
    monkeypatch.setattr(sensors, "_FORCE_DENSE", False)
    monkeypatch.setattr(sensors, "_FORCE_CULLED", True)
    culled = cast_ranges(geometry, pose, radius, layouts, extra_circles=movers)
    assert [d.tobytes() for d in dense] == [c.tobytes() for c in culled]
    want = brute_force(scenario, pose.tolist(), radius.tolist(), layouts, movers.tolist())
    hits = 0
    for d, w, spec in zip(dense, want, layouts, strict=True):
        assert d.tolist() == pytest.approx(w, abs=1e-9)
        hits += sum(1 for r in w if r < spec.range_m)
    assert hits > 10
    assert dense[0][0] >= 0.0 and min(min(d) for d in dense) == 0.0  # someone touches


@pytest.mark.parametrize("seed", range(4))
def test_evenly_spaced_shared_ring_windows_are_supersets_and_read_the_same(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A crowd sharing one evenly spaced ring finds each item's sensors by arithmetic instead
    of ``searchsorted``: every (sensor, item) pair of the searched window is in the arithmetic
    one (bearings placed exactly on mounting angles and window edges included), and the culled
    cast reads the same bytes either way and matches the brute force."""
    rng = np.random.default_rng(500 + seed)
    size = (20.0, 15.0)
    obstacles = random_obstacles(rng, size=size, counts=(40, 12, 8), span_m=(1.0, 4.0, 2.0))
    scenario = scene(obstacles, size=size)
    geometry = build_geometry(scenario)
    n = 60
    pose = np.column_stack(
        [rng.uniform(0.3, 19.7, n), rng.uniform(0.3, 14.7, n), rng.uniform(-4, 4, n)]
    )
    radius = np.full(n, 0.2)
    count = int(rng.integers(3, 24))
    spec = layout(
        count,
        range_m=float(rng.uniform(0.5, 3.0)),
        fov_deg=float(rng.uniform(0.0, 60.0)),
        rays=int(rng.integers(1, 4)),
    )
    table = sensors.RingTable.build([spec] * n)
    searched = dataclasses.replace(table, ring_step_rad=0.0)
    assert table.ring_step_rad == pytest.approx(2 * math.pi / count)

    # Discs around every body: on each mounting angle's bearing, and points (radius 0) whose
    # window starts or ends exactly on a mounting angle (bearing = angle ± (half fov + 2ε)).
    angles = np.tile(np.asarray(spec.angles_rad), n)
    edge = 0.5 * spec.fov_rad + 2e-9
    body = np.tile(np.repeat(np.arange(n), count), 3)
    bearing = pose[body, 2] + np.concatenate([angles, angles + edge, angles - edge])
    dist = rng.uniform(0.3, 3.0, len(body))
    radii = np.concatenate([rng.choice([0.0, 1e-9, 0.05, 0.3], n * count), np.zeros(2 * n * count)])
    discs = np.column_stack(
        [pose[body, 0] + dist * np.cos(bearing), pose[body, 1] + dist * np.sin(bearing), radii]
    )
    item = np.arange(len(body))
    fast = set(zip(*sensors._to_sensors(table, pose, body, item, discs), strict=True))
    slow = set(zip(*sensors._to_sensors(searched, pose, body, item, discs), strict=True))
    assert slow <= fast
    assert len(fast) <= 1.5 * len(slow)  # a superset by a few edge sensors, not everything

    monkeypatch.setattr(sensors, "_FORCE_CULLED", True)
    monkeypatch.setattr(sensors, "_DENSE_DISCS_MAX", 0)
    movers = np.column_stack([rng.uniform(0, 20, 4), rng.uniform(0, 15, 4), np.full(4, 0.3)])
    by_arithmetic = sensors.cast_flat(geometry, table, pose, radius, extra_circles=movers)
    by_search = sensors.cast_flat(geometry, searched, pose, radius, extra_circles=movers)
    assert by_arithmetic.tobytes() == by_search.tobytes()
    want = brute_force(scenario, pose.tolist(), radius.tolist(), [spec] * n, movers.tolist())
    assert by_arithmetic.tolist() == pytest.approx([r for w in want for r in w], abs=1e-9)
    assert int((by_arithmetic < spec.range_m).sum()) > 20


@pytest.mark.parametrize("exclude_self", [True, False])
def test_crowd_candidates_from_the_sorted_centres_equal_the_dense_table(
    exclude_self: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Bodies and movers found through the per-tick crowd path (body pairs from one sort of the
    centres, movers from their own grid) read the same bytes as through the dense table of
    every (body, disc) pair, with and without each body's own disc."""
    rng = np.random.default_rng(77)
    size = (16.0, 12.0)
    scenario = scene(random_obstacles(rng, size=size, counts=(20, 6, 4), span_m=(1.0, 3.0, 2.0)))
    geometry = build_geometry(scenario)
    n = 120
    pose = np.column_stack(
        [rng.uniform(0.3, 15.7, n), rng.uniform(0.3, 11.7, n), rng.uniform(-4, 4, n)]
    )
    radius = rng.uniform(0.1, 0.3, n)
    table = sensors.RingTable.build([layout(12, range_m=1.5)] * n)
    movers = np.column_stack([rng.uniform(0, 16, 5), rng.uniform(0, 12, 5), np.full(5, 0.3)])
    monkeypatch.setattr(sensors, "_FORCE_CULLED", True)
    dense = sensors.cast_flat(
        geometry, table, pose, radius, extra_circles=movers, exclude_self=exclude_self
    )
    monkeypatch.setattr(sensors, "_DENSE_DISCS_MAX", 0)
    crowd = sensors.cast_flat(
        geometry, table, pose, radius, extra_circles=movers, exclude_self=exclude_self
    )
    assert dense.tobytes() == crowd.tobytes()
    assert int((dense < 1.5).sum()) > 100


def test_unevenly_spaced_rings_use_the_searched_window() -> None:
    assert sensors.RingTable.build([layout(8)] * 3).ring_step_rad == pytest.approx(math.pi / 4)
    uneven = layout(3, angles=(0.0, 1.0, 2.5))
    assert sensors.RingTable.build([uneven] * 3).ring_step_rad == 0.0
    assert sensors.RingTable.build([layout(8), layout(6)]).ring_step_rad == 0.0


def test_nothing_seen_reads_exactly_range_and_touching_reads_zero() -> None:
    scenario = scene(['type = "circle"\ncenter = [5.0, 3.0]\nradius = 0.5'], size=(10.0, 6.0))
    geometry = build_geometry(scenario)
    pose = np.array([[2.0, 3.0, 0.0], [5.0, 3.7, 0.0]])  # body 1 touches the circle from above
    spec = layout(16, range_m=1.0)
    far, touching = cast_ranges(geometry, pose, np.array([0.2, 0.2]), [spec, spec])
    assert far.tolist() == [1.0] * 16
    assert touching[12] == pytest.approx(0.0, abs=1e-12)  # pointing down, on the circle
    assert touching[0] == 1.0


def test_sees_other_bodies_but_not_itself() -> None:
    geometry = build_geometry(scene([], size=(10.0, 6.0)))
    pose = np.array([[2.0, 3.0, 0.0], [3.0, 3.0, math.pi]])
    spec = layout(4, rays=1, range_m=3.0)
    a, b = cast_ranges(geometry, pose, np.array([0.2, 0.3]), [spec, spec])
    assert a[0] == pytest.approx(1.0 - 0.2 - 0.3)
    assert b[0] == pytest.approx(0.5)
    assert a[2] == pytest.approx(1.8)  # backwards to the wall at x = 0
    assert a[1] == pytest.approx(2.8)  # up to the wall at y = 6
    assert b[1] == pytest.approx(2.7)  # heading π: sensor 1 points down, wall at y = 0


# ---- faults ------------------------------------------------------------------------------


def faults_of(spec: SensorSpec, agent: int = 1) -> tuple[FaultTable, np.ndarray]:
    return FaultTable.build([spec], [agent]), np.full(spec.count, spec.range_m)


def test_no_faults_leave_readings_alone() -> None:
    ranges = np.array([0.5, 1.0, 2.0])
    table, limit = faults_of(layout(3))
    out = apply_faults(ranges, limit, table, seed=0, tick=0)
    assert out.tolist() == ranges.tolist()
    assert out is not ranges


def test_dead_sensors_read_range() -> None:
    table, limit = faults_of(layout(3, dead=(0, 2)))
    out = apply_faults(np.array([0.5, 1.0, 0.2]), limit, table, seed=0, tick=0)
    assert out.tolist() == [2.0, 1.0, 2.0]


def test_dropout() -> None:
    table, limit = faults_of(layout(1000, dropout=0.3))
    out = apply_faults(np.full(1000, 0.5), limit, table, seed=1, tick=0)
    lost = np.count_nonzero(out == 2.0)
    assert 230 < lost < 370
    assert set(out.tolist()) == {0.5, 2.0}
    table, limit = faults_of(layout(5, dropout=1.0))
    assert apply_faults(np.full(5, 0.5), limit, table, seed=1, tick=0).tolist() == [2.0] * 5


def test_noise_clipped_and_free_readings_stay_at_range() -> None:
    table, limit = faults_of(layout(2000, noise_m=0.5))
    ranges = np.where(np.arange(2000) % 2 == 0, 0.3, 2.0)
    out = apply_faults(ranges, limit, table, seed=2, tick=0)
    assert np.all(out[1::2] == 2.0)
    assert np.all((out >= 0.0) & (out <= 2.0))
    assert np.any(out[0::2] == 0.0)  # clipped at 0
    assert np.std(out[0::2]) > 0.2


def test_noise_is_gaussian_and_streams_are_independent() -> None:
    table, limit = faults_of(layout(20000, noise_m=0.1, range_m=10.0))
    out = apply_faults(np.full(20000, 5.0), limit * 0 + 10.0, table, seed=3, tick=4) - 5.0
    assert abs(out.mean()) < 0.005
    assert out.std() == pytest.approx(0.1, rel=0.03)
    assert np.mean(np.abs(out) < 0.1) == pytest.approx(0.6827, abs=0.02)
    other, _ = faults_of(layout(20000, noise_m=0.1, range_m=10.0), agent=2)
    out2 = apply_faults(np.full(20000, 5.0), limit * 0 + 10.0, other, seed=3, tick=4) - 5.0
    assert abs(np.corrcoef(out, out2)[0, 1]) < 0.03


def test_fault_draws_depend_only_on_seed_stream_tick_and_sensor() -> None:
    spec = layout(8, noise_m=0.05, dropout=0.2, dead=(1,))
    ranges = np.linspace(0.1, 1.9, 8)
    table, limit = faults_of(spec)
    a = [apply_faults(ranges, limit, table, seed=7, tick=k).tobytes() for k in range(5)]
    b = [apply_faults(ranges, limit, table, seed=7, tick=k).tobytes() for k in range(5)]
    assert a == b
    assert len(set(a)) == 5  # fresh draws every tick
    assert apply_faults(ranges, limit, table, seed=8, tick=0).tobytes() != a[0]
    # Two agents in one table draw exactly what each draws alone.
    both = FaultTable.build([spec, spec], [1, 2])
    joint = apply_faults(np.tile(ranges, 2), np.tile(limit, 2), both, seed=7, tick=3)
    alone2, _ = faults_of(spec, agent=2)
    assert joint[:8].tobytes() == apply_faults(ranges, limit, table, seed=7, tick=3).tobytes()
    assert joint[8:].tobytes() == apply_faults(ranges, limit, alone2, seed=7, tick=3).tobytes()
