"""Layer 6 over real processes: every @ctl verb, broadcast, every error reply, msg/**."""

from __future__ import annotations

import json

import msgpack
import pytest
import zenoh

from agent_probe import States, ctl, fetch_log, get_replies, start_fleet
from fleet_harness import Fleet, wait_until
from zenfleet_protocol import keys
from zenfleet_protocol.messages import AgentEvent, AgentState, Command

pytestmark = pytest.mark.integration


def test_every_verb_is_applied_and_acknowledged(fleet: Fleet) -> None:
    probe = start_fleet(fleet, {"a1": ["--layer", "gripper", "--layer", "patrol"], "a2": []})
    a1, a2 = States(probe, "a1"), States(probe, "a2")
    events = probe.watch(keys.agent_events("a1"))
    a1.wait(lambda s: s.status == "driving", "driving")

    # goto, as JSON and as msgpack (Command.encode)
    reply = ctl(probe, "a1", "goto", {"x": 3.0, "y": 1.5, "tolerance": 0.2}, as_json=True)
    assert reply.ok and reply.id == "a1" and reply.verb == "goto"
    assert reply.data["goal"] == [3.0, 1.5] and reply.data["running"] is True
    a1.wait(lambda s: s.goal == (3.0, 1.5), "goal (3, 1.5)")
    reply = ctl(probe, "a1", "goto", Command("goto", {"x": 2.5, "y": 1.5}).encode())
    assert reply.ok
    a1.wait(lambda s: s.goal == (2.5, 1.5), "goal (2.5, 1.5)")

    # stop / start
    assert ctl(probe, "a1", "stop").data["running"] is False
    a1.fresh(lambda s: s.status == "stopped" and s.wheels_ref == (0.0, 0.0), "stopped")
    assert ctl(probe, "a1", "start").data["running"] is True
    a1.fresh(lambda s: s.status != "stopped", "running again")

    # enable / disable: the Layer-3 flags are in the state
    reply = ctl(probe, "a1", "disable", {"layer": "dtg"})
    assert reply.ok and reply.data["enables"] == {"drive": True, "dtg": False, "oa": True}
    a1.fresh(lambda s: not s.enables.dtg, "dtg disabled in state")
    assert ctl(probe, "a1", "disable", {"layer": "drive"}).ok
    a1.fresh(lambda s: not s.enables.drive and s.wheels_ref == (0.0, 0.0), "drive off, wheels 0")
    for layer in ("drive", "dtg"):
        assert ctl(probe, "a1", "enable", {"layer": layer}).ok
    a1.fresh(lambda s: s.enables.drive and s.enables.dtg, "enabled again")

    # set: a whitelisted parameter with a range
    reply = ctl(probe, "a1", "set", {"name": "speed_scale", "value": 0.5})
    assert reply.ok and reply.data == {
        "name": "speed_scale",
        "value": 0.5,
        "seq": reply.data["seq"],
    }
    assert ctl(probe, "a1", "set", {"name": "log_every", "value": 2}).data["value"] == 2

    # gripper: the agent stands still while the gripper closes
    reply = ctl(probe, "a1", "gripper", {"action": "close"})
    assert reply.ok and reply.data["result"] == {"gripper": "closing"}
    held = a1.fresh(lambda s: s.layers.get("gripper") == {"state": "closing"}, "gripper closing")
    closing: list[AgentState] = []

    def closed(state: AgentState) -> bool:
        if state.layers["gripper"] == {"state": "closing"}:
            closing.append(state)
        return state.layers["gripper"] == {"state": "closed"}

    a1.wait(closed, "gripper closed")
    # Every control step while closing held the wheels at 0 (a heartbeat right after the
    # command may still show the wheels of the step before it).
    stepped = [s for s in closing if s.tick > held.tick]
    assert stepped and all(s.wheels_ref == (0.0, 0.0) for s in stepped)
    assert all(s.status == "stopped" for s in stepped)
    assert ctl(probe, "a1", "gripper", {"action": "open"}).data["result"] == {"gripper": "opening"}

    # layer: patrol feeds the goal
    waypoints = [[2.0, 1.0], [2.0, 2.0]]
    reply = ctl(
        probe, "a1", "layer", {"name": "patrol", "verb": "set", "args": {"waypoints": waypoints}}
    )
    assert reply.ok and reply.data["layer"] == "patrol" and reply.data["result"]["active"] is True
    a1.fresh(lambda s: s.goal in ((2.0, 1.0), (2.0, 2.0)), "goal from the patrol")
    assert ctl(probe, "a1", "layer", {"name": "patrol", "verb": "cancel"}).ok
    a1.fresh(lambda s: s.goal == (2.5, 1.5), "operator goal back")

    # broadcast: one query, one ack from every agent
    replies = get_replies(probe, keys.agent_ctl("*", "stop"))
    assert sorted((r.reply.id, r.reply.ok, r.err) for r in replies) == [
        ("a1", True, False),
        ("a2", True, False),
    ]
    a2.fresh(lambda s: s.status == "stopped", "a2 stopped by the broadcast")
    a1.fresh(lambda s: s.status == "stopped", "a1 stopped by the broadcast")
    assert {r.reply.id for r in get_replies(probe, keys.agent_ctl("*", "start"))} == {"a1", "a2"}

    # every command is an event of kind "command" with the seq of its reply
    seen: dict[int, AgentEvent] = {}

    def fold(samples: list[zenoh.Sample]) -> bool:
        for s in samples:
            event = AgentEvent.decode(s.payload.to_bytes())
            seen[event.seq] = event
        return reply.data["seq"] in seen

    wait_until(events, fold, timeout_s=10, what="the command events")
    assert seen[reply.data["seq"]].kind == "command"
    assert seen[reply.data["seq"]].data["verb"] == "layer"
    logged = [r for r in fetch_log(probe, "a1") if r.kind == "command"]
    verbs = [r.data["verb"] for r in logged]
    for verb in ("goto", "stop", "start", "enable", "disable", "set", "gripper", "layer"):
        assert verb in verbs


