"""Scenario schema: loading, defaults, overrides and one-line error messages."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from zenfleet_protocol import limits
from zenfleet_protocol.cells import DEFAULT_RADIUS_M, cell_size_for
from zenfleet_world.info import wire_checked
from zenfleet_world.scenario import (
    AgentSpec,
    CircleObstacle,
    EnableFlags,
    PolygonObstacle,
    ScenarioError,
    SegmentObstacle,
    builtin_scenarios,
    load_scenario,
    parse_scenario,
)

BASE = """
name = "t"
[world]
size = [10.0, 6.0]
[[obstacles]]
type = "circle"
center = [5.0, 3.0]
radius = 0.5
[[agents]]
id = "a1"
start = [1.0, 1.0, 0.0]
"""


def error_of(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="my.toml")
    message = str(info.value)
    assert "\n" not in message
    return message


def test_the_lanes_scenario_keeps_every_lane_free() -> None:
    scenario = load_scenario("lanes")
    assert scenario.name == "lanes"
    assert scenario.world.size_m == (10.0, 6.0)
    assert [a.id for a in scenario.agents] == ["a1", "a2", "a3"]
    for agent, lane in zip(scenario.agents, (1.5, 3.0, 4.5), strict=True):
        assert agent.start == (1.0, lane, 0.0)
        assert agent.goal == (9.0, lane)
    # Lanes are free: every obstacle keeps >= 0.3 m from every body on its straight lane.
    for obstacle in scenario.obstacles:
        assert isinstance(obstacle, CircleObstacle)
        for agent in scenario.agents:
            gap = abs(obstacle.center[1] - agent.start[1]) - obstacle.radius_m - agent.body.radius_m
            assert gap >= 0.3 - 1e-12
    assert ("lanes", scenario.description) in builtin_scenarios()


def _clearance_of_line(
    start: tuple[float, float], goal: tuple[float, float], center: tuple[float, float]
) -> float:
    """Distance from ``center`` to the segment start-goal (m)."""
    sx, sy = start
    dx, dy = goal[0] - sx, goal[1] - sy
    u = max(0.0, min(1.0, ((center[0] - sx) * dx + (center[1] - sy) * dy) / (dx * dx + dy * dy)))
    return math.hypot(sx + u * dx - center[0], sy + u * dy - center[1])


def test_the_default_scenario_puts_an_obstacle_on_every_straight_line() -> None:
    scenario = load_scenario("default")
    assert scenario.name == "default"
    assert scenario.world.duration_s <= 60.0
    assert [a.id for a in scenario.agents] == ["a1", "a2", "a3"]
    assert len(scenario.movers) == 1
    for agent in scenario.agents:
        assert agent.goal is not None
        blocked = [
            o
            for o in scenario.obstacles
            if isinstance(o, CircleObstacle)
            and _clearance_of_line(agent.start[:2], agent.goal, o.center)
            < o.radius_m + agent.body.radius_m
        ]
        assert blocked, f"{agent.id} has a free straight line to its goal"
    # Agents cross: a1 and a2 swap sides in y, a3 drives against both in x.
    a1, a2, a3 = scenario.agents
    assert (a1.start[1] - a2.start[1]) * (a1.goal[1] - a2.goal[1]) < 0
    assert a3.start[0] > a3.goal[0] and a1.start[0] < a1.goal[0]
    assert ("default", scenario.description) in builtin_scenarios()
    assert builtin_scenarios() == sorted(builtin_scenarios())


def test_defaults_and_layout() -> None:
    scenario = parse_scenario(BASE, source="my.toml")
    assert scenario.description == ""
    assert scenario.seed == 0
    assert scenario.source == "my.toml"
    agent = scenario.agents[0]
    assert agent.goal is None
    assert agent.enable == EnableFlags(drive=True, dtg=True, oa=True)
    assert agent.body == scenario.body
    assert (agent.body.radius_m, agent.body.wheel_base_m, agent.body.max_wheel_speed_mps) == (
        0.2,
        0.3,
        0.5,
    )
    sensors = agent.sensors
    assert sensors.count == 16
    assert sensors.angles_rad[0] == 0.0
    assert sensors.angles_rad[4] == pytest.approx(math.pi / 2)
    assert sensors.range_m == 2.0
    assert sensors.fov_rad == pytest.approx(math.radians(20.0))
    assert sensors.rays_per_cone == 3
    assert (sensors.noise_m, sensors.dropout, sensors.dead) == (0.0, 0.0, ())


def test_per_agent_overrides_merge() -> None:
    text = (
        BASE.replace('name = "t"', 'name = "t"\nseed = 7')
        + """
