"""Movers (bounce, cycle) and their contacts, fields, dynamic joiners, in the engine."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zenfleet_world.engine import NoFreeSpotError, WorldEngine
from zenfleet_world.fields import sample_field
from zenfleet_world.movers import build_tracks
from zenfleet_world.scenario import FieldSource, FieldSpec, MoverSpec, parse_scenario


def test_bounce_and_cycle_positions() -> None:
    bounce, cycle = build_tracks(
        (
            MoverSpec(0.3, ((0.0, 0.0), (4.0, 0.0)), 1.0, "bounce"),
            MoverSpec(0.3, ((0.0, 0.0), (2.0, 0.0), (2.0, 2.0)), 1.0, "cycle"),
        )
    )
    assert bounce.position(0.0) == (0.0, 0.0)
    assert bounce.position(3.0) == pytest.approx((3.0, 0.0))
    assert bounce.position(5.0) == pytest.approx((3.0, 0.0))  # on its way back
    assert bounce.position(8.0) == pytest.approx((0.0, 0.0))
    assert bounce.position(9.5) == pytest.approx((1.5, 0.0))
    # cycle: 2 + 2 + sqrt(8) round, back along the diagonal
    period = 4.0 + math.sqrt(8.0)
    assert cycle.period_m == pytest.approx(period)
    assert cycle.position(3.0) == pytest.approx((2.0, 1.0))
    assert cycle.position(4.0 + math.sqrt(2.0)) == pytest.approx((1.0, 1.0))
    assert cycle.position(period + 1.0) == pytest.approx((1.0, 0.0))


MOVER_SCENE = """
name = "m"
[world]
size = [10.0, 6.0]
dt = 0.1
[[movers]]
radius = 0.3
path = [[1.0, 3.0], [9.0, 3.0]]
speed = 1.0
[[agents]]
id = "a"
start = [5.0, 3.0, 0.0]
[[agents]]
id = "b"
start = [5.0, 5.0, 0.0]
"""


def test_a_mover_holds_at_a_body_and_both_report_the_contact() -> None:
    engine = WorldEngine(parse_scenario(MOVER_SCENE, source="m.toml"))
    assert engine.movers() == ((1.0, 3.0, 0.3),)
    contacts: list[tuple[str, str]] = []
    for _ in range(60):
        contacts += engine.step({})
    (mx, my, mr) = engine.movers()[0]
    # Held where it touches body a (radius 0.2), never overlapping it.
    assert 0.0 <= (5.0 - 0.2 - mr) - mx <= 1e-3
    assert my == 3.0
    assert ("a", "mover:0") in contacts
    assert engine.sense()["a"].contact is True
    assert engine.sense()["b"].contact is False
    # The body sees the mover in front of its backward sensor.
    back = engine.sense()["a"].ranges[8]  # sensor 8 of 16 points backwards
    assert back == pytest.approx(0.0, abs=2e-3)


def test_a_body_stops_at_a_mover_and_a_freed_mover_moves_on() -> None:
    up = "start = [5.0, 2.45, 1.5707963267948966]"
    scene = MOVER_SCENE.replace("start = [5.0, 3.0, 0.0]", up)
    engine = WorldEngine(parse_scenario(scene, source="m.toml"))
    for _ in range(30):  # the mover reaches x = 4
        engine.step({})
    seen = []
    for _ in range(60):  # a creeps up across the mover's lane at 0.1 m/s
        seen += engine.step({"a": (0.1, 0.1)})
        mx, my, mr = engine.movers()[0]
        ax, ay, _ = engine.poses()["a"]
        assert math.hypot(ax - mx, ay - my) >= 0.2 + mr - 1e-9
    assert ("a", "mover:0") in seen
    held_x = engine.movers()[0][0]
    assert held_x < 5.0
    for _ in range(40):  # a backs out of the lane; the mover goes on
        engine.step({"a": (-0.5, -0.5)})
    assert engine.movers()[0][0] > 5.5


def test_fields_are_sampled_at_each_body() -> None:
    spec = FieldSpec(
        "r", (FieldSource((6.0, 4.0), 2.0, 1.5), FieldSource((0.0, 0.0), 1.0, 1.0)), 0.5
    )
    points = np.array([[6.0, 4.0], [7.5, 4.0], [0.0, 0.0]])
    got = sample_field(spec, points)
    want = [
        0.5 + 2.0 + math.exp(-52.0 / 2.0),
        0.5 + 2.0 * math.exp(-0.5) + math.exp(-(7.5**2 + 16.0) / 2.0),
        0.5 + 2.0 * math.exp(-52.0 / (2 * 2.25)) + 1.0,
    ]
    assert got.tolist() == pytest.approx(want)
    scene = MOVER_SCENE + (
        '[[fields]]\nname = "heat"\n'
        "sources = [{ center = [5.0, 3.0], strength = 3.0, sigma = 1.0 }]\n"
    )
    engine = WorldEngine(parse_scenario(scene, source="m.toml"))
    readings = engine.sense()
    assert readings["a"].fields == {"heat": pytest.approx(3.0)}
    assert readings["b"].fields == {"heat": pytest.approx(3.0 * math.exp(-2.0))}


def test_a_field_without_sources_is_its_base_everywhere() -> None:
    scene = MOVER_SCENE + '[[fields]]\nname = "level"\nbase = 2.5\nsources = []\n'
    engine = WorldEngine(parse_scenario(scene, source="m.toml"))
    assert {r.fields["level"] for r in engine.sense().values()} == {2.5}


def test_dynamic_joiners_are_placed_free_deterministically_and_sensed() -> None:
    scenario = parse_scenario(MOVER_SCENE, source="m.toml")
    engine = WorldEngine(scenario)
    spec = engine.admit("new-1")
    assert engine.admit("new-1") == spec  # idempotent
    assert engine.admit("a") == scenario.agents[0]
    assert engine.agent_ids == ("a", "b", "new-1")
    x, y, _ = spec.start
    for other in scenario.agents:
        assert math.dist((x, y), other.start[:2]) >= 0.4
    assert not (abs(y - 3.0) < 0.5)  # off the mover's lane
    assert WorldEngine(scenario).admit("new-1") == spec  # seeded by (seed, id)
    readings = engine.sense()
    assert readings["new-1"].pose == pytest.approx((*spec.start[:2], readings["new-1"].pose[2]))
    assert len(readings["new-1"].ranges) == 16
    engine.step({"new-1": (0.3, 0.3)})
    assert engine.poses()["new-1"] != readings["new-1"].pose
    engine.reset()
    assert engine.poses()["new-1"][:2] == spec.start[:2]


def test_no_free_spot_is_an_error() -> None:
    tiny = (
        'name = "t"\n[world]\nsize = [0.5, 0.5]\n[[agents]]\nid = "a"\nstart = [0.25, 0.25, 0.0]\n'
    )
    engine = WorldEngine(parse_scenario(tiny, source="t.toml"))
    with pytest.raises(NoFreeSpotError, match="no free spot for agent 'b'"):
        engine.admit("b")
