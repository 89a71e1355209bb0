"""Layer 5 over real processes: --layer module:Class, entry points, follow-the-leader."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from agent_probe import States, ctl, fetch_log, start_fleet
from fleet_harness import Fleet, zenfleet
from zenfleet_protocol import keys

pytestmark = pytest.mark.integration

PLUGINS = Path(__file__).resolve().parents[1] / "plugins"


def _with_pythonpath(fleet: Fleet, *paths: Path) -> None:
    extra = os.pathsep.join(str(p) for p in paths)
    old = os.environ.get("PYTHONPATH")
    fleet.group.env = {**os.environ, "PYTHONPATH": f"{extra}{os.pathsep}{old}" if old else extra}


def test_a_layer_from_a_test_module_changes_motion_only_through_the_arbitration(
    fleet: Fleet,
) -> None:
    _with_pythonpath(fleet, PLUGINS)
    probe = start_fleet(fleet, {"a1": ["--layer", 'slowzone:SlowZone={"scale": 0.4}']})
    states = States(probe, "a1")
    state = states.wait(
        lambda s: s.status == "driving" and s.layers["slowzone"]["steps"] > 5, "steps"
    )
    assert state.layers["slowzone"]["scale"] == 0.4
    for _ in range(5):  # max wheel speed 0.5 m/s, scaled by 0.4
        state = states.fresh(lambda s: s.status == "driving", "driving")
        assert max(abs(v) for v in state.wheels_ref) <= 0.2 + 1e-9
        assert max(abs(v) for v in state.wheels_ref) > 0.0
    reply = ctl(probe, "a1", "layer", {"name": "slowzone", "verb": "ping"})
    assert reply.ok and reply.data["result"]["pong"] > 5
    reply = ctl(probe, "a1", "layer", {"name": "slowzone", "verb": "nope"})
    assert not reply.ok and reply.error == "slowzone: unknown verb 'nope'"
    ticks = [r for r in fetch_log(probe, "a1") if r.kind == "slowzone.tick"]
    assert ticks and ticks[0].data["steps"] == 1


def test_layers_are_found_through_the_entry_point_group(fleet: Fleet, tmp_path: Path) -> None:
    # A throw-away "installed distribution" registering a layer in group zenfleet.layers.
    site = tmp_path / "site"
    dist = site / "zenfleet_wave-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: zenfleet-wave\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[zenfleet.layers]\nwave = slowzone:Wave\n")
    _with_pythonpath(fleet, site, PLUGINS)
    probe = start_fleet(fleet, {"a1": ["--layer", "wave", "--layer", "gripper"]})
    state = States(probe, "a1").wait(lambda s: "wave" in s.layers, "the wave layer")
    assert state.layers == {"wave": {"hello": True}, "gripper": {"state": "open"}}
    reply = ctl(probe, "a1", "layer", {"name": "wave", "verb": "hi"})
    assert reply.ok and reply.data["result"] == {"waved": "hi"}


def test_layers_talk_agent_to_agent_over_msg(fleet: Fleet) -> None:
    _with_pythonpath(fleet, PLUGINS)
    probe = start_fleet(fleet, {"a1": ["--layer", "slowzone:Echo"], "a2": []})
    States(probe, "a1").wait(lambda s: "echo" in s.layers, "a1 with its echo layer")
    probe.session.put(keys.agent_msg("a1", "ping"), b'{"from": "a2", "n": 7}')
    a2 = States(probe, "a2")
    pongs: list[dict[str, object]] = []
    for _ in range(100):  # each heartbeat of a2 is a chance that the pong has been logged
        a2.fresh(lambda s: True, "a2 heartbeat")
        pongs = [r.data for r in fetch_log(probe, "a2") if r.kind == "msg"]
        if pongs:
            break
    assert pongs == [{"subject": "pong", "data": {"n": 7}}]


def test_a_failing_layer_holds_the_agent_still_and_is_reported(fleet: Fleet) -> None:
    _with_pythonpath(fleet, PLUGINS)
    probe = start_fleet(fleet, {"a1": ["--layer", "slowzone:Broken"]})
    states = States(probe, "a1")
    for _ in range(5):
        state = states.fresh(lambda s: s.tick > 0, "a stepped state")
        assert state.wheels_ref == (0.0, 0.0) and state.status == "stopped"
    errors = [r for r in fetch_log(probe, "a1") if r.kind == "layer_error"]
    assert len(errors) == 1 and "boom" in errors[0].data["error"]


def test_follow_keeps_its_distance_behind_the_leader(fleet: Fleet) -> None:
    probe = start_fleet(
        fleet,
        {"a1": [], "a2": ["--layer", 'follow={"leader": "a1", "distance": 1.0}']},
        rate="60",
    )
    a1, a2 = States(probe, "a1"), States(probe, "a2")
    following = a2.wait(lambda s: s.layers["follow"]["mode"] == "following", "following")
    assert following.layers["follow"]["leader"] == "a1"
    leader = a1.wait(lambda s: s.status == "arrived", "a1 arrived", timeout_s=90)
    close = a2.fresh(lambda s: s.layers["follow"]["mode"] == "close", "a2 close", timeout_s=90)
    gap = math.dist(close.pose[:2], leader.pose[:2])
    assert 0.8 <= gap <= 1.0 + 0.1 + 0.15  # distance + goal tolerance, and what a tick overshoots
    assert close.wheels_ref == (0.0, 0.0)
    # the leader goes: the follower holds still rather than chase a ghost
    fleet.group.children[[c.name for c in fleet.group.children].index("agent-a1")].process.kill()
    lost = a2.wait(lambda s: s.layers["follow"]["mode"] == "leader-lost", "leader lost")
    assert lost.wheels_ref == (0.0, 0.0)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nosuch", "unknown layer 'nosuch' (registered: follow, gripper, patrol"),
        ("nosuch_module_x:Layer", "cannot import 'nosuch_module_x'"),
        ("zenfleet_agent.user_layers.contract:NoClass", "has no 'NoClass'"),
        ("zenfleet_agent.user_layers.contract:LayerInput", "is not a UserLayer subclass"),
        ('patrol={"waypoints": 3}', "--layer patrol: argument 'waypoints'"),
        ("patrol=[1]", "config must be a JSON map"),
        ("patrol={bad", "config is not JSON"),
    ],
)
def test_bad_layer_specs_are_one_line_usage_errors(spec: str, message: str) -> None:
    done = zenfleet("agent", "--id", "a1", "--layer", spec, timeout_s=60)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines


def test_a_layer_given_twice_is_refused() -> None:
    done = zenfleet("agent", "--id", "a1", "--layer", "gripper", "--layer", "gripper")
    assert done.returncode == 2 and "layer 'gripper' is given twice" in done.stderr
