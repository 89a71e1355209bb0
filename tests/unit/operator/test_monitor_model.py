"""The monitor's pure mapping from messages to batched arrays."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_operator.monitor_model import (
    LABEL_LIMIT,
    MAX_MARKS,
    QUANTITIES,
    RING_GAP_M,
    STATUS_COLORS,
    FleetIndex,
    MapModel,
    SeriesAssembler,
    agent_colors,
    event_line,
    goal_crosses,
    grid,
    grid_step_m,
    labels_shown,
    quantities_of,
    ray_segments,
    static_scene,
    status_rings,
)
from zenfleet_protocol.messages import (
    STATUSES,
    AgentEvent,
    AgentState,
    Arbitration,
    BodyInfo,
    Enables,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WorldInfo,
    WorldState,
)

LAYOUT = SensorLayout(angles=(0.0, math.pi / 2, math.pi), range=2.0, fov=0.3)


def slot(radius: float = 0.2, goal: tuple[float, float] | None = (9.0, 1.0)) -> SlotInfo:
    return SlotInfo(
        start=(1.0, 1.0, 0.0),
        goal=goal,
        enable=Enables(),
        body=BodyInfo(radius=radius, wheel_base=0.3, max_wheel_speed=0.5),
        sensors=LAYOUT,
    )


def info(**agents: SlotInfo) -> WorldInfo:
    return WorldInfo(
        name="t",
        size=(10.0, 6.0),
        dt=0.05,
        mode="realtime",
        obstacles=(
            {"type": "circle", "center": [4.0, 2.0], "radius": 0.5},
            {"type": "segment", "start": [6.0, 0.0], "end": [6.0, 3.0]},
            {"type": "polygon", "points": [[8.0, 5.0], [9.0, 5.0], [9.0, 6.0]]},
        ),
        agents=agents,
    )


def state(agent_id: str, tick: int, *, status: str = "driving", A: float = 0.5) -> AgentState:
    return AgentState(
        tick=tick,
        t=tick * 0.05,
        id=agent_id,
        pose=(1.0, 1.0, 0.0),
        status=status,
        goal=(9.0, 1.0),
        enables=Enables(),
        arb=Arbitration(A=A, B=0.25, dphi_oa=0.1, dphi_dtg=-0.2, phi_ref=0.3, v_ref=0.4),
        wheels_ref=(0.45, 0.35),
        controller="paper",
    )


def world(tick: int, **poses: tuple[float, float, float]) -> WorldState:
    return WorldState(tick=tick, t=tick * 0.05, agents=dict(poses))


# -- static scene -------------------------------------------------------------------------------


def test_static_scene_draws_every_obstacle_kind() -> None:
    scene = static_scene(info())
    assert scene.problems == ()
    np.testing.assert_array_equal(scene.disc_centers, [[4.0, 2.0]])
    np.testing.assert_array_equal(scene.disc_radii, [0.5])
    segment, polygon = scene.outlines
    np.testing.assert_array_equal(segment, [[6.0, 0.0], [6.0, 3.0]])
    assert polygon.shape == (4, 2) and (polygon[0] == polygon[-1]).all()  # closed
    np.testing.assert_array_equal(scene.arena[[0, 2]], [[0.0, 0.0], [10.0, 6.0]])


def test_static_scene_reports_bad_obstacles_and_keeps_the_good_ones() -> None:
    bad = WorldInfo(
        name="t",
        size=(4.0, 4.0),
        dt=0.05,
        mode="realtime",
        obstacles=(
            {"type": "circle", "center": [1.0, 1.0], "radius": -1.0},
            {"type": "blob"},
            {"type": "polygon", "points": [[0, 0], [1, 1]]},
            {"type": "segment", "start": [0, True], "end": [1, 1]},
            {"type": "circle", "center": [2.0, 2.0], "radius": 0.3},
        ),
    )
    scene = static_scene(bad)
    assert len(scene.problems) == 4
    assert scene.problems[0].startswith("obstacle 0: radius")
    assert "unknown type 'blob'" in scene.problems[1]
    np.testing.assert_array_equal(scene.disc_centers, [[2.0, 2.0]])


_json = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.dictionaries(
            st.sampled_from(["type", "center", "radius", "start", "end", "points"]),
            _json,
        ).map(lambda d: {"type": d.get("type", "circle"), **d}),
        max_size=5,
    )
)
def test_static_scene_never_raises_on_free_form_obstacles(obstacles: list[dict[str, Any]]) -> None:
    wi = WorldInfo(name="t", size=(4.0, 4.0), dt=0.05, mode="realtime", obstacles=tuple(obstacles))
    scene = static_scene(wi)
    drawn = len(scene.disc_radii) + len(scene.outlines)
    assert drawn + len(scene.problems) == len(obstacles)
    assert np.isfinite(scene.disc_centers).all()
    assert all(np.isfinite(o).all() for o in scene.outlines)


# -- fleet index and map ------------------------------------------------------------------------


def test_fleet_index_rows_are_stable_and_slots_come_first() -> None:
    model = MapModel()
    model.on_agent_state(state("zz", 0))
    model.on_world_info(info(a1=slot(), a2=slot()))
    model.on_agent_state(state("a2", 0))
    assert model.index.ids == ("zz", "a1", "a2")
    index = FleetIndex()
    index.add(["b", "a"])
    version = index.version
    index.add(["a", "b"])
    assert index.version == version and index.row("a") == 1
    index.row("c")
    assert index.version > version and index.ids == ("b", "a", "c")


def test_every_status_has_its_own_colour() -> None:
    assert set(STATUS_COLORS) == set(STATUSES)
    assert len(set(STATUS_COLORS.values())) == len(STATUSES)


def test_frame_positions_headings_colours_and_measured_speed() -> None:
    model = MapModel()
    model.on_world_info(info(a1=slot(radius=0.2), a2=slot(radius=0.4)))
    model.on_agent_state(state("a1", 0, status="arrived"))
    first = model.frame(world(0, a1=(1.0, 1.0, 0.0), a2=(2.0, 2.0, math.pi / 2)))
    assert np.isnan(first.speeds).all()  # nothing to compare with yet
    frame = model.frame(world(1, a1=(1.02, 1.0, 0.0), a2=(2.0, 2.0, math.pi / 2)))
    np.testing.assert_allclose(frame.positions, [[1.02, 1.0], [2.0, 2.0]])
    np.testing.assert_allclose(frame.headings, [[0.3, 0.0], [0.0, 0.6]], atol=1e-12)
    np.testing.assert_allclose(frame.speeds, [0.4, 0.0], atol=1e-9)  # 0.02 m in 0.05 s
    # Each agent in its own colour; the status is the ring's: a1 arrived, a2 not heard yet.
    np.testing.assert_array_equal(frame.colors, agent_colors(2))
    assert len(frame.rings.strips) == 1 and tuple(frame.rings.colors[0]) == STATUS_COLORS["arrived"]
    ring = frame.rings.strips[0]
    np.testing.assert_allclose(np.hypot(*(ring - [1.02, 1.0]).T), 0.2 + RING_GAP_M)


def test_a_driving_or_absent_agent_has_no_ring() -> None:
    rings = status_rings(
        np.array([[1.0, 1.0], [2.0, 2.0], [np.nan, np.nan], [3.0, 3.0]]),
        np.full(4, 0.2),
        ["driving", "blocked", "stopped", None],
    )
    assert len(rings.strips) == 1 and tuple(rings.colors[0]) == STATUS_COLORS["blocked"]


def test_agent_colours_are_distinct_up_to_a_hundred_and_stable() -> None:
    colors = agent_colors(100)
    assert colors.shape == (100, 4) and (colors[:, 3] == 255).all()
    assert len({tuple(c) for c in colors}) == 100
    np.testing.assert_array_equal(agent_colors(3), colors[:3])  # a row keeps its colour
    # none is a grey (the obstacles' colour): the channels of each colour differ
    assert (colors[:, :3].max(axis=1).astype(int) - colors[:, :3].min(axis=1) >= 60).all()


def test_labels_only_for_a_small_fleet() -> None:
    assert labels_shown(3) and labels_shown(LABEL_LIMIT)
    assert not labels_shown(LABEL_LIMIT + 1) and not labels_shown(100)


def test_grid_spacing_lines_and_scale_marks() -> None:
    assert grid_step_m((10.0, 6.0)) == 0.5 and grid_step_m((12.0, 8.0)) == 1.0
    assert grid_step_m((30.0, 30.0)) == 2.0 and grid_step_m((1000.0, 10.0)) == 50.0
    g = grid((4.0, 2.0))
    assert g.step_m == 0.5
    assert len(g.lines) == 7 + 3  # x = 0.5 … 3.5 and y = 0.5 … 1.5, inside the border
    # eight steps along x: a mark on every grid line (0 m … 4 m), then y's 0.5 m … 2 m
    assert g.mark_labels[:3] == ("0 m", "0.5 m", "1 m") and len(g.mark_labels) == 9 + 4
    assert (g.mark_positions[:9, 1] < 0).all() and (g.mark_positions[9:, 0] < 0).all()
    # twenty steps: a mark on every fourth, so that labels stay apart
    assert grid((10.0, 6.0)).mark_labels == (
        *("0 m", "2 m", "4 m", "6 m", "8 m", "10 m"),
        *("2 m", "4 m", "6 m"),
    )
    assert len(grid((16.0, 12.0)).mark_labels) <= 2 * MAX_MARKS


def test_goal_crosses_are_two_segments_through_each_goal() -> None:
    crosses = goal_crosses(np.array([[1.0, 2.0], [5.0, 5.0]]), half_m=0.1)
    assert crosses.shape == (4, 2, 2)
    np.testing.assert_allclose(crosses.mean(axis=1), [[1, 2], [1, 2], [5, 5], [5, 5]])
    np.testing.assert_allclose(np.linalg.norm(crosses[:, 1] - crosses[:, 0], axis=1), 0.2)


def test_an_agent_missing_from_the_world_state_is_nan() -> None:
    model = MapModel()
    model.on_world_info(info(a1=slot(), a2=slot()))
    frame = model.frame(world(0, a2=(2.0, 2.0, 0.0)))
    assert np.isnan(frame.positions[0]).all() and not np.isnan(frame.positions[1]).any()


def test_tick_going_back_is_a_world_restart() -> None:
    model = MapModel(trail_every=1)
    model.on_world_info(info(a1=slot()))
    model.frame(world(10, a1=(1.0, 1.0, 0.0)))
    model.trail_step(world(10, a1=(1.0, 1.0, 0.0)))
    frame = model.frame(world(0, a1=(5.0, 5.0, 0.0)))
    assert model.restarts == 1
    assert np.isnan(frame.speeds).all()
    segments = model.trail_step(world(0, a1=(5.0, 5.0, 0.0)))
    assert segments is not None and np.isnan(segments).all()  # no segment across the restart


def test_trail_steps_connect_successive_points() -> None:
    model = MapModel(trail_every=5)
    model.on_world_info(info(a1=slot()))
    assert model.trail_step(world(3, a1=(1.0, 1.0, 0.0))) is None
    first = model.trail_step(world(5, a1=(1.0, 1.0, 0.0)))
    assert first is not None and np.isnan(first).all()
    second = model.trail_step(world(10, a1=(2.0, 1.5, 0.0)))
    assert second is not None
    np.testing.assert_array_equal(second[0], [[1.0, 1.0], [2.0, 1.5]])


def test_goals_follow_the_newest_state() -> None:
    model = MapModel()
    model.on_world_info(info(a1=slot(goal=(9.0, 1.0)), a2=slot(goal=None)))
    ids, goals = model.goals()
    assert ids == ("a1",) and goals.tolist() == [[9.0, 1.0]]
    version = model.goals_version
    model.on_agent_state(state("a2", 3))  # state() carries goal (9, 1)
    assert model.goals_version > version
    assert model.goals()[0] == ("a1", "a2")


def test_ray_segments_start_on_the_rim_and_mark_hits() -> None:
    rays = ray_segments((1.0, 2.0, math.pi / 2), 0.25, LAYOUT, (0.5, 2.0, 1.0))
    assert rays.segments.shape == (3, 2, 2)
    # sensor 0 looks along the heading (+y): from (1, 2.25) to (1, 2.75)
    np.testing.assert_allclose(rays.segments[0], [[1.0, 2.25], [1.0, 2.75]], atol=1e-12)
    # sensor 1 at +90° from the heading looks along -x
    np.testing.assert_allclose(rays.segments[1], [[0.75, 2.0], [-1.25, 2.0]], atol=1e-12)
    assert rays.hits.tolist() == [True, False, True]


def test_rays_of_the_fleet_use_the_slot_layouts() -> None:
    model = MapModel()
    model.on_world_info(info(a1=slot()))
    packet = SensorPacket(
        tick=0,
        t=0.0,
        pose=(1.0, 1.0, 0.0),
        wheels=(0.0, 0.0),
        ranges=(2.0, 2.0, 2.0),
        contact=False,
    )
    rays = model.rays({"a1": packet, "ghost": packet})
    assert rays.segments.shape == (3, 2, 2) and not rays.hits.any()


# -- series -------------------------------------------------------------------------------------


def test_quantities_square_the_weights() -> None:
    values = dict(zip(QUANTITIES, quantities_of(state("a1", 0, A=0.5)), strict=True))
    assert values["A2"] == 0.25 and values["B2"] == 0.0625
    assert values["wheel_ref_right"] == 0.45 and values["wheel_ref_left"] == 0.35


def test_a_tick_is_cut_once_every_active_agent_reported() -> None:
    index = FleetIndex()
    series = SeriesAssembler(index, hold_s=10.0)
    series.push(state("a1", 0), 0.0)
    series.push(state("a2", 0), 0.0)
    assert series.pop_ready(0.0) is not None  # both were heard: complete
    series.push(state("a1", 1), 0.1)
    assert series.pop_ready(0.1) is None  # a2 is active and has not answered tick 1
    series.push(state("a2", 1), 0.12)
    rows = series.pop_ready(0.12)
    assert rows is not None and rows.ticks.tolist() == [1]
    np.testing.assert_allclose(rows.values["A2"], [[0.25, 0.25]])


def test_a_silent_agent_does_not_hold_rows_forever() -> None:
    index = FleetIndex()
    series = SeriesAssembler(index, hold_s=0.25)
    series.push(state("a1", 0), 0.0)
    series.push(state("a2", 0), 0.0)
    series.pop_ready(0.0)
    series.push(state("a1", 1), 0.05)
    assert series.pop_ready(0.2) is None
    rows = series.pop_ready(0.31)  # held long enough
    assert rows is not None and rows.ticks.tolist() == [1]
    assert rows.values["v_ref"][0, 0] == pytest.approx(0.4) and np.isnan(rows.values["v_ref"][0, 1])


def test_late_and_repeated_ticks_are_dropped_and_rows_stay_in_order() -> None:
    index = FleetIndex()
    series = SeriesAssembler(index, hold_s=0.0)
    for tick in (2, 0, 1):
        series.push(state("a1", tick), 0.0)
    rows = series.pop_ready(0.0)
    assert rows is not None and rows.ticks.tolist() == [0, 1, 2]
    series.push(state("a1", 2), 0.1)  # a heartbeat repeats the last tick
    series.push(state("a1", 1), 0.1)
    assert series.pop_ready(0.1) is None and series.late == 2
    series.push(state("a1", 3), 0.2)
    rows = series.pop_ready(0.2)
    assert rows is not None and rows.ticks.tolist() == [3]


def test_reset_lets_ticks_start_over() -> None:
    index = FleetIndex()
    series = SeriesAssembler(index, hold_s=0.0)
    series.push(state("a1", 50), 0.0)
    series.pop_ready(0.0)
    series.reset()
    series.push(state("a1", 0), 0.1)
    rows = series.pop_ready(0.1)
    assert rows is not None and rows.ticks.tolist() == [0]


def test_flush_cuts_everything_pending() -> None:
    series = SeriesAssembler(FleetIndex(), hold_s=100.0)
    series.push(state("a1", 0), 0.0)
    series.push(state("a2", 1), 0.0)
    rows = series.pop_ready(0.0, flush=True)
    assert rows is not None and len(rows) == 2


# -- events -------------------------------------------------------------------------------------


def event(kind: str, data: dict[str, Any]) -> AgentEvent:
    return AgentEvent(seq=1, tick=20, t=1.0, kind=kind, data=data)


def test_event_lines() -> None:
    assert event_line("a1", event("status", {"from": "driving", "to": "blocked"})) == (
        "t=1.00 s  a1: driving → blocked",
        "WARN",
    )
    text, level = event_line("a2", event("goal_reached", {"goal": [9.0, 1.5]}))
    assert text == "t=1.00 s  a2: goal_reached (goal=[9, 1.5])" and level == "INFO"


@settings(max_examples=100, deadline=None)
@given(st.text(min_size=1, max_size=20), st.dictionaries(st.text(max_size=8), _json, max_size=4))
def test_event_line_never_raises(kind: str, data: dict[str, Any]) -> None:
    text, level = event_line("a1", event(kind, data))
    assert text.startswith("t=1.00 s  a1: ") and level in ("INFO", "WARN")