body = { radius = 0.25 }
sensors = { dead = [3], rays = 1 }
enable = { oa = false }
goal = [9.0, 5.0]
[[agents]]
id = "b-2"
start = [1.0, 5.0, 1.5]
sensors = { angles_deg = [0.0, 90.0, -90.0] }
[body]
max_wheel_speed = 0.8
[sensors]
count = 8
range = 3.0
"""
    )
    scenario = parse_scenario(text, source="my.toml")
    a1, b2 = scenario.agents
    assert scenario.seed == 7
    assert a1.body.radius_m == 0.25
    assert a1.body.max_wheel_speed_mps == 0.8
    assert a1.body.wheel_base_m == 0.3
    assert a1.sensors.count == 8
    assert a1.sensors.range_m == 3.0
    assert a1.sensors.dead == (3,)
    assert a1.sensors.rays_per_cone == 1
    assert a1.enable == EnableFlags(drive=True, dtg=True, oa=False)
    assert a1.goal == (9.0, 5.0)
    assert b2.body.radius_m == 0.2
    assert b2.sensors.angles_rad == pytest.approx((0.0, math.pi / 2, -math.pi / 2))
    assert b2.sensors.range_m == 3.0
    assert isinstance(b2, AgentSpec)


def test_obstacle_types_and_to_dict() -> None:
    text = BASE + (
        '[[obstacles]]\ntype = "segment"\nstart = [6.0, 0.0]\nend = [6.0, 2.0]\n'
        '[[obstacles]]\ntype = "polygon"\npoints = [[8.0, 4.0], [9.0, 4.0], [9.0, 5.0]]\n'
    )
    obstacles = parse_scenario(text, source="my.toml").obstacles
    assert obstacles[1] == SegmentObstacle(start=(6.0, 0.0), end=(6.0, 2.0))
    assert obstacles[2] == PolygonObstacle(points=((8.0, 4.0), (9.0, 4.0), (9.0, 5.0)))
    assert [o.to_dict() for o in obstacles] == [
        {"type": "circle", "center": [5.0, 3.0], "radius": 0.5},
        {"type": "segment", "start": [6.0, 0.0], "end": [6.0, 2.0]},
        {"type": "polygon", "points": [[8.0, 4.0], [9.0, 4.0], [9.0, 5.0]]},
    ]


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        # unknown keys at every level
        ('name = "t"', 'name = "t"\nnmae = 1', "my.toml: nmae: unknown key (expected one of name,"),
        (
            "size = [10.0, 6.0]",
            "sizee = [10.0, 6.0]",
            "my.toml: world.sizee: unknown key (expected one of size, dt, duration, border)",
        ),
        ("radius = 0.5", "radius = 0.5\nrdius = 1", "my.toml: obstacles[0].rdius: unknown key"),
        ('id = "a1"', 'id = "a1"\nspeed = 1', "my.toml: agents[0].speed: unknown key"),
        (
            'id = "a1"',
            'id = "a1"\nbody = { mass = 1 }',
            "my.toml: agents[0].body.mass: unknown key",
        ),
        (
            'id = "a1"',
            'id = "a1"\nsensors = { cnt = 1 }',
            "my.toml: agents[0].sensors.cnt: unknown key",
        ),
        (
            'id = "a1"',
            'id = "a1"\nenable = { gripper = true }',
            "agents[0].enable.gripper: unknown",
        ),
        # wrong types, bool is not a number
        ('name = "t"', "name = 3", "my.toml: name: expected a string, got integer"),
        (
            "radius = 0.5",
            "radius = true",
            "my.toml: obstacles[0].radius: expected a number, got boolean",
        ),
        (
            "size = [10.0, 6.0]",
            'size = [10.0, "6"]',
            "my.toml: world.size[1]: expected a number, got string",
        ),
        ("size = [10.0, 6.0]", "size = 10.0", "my.toml: world.size: expected 2 numbers"),
        (
            "start = [1.0, 1.0, 0.0]",
            "start = [1.0, 1.0]",
            "my.toml: agents[0].start: expected 3 numbers [x, y, heading_rad], got 2",
        ),
        ('id = "a1"', 'id = "a1"\nenable = { oa = 1 }', "agents[0].enable.oa: expected a boolean"),
        ('name = "t"', 'name = "t"\nseed = -1', "my.toml: seed: expected an integer >= 0, got -1"),
        ('name = "t"', 'name = "t"\nseed = 1.5', "my.toml: seed: expected an integer, got float"),
        # bad values
        (
            "size = [10.0, 6.0]",
            "size = [10.0, 0.0]",
            "my.toml: world.size[1]: expected a number > 0",
        ),
        (
            "size = [10.0, 6.0]",
            "size = [10.0, 6.0]\ndt = 2.0",
            "my.toml: world.dt: expected a number in (0, 1]",
        ),
        ("radius = 0.5", "radius = -0.5", "my.toml: obstacles[0].radius: expected a number > 0"),
        (
            'type = "circle"',
            'type = "blob"',
            "my.toml: obstacles[0].type: unknown obstacle type 'blob'",
        ),
        (
            'id = "a1"',
            'id = "a1"\nsensors = { dead = [16] }',
            "agents[0].sensors.dead[0]: sensor index 16",
        ),
        (
            'id = "a1"',
            'id = "a1"\nsensors = { rays = 0 }',
            "agents[0].sensors.rays: expected an integer in 1..32",
        ),
        ('id = "a1"', 'id = "a1"\nsensors = { dropout = 1.5 }', "agents[0].sensors.dropout"),
        (
            'id = "a1"',
            'id = "a1"\nsensors = { count = 2, angles_deg = [0.0, 90.0, 180.0] }',
            "agents[0].sensors.count: count 2 does not match the 3 entries of angles_deg",
        ),
        # missing required
        ('name = "t"', "", "my.toml: name: missing required key"),
        ("size = [10.0, 6.0]", "dt = 0.1", "my.toml: world.size: missing required key"),
        ("start = [1.0, 1.0, 0.0]", "", "my.toml: agents[0].start: missing required key"),
        ('type = "circle"\n', "", "my.toml: obstacles[0].type: missing required key"),
        # ids
        (
            'id = "a1"',
            'id = "a 1"',
            "my.toml: agents[0].id: expected an id matching [A-Za-z0-9_-]{1,64}",
        ),
        ('id = "a1"', f'id = "{"x" * 65}"', "my.toml: agents[0].id: expected an id matching"),
        # placement
        (
            "start = [1.0, 1.0, 0.0]",
            "start = [11.0, 1.0, 0.0]",
            "my.toml: agents[0].start: agent 'a1'",
        ),
        ("start = [1.0, 1.0, 0.0]", "start = [0.1, 1.0, 0.0]", "is not inside the 10 x 6 m arena"),
        (
            "start = [1.0, 1.0, 0.0]",
            "start = [1.0, 1.0, 0.0]\ngoal = [10.5, 1.0]",
            "agents[0].goal: goal",
        ),
        (
            "size = [10.0, 6.0]",
            "size = [10.0, 6.0]\nborder = 1",
            "world.border: expected a boolean",
        ),
        # movers
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.3\nspeed = 1.0',
            "my.toml: movers[0].path: missing required key",
        ),
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.3\npath = [[1.0, 1.0]]\nspeed = 0.1',
            "my.toml: movers[0].path: a moving mover needs a path of non-zero length",
        ),
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.3\npath = [[1.0, 1.0], [12.0, 1.0]]\nspeed = 0.1',
            "my.toml: movers[0].path[1]: waypoint (12, 1) is outside the 10 x 6 m arena",
        ),
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.3\npath = [[1, 5], [2, 5]]\nspeed = 0.1\n'
            'loop = "x"',
            "my.toml: movers[0].loop: expected bounce or cycle, got 'x'",
        ),
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.3\npath = [[1, 5], [2, 5]]\nspeed = -1',
            "my.toml: movers[0].speed: expected a number >= 0",
        ),
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.3\npath = [[1, 5], [2, 5]]\nspeed = 1\nsped = 1',
            "my.toml: movers[0].sped: unknown key (expected one of radius, path, speed, loop)",
        ),
        # groups
        (
            'name = "t"',
            'name = "t"\n[[groups]]\ncount = 3',
            "my.toml: groups[0].pattern: missing required key (circle or random)",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "line"\ncount = 3',
            "my.toml: groups[0].pattern: unknown pattern 'line' (expected circle or random)",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "circle"\ncount = 3\ncenter = [5.0, 3.0]',
            "my.toml: groups[0].radius: missing required key",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "circle"\ncount = 0\ncenter = [5, 3]\nradius = 2',
            "my.toml: groups[0].count: expected an integer in 1..10000, got 0",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "circle"\ncount = 40\ncenter = [5, 3]\nradius = 2',
            "my.toml: groups[0]: agent 'g0-2' overlaps agent 'g0-1' (groups[0])",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "circle"\ncount = 4\ncenter = [5, 3]\nradius = 2.9',
            "my.toml: groups[0]: agent 'g0-2' at (5, 5.9) with radius 0.2 m is not inside",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "circle"\ncount = 4\ncenter = [5, 3]\nradius = 2\n'
            "region = [0, 0, 1, 1]",
            "my.toml: groups[0].region: unknown key (expected one of pattern, count, center",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "circle"\ncount = 2\ncenter = [5, 3]\nradius = 2\n'
            'prefix = "a"',
            "my.toml: groups[0].prefix: duplicate id 'a1' (first used by agents[0])",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "random"\ncount = 2\nprefix = "a b"',
            "my.toml: groups[0].prefix: expected an id matching",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "random"\ncount = 500',
            "my.toml: groups[0].count: could not place agent",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "random"\ncount = 2\nregion = [3, 0, 1, 1]',
            "my.toml: groups[0].region: expected x_min < x_max and y_min < y_max",
        ),
        (
            'name = "t"',
            'name = "t"\n[[groups]]\npattern = "random"\ncount = 2\nbody = { radius = 0 }',
            "my.toml: groups[0].body.radius: expected a number > 0",
        ),
        # fields
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"',
            "my.toml: fields[0].sources: missing required key",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r r"\nsources = []',
            "my.toml: fields[0].name: expected a name matching",
        ),
        (
            'name = "t"',
            'name = "t"\n[[obstacles]]\ntype = "polygon"\n'
            "points = [[0.5, 0.5], [2.5, 2.5], [2.5, 0.5], [0.5, 3.5]]",
            "my.toml: obstacles[0].points: the polygon crosses itself: its edge from point 0 "
            "meets its edge from point 2",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"\nsources = [' + "{}, " * 1025 + "]",
            "my.toml: fields[0].sources: expected at most 1024 sources, got 1025",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"\nsources = [{ center = [1, 1], strength = 1 }]',
            "my.toml: fields[0].sources[0].sigma: missing required key",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"\n'
            "sources = [{ center = [1, 1], strength = 1, sigma = 0 }]",
            "my.toml: fields[0].sources[0].sigma: expected a number in [0.001, 1e+06], got 0",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"\n'
            "sources = [{ center = [1, 1], strength = 1, sigma = 1, x = 2 }]",
            "my.toml: fields[0].sources[0].x: unknown key",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"\n'
            "sources = [{ center = [1, 1], strength = 1, sigma = 1 }]\n"
            '[[fields]]\nname = "r"\nsources = [{ center = [1, 1], strength = 1, sigma = 1 }]',
            "my.toml: fields[1].name: duplicate field name 'r' (first used by fields[0])",
        ),
        ('name = "t"', 'name = "t"\nfields = 3', "my.toml: fields: expected an array of tables"),
        # TOML syntax
        ('name = "t"', 'name = "t', "my.toml: invalid TOML: "),
    ],
)
def test_error_messages(old: str, new: str, expected: str) -> None:
    assert old in BASE
    message = error_of(BASE.replace(old, new, 1))
    assert message.startswith("my.toml: ")
    assert expected in message


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        # What the wire refuses is refused at load (else every agent refuses its world).
        (
            "size = [10.0, 6.0]",
            "size = [2e6, 6.0]",
            "world.size[0]: expected a number of magnitude",
        ),
        ("start = [1.0, 1.0, 0.0]", "start = [1.0, 1.0, 1e300]", "agents[0].start[2]: expected"),
        ('name = "t"', f'name = "{"n" * 257}"', "name: expected at most 256 characters, got 257"),
        (
            'name = "t"',
            'name = "t"\n[body]\nmax_wheel_speed = 5000',
            "body.max_wheel_speed: expected a number in (0, 1000], got 5000",
        ),
        (
            'name = "t"',
            'name = "t"\n[sensors]\nrange = 20000',
            "sensors.range: expected a number in (0, 10000], got 20000",
        ),
        ('name = "t"', 'name = "t"\n[sensors]\nnoise = 1e5', "sensors.noise: expected a number in"),
        # What would stall the physics or make NaN.
        (
            'name = "t"',
            'name = "t"\n[body]\nradius = 1e-300',
            "body.radius: expected a radius >= 0.01",
        ),
        (
            'name = "t"',
            'name = "t"\n[body]\nmax_wheel_speed = 999',
            "body.max_wheel_speed: 999 m/s for dt 0.05 s moves 49.95 m a tick, more than 100 "
            "times the radius 0.2 m",
        ),
        (
            'name = "t"',
            'name = "t"\n[[movers]]\nradius = 0.01\npath = [[5, 5], [6, 5]]\nspeed = 1000',
            "movers[0].speed: 1000 m/s for dt 0.05 s moves 50 m a tick",
        ),
        (
            'name = "t"',
            'name = "t"\n[[fields]]\nname = "r"\nsources = [{ center = [1, 1], strength = 1, '
            "sigma = 1e-200 }]",
            "fields[0].sources[0].sigma: expected a number in [0.001, 1e+06]",
        ),
        (
            'name = "t"',
            'name = "t"\nx = ' + "[" * 3000 + "]" * 3000,
            "invalid TOML: nested too deeply",
        ),
    ],
    ids=[
        "arena",
        "heading",
        "name",
        "wheel-speed",
        "range",
        "noise",
        "radius",
        "reach",
        "mover-reach",
        "sigma",
        "nesting",
    ],
)
def test_limits(old: str, new: str, expected: str) -> None:
    message = error_of(BASE.replace(old, new, 1))
    assert message.startswith("my.toml: ")
    assert expected in message


def test_more_obstacles_than_the_wire_carries_is_an_error() -> None:
    many = '[[obstacles]]\ntype = "circle"\ncenter = [9.0, 5.0]\nradius = 0.01\n' * 4096
    assert error_of(BASE + many) == "my.toml: obstacles: expected at most 4096 obstacles, got 4097"


def test_duplicate_id_and_overlapping_starts() -> None:
    second = '[[agents]]\nid = "a1"\nstart = [3.0, 1.0, 0.0]\n'
    assert error_of(BASE + second) == (
        "my.toml: agents[1].id: duplicate id 'a1' (first used by agents[0])"
    )
    overlapping = '[[agents]]\nid = "a2"\nstart = [1.3, 1.0, 0.0]\n'
    assert error_of(BASE + overlapping) == (
        "my.toml: agents[1].start: agent 'a2' overlaps agent 'a1' (agents[0])"
    )
    touching = '[[agents]]\nid = "a2"\nstart = [1.5, 1.0, 0.0]\nbody = { radius = 0.3 }\n'
    assert len(parse_scenario(BASE + touching, source="my.toml").agents) == 2


def warnings_of(text: str) -> tuple[str, ...]:
    return parse_scenario(text, source="my.toml").warnings


@pytest.mark.parametrize(
    ("extra", "start", "expected"),
    [
        (
            "",
            "[5.6, 3.0, 0.0]",
            "my.toml: agents[0].start: agent 'a1' overlaps obstacles[0] (circle)",
        ),
        (
            '[[obstacles]]\ntype = "segment"\nstart = [1.1, 0.0]\nend = [1.1, 2.0]\n',
            "[1.0, 1.0, 0.0]",
            "my.toml: agents[0].start: agent 'a1' overlaps obstacles[1] (segment)",
        ),
        (
            '[[obstacles]]\ntype = "polygon"\n'
            "points = [[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 2.0]]\n",
            "[1.0, 1.0, 0.0]",
            "my.toml: agents[0].start: agent 'a1' overlaps obstacles[1] (polygon)",
        ),
        (
            "[[movers]]\nradius = 0.3\npath = [[1, 1.2], [2, 5]]\nspeed = 1\n",
            "[1.0, 1.0, 0.0]",
            "my.toml: agents[0].start: agent 'a1' overlaps movers[0] at its start",
        ),
    ],
)
def test_a_start_on_an_obstacle_or_a_mover_loads_with_a_warning(
    extra: str, start: str, expected: str
) -> None:
    # a scenario may well put an agent of a circle group on a wall; the
    # physics lets a body that starts overlapping leave, so this is a warning, not an error.
    text = BASE.replace("start = [1.0, 1.0, 0.0]", f"start = {start}", 1) + extra
    assert warnings_of(text) == (expected,)


def test_goals_too_near_for_both_bodies_load_with_a_warning() -> None:
    goals = BASE.replace("start = [1.0, 1.0, 0.0]", "start = [1.0, 1.0, 0.0]\ngoal = [8.0, 1.0]")
    near = '[[agents]]\nid = "a2"\nstart = [1.0, 4.0, 0.0]\ngoal = [8.3, 1.0]\n'
    assert warnings_of(goals + near) == (
        "my.toml: agents[1].goal: goal (8.3, 1) of agent 'a2' overlaps the goal of agent 'a1': "
        "both bodies cannot stand there at once",
    )
    apart = near.replace("8.3, 1.0", "8.4, 1.0")  # radii 0.2 + 0.2: they just fit
    assert warnings_of(goals + apart) == ()


def test_a_group_warns_once_per_agent_on_an_obstacle() -> None:
    # Each group re-checks the agents placed before it: a warning is still given once.
    wall = '[[obstacles]]\ntype = "segment"\nstart = [1.1, 0.0]\nend = [1.1, 2.0]\n'
    group = '[[groups]]\npattern = "circle"\ncount = 4\ncenter = [5.0, 3.0]\nradius = 1.5\n'
    other = '[[groups]]\npattern = "circle"\ncount = 4\ncenter = [8.0, 3.0]\nradius = 1.0\n'
    assert warnings_of(BASE + wall + group + other + 'prefix = "h"\n') == (
        "my.toml: agents[0].start: agent 'a1' overlaps obstacles[1] (segment)",
    )


#: A scenario that uses every key of the schema.
EVERY_KEY = """
name = "paper-stationary"
description = "One agent crosses past four stationary obstacles (paper, Fig. 6)"
seed = 0