ERRORS = [
    ("fly", {}, "unknown verb 'fly'"),
    ("goto", {"x": 1.0}, "missing argument 'y'"),
    ("goto", {"x": 1.0, "y": 2.0, "z": 0.0}, "unknown argument 'z'"),
    ("goto", {"x": "far", "y": 2.0}, "goto.x"),
    ("goto", {"x": 1.0, "y": 2.0, "tolerance": -1.0}, "goto.tolerance"),
    ("stop", {"now": True}, "unknown argument 'now'"),
    ("start", {"x": 1}, "unknown argument 'x'"),
    ("enable", {}, "missing argument 'layer'"),
    ("disable", {"layer": "wings"}, "expected one of drive, dtg, oa"),
    ("set", {"name": "warp", "value": 9}, "unknown setting 'warp'"),
    ("set", {"name": "speed_scale", "value": 2.0}, "outside [0, 1]"),
    ("set", {"name": "speed_scale", "value": "fast"}, "expected a number"),
    ("set", {"name": "log_every", "value": 1.5}, "expected an integer"),
    ("set", {"value": 1}, "missing argument 'name'"),
    ("gripper", {"action": "squeeze"}, "expected one of open, close"),
    ("gripper", {"action": "close"}, "no layer 'gripper' is loaded"),
    ("layer", {"verb": "x"}, "missing argument 'name'"),
    ("layer", {"name": "ghost", "verb": "x"}, "no layer 'ghost' is loaded"),
]


def test_every_bad_command_gets_an_error_reply_naming_the_problem(fleet: Fleet) -> None:
    probe = start_fleet(fleet, {"a2": [], "a1": ["--layer", "patrol"]})
    for verb, args, expected in ERRORS:
        reply = ctl(probe, "a2", verb, args)
        assert reply.ok is False and reply.id == "a2" and reply.verb == verb, (verb, args)
        assert reply.error is not None and expected in reply.error, (verb, reply.error)
    raw = [
        (b"{not json", "not valid JSON"),
        (b"\xc1", "not valid msgpack"),
        (msgpack.packb([1, 2]), "expected a map"),
        (json.dumps({"x": float("nan"), "y": 0}).encode(), "goto"),
    ]
    for payload, expected in raw:
        reply = ctl(probe, "a2", "goto", payload)
        assert reply.ok is False and reply.error is not None and expected in reply.error, reply
    # the layer refuses: bad verb, bad arguments
    bad_layer = [
        ({"name": "patrol", "verb": "dance"}, "unknown verb 'dance'"),
        ({"name": "patrol", "verb": "set", "args": {"waypoints": []}}, "waypoints"),
        ({"name": "patrol", "verb": "set", "args": {"waypoints": [[1, "a"]]}}, "waypoints'[0]"),
        ({"name": "patrol", "verb": "set", "args": {"waypoints": [[1, 2]], "x": 1}}, "'x'"),
    ]
    for args, expected in bad_layer:
        reply = ctl(probe, "a1", "layer", args)
        assert reply.ok is False and reply.error is not None and expected in reply.error, reply
    # a wildcard verb chunk: still one error reply (as reply_err), never silence
    replies = get_replies(probe, f"{keys.ROOT}/agent/a2/@ctl/*")
    assert len(replies) == 1 and replies[0].err and not replies[0].reply.ok
    # refused commands are logged too, and the agent is still fine
    logged = [r for r in fetch_log(probe, "a2") if r.kind == "command"]
    assert len(logged) >= len(ERRORS) + len(raw)
    assert all(r.data["ok"] is False for r in logged)
    assert ctl(probe, "a2", "goto", {"x": 5.0, "y": 3.0}).ok


def test_agent_messages_reach_the_agent_and_its_memory(fleet: Fleet) -> None:
    probe = start_fleet(fleet, {"a1": []})
    states = States(probe, "a1")
    states.wait(lambda s: s.status == "driving", "driving")
    probe.session.put(keys.agent_msg("a1", "hello/there"), msgpack.packb({"from": "a2", "n": 1}))
    probe.session.put(keys.agent_msg("a1", "json"), b'{"from": "op", "text": "hi"}')
    probe.session.put(keys.agent_msg("a1", "junk"), b"\xc1\xc1")
    states.fresh(lambda s: True, "a heartbeat")

    def messages() -> list[dict[str, object]]:
        return [r.data for r in fetch_log(probe, "a1") if r.kind == "msg"]

    deadline_states = 0
    while len(messages()) < 2 and deadline_states < 50:
        states.fresh(lambda s: True, "a heartbeat")  # the loop drains messages every iteration
        deadline_states += 1
    assert messages() == [
        {"subject": "hello/there", "data": {"from": "a2", "n": 1}},
        {"subject": "json", "data": {"from": "op", "text": "hi"}},
    ]
