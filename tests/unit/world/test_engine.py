"""The in-process world engine: ticks, readings, contacts, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from zenfleet_world import engine as engine_module
from zenfleet_world import sensors as sensors_module
from zenfleet_world.engine import BodyReading, WorldEngine
from zenfleet_world.geometry import is_small
from zenfleet_world.scenario import load_scenario, parse_scenario
from zenfleet_world.sensors import cast_ranges

TWO = """
name = "two"
seed = 5
[world]
size = [6.0, 4.0]
dt = 0.1
[sensors]
count = 8
noise = 0.02
dropout = 0.1
[[agents]]
id = "a"
start = [1.0, 2.0, 0.0]
[[agents]]
id = "b"
start = [3.0, 2.0, 3.141592653589793]
sensors = { noise = 0.0, dropout = 0.0 }
"""


def test_tick_sequence_on_the_lanes_scenario() -> None:
    engine = WorldEngine(load_scenario("lanes"))
    assert engine.agent_ids == ("a1", "a2", "a3")
    assert (engine.tick, engine.t_s) == (0, 0.0)
    readings = engine.sense()
    assert set(readings) == {"a1", "a2", "a3"}
    for agent in engine.scenario.agents:
        reading = readings[agent.id]
        assert isinstance(reading, BodyReading)
        assert reading.pose == agent.start
        assert reading.wheels == (0.0, 0.0)
        assert len(reading.ranges) == 16
        assert all(0.0 <= r <= 2.0 for r in reading.ranges)
        assert reading.contact is False

    for _ in range(10):
        assert engine.step(dict.fromkeys(engine.agent_ids, (0.3, 0.3))) == []
    assert engine.tick == 10
    assert engine.t_s == pytest.approx(0.5)
    for agent in engine.scenario.agents:
        x, y, heading = engine.poses()[agent.id]
        assert x == pytest.approx(agent.start[0] + 0.3 * 0.5)
        assert (y, heading) == (agent.start[1], 0.0)
        assert engine.sense()[agent.id].wheels == (0.3, 0.3)

    # Commands are clamped keeping curvature; a missing id drives 0; frozen bodies stay.
    before = engine.poses()
    engine.step({"a1": (1.0, 1.0), "a2": (0.4, 0.4)}, frozen={"a2"})
    after = engine.poses()
    assert after["a1"][0] == pytest.approx(before["a1"][0] + 0.5 * 0.05)
    assert after["a2"] == before["a2"]
    assert after["a3"] == before["a3"]
    readings = engine.sense()
    assert readings["a1"].wheels == (0.5, 0.5)
    assert readings["a2"].wheels == (0.0, 0.0)


def test_driving_into_the_wall_reports_contacts() -> None:
    engine = WorldEngine(load_scenario("lanes"))
    full = dict.fromkeys(engine.agent_ids, (0.5, 0.5))
    contacts: list[tuple[str, str]] = []
    for _ in range(400):
        contacts = engine.step(full)
        if contacts:
            break
    assert contacts == [("a1", "wall"), ("a2", "wall"), ("a3", "wall")]
    readings = engine.sense()
    for agent_id in engine.agent_ids:
        assert readings[agent_id].contact is True
        assert 10.0 - 0.2 - 1e-3 <= readings[agent_id].pose[0] <= 10.0 - 0.2
        assert readings[agent_id].ranges[0] == pytest.approx(0.0, abs=1e-3)
    # Still pushing: still in contact, no motion.
    assert engine.step(full) == [("a1", "wall"), ("a2", "wall"), ("a3", "wall")]
    # Backing off clears the contact.
    assert engine.step(dict.fromkeys(engine.agent_ids, (-0.5, -0.5))) == []
    assert not any(r.contact for r in engine.sense().values())


def test_body_contact_names_both_agents() -> None:
    engine = WorldEngine(parse_scenario(TWO, source="two.toml"))
    seen: list[tuple[str, str]] = []
    for _ in range(30):
        seen += engine.step({"a": (0.5, 0.5), "b": (0.5, 0.5)})
    assert ("a", "b") in seen
    poses = engine.poses()
    assert poses["b"][0] - poses["a"][0] == pytest.approx(0.4, abs=1e-3)
    assert poses["b"][0] - poses["a"][0] >= 0.4


def test_deterministic_readings_reset_and_per_tick_cache() -> None:
    scenario = parse_scenario(TWO, source="two.toml")

    def run(engine: WorldEngine) -> list[dict[str, BodyReading]]:
        out = []
        for k in range(8):
            out.append(engine.sense())
            assert engine.sense() == out[-1]  # same tick, same readings (no extra draws)
            engine.step({"a": (0.2, 0.1 * k), "b": (-0.1, 0.1)})
        return out

    first = WorldEngine(scenario)
    a = run(first)
    b = run(WorldEngine(scenario))
    assert a == b
    first.reset()
    assert (first.tick, first.poses()["a"]) == (0, (1.0, 2.0, 0.0))
    assert run(first) == a
    # Agent b has no faults: its readings are the clean ray cast; agent a's are noisy.
    fresh = WorldEngine(scenario)
    clean = cast_ranges(
        fresh.geometry,
        np.array([agent.start for agent in scenario.agents]),
        np.array([agent.body.radius_m for agent in scenario.agents]),
        [agent.sensors for agent in scenario.agents],
    )
    readings = fresh.sense()
    assert readings["b"].ranges == tuple(clean[1].tolist())
    assert readings["a"].ranges != tuple(clean[0].tolist())


def test_unknown_ids_are_refused() -> None:
    engine = WorldEngine(parse_scenario(TWO, source="two.toml"))
    with pytest.raises(KeyError, match="unknown agent id 'zz'"):
        engine.step({"zz": (0.1, 0.1)})
    with pytest.raises(KeyError, match="unknown agent id 'zz'"):
        engine.step({}, frozen=["zz"])
    assert engine.tick == 0


@pytest.mark.parametrize("movers", [False, True])
def test_a_world_without_bodies_ticks_and_takes_a_joiner(movers: bool) -> None:
    """No agent slots (agents only join later), with or without movers: sensing and stepping
    an empty fleet work, and a joiner is then sensed like any body."""
    text = 'name = "empty"\n[world]\nsize = [8.0, 6.0]\n'
    if movers:
        text += "[[movers]]\nradius = 0.3\nspeed = 0.4\npath = [[1.0, 1.0], [7.0, 1.0]]\n"
    engine = WorldEngine(parse_scenario(text, source="empty.toml"))
    for _ in range(3):
        assert engine.sense() == {}
        engine.step({})
    assert engine.tick == 3
    spec = engine.admit("late")
    readings = engine.sense()
    assert list(readings) == ["late"] and len(readings["late"].ranges) == spec.sensors.count


def test_a_withdrawn_joiner_leaves_no_trace_and_slots_cannot_be_withdrawn() -> None:
    engine = WorldEngine(load_scenario("default"))
    engine.step(dict.fromkeys(engine.agent_ids, (0.3, 0.2)))
    before = engine.poses()
    engine.admit("ghost")
    engine.admit("late")
    engine.withdraw("ghost")
    assert engine.agent_ids == (*before, "late")
    assert {k: engine.poses()[k] for k in before} == before
    readings = engine.sense()
    assert list(readings) == [*before, "late"]
    engine.step({"late": (0.2, 0.2)})  # the arrays still line up with the bodies
    with pytest.raises(ValueError, match="not a dynamic joiner"):
        engine.withdraw(next(iter(before)))
    with pytest.raises(ValueError, match="not a dynamic joiner"):
        engine.withdraw("ghost")


@pytest.mark.parametrize("name", ["showcase", "circle8"])
def test_small_scene_tables_do_not_change_a_run(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The engine's small-scene path (proximity tables shared by the sensors and the step)
    and the culled path give the same run, bit for bit: readings, poses, contacts."""

    def run() -> list[tuple[bytes, bytes, list[tuple[str, str]]]]:
        engine = WorldEngine(load_scenario(name))
        rng = np.random.default_rng(3)
        out = []
        for _ in range(150):
            flat = engine.ranges_flat()
            ids = engine.agent_ids
            wheels = rng.uniform(0.0, 1.0, size=(len(ids), 2)).tolist()
            contacts = engine.step(dict(zip(ids, map(tuple, wheels), strict=True)))
            pose = np.array([engine.poses()[i] for i in ids])
            out.append((flat.tobytes(), pose.tobytes(), contacts))
        return out

    probe = WorldEngine(load_scenario(name))
    assert is_small(probe.geometry, len(probe.agent_ids), len(probe.movers()))
    small = run()
    monkeypatch.setattr(engine_module, "is_small", lambda *_: False)
    monkeypatch.setattr(sensors_module, "is_small", lambda *_: False)
    culled = run()
    assert small == culled
    assert any(contacts for _, _, contacts in small)  # the runs exercise contacts