[world]
size = [12.0, 8.0]        # arena width, height in m; the border is a wall
dt = 0.05                 # control period, s
duration = 60.0           # s

[body]                    # defaults for every agent
radius = 0.2              # m
wheel_base = 0.3          # L in paper eq. 1, m
max_wheel_speed = 0.5     # m/s

[sensors]                 # ultrasonic ring, defaults for every agent
count = 16                # evenly spaced around the body unless angles_deg is given
range = 2.0               # m
fov_deg = 20.0            # cone width of one sensor
noise = 0.0               # std-dev of range noise, m
dropout = 0.0             # probability a reading is lost (reads as max range)
dead = []                 # indices of failed sensors (always read max range)

[[obstacles]]
type = "circle"
center = [4.0, 4.2]
radius = 0.5

[[obstacles]]
type = "segment"          # a thin wall
start = [6.0, 0.0]
end = [6.0, 3.0]

[[obstacles]]
type = "polygon"
points = [[8.0, 5.0], [9.0, 5.0], [9.0, 6.0]]

[[movers]]                # scripted moving obstacles
radius = 0.3
path = [[2.0, 7.0], [2.0, 1.0]]
speed = 0.3               # m/s
loop = "bounce"           # or "cycle"

[[agents]]
id = "a1"
start = [1.0, 4.0, 0.0]   # x, y, heading (rad)
goal = [11.0, 4.0]        # optional
enable = { oa = true, dtg = true, drive = true }  # optional Layer 3 flags
body = { radius = 0.25 }  # optional per-agent overrides ("platform independence")
sensors = { dead = [3] }  # optional per-agent overrides

