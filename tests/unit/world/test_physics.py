"""Kinematics (paper eq. 1), wheel clamping and contact handling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_world.geometry import Geometry, build_geometry, point_segment_distances, proximity
from zenfleet_world.physics import clamp_wheels, integrate_unicycle, step_bodies
from zenfleet_world.scenario import parse_scenario


def arena(obstacles: str = "", size: tuple[float, float] = (10.0, 6.0)) -> Geometry:
    text = f'name = "t"\n[world]\nsize = [{size[0]}, {size[1]}]\n{obstacles}'
    return build_geometry(parse_scenario(text, source="t.toml"))


def one(x: float, y: float, phi: float = 0.0) -> np.ndarray:
    return np.array([[x, y, phi]])


L = np.array([0.3])
R = np.array([0.2])


# ---- integration --------------------------------------------------------------------------


def test_straight_line() -> None:
    out = integrate_unicycle(one(1.0, 2.0, 0.3), np.array([[0.5, 0.5]]), L, 2.0)
    assert out[0] == pytest.approx([1.0 + math.cos(0.3), 2.0 + math.sin(0.3), 0.3], abs=1e-12)


def test_pure_rotation() -> None:
    # ω = (0.3 - (-0.3)) / 0.3 = 2 rad/s
    out = integrate_unicycle(one(1.0, 2.0, 0.0), np.array([[0.3, -0.3]]), L, 0.5)
    assert out[0] == pytest.approx([1.0, 2.0, 1.0], abs=1e-12)


def test_arc_with_known_radius() -> None:
    wheels = np.array([[0.6, 0.4]])  # v = 0.5, ω = 2/3 rad/s, R = v/ω = 0.75 m (left turn)
    omega = 0.2 / 0.3
    quarter = integrate_unicycle(one(0.0, 0.0), wheels, L, (math.pi / 2) / omega)
    assert quarter[0] == pytest.approx([0.75, 0.75, math.pi / 2], abs=1e-12)
    full = integrate_unicycle(one(1.0, 2.0, 0.5), wheels, L, 2 * math.pi / omega)
    assert full[0, :2] == pytest.approx([1.0, 2.0], abs=1e-12)
    assert math.remainder(full[0, 2] - 0.5, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_arc_is_exact_under_subdivision() -> None:
    rng = np.random.default_rng(3)
    pose = rng.uniform(-3, 3, size=(20, 3))
    wheels = rng.uniform(-0.5, 0.5, size=(20, 2))
    base = rng.uniform(0.2, 0.4, size=20)
    once = integrate_unicycle(pose, wheels, base, 1.0)
    many = pose
    for _ in range(100):
        many = integrate_unicycle(many, wheels, base, 0.01)
    assert np.allclose(once[:, :2], many[:, :2], atol=1e-10)
    assert np.allclose(np.cos(once[:, 2] - many[:, 2]), 1.0)


def test_straight_limit_is_continuous_and_heading_wrapped() -> None:
    tiny = integrate_unicycle(one(0.0, 0.0, 1.0), np.array([[0.5 + 1e-12, 0.5]]), L, 1.0)
    small = integrate_unicycle(one(0.0, 0.0, 1.0), np.array([[0.5 + 1e-7, 0.5]]), L, 1.0)
    assert np.allclose(tiny, small, atol=1e-6)
    headings = integrate_unicycle(
        np.tile([0.0, 0.0, math.pi - 0.1], (4, 1)),
        np.array([[0.3, -0.3], [-0.3, 0.3], [0.0, 0.0], [3.0, -3.0]]),
        np.full(4, 0.3),
        0.1,
    )[:, 2]
    assert np.all(headings >= -math.pi)
    assert np.all(headings < math.pi)
    assert headings[0] == pytest.approx(-math.pi + 0.1)
    assert headings[2] == pytest.approx(math.pi - 0.1)


# ---- clamping -----------------------------------------------------------------------------


def test_clamp_preserves_curvature() -> None:
    wheels = np.array([[1.0, 0.5], [-2.0, 1.0], [0.2, -0.1], [math.nan, 0.3], [0.0, 0.0]])
    out = clamp_wheels(wheels, np.full(5, 0.5))
    assert out[0] == pytest.approx([0.5, 0.25])
    assert out[1] == pytest.approx([-0.5, 0.25])
    assert out[2] == pytest.approx([0.2, -0.1])
    assert out[3] == pytest.approx([0.0, 0.0])
    assert out[4] == pytest.approx([0.0, 0.0])
    assert np.all(np.abs(out) <= 0.5)


# ---- contacts -----------------------------------------------------------------------------


def test_no_tunnelling_through_thin_wall() -> None:
    geometry = arena('[[obstacles]]\ntype = "segment"\nstart = [3.0, 0.0]\nend = [3.0, 6.0]\n')
    result = step_bodies(geometry, one(1.0, 3.0), np.array([[0.5, 0.5]]), R, L, 100.0)
    x = result.pose[0, 0]
    assert 3.0 - 0.2 - 1e-3 <= x <= 3.0 - 0.2
    assert result.contact.tolist() == [True]
    assert result.contacts == [(0, "obstacle:0")]


def test_stops_at_contact_with_circle() -> None:
    geometry = arena('[[obstacles]]\ntype = "circle"\ncenter = [3.0, 1.1]\nradius = 0.5\n')
    result = step_bodies(geometry, one(1.0, 1.0), np.array([[0.5, 0.45]]), R, L, 10.0)
    gap = np.hypot(*(result.pose[0, :2] - [3.0, 1.1])) - 0.7
    assert 0.0 <= gap <= 1e-3
    assert result.contacts == [(0, "obstacle:0")]
    # Pushing on: no motion into the obstacle, still in contact.
    again = step_bodies(geometry, result.pose, np.array([[0.5, 0.5]]), R, L, 0.05)
    assert np.hypot(*(again.pose[0, :2] - [3.0, 1.1])) - 0.7 >= 0.0
    assert again.contact.tolist() == [True]
    # Backing off is free.
    back = step_bodies(geometry, again.pose, np.array([[-0.5, -0.5]]), R, L, 0.05)
    assert back.contacts == []
    assert back.pose[0, 0] < again.pose[0, 0]


def test_stops_at_polygon_and_wall() -> None:
    geometry = arena(
        '[[obstacles]]\ntype = "polygon"\n'
        "points = [[4.0, 2.0], [5.0, 2.0], [5.0, 4.0], [4.0, 4.0]]\n"
    )
    pose = np.array([[1.0, 3.0, 0.0], [1.0, 1.0, -math.pi / 2]])
    result = step_bodies(
        geometry, pose, np.full((2, 2), 0.5), np.full(2, 0.2), np.full(2, 0.3), 20.0
    )
    assert 4.0 - 0.2 - 1e-3 <= result.pose[0, 0] <= 4.0 - 0.2
    assert 0.2 <= result.pose[1, 1] <= 0.2 + 1e-3
    assert result.contacts == [(0, "obstacle:0"), (1, "wall")]


def test_body_body_stop() -> None:
    geometry = arena()
    pose = np.array([[1.0, 3.0, 0.0], [3.0, 3.0, math.pi], [5.0, 3.0, 0.0]])
    wheels = np.array([[0.5, 0.5], [0.3, 0.3], [0.0, 0.0]])
    result = step_bodies(geometry, pose, wheels, np.full(3, 0.2), np.full(3, 0.3), 10.0)
    gap = result.pose[1, 0] - result.pose[0, 0] - 0.4
    assert 0.0 <= gap <= 1e-3
    # Both moved toward each other in proportion to their speeds until first contact.
    assert (result.pose[0, 0] - 1.0) / (3.0 - result.pose[1, 0]) == pytest.approx(
        0.5 / 0.3, rel=1e-2
    )
    assert result.contact.tolist() == [True, True, False]
    assert result.contacts == [(0, 1)]


def test_frozen_body_is_an_obstacle() -> None:
    geometry = arena()
    pose = np.array([[1.0, 3.0, 0.0], [2.0, 3.0, 0.0]])
    wheels = np.array([[0.5, 0.5], [0.5, 0.5]])
    frozen = np.array([False, True])
    result = step_bodies(
        geometry, pose, wheels, np.full(2, 0.2), np.full(2, 0.3), 5.0, frozen=frozen
    )
    assert result.pose[1].tolist() == [2.0, 3.0, 0.0]
    assert 0.0 <= result.pose[1, 0] - result.pose[0, 0] - 0.4 <= 1e-3
    assert result.contacts == [(0, 1)]


def test_can_leave_an_existing_overlap() -> None:
    geometry = arena('[[obstacles]]\ntype = "circle"\ncenter = [3.0, 3.0]\nradius = 0.5\n')
    inside = one(2.5, 3.0, math.pi)  # overlapping by 0.2 m, facing away
    out = step_bodies(geometry, inside, np.array([[0.5, 0.5]]), R, L, 0.1)
    assert out.pose[0, 0] == pytest.approx(2.45)
    assert out.contacts == []
    deeper = step_bodies(geometry, one(2.5, 3.0, 0.0), np.array([[0.5, 0.5]]), R, L, 0.1)
    assert deeper.pose[0, 0] == pytest.approx(2.5)
    assert deeper.contact.tolist() == [True]


def random_run(seed: int, steps: int) -> tuple[np.ndarray, list[list[tuple[int, str | int]]]]:
    geometry = arena(
        '[[obstacles]]\ntype = "circle"\ncenter = [3.0, 3.0]\nradius = 0.6\n'
        '[[obstacles]]\ntype = "segment"\nstart = [6.0, 1.0]\nend = [7.0, 4.0]\n'
        '[[obstacles]]\ntype = "polygon"\npoints = [[8.0, 4.0], [9.0, 4.5], [8.5, 5.5]]\n'
    )
    rng = np.random.default_rng(seed)
    n = 12
    i = np.arange(n)
    pose = np.column_stack([0.5 + 1.5 * (i % 6), np.where(i < 6, 0.6, 5.4), np.zeros(n)])
    radius = rng.uniform(0.15, 0.3, n)
    base = rng.uniform(0.2, 0.4, n)
    history = []
    for _ in range(steps):
        wheels = rng.uniform(-0.5, 1.5, size=(n, 2))
        result = step_bodies(geometry, pose, wheels, radius, base, 0.5)
        pose = result.pose
        history.append(result.contacts)
        # Invariant: nothing ever overlaps.
        w, h = geometry.size_m
        assert np.all(pose[:, 0] >= radius) and np.all(pose[:, 0] <= w - radius)
        assert np.all(pose[:, 1] >= radius) and np.all(pose[:, 1] <= h - radius)
        seg = point_segment_distances(pose[:, :2], geometry.segments) - radius[:, None]
        assert seg.min() >= 0.0
        circ = np.hypot(pose[:, 0] - 3.0, pose[:, 1] - 3.0) - 0.6 - radius
        assert circ.min() >= 0.0
        gaps = np.hypot(*(pose[:, None, :2] - pose[None, :, :2]).transpose(2, 0, 1))
        gaps -= radius[:, None] + radius[None, :]
        np.fill_diagonal(gaps, np.inf)
        assert gaps.min() >= 0.0
    return pose, history


def test_random_crowd_never_overlaps_and_is_deterministic() -> None:
    pose_a, contacts_a = random_run(11, 60)
    pose_b, contacts_b = random_run(11, 60)
    assert pose_a.tobytes() == pose_b.tobytes()
    assert contacts_a == contacts_b
    assert any(any(isinstance(o, int) for _, o in c) for c in contacts_a)  # pairs did happen


@settings(max_examples=150, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    radius=st.floats(0.02, 0.5),
    max_speed=st.floats(0.05, 50.0),
    turn=st.floats(0.9, 1.0),
    dt=st.floats(0.01, 20.0),
    tilt=st.floats(-1.2, 1.2),
)
def test_no_tunnelling_at_max_speed_through_the_thinnest_wall(  # noqa: PLR0917
    heading: float, radius: float, max_speed: float, turn: float, dt: float, tilt: float
) -> None:
    """A zero-thickness wall (a segment) through the middle of the arena, at any angle: a body
    at full wheel speed on a straight line or a wide arc never ends up on the other side."""
    cx, cy = 5.0, 3.0
    dx, dy = math.sin(tilt), math.cos(tilt)
    # Longer than the arena: nothing can drive round its ends.
    wall = f"start = [{cx - 20 * dx}, {cy - 20 * dy}]\nend = [{cx + 20 * dx}, {cy + 20 * dy}]"
    geometry = arena(f'[[obstacles]]\ntype = "segment"\n{wall}\n')
    side0 = None
    pose = one(cx - (radius + 0.5) * dy, cy + (radius + 0.5) * dx, heading)
    wheels = np.array([[max_speed, max_speed * turn]])
    limit = np.array([max_speed])
    for _ in range(5):
        result = step_bodies(geometry, pose, clamp_wheels(wheels, limit), np.array([radius]), L, dt)
        pose = result.pose
        x, y = pose[0, 0] - cx, pose[0, 1] - cy
        side = x * dy - y * dx  # signed distance to the wall's line
        if side0 is None:
            side0 = math.copysign(1.0, side)
        assert side * side0 >= radius - 1e-9  # never across, never closer than the radius


@pytest.mark.parametrize("seed", range(4))
def test_step_with_proximity_tables_equals_step_without(seed: int) -> None:
    """The small-scene path (candidate pairs from the instant's proximity tables, shared with
    the sensors) and the culled path give the same step, bit for bit: poses, contact flags
    and contact lists, in a crowded scene with movers, frozen bodies and fast bodies."""
    rng = np.random.default_rng(seed)
    obstacles = "".join(
        f'[[obstacles]]\ntype = "circle"\ncenter = [{x}, {y}]\nradius = {r}\n'
        for x, y, r in zip(
            rng.uniform(0.5, 7.5, 12),
            rng.uniform(0.5, 5.5, 12),
            rng.uniform(0.1, 0.6, 12),
            strict=True,
        )
    )
    obstacles += '[[obstacles]]\ntype = "segment"\nstart = [1.0, 1.0]\nend = [6.0, 4.5]\n'
    obstacles += '[[obstacles]]\ntype = "polygon"\npoints = [[5, 1], [6.5, 1.2], [5.5, 2.5]]\n'
    geometry = arena(obstacles, size=(8.0, 6.0))
    n = 40
    pose = np.column_stack(
        [rng.uniform(0.3, 7.7, n), rng.uniform(0.3, 5.7, n), rng.uniform(-4, 4, n)]
    )
    radius = rng.uniform(0.1, 0.3, n)
    base = np.full(n, 0.3)
    movers = np.column_stack([rng.uniform(0, 8, 3), rng.uniform(0, 6, 3), np.full(3, 0.3)])
    frozen = rng.uniform(size=n) < 0.2
    contacts = 0
    for _ in range(15):
        wheels = rng.uniform(-1.0, 1.5, size=(n, 2))
        near = proximity(geometry, pose[:, :2], radius, movers)
        a, b = (
            step_bodies(
                geometry,
                pose,
                wheels,
                radius,
                base,
                0.1,
                frozen=frozen,
                extra_circles=movers,
                extra_labels=("m0", "m1", "m2"),
                near=tables,
            )
            for tables in (near, None)
        )
        assert a.pose.tobytes() == b.pose.tobytes()
        assert a.contact.tolist() == b.contact.tolist()
        assert a.contacts == b.contacts
        contacts += len(a.contacts)
        pose = a.pose
    assert contacts > 10  # crowded enough that contacts are exercised


@pytest.mark.parametrize(("seed", "far"), [(0, False), (1, False), (2, False), (3, True)])
def test_body_pairs_of_a_crowd_are_exactly_the_pairs_within_reach(seed: int, far: bool) -> None:
    """The many-body path (bodies binned into cells; with ``far``, a few bodies reaching
    much further than the rest, paired with everyone) against every pair tested directly."""
    from zenfleet_world.physics import _DENSE_PAIRS_MAX, _body_pairs

    rng = np.random.default_rng(seed)
    n = _DENSE_PAIRS_MAX + 200
    pose = np.column_stack([rng.uniform(0, 30, n), rng.uniform(0, 30, n), np.zeros(n)])
    pose[: n // 10, 0] = pose[n // 10 : 2 * (n // 10), 0]  # shared x: ties in the sort
    reach = rng.uniform(0.1, 0.6, n)
    if far:
        reach[[5, 60, 61, 300]] = [3.0, 8.0, 2.5, 0.0]
    moving = rng.random(n) < 0.7
    got = _body_pairs(pose, reach, moving)
    i, j = np.triu_indices(n, 1)
    near = np.hypot(*(pose[i, :2] - pose[j, :2]).T) <= reach[i] + reach[j]
    want = np.column_stack([i, j])[near & (moving[i] | moving[j])]
    assert len(want) > 50  # the crowd is dense enough that the test means something
    assert got.tolist() == want.tolist()


def crowd_geometry(rng: np.random.Generator, n_circles: int, n_segments: int) -> Geometry:
    size = 20.0
    text = "".join(
        f'[[obstacles]]\ntype = "circle"\ncenter = [{x}, {y}]\nradius = {r}\n'
        for x, y, r in zip(
            rng.uniform(1, size - 1, n_circles),
            rng.uniform(1, size - 1, n_circles),
            rng.uniform(0.1, 0.5, n_circles),
            strict=True,
        )
    )
    for x, y, dx, dy in rng.uniform([1, 1, -2, -2], [size - 3, size - 3, 2, 2], (n_segments, 4)):
        text += f'[[obstacles]]\ntype = "segment"\nstart = [{x}, {y}]\nend = [{x + dx}, {y + dy}]\n'
    text += '[[obstacles]]\ntype = "polygon"\npoints = [[5, 5], [6.5, 5.2], [5.5, 6.5]]\n'
    return arena(text, size=(size, size))


@pytest.mark.parametrize("seed", [0, 1])
def test_static_candidates_are_the_objects_within_reach(seed: int) -> None:
    """The binned static candidates of many bodies against every (point, object) pair: all
    pairs within reach, nothing beyond reach plus a rounding's width."""
    from zenfleet_world.physics import _static_candidates

    rng = np.random.default_rng(seed)
    geometry = crowd_geometry(rng, 150, 40)
    n = 400
    x, y = rng.uniform(-1, 21, n), rng.uniform(-1, 21, n)
    reach = rng.uniform(0.05, 0.6, n)
    reach[:3] = [1.7, 0.0, 3.1]  # a far-reaching point widens the bins for everyone
    q_c, cc, q_s, sg = _static_candidates(geometry, x, y, reach)
    c = geometry.circles
    disc_gap = np.hypot(x[:, None] - c[:, 0], y[:, None] - c[:, 1]) - c[:, 2] - reach[:, None]
    got_c = set(zip(q_c.tolist(), cc.tolist(), strict=True))
    assert set(zip(*np.nonzero(disc_gap <= 0.0), strict=True)) <= got_c
    assert all(disc_gap[p, k] <= 1e-6 for p, k in got_c)
    seg_gap = point_segment_distances(np.column_stack([x, y]), geometry.segments)
    seg_gap -= reach[:, None]
    got_s = set(zip(q_s.tolist(), sg.tolist(), strict=True))
    assert set(zip(*np.nonzero(seg_gap <= 0.0), strict=True)) <= got_s
    assert all(seg_gap[p, k] <= 1e-6 for p, k in got_s)
    assert len(got_c) > 20 and len(got_s) > 20  # enough pairs for the test to mean something


