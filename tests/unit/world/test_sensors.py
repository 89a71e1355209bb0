"""Range sensors against an independent brute-force ray cast, and fault injection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zenfleet_world.geometry import build_geometry
from zenfleet_world.scenario import (
    CircleObstacle,
    Obstacle,
    Scenario,
    SegmentObstacle,
    SensorSpec,
    parse_scenario,
)
from zenfleet_world.sensors import apply_faults, cast_ranges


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
    scenario: Scenario, pose: list[list[float]], radius: list[float], layouts: list[SensorSpec]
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


# ---- faults -------------------------------------------------------------------------------


def test_no_faults_draw_nothing() -> None:
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    ranges = np.array([0.5, 1.0, 2.0])
    out = apply_faults(ranges, layout(3), rng)
    assert out.tolist() == ranges.tolist()
    assert out is not ranges
    assert rng.bit_generator.state == before


def test_dead_sensors_read_range() -> None:
    out = apply_faults(np.array([0.5, 1.0, 0.2]), layout(3, dead=(0, 2)), np.random.default_rng(0))
    assert out.tolist() == [2.0, 1.0, 2.0]


def test_dropout() -> None:
    spec = layout(1000, dropout=0.3)
    out = apply_faults(np.full(1000, 0.5), spec, np.random.default_rng(1))
    lost = np.count_nonzero(out == 2.0)
    assert 230 < lost < 370
    assert set(out.tolist()) == {0.5, 2.0}
    assert (
        apply_faults(np.full(5, 0.5), layout(5, dropout=1.0), np.random.default_rng(1)).tolist()
        == [2.0] * 5
    )


def test_noise_clipped_and_free_readings_stay_at_range() -> None:
    spec = layout(2000, noise_m=0.5)
    ranges = np.where(np.arange(2000) % 2 == 0, 0.3, 2.0)
    out = apply_faults(ranges, spec, np.random.default_rng(2))
    assert np.all(out[1::2] == 2.0)
    assert np.all((out >= 0.0) & (out <= 2.0))
    assert np.any(out[0::2] == 0.0)  # clipped at 0
    assert np.std(out[0::2]) > 0.2


def test_fault_stream_is_deterministic() -> None:
    spec = layout(8, noise_m=0.05, dropout=0.2, dead=(1,))
    ranges = np.linspace(0.1, 1.9, 8)
    a = np.random.default_rng(7)
    b = np.random.default_rng(7)
    for _ in range(5):
        assert apply_faults(ranges, spec, a).tobytes() == apply_faults(ranges, spec, b).tobytes()
    # Exactly S normal draws then S uniform draws per call, whatever the readings.
    c = np.random.default_rng(9)
    apply_faults(np.full(8, 2.0), spec, c)
    d = np.random.default_rng(9)
    d.normal(0.0, 0.05, size=8)
    d.random(8)
    assert c.bit_generator.state == d.bit_generator.state