[[groups]]                # optional generated agents
pattern = "circle"        # N agents on a circle, each heading to the antipodal point
count = 8
center = [6.0, 4.0]
radius = 3.0
prefix = "c"

[[fields]]                # optional environmental scalar field, sampled into sensors.fields
name = "radiation"
sources = [{ center = [6.0, 4.0], strength = 1.0, sigma = 1.5 }]
"""


def test_a_scenario_with_every_key_loads_with_its_two_warnings() -> None:
    scenario = parse_scenario(EVERY_KEY, source="every-key.toml")
    assert [a.id for a in scenario.agents] == ["a1", *[f"c{i}" for i in range(1, 9)]]
    assert [o.to_dict()["type"] for o in scenario.obstacles] == ["circle", "segment", "polygon"]
    assert len(scenario.movers) == 1 and [f.name for f in scenario.fields] == ["radiation"]
    # Its circle group's seventh agent, at (6, 1), stands on its wall from (6, 0) to (6, 3),
    # which is where the third one, at (6, 7), is sent.
    assert scenario.warnings == (
        "every-key.toml: groups[0]: goal (6, 1) of agent 'c3' overlaps obstacles[1] (segment): "
        "the body cannot stand there",
        "every-key.toml: groups[0]: agent 'c7' overlaps obstacles[1] (segment)",
    )


def test_a_goal_on_an_obstacle_loads_with_a_warning() -> None:
    text = BASE.replace("start = [1.0, 1.0, 0.0]", "start = [1.0, 1.0, 0.0]\ngoal = [5.2, 3.0]")
    assert warnings_of(text) == (
        "my.toml: agents[0].goal: goal (5.2, 3) of agent 'a1' overlaps obstacles[0] (circle): "
        "the body cannot stand there",
    )


def test_a_clear_scenario_has_no_warnings() -> None:
    assert warnings_of(BASE) == ()


def test_files_and_refs(tmp_path: Path) -> None:
    path = tmp_path / "my.toml"
    path.write_text(BASE, encoding="utf-8")
    assert load_scenario(str(path)).source == str(path)
    path.write_text(BASE.replace("size = [10.0, 6.0]", "sizee = [1, 2]"), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"^.*my\.toml: world\.sizee: unknown key"):
        load_scenario(str(path))
    missing = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(missing))
    assert str(info.value) == f"{missing}: no such file"
    with pytest.raises(ScenarioError) as info:
        load_scenario("nonesuch")
    assert str(info.value).startswith("unknown scenario 'nonesuch' (built-ins: circle8, default")
    assert str(info.value).endswith("; or give a path to a .toml file)")


MORE = """
name = "full"
seed = 3
[world]
size = [12.0, 8.0]
border = false
[[movers]]
radius = 0.3
path = [[2.0, 7.0], [2.0, 1.0]]
speed = 0.3
[[movers]]
radius = 0.2
path = [[10.0, 1.0], [11.0, 1.0], [11.0, 2.0]]
speed = 0.5
loop = "cycle"
[[agents]]
id = "a1"
start = [5.0, 4.0, 0.0]
[[groups]]
pattern = "circle"
count = 8
center = [6.0, 4.0]
radius = 3.0
prefix = "c"
enable = { oa = false }
[[groups]]
pattern = "random"
count = 20
prefix = "r"
body = { radius = 0.15 }
[[fields]]
name = "radiation"
base = 0.5
sources = [{ center = [6.0, 4.0], strength = 1.0, sigma = 1.5 }]
"""


def test_movers_groups_fields_and_border() -> None:
    scenario = parse_scenario(MORE, source="full.toml")
    assert scenario.world.border is False
    m0, m1 = scenario.movers
    assert (m0.radius_m, m0.path, m0.speed_mps, m0.loop) == (
        0.3,
        ((2.0, 7.0), (2.0, 1.0)),
        0.3,
        "bounce",
    )
    assert m1.loop == "cycle"
    assert m0.to_dict() == {
        "radius": 0.3,
        "path": [[2.0, 7.0], [2.0, 1.0]],
        "speed": 0.3,
        "loop": "bounce",
    }
    ids = [a.id for a in scenario.agents]
    assert ids == ["a1"] + [f"c{i}" for i in range(1, 9)] + [f"r{i}" for i in range(1, 21)]
    circle = scenario.agents[1:9]
    for agent in circle:
        x, y, heading = agent.start
        assert math.hypot(x - 6.0, y - 4.0) == pytest.approx(3.0)
        assert agent.goal is not None
        gx, gy = agent.goal
        assert (gx + x, gy + y) == pytest.approx((12.0, 8.0))  # antipodal
        assert (math.cos(heading), math.sin(heading)) == pytest.approx(
            ((gx - x) / 6.0, (gy - y) / 6.0)
        )
        assert agent.enable.oa is False
    randoms = scenario.agents[9:]
    discs = [(a.start[0], a.start[1], a.body.radius_m) for a in scenario.agents]
    for i, (x, y, r) in enumerate(discs):
        for xo, yo, ro in discs[:i]:
            assert math.hypot(x - xo, y - yo) >= r + ro
    for agent in randoms:
        assert agent.body.radius_m == 0.15
        assert agent.goal is not None
        x, y, _ = agent.start
        # clear of both mover paths (widened by both radii)
        assert not (abs(x - 2.0) < 0.45 and 0.55 < y < 7.45)
    (radiation,) = scenario.fields
    assert radiation.name == "radiation"
    assert radiation.base == 0.5
    assert radiation.to_dict()["sources"] == [{"center": [6.0, 4.0], "strength": 1.0, "sigma": 1.5}]
    # Seeded: the same file gives the same placement; another seed another one.
    assert parse_scenario(MORE, source="full.toml").agents == scenario.agents
    other = parse_scenario(MORE.replace("seed = 3", "seed = 4"), source="full.toml")
    assert other.agents[9:] != scenario.agents[9:]
    assert other.agents[:9] == scenario.agents[:9]


def test_every_builtin_loads() -> None:
    rows = builtin_scenarios()
    assert len(rows) >= 3
    for name, description in rows:
        assert description, name
        assert load_scenario(name).name == name


def test_a_polygon_of_more_points_than_the_wire_carries_is_an_error() -> None:
    points = ", ".join(
        f"[{5 + math.cos(a / 700):.6f}, {3 + math.sin(a / 700):.6f}]" for a in range(4097)
    )
    polygon = f'[[obstacles]]\ntype = "polygon"\npoints = [{points}]\n'
    assert error_of(BASE + polygon) == (
        "my.toml: obstacles[1].points: expected at most 4096 points, got 4097"
    )


def test_a_scenario_whose_world_info_outgrows_a_message_is_an_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    scenario = load_scenario("default")
    assert wire_checked(scenario) is scenario
    monkeypatch.setattr(limits, "MAX_PAYLOAD_BYTES", 1000)  # the default's info is ~1.5 KB
    with pytest.raises(
        ScenarioError, match=r"default.toml: its world info is \d+ bytes, more than the 1000"
    ):
        wire_checked(scenario)


def test_communication_radius_defaults_and_overrides() -> None:
    plain = parse_scenario(BASE, source="my.toml")
    assert plain.comm.radius_m == DEFAULT_RADIUS_M and plain.comm.cell_m is None
    assert plain.agents[0].comm_radius_m == DEFAULT_RADIUS_M
    assert plain.comm_cell_m == cell_size_for(DEFAULT_RADIUS_M)
    text = (
        BASE.replace('id = "a1"', 'id = "a1"\ncomm = { radius = 12.0 }')
        + """