@pytest.mark.parametrize(("n", "n_circles", "dt"), [(40, 12, 0.1), (300, 120, 0.1), (60, 20, 1.0)])
def test_first_sample_shortcut_changes_nothing(
    monkeypatch: pytest.MonkeyPatch, n: int, n_circles: int, dt: float
) -> None:
    """Bodies pressed against what they touch are resolved from the first samples of each
    search round; with that shortcut disabled (no first sample ever blocked, so every body
    runs the full search) every step is the same, bit for bit: crowds pushing into obstacles,
    walls, movers and each other, some frozen, small and many-body paths, several substeps."""
    from zenfleet_world import physics

    rng = np.random.default_rng(n)
    geometry = crowd_geometry(rng, n_circles, 10)
    pose0 = np.column_stack(
        [rng.uniform(0.4, 19.6, n), rng.uniform(0.4, 19.6, n), rng.uniform(-4, 4, n)]
    )
    radius = rng.uniform(0.15, 0.3, n)
    base = np.full(n, 0.3)
    movers = np.column_stack([rng.uniform(0, 20, 3), rng.uniform(0, 20, 3), np.full(3, 0.4)])
    frozen = rng.uniform(size=n) < 0.1
    commands = [rng.uniform(-0.2, 1.0, size=(n, 2)) for _ in range(12)]

    def run() -> tuple[list[bytes], list[list[tuple[int, str | int]]]]:
        pose, poses, contacts = pose0, [], []
        for wheels in commands:
            result = step_bodies(
                geometry,
                pose,
                wheels,
                radius,
                base,
                dt,
                frozen=frozen,
                extra_circles=movers,
                extra_labels=("m0", "m1", "m2"),
            )
            pose = result.pose
            poses.append(pose.tobytes() + result.contact.tobytes())
            contacts.append(result.contacts)
        return poses, contacts

    with_shortcut = run()
    monkeypatch.setattr(physics, "_first_samples", lambda t0, t1: np.full(3, math.nan))
    without = run()
    assert with_shortcut == without
    flat = [c for step in with_shortcut[1] for c in step]
    assert sum(isinstance(o, int) for _, o in flat) > 5  # body pairs pressed together
    assert sum(isinstance(o, str) for _, o in flat) > 5  # and bodies against scenery
