"""The runtime's Layer 3/5/6 logic without a network: commands, arbitration, layers, seq."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import msgpack
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_agent.comms.commands import Control
from zenfleet_agent.controllers.contract import ControlOutput, Observation, Platform, stopped
from zenfleet_agent.runtime import AgentRuntime
from zenfleet_agent.user_layers.contract import LayerContext, LayerInput, MotionRequest, UserLayer
from zenfleet_agent.user_layers.follow import Follow
from zenfleet_agent.user_layers.gripper import Gripper
from zenfleet_agent.user_layers.patrol import Patrol
from zenfleet_protocol.messages import (
    VERBS,
    AgentState,
    Arbitration,
    BodyInfo,
    Enables,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WorldInfo,
)

ANGLES = tuple(2 * math.pi * i / 8 for i in range(8))


def _info() -> WorldInfo:
    slot = SlotInfo(
        start=(1.0, 1.0, 0.0),
        goal=(5.0, 1.0),
        enable=Enables(oa=False),
        body=BodyInfo(radius=0.2, wheel_base=0.3, max_wheel_speed=0.5),
        sensors=SensorLayout(angles=ANGLES, range=2.0, fov=0.3),
    )
    return WorldInfo(name="unit", size=(6.0, 2.0), dt=0.05, mode="realtime", agents={"a1": slot})


def _packet(tick: int, x: float = 1.0, y: float = 1.0) -> SensorPacket:
    return SensorPacket(
        tick=tick,
        t=tick * 0.05,
        pose=(x, y, 0.0),
        wheels=(0.0, 0.0),
        ranges=(2.0,) * 8,
        contact=False,
    )


class Recorder:
    """A controller that drives full ahead and remembers what it was shown."""

    name = "recorder"

    def __init__(self, platform: Platform) -> None:
        self.seen: list[Observation] = []

    def initial_state(self) -> None:
        return None

    def step(self, state: None, obs: Observation) -> tuple[None, ControlOutput]:
        self.seen.append(obs)
        if obs.goal is None:
            return state, stopped("idle")
        return state, ControlOutput(wheels_ref_mps=(0.4, 0.2), arb=Arbitration(), status="driving")


def _runtime(
    *layers: UserLayer, control: Control | None = None
) -> tuple[AgentRuntime, list[Recorder]]:
    made: list[Recorder] = []

    def make(platform: Platform) -> Recorder:
        made.append(Recorder(platform))
        return made[-1]

    runtime = AgentRuntime(
        agent_id="a1",
        controller_name="recorder",
        make_controller=make,
        control=control or Control(),
        layers=layers,
    )
    runtime.on_world_info(_info())
    return runtime, made


def _cmd(runtime: AgentRuntime, command: str, /, **args: Any) -> Any:
    return runtime.on_command(command, msgpack.packb(args))


def test_scenario_goal_and_enables_seed_the_control_and_are_persisted() -> None:
    runtime, made = _runtime()
    out = runtime.on_sensors(_packet(1), now_s=0.0)
    assert out.control is not None and out.control.goal == (5.0, 1.0)
    assert out.control.enables == Enables(oa=False)
    assert made[0].seen[-1].enables == Enables(oa=False)
    assert out.state.enables == Enables(oa=False)
    assert runtime.on_sensors(_packet(2), now_s=0.05).control is None  # unchanged: not rewritten


def test_restored_control_wins_over_the_slot() -> None:
    made: list[Recorder] = []
    runtime = AgentRuntime(
        agent_id="a1",
        controller_name="recorder",
        make_controller=lambda p: made.append(Recorder(p)) or made[-1],
        next_seq=42,
    )
    runtime.restore(Control(goal=(2.0, 2.0), enables=Enables(dtg=False)))
    runtime.on_world_info(_info())
    out = runtime.on_sensors(_packet(1), now_s=0.0)
    assert out.state.goal == (2.0, 2.0) and not out.state.enables.dtg
    assert [r.kind for r in out.records][:2] == ["resumed", "world"]
    assert [r.seq for r in out.records] == list(range(42, 42 + len(out.records)))
    assert [e.seq for e in out.events] == [
        r.seq for r in out.records if r.kind in {"resumed", "world", "status"}
    ]


def test_each_verb_changes_what_the_controller_sees() -> None:
    runtime, made = _runtime(Gripper())
    reply = _cmd(runtime, "goto", x=3.0, y=0.5, tolerance=0.3)
    assert reply.ok and reply.data["goal"] == [3.0, 0.5]
    runtime.on_sensors(_packet(1), now_s=0.0)
    assert made[0].seen[-1].goal == (3.0, 0.5) and made[0].seen[-1].goal_tolerance_m == 0.3
    assert _cmd(runtime, "disable", layer="oa").data["enables"]["oa"] is False
    assert _cmd(runtime, "enable", layer="oa").data["enables"]["oa"] is True
    assert _cmd(runtime, "disable", layer="dtg").ok
    runtime.on_sensors(_packet(2), now_s=0.05)
    assert made[0].seen[-1].enables == Enables(dtg=False)
    # stop: the controller sees drive off and the wheels are forced to 0, whatever it says
    assert _cmd(runtime, "stop").data == {"running": False, "seq": runtime.next_seq - 1}
    out = runtime.on_sensors(_packet(3), now_s=0.1)
    assert not made[0].seen[-1].enables.drive
    assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)
    assert out.state.status == "stopped"
    assert _cmd(runtime, "start").ok and _cmd(runtime, "enable", layer="dtg").ok
    out = runtime.on_sensors(_packet(4), now_s=0.15)
    assert out.wheels is not None and out.wheels.wheels == (0.4, 0.2)
    assert _cmd(runtime, "set", name="speed_scale", value=0.5).data["value"] == 0.5
    out = runtime.on_sensors(_packet(5), now_s=0.2)
    assert out.wheels is not None and out.wheels.wheels == (0.2, 0.1)
    # gripper: hold while it closes (actuate_s = 1 s of world time)
    assert _cmd(runtime, "gripper", action="close").data["result"] == {"gripper": "closing"}
    for tick in range(6, 26):
        out = runtime.on_sensors(_packet(tick), now_s=tick * 0.05)
        assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0), tick
        assert out.state.layers == {"gripper": {"state": "closing"}}
    out = runtime.on_sensors(_packet(26), now_s=1.3)
    assert out.state.layers == {"gripper": {"state": "closed"}}
    assert out.wheels is not None and out.wheels.wheels == (0.2, 0.1)
    assert any(
        r.kind == "gripper.change" and r.data == {"from": "closing", "to": "closed"}
        for r in out.records
    )


def test_commands_are_events_and_records_and_refusals_name_the_problem() -> None:
    runtime, _ = _runtime()
    bad = runtime.on_command("goto", b'{"x": 1}')
    assert not bad.ok and bad.error == "goto: missing argument 'y'"
    refused = runtime.on_command("gripper", msgpack.packb({"action": "open"}))
    assert not refused.ok and "no layer 'gripper' is loaded" in (refused.error or "")
    out = runtime.on_idle(0.0)
    commands = [e for e in out.events if e.kind == "command"]
    assert [e.seq for e in commands] == [bad.data["seq"], refused.data["seq"]]
    assert commands[0].data == {"verb": "goto", "ok": False, "error": "goto: missing argument 'y'"}
    assert {r.seq for r in out.records} >= {e.seq for e in out.events}


def test_patrol_feeds_the_goal_and_loops() -> None:
    patrol = Patrol()
    runtime, made = _runtime(patrol)
    reply = _cmd(runtime, "layer", name="patrol", verb="set", args={"waypoints": [[2, 1], [3, 1]]})
    assert reply.ok and reply.data["result"]["active"]
    out = runtime.on_sensors(_packet(1), now_s=0.0)
    assert made[0].seen[-1].goal == (2.0, 1.0) and out.state.goal == (2.0, 1.0)
    runtime.on_sensors(_packet(2, x=2.0), now_s=0.05)
    assert made[0].seen[-1].goal == (3.0, 1.0)
    out = runtime.on_sensors(_packet(3, x=3.0), now_s=0.1)
    assert made[0].seen[-1].goal == (2.0, 1.0) and patrol.laps == 1
    assert [r.data["index"] for r in out.records if r.kind == "patrol.waypoint"] == [1]
    assert _cmd(runtime, "layer", name="patrol", verb="cancel").ok
    runtime.on_sensors(_packet(4), now_s=0.15)
    assert made[0].seen[-1].goal == (5.0, 1.0)  # the operator's goal again


def test_patrol_refuses_a_waypoint_that_goto_would_refuse() -> None:
    patrol = Patrol()
    runtime, made = _runtime(patrol)
    outside = {"waypoints": [[2, 1], [5.9, 1]]}  # the 6 x 2 m arena, a 0.2 m body
    reply = _cmd(runtime, "layer", name="patrol", verb="set", args=outside)
    assert not reply.ok
    assert reply.error == (
        "argument 'waypoints'[1]: (5.9, 1) is not inside the 6 x 2 m arena (radius 0.2 m)"
    )
    assert not patrol.status()["active"]
    runtime.on_sensors(_packet(1), now_s=0.0)
    assert made[0].seen[-1].goal == (5.0, 1.0)  # the operator's goal, untouched
    edge = {"waypoints": [[0.2, 1.8], [5.8, 0.2]]}  # the body just clear of the border
    assert _cmd(runtime, "layer", name="patrol", verb="set", args=edge).ok
    goto = _cmd(runtime, "goto", x=5.9, y=1)
    assert goto.error == "goto: goal (5.9, 1) is not inside the 6 x 2 m arena (radius 0.2 m)"


def _peer(x: float, y: float) -> AgentState:
    return AgentState(
        tick=1, t=0.05, id="lead", pose=(x, y, 0.0), status="driving", goal=None,
        enables=Enables(), arb=Arbitration(), wheels_ref=(0.0, 0.0), controller="x",
    )  # fmt: skip


def test_follow_aims_short_of_the_leader_holds_when_close_and_when_it_is_lost() -> None:
    runtime, made = _runtime(Follow())
    assert _cmd(
        runtime, "layer", name="follow", verb="follow", args={"leader": "lead", "distance": 1.0}
    ).ok
    assert runtime.watched_agents() == {"lead"}
    out = runtime.on_sensors(_packet(1), now_s=0.0)  # no leader state yet
    assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)
    assert out.state.layers["follow"]["mode"] == "leader-lost"
    runtime.on_peer_state(_peer(4.0, 1.0), now_s=0.0)
    out = runtime.on_sensors(_packet(2), now_s=0.1)
    goal = made[0].seen[-1].goal
    assert goal is not None and math.isclose(goal[0], 3.0) and math.isclose(goal[1], 1.0)
    assert out.state.layers["follow"]["mode"] == "following"
    runtime.on_peer_state(_peer(1.9, 1.0), now_s=0.2)
    out = runtime.on_sensors(_packet(3), now_s=0.2)
    assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)
    assert out.state.layers["follow"]["mode"] == "close"
    out = runtime.on_sensors(_packet(4), now_s=1.5)  # the leader's state is 1.3 s old
    assert out.state.layers["follow"]["mode"] == "leader-lost"
    bad = _cmd(runtime, "layer", name="follow", verb="follow", args={"leader": "no/slash"})
    assert not bad.ok and "argument 'leader'" in (bad.error or "")


class Chatty(UserLayer):
    name: ClassVar[str] = "chatty"

    def __init__(self) -> None:
        self.heard: list[tuple[str, Mapping[str, Any]]] = []

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        ctx.send("a2", "hello/there", {"tick": inp.tick})
        return MotionRequest(goal=(0.0, 0.0), hold=inp.below.hold)

    def on_message(self, subject: str, data: Mapping[str, Any], ctx: LayerContext) -> None:
        self.heard.append((subject, data))

    def status(self) -> dict[str, Any]:
        return {"bad": float("nan")}  # invalid: the runtime must not publish it


def test_layers_send_messages_hear_messages_and_a_bad_status_is_contained() -> None:
    chatty = Chatty()
    runtime, made = _runtime(Gripper(), chatty)
    runtime.on_message("x/y", {"n": 1})
    assert chatty.heard == [("x/y", {"n": 1})]
    out = runtime.on_sensors(_packet(7), now_s=0.0)
    assert [(m.to, m.subject, m.data) for m in out.messages] == [("a2", "hello/there", {"tick": 7})]
    assert out.state.layers["chatty"]["error"].startswith("ProtocolError")
    AgentState.decode(out.state.encode())  # still a valid message
    assert made[0].seen[-1].goal == (0.0, 0.0)  # the higher layer's goal wins
    assert any(r.kind == "msg" for r in out.records)


class Exploding(UserLayer):
    name: ClassVar[str] = "exploding"
    fail = True

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        if self.fail:
            raise RuntimeError("boom")
        return MotionRequest()

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        raise KeyError(verb)


def test_a_failing_layer_holds_the_agent_until_it_recovers() -> None:
    layer = Exploding()
    runtime, _ = _runtime(layer)
    for tick in (1, 2):
        out = runtime.on_sensors(_packet(tick), now_s=tick * 0.05)
        assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)
    errors = [e for e in runtime.on_idle(0.1).events if e.kind == "layer_error"]
    layer.fail = False
    out = runtime.on_sensors(_packet(3), now_s=0.15)
    assert out.wheels is not None and out.wheels.wheels == (0.4, 0.2)
    reply = _cmd(runtime, "layer", name="exploding", verb="x")
    assert not reply.ok and "layer 'exploding' failed: KeyError" in (reply.error or "")
    assert len(errors) <= 1


class ResetWatcher(UserLayer):
    """Records the tick it was told of a world reset at."""

    name: ClassVar[str] = "resetwatcher"
    fail = False

    def __init__(self) -> None:
        self.ticks: list[int] = []
        self.told: list[int] = []

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        self.ticks.append(inp.tick)
        return MotionRequest()

    def on_world_reset(self, ctx: LayerContext) -> None:
        self.told.append(self.ticks[-1])
        if self.fail:
            raise RuntimeError("cannot start over")


class FailingReset(ResetWatcher):
    name: ClassVar[str] = "failingreset"
    fail = True


def test_a_world_reset_is_told_to_each_layer_before_its_next_step() -> None:
    # The gripper timed its motion in world time: after the reset it closes in actuate_s
    # (1 s) from the new start, not 1 s after the old run's time (it held 2 s too long).
    watcher, failing = ResetWatcher(), FailingReset()
    runtime, _ = _runtime(Gripper(), watcher, failing)
    for tick in range(40):
        runtime.on_sensors(_packet(tick), now_s=tick * 0.05)
    assert _cmd(runtime, "gripper", action="close").ok
    for tick in range(40, 45):
        runtime.on_sensors(_packet(tick), now_s=tick * 0.05)
    outs = [runtime.on_sensors(_packet(tick), now_s=3.0 + tick * 0.05) for tick in range(21)]
    assert watcher.told == failing.told == [44]  # told once, the last tick before the reset
    assert watcher.ticks[-21:] == list(range(21))
    states = [out.state.layers["gripper"]["state"] for out in outs]
    assert states == ["closing"] * 20 + ["closed"]
    errors = [e.data for out in outs for e in out.events if e.kind == "layer_error"]
    assert errors == [{"layer": "failingreset", "error": "RuntimeError: cannot start over"}]
    assert outs[-1].wheels is not None and outs[-1].wheels.wheels == (0.4, 0.2)


def test_without_sensors_it_stops_and_the_timeout_is_settable() -> None:
    runtime, _ = _runtime()
    runtime.on_sensors(_packet(1), now_s=0.0)
    assert _cmd(runtime, "set", name="sensor_timeout", value=2.0).ok
    assert runtime.on_idle(1.0).state.status == "driving"
    out = runtime.on_idle(2.5)
    assert out.state.status == "no-world" and out.wheels is not None
    assert out.wheels.wheels == (0.0, 0.0)


def test_log_every_decimates_samples() -> None:
    runtime, _ = _runtime(control=Control(log_every=3))
    kinds: list[str] = []
    for tick in range(1, 10):
        kinds += [r.kind for r in runtime.on_sensors(_packet(tick), now_s=tick * 0.05).records]
    assert kinds.count("sensors") == 3 and kinds.count("state") == 3


JUNK = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=10),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
ARGS = st.dictionaries(
    st.sampled_from(["x", "y", "tolerance", "layer", "name", "value", "action", "verb", "args"]),
    JUNK,
    max_size=4,
)


@settings(max_examples=400, deadline=None)
@given(
    verb=st.sampled_from([*VERBS, "nope", "BAD", "*"]),
    payload=st.one_of(
        st.binary(max_size=50),
        ARGS.map(msgpack.packb),
        ARGS.map(lambda a: json.dumps(a, default=repr).encode()),
    ),
)
def test_no_payload_crashes_the_runtime(verb: str, payload: bytes) -> None:
    runtime, _ = _runtime(Gripper(), Patrol(), Follow())
    reply = runtime.on_command(verb, payload)
    assert reply.ok or (reply.error and "\n" not in reply.error)
    out = runtime.on_sensors(_packet(1), now_s=0.0)
    AgentState.decode(out.state.encode())
    runtime.on_idle(5.0)


class Vandal(UserLayer):
    name: ClassVar[str] = "vandal"

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        inp.ranges_m[0] = 0.0  # must fail: a layer changes motion only through its request
        return MotionRequest()


def test_a_layer_cannot_change_what_the_controller_sees() -> None:
    runtime, made = _runtime(Vandal())
    out = runtime.on_sensors(_packet(1), now_s=0.0)
    assert made[0].seen[-1].ranges_m[0] == 2.0
    assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)  # held: the layer failed
    assert any(e.kind == "layer_error" and "read-only" in e.data["error"] for e in out.events)


def test_a_failing_controller_stops_the_wheels_and_is_reported_once() -> None:
    runtime, made = _runtime()

    def boom(state: None, obs: Observation) -> tuple[None, ControlOutput]:
        raise ZeroDivisionError("bad math")

    made[0].step = boom  # type: ignore[method-assign]
    for tick in (1, 2, 3):
        out = runtime.on_sensors(_packet(tick), now_s=tick * 0.05)
        assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)
        assert out.state.status == "stopped"
        errors = [e for e in out.events if e.kind == "controller_error"]
        assert len(errors) == (1 if tick == 1 else 0)


def test_layer_state_is_snapshotted_when_it_changes_and_restored_after_a_restart() -> None:
    runtime, _ = _runtime(Gripper(), Patrol(), Follow())
    first = runtime.on_idle(0.0)
    assert first.layers is not None and first.layers["gripper"]["state"] == "open"
    assert _cmd(runtime, "gripper", action="close").ok
    waypoints = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]
    assert _cmd(runtime, "layer", name="patrol", verb="set", args={"waypoints": waypoints}).ok
    assert _cmd(runtime, "layer", name="follow", verb="follow", args={"leader": "lead"}).ok
    for tick in range(1, 30):  # the gripper closes, the patrol passes its first waypoint
        runtime.on_sensors(_packet(tick, x=2.0), now_s=tick * 0.05)
    out = runtime.on_sensors(_packet(30, x=2.0), now_s=1.5)
    assert out.layers is None  # unchanged since the last output: nothing to rewrite
    snapshot = runtime._layer_snapshot
    assert snapshot["gripper"]["state"] == "closed"
    assert snapshot["patrol"]["index"] == 1 and snapshot["follow"]["leader"] == "lead"

    again, made = _runtime(Gripper(), Patrol(), Follow())
    again.restore_layers(snapshot)
    out = again.on_sensors(_packet(1, x=1.0), now_s=0.0)
    assert out.state.layers["gripper"] == {"state": "closed"}
    assert made[0].seen[-1].goal == (3.0, 1.0)  # the patrol goes on where it was
    assert again.watched_agents() == {"lead"}


def test_a_bad_snapshot_is_reported_and_the_layer_starts_afresh() -> None:
    runtime, _ = _runtime(Gripper(), Patrol())
    runtime.restore_layers({"gripper": {"state": "melted"}, "patrol": {"waypoints": "x"}})
    out = runtime.on_idle(0.0)
    errors = [e.data for e in out.events if e.kind == "layer_error"]
    assert [e["layer"] for e in errors] == ["gripper", "patrol"]
    assert all("cannot restore" in e["error"] for e in errors)
    assert out.state.layers["gripper"] == {"state": "open"}


def test_field_readings_are_recorded_with_the_pose() -> None:
    runtime, _ = _runtime(control=Control(log_every=1))
    packet = dataclasses.replace(_packet(1, x=2.0), fields={"radiation": 0.7})
    out = runtime.on_sensors(packet, now_s=0.0)
    fields = [r for r in out.records if r.kind == "field"]
    assert [r.data for r in fields] == [{"pose": [2.0, 1.0, 0.0], "fields": {"radiation": 0.7}}]
    assert fields[0].tick == 1 and fields[0].t == 0.05
    assert not any(r.kind == "field" for r in runtime.on_sensors(_packet(2), now_s=0.05).records)


def test_commands_before_the_world_are_not_undone_by_its_slot() -> None:
    made: list[Recorder] = []
    runtime = AgentRuntime(
        agent_id="a1",
        controller_name="recorder",
        make_controller=lambda p: made.append(Recorder(p)) or made[-1],
    )
    assert _cmd(runtime, "disable", layer="dtg").ok
    runtime.on_world_info(_info())  # its slot says oa off, dtg on, goal (5, 1)
    out = runtime.on_sensors(_packet(1), now_s=0.0)
    assert out.state.enables == Enables(dtg=False) and out.state.goal == (5.0, 1.0)
