"""The Rerun adapter writes what the model computed: read the .rrd back with Rerun's chunk API."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rrd_reading import read_rrd
from zenfleet_operator.monitor import Recorder, SinkError, SinkOptions
from zenfleet_operator.monitor_model import QUANTITIES, MapModel, SeriesAssembler, static_scene
from zenfleet_protocol.messages import (
    AgentState,
    Arbitration,
    BodyInfo,
    Enables,
    SensorLayout,
    SlotInfo,
    WorldInfo,
    WorldState,
)

SLOT = SlotInfo(
    start=(1.0, 1.0, 0.0),
    goal=(9.0, 1.0),
    enable=Enables(),
    body=BodyInfo(radius=0.2, wheel_base=0.3, max_wheel_speed=0.5),
    sensors=SensorLayout(angles=(0.0, math.pi), range=2.0, fov=0.3),
)
INFO = WorldInfo(
    name="t",
    size=(10.0, 6.0),
    dt=0.05,
    mode="realtime",
    obstacles=({"type": "circle", "center": [4.0, 2.0], "radius": 0.5},),
    agents={"a1": SLOT, "a2": SLOT},
)


def agent_state(agent_id: str, tick: int) -> AgentState:
    return AgentState(
        tick=tick,
        t=tick * 0.05,
        id=agent_id,
        pose=(1.0, 1.0, 0.0),
        status="driving",
        goal=(9.0, 1.0),
        enables=Enables(),
        arb=Arbitration(A=0.5, B=1.0, v_ref=0.3),
        wheels_ref=(0.3, 0.3),
        controller="paper",
    )


def test_a_recording_has_the_static_scene_and_one_row_per_tick(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    recorder = Recorder(SinkOptions(save=path, recording_id="shared-id"))
    model = MapModel(trail_every=2)
    series = SeriesAssembler(model.index, hold_s=0.0)
    try:
        model.on_world_info(INFO)
        recorder.log_scene(static_scene(INFO))
        for tick in range(10):
            ws = WorldState(
                tick=tick,
                t=tick * 0.05,
                agents={"a1": (1.0 + 0.02 * tick, 1.0, 0.0), "a2": (2.0, 3.0, 1.0)},
                movers=((5.0, 0.1 * tick, 0.3),) if tick < 8 else (),
            )
            for agent_id in ("a1", "a2"):
                model.on_agent_state(agent_state(agent_id, tick))
                series.push(agent_state(agent_id, tick), 0.0)
            frame = model.frame(ws)
            recorder.log_series_styles(model.index)
            recorder.log_frame(frame, model.index.ids)
            trail = model.trail_step(ws)
            if trail is not None:
                recorder.log_trail(ws.tick, ws.t, trail)
            rows = series.pop_ready(0.0)
            assert rows is not None
            recorder.log_series(rows)
        ids, goals = model.goals()
        recorder.log_goals(9, 0.45, ids, goals, model.goal_colors(ids))
        recorder.log_event(3, 0.15, "a1", "a1: idle → driving", "INFO")
    finally:
        recorder.close()
    rec = read_rrd(path)
    assert rec.application_id == "zenfleet" and rec.recording_id == "shared-id"
    static = ("/map/arena", "/map/grid", "/map/scale", "/map/obstacles/discs")
    for entity in ("/map", *static, "/map/obstacles/outlines"):
        assert rec.is_static(entity), entity
    assert "10 m" in rec.flat("/map/scale", "Points2D:labels")
    assert rec.ticks("/map/agents") == list(range(10))
    assert set(rec.flat("/map/agents", "Points2D:labels")) == {"a1", "a2"}
    # the agents' dots and their plot lines share each agent's colour
    dots = rec.column("/map/agents", "Points2D:colors", static=False)[-1]
    assert dots == rec.flat("/series/A2", "SeriesLines:colors")
    assert rec.ticks("/map/goals") == [9]
    for name in (*QUANTITIES, "speed"):
        assert rec.ticks(f"/series/{name}") == list(range(10)), name
        assert rec.flat(f"/series/{name}", "SeriesLines:names") == ["a1", "a2"]
    a2 = [row for row in rec.column("/series/A2", "Scalars:scalars") if row is not None]
    assert all(np.allclose(row, [0.25, 0.25]) for row in a2)
    assert len(rec.ticks("/map/trail")) == 5
    # movers every tick while there are some, then one empty batch clears them
    assert rec.ticks("/map/movers") == list(range(9))
    movers = rec.column("/map/movers", "Points2D:positions", static=False)
    assert np.allclose(movers[3], [[5.0, 0.3]]) and movers[-1] == []
    assert rec.ticks("/events/a1") == [3]
    assert rec.flat("/events/a1", "TextLog:text") == ["a1: idle → driving"]


def test_an_unwritable_save_path_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "dir.rrd").mkdir()
    with pytest.raises(SinkError, match="is a folder"):
        Recorder(SinkOptions(save=tmp_path / "dir.rrd"))