[[agents]]
id = "a2"
start = [3.0, 1.0, 0.0]
[[groups]]
pattern = "circle"
count = 2
center = [8.0, 3.0]
radius = 1.0
comm = { radius = 2.0 }
[comm]
radius = 3.0
cell = 4.0
"""
    )
    scenario = parse_scenario(text, source="my.toml")
    radii = {a.id: a.comm_radius_m for a in scenario.agents}
    assert radii == {"a1": 12.0, "a2": 3.0, "g0-1": 2.0, "g0-2": 2.0}
    assert (scenario.comm.radius_m, scenario.comm_cell_m) == (3.0, 4.0)
    # Without a cell size, the cells are sized for the largest radius.
    sized = parse_scenario(text.replace("cell = 4.0\n", ""), source="my.toml")
    assert sized.comm_cell_m == cell_size_for(12.0)


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ("[comm]\nradius = 0.0\n", "my.toml: comm.radius: expected a number in (0, 10000], got 0"),
        (
            "[comm]\nrange = 3.0\n",
            "my.toml: comm.range: unknown key (expected one of radius, cell)",
        ),
        ("[comm]\nradius = 100.0\ncell = 0.5\n", "my.toml: comm.cell: cells of 0.5 m for a radius"),
        ("[comm]\nradius = true\n", "my.toml: comm.radius: expected a number, got boolean"),
    ],
)
def test_bad_communication_settings_name_the_key(extra: str, expected: str) -> None:
    assert error_of(BASE + extra).startswith(expected)


def test_a_bad_per_agent_radius_names_the_agent_key() -> None:
    text = BASE.replace('id = "a1"', 'id = "a1"\ncomm = { radius = -1.0 }')
    assert error_of(text).startswith("my.toml: agents[0].comm.radius: expected a number in (0")
    text = BASE.replace('id = "a1"', 'id = "a1"\ncomm = { cell = 1.0 }')
    assert error_of(text) == "my.toml: agents[0].comm.cell: unknown key (expected one of radius)"
