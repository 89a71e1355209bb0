"""Unit tests of zenfleet_protocol.messages: round trips, wire keys and every class of error."""

from __future__ import annotations

import json
import math
from typing import Any

import msgpack
import pytest

from zenfleet_protocol.messages import (
    LAYERS,
    SCHEMA_VERSION,
    STATUSES,
    VERBS,
    AgentEvent,
    AgentState,
    Arbitration,
    BodyInfo,
    Command,
    CommandReply,
    Enables,
    LogRecord,
    ProtocolError,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WheelCommand,
    WorldInfo,
    WorldState,
    decode_command,
)

NAN = float("nan")
INF = float("inf")
DELETE = object()

SENSORS = SensorPacket(
    tick=42,
    t=2.1,
    pose=(1.0, 4.0, 0.25),
    wheels=(0.3, 0.28),
    ranges=(2.0,) * 15 + (0.42,),
    contact=False,
    fields={"radiation": 0.61},
)
WHEELS = WheelCommand(tick=42, wheels=(0.5, -0.5))
WORLD_STATE = WorldState(
    tick=42,
    t=2.1,
    agents={"a1": (1.0, 4.0, 0.25), "c-07": (-3.5, 2.0, -3.1)},
    movers=((2.0, 6.5, 0.3),),
    contacts=(("a1", "wall"), ("c-07", "obstacle:3"), ("a1", "c-07")),
)
STATE = AgentState(
    tick=42,
    t=2.1,
    id="a1",
    pose=(1.0, 4.0, 0.25),
    status="driving",
    goal=(11.0, 4.0),
    enables=Enables(drive=True, dtg=True, oa=False),
    arb=Arbitration(A=0.3, B=0.95, dphi_oa=0.4, dphi_dtg=-0.1, phi_ref=0.2, v_ref=0.45),
    wheels_ref=(0.47, 0.43),
    controller="paper",
)
EVENT = AgentEvent(
    seq=7,
    tick=42,
    t=2.1,
    kind="goal_reached",
    data={"goal": [11.0, 4.0], "distance": 0.04, "extra": {"list": [1, "x", None, True]}},
)
LOG = LogRecord(seq=8, tick=43, t=2.15, kind="command", data={"verb": "goto", "args": {"x": 1.0}})
SLOT = SlotInfo(
    start=(1.0, 4.0, 0.0),
    goal=(11.0, 4.0),
    enable=Enables(),
    body=BodyInfo(radius=0.25, wheel_base=0.3, max_wheel_speed=0.5),
    sensors=SensorLayout(
        angles=tuple(i * math.tau / 16 for i in range(16)), range=2.0, fov=math.radians(20)
    ),
)
WORLD_INFO = WorldInfo(
    name="paper-stationary",
    size=(12.0, 8.0),
    dt=0.05,
    mode="realtime",
    obstacles=(
        {"type": "circle", "center": [4.0, 4.2], "radius": 0.5},
        {"type": "polygon", "points": [[8.0, 5.0], [9.0, 5.0], [9.0, 6.0]]},
    ),
    movers=({"radius": 0.3, "path": [[2.0, 7.0], [2.0, 1.0]], "speed": 0.3, "loop": "bounce"},),
    fields=("radiation",),
    defaults={"body": {"radius": 0.2}, "sensors": {"count": 16, "range": 2.0}},
    agents={
        "a1": SLOT,
        "a2": SlotInfo(SLOT.start, None, Enables(oa=False), SLOT.body, SLOT.sensors),
    },
)
REPLY_OK = CommandReply(ok=True, id="a1", verb="goto", data={"goal": [11.0, 4.0]})
REPLY_ERROR = CommandReply(ok=False, id="a1", verb="goto", error="no world yet")

MESSAGES = [
    SENSORS,
    WHEELS,
    WORLD_STATE,
    STATE,
    EVENT,
    LOG,
    WORLD_INFO,
    REPLY_OK,
    REPLY_ERROR,
]


def _id(value: object) -> str:
    return type(value).__name__


def pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def wire(message: Any) -> Any:
    return msgpack.unpackb(message.encode())


def edited(message: Any, path: tuple[Any, ...], value: object) -> bytes:
    """The wire bytes of ``message`` with the item at ``path`` replaced (or DELETEd)."""
    root = wire(message)
    node = root
    for step in path[:-1]:
        node = node[step]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return pack(root)


def reject(cls: Any, payload: object, *fragments: str) -> str:
    with pytest.raises(ProtocolError) as info:
        cls.decode(payload)
    text = str(info.value)
    assert "\n" not in text
    for fragment in fragments:
        assert fragment in text
    return text


# -- round trips ----------------------------------------------------------------------------------


@pytest.mark.parametrize("message", MESSAGES, ids=_id)
def test_round_trip(message: Any) -> None:
    decoded = type(message).decode(message.encode())
    assert decoded == message
    assert type(decoded) is type(message)


@pytest.mark.parametrize("convert", [bytes, bytearray, memoryview])
def test_decode_accepts_any_bytes_like(convert: Any) -> None:
    assert SensorPacket.decode(convert(SENSORS.encode())) == SENSORS


def test_wire_keys_are_the_design_names() -> None:
    assert set(wire(SENSORS)) == {"v", "tick", "t", "pose", "wheels", "ranges", "contact", "fields"}
    assert set(wire(WHEELS)) == {"v", "tick", "wheels"}
    assert set(wire(WORLD_STATE)) == {"v", "tick", "t", "agents", "movers", "contacts"}
    state = wire(STATE)
    assert set(state) == {
        "v",
        *("tick", "t", "id", "pose", "status", "goal", "enables", "arb", "wheels_ref"),
        "controller",
    }
    assert set(state["enables"]) == {"drive", "dtg", "oa"}
    assert set(state["arb"]) == {"A", "B", "dphi_oa", "dphi_dtg", "phi_ref", "v_ref"}
    assert set(wire(EVENT)) == {"v", "seq", "tick", "t", "kind", "data"}
    assert set(wire(LOG)) == {"v", "seq", "tick", "t", "kind", "data"}
    info = wire(WORLD_INFO)
    assert set(info) == {
        "v",
        *("name", "size", "dt", "mode", "obstacles", "movers", "fields", "defaults"),
        "agents",
        # extensions (fields are added, never renamed: docs/design.md)
        *("period_s", "comm_cell"),
    }
    assert set(info["agents"]["a1"]) == {
        *("start", "goal", "enable", "body", "sensors"),
        "comm_radius",  # an extension
    }
    assert set(info["agents"]["a1"]["body"]) == {"radius", "wheel_base", "max_wheel_speed"}
    assert set(info["agents"]["a1"]["sensors"]) == {"angles", "range", "fov"}
    assert info["agents"]["a2"]["goal"] is None
    assert wire(REPLY_OK) == {"v": 1, "ok": True, "id": "a1", "verb": "goto", "goal": [11.0, 4.0]}
    assert wire(REPLY_ERROR) == {
        "v": 1,
        "ok": False,
        "id": "a1",
        "verb": "goto",
        "error": "no world yet",
    }
    assert state["v"] == SCHEMA_VERSION


def test_integers_are_accepted_as_floats_and_vectors_become_tuples() -> None:
    raw = wire(SENSORS) | {"t": 2, "pose": [1, 4, 0], "wheels": [0, 1], "ranges": [2, 0]}
    decoded = SensorPacket.decode(pack(raw))
    assert decoded.pose == (1.0, 4.0, 0.0)
    assert all(type(x) is float for x in (decoded.t, *decoded.pose, *decoded.wheels))
    assert decoded.ranges == (2.0, 0.0)
    assert isinstance(decoded.ranges, tuple)
    assert isinstance(decoded.wheels, tuple)


def test_unknown_keys_are_ignored() -> None:
    raw = wire(STATE) | {"battery": 0.9, "future": {"nested": [1, 2]}, b"bin": 1}
    raw["arb"]["extra"] = "x"
    assert AgentState.decode(pack(raw)) == STATE


def test_fields_with_defaults_may_be_omitted_and_nil_means_absent() -> None:
    raw = wire(SENSORS)
    del raw["fields"]
    assert SensorPacket.decode(pack(raw)).fields == {}
    raw = wire(WORLD_STATE)
    del raw["movers"]
    raw["contacts"] = None
    assert WorldState.decode(pack(raw)) == WorldState(42, 2.1, WORLD_STATE.agents)
    raw = wire(STATE)
    del raw["goal"]
    assert AgentState.decode(pack(raw)).goal is None
    raw = wire(EVENT)
    del raw["data"]
    assert AgentEvent.decode(pack(raw)).data == {}
    minimal = {"v": 1, "name": "n", "size": [1, 1], "dt": 0.1, "mode": "lockstep"}
    assert WorldInfo.decode(pack(minimal)) == WorldInfo("n", (1.0, 1.0), 0.1, "lockstep")
    assert WorldInfo.decode(pack(minimal | {"period_s": None})).period_s is None
    assert WorldInfo.decode(pack(minimal | {"period_s": 0.8})).period_s == 0.8
    for bad in (0.0, -1.0, 1e4, "fast"):
        with pytest.raises(ProtocolError, match="period_s"):
            WorldInfo.decode(pack(minimal | {"period_s": bad}))


def test_free_form_lists_stay_lists() -> None:
    decoded = AgentEvent.decode(EVENT.encode())
    assert isinstance(decoded.data["goal"], list)
    assert isinstance(WorldInfo.decode(WORLD_INFO.encode()).obstacles, tuple)


def test_event_and_log_record_are_distinct_types() -> None:
    same = LogRecord(EVENT.seq, EVENT.tick, EVENT.t, EVENT.kind, EVENT.data)
    event: object = EVENT
    assert same != event
    assert LogRecord.decode(EVENT.encode()) == same


def test_enables_helpers() -> None:
    assert Enables().with_layer("oa", False) == Enables(oa=False)
    assert Enables(dtg=False).to_dict() == {"drive": True, "dtg": False, "oa": True}
    with pytest.raises(ValueError, match="unknown layer"):
        Enables().with_layer("fly", True)
    assert Enables.from_map({"drive": False, "dtg": True, "oa": True}) == Enables(drive=False)
    assert LAYERS == ("drive", "dtg", "oa")
    assert "no-world" in STATUSES


def test_encode_refuses_unencodable_data() -> None:
    with pytest.raises(ProtocolError, match=r"^event: cannot encode"):
        AgentEvent(1, 1, 0.0, "k", {"s": {1, 2}}).encode()
    with pytest.raises(ProtocolError, match=r"reply\.data: key 'ok' is reserved"):
        CommandReply(True, "a1", "stop", data={"ok": 1}).encode()


# -- errors -------------------------------------------------------------------------------------

FIELD_ERRORS: list[tuple[Any, tuple[Any, ...], object, str]] = [
    # wrong type
    (SENSORS, ("tick",), "42", "sensors.tick: expected an integer, got '42'"),
    (SENSORS, ("pose",), "north", "sensors.pose: expected 3 finite numbers, got 'north'"),
    (SENSORS, ("contact",), 1, "sensors.contact: expected a boolean, got 1"),
    (SENSORS, ("fields",), [1], "sensors.fields: expected a map, got a list of 1"),
    (SENSORS, ("fields", "radiation"), "hot", "sensors.fields.radiation: expected a finite number"),
    (STATE, ("enables",), True, "state.enables: expected a map, got boolean true"),
    (STATE, ("enables", "oa"), 1, "state.enables.oa: expected a boolean, got 1"),
    (STATE, ("controller",), 7, "state.controller: expected a string, got 7"),
    (WORLD_INFO, ("defaults",), [], "world.info.defaults: expected a map"),
    (WORLD_INFO, ("obstacles", 0), "circle", "world.info.obstacles[0]: expected a map"),
    # bool is not a number
    (SENSORS, ("tick",), True, "sensors.tick: expected an integer, got boolean true"),
    (SENSORS, ("t",), False, "sensors.t: expected a finite number, got boolean false"),
    (WHEELS, ("wheels", 1), True, "wheels.wheels[1]: expected a finite number, got boolean"),
    (EVENT, ("seq",), True, "event.seq: expected an integer, got boolean true"),
    # not finite
    (SENSORS, ("pose", 2), NAN, "sensors.pose[2]: expected a finite number, got nan"),
    (SENSORS, ("wheels", 0), INF, "sensors.wheels[0]: expected a finite number, got inf"),
    (SENSORS, ("ranges", 3), -INF, "sensors.ranges[3]: expected a finite number, got -inf"),
    (SENSORS, ("t",), NAN, "sensors.t: expected a finite number, got nan"),
    (STATE, ("arb", "phi_ref"), NAN, "state.arb.phi_ref: expected a finite number"),
    (WORLD_STATE, ("movers", 0, 2), INF, "world.state.movers[0][2]: expected a finite number"),
    (EVENT, ("data", "distance"), NAN, "event.data.distance: expected a finite number"),
    (WORLD_INFO, ("obstacles", 0, "radius"), NAN, "world.info.obstacles[0].radius: expected a"),
    # wrong length
    (SENSORS, ("pose",), [1.0, 2.0], "sensors.pose: expected 3 finite numbers, got 2"),
    (WHEELS, ("wheels",), [0.1, 0.2, 0.3], "wheels.wheels: expected 2 finite numbers, got 3"),
    (STATE, ("goal",), [1.0], "state.goal: expected 2 finite numbers, got 1"),
    (WORLD_INFO, ("size",), [1.0, 2.0, 3.0], "world.info.size: expected 2 finite numbers, got 3"),
    (SENSORS, ("ranges",), [1.0] * 1025, "sensors.ranges: expected at most 1024 items, got 1025"),
    (WORLD_STATE, ("contacts", 0), ["a1"], "world.state.contacts[0]: expected [agent id, other]"),
    # out of range
    (SENSORS, ("tick",), -1, "sensors.tick: expected an integer in [0, 9007199254740992], got -1"),
    (SENSORS, ("tick",), 2**53 + 1, "sensors.tick: expected an integer in [0, "),
    (SENSORS, ("tick",), 2**64 - 1, "sensors.tick: expected an integer in"),
    (SENSORS, ("t",), -0.5, "sensors.t: expected a number >= 0, got -0.5"),
    (SENSORS, ("pose", 0), 2e6, "sensors.pose[0]: expected a number in [-1e+06, 1e+06]"),
    (SENSORS, ("wheels", 1), -1001, "sensors.wheels[1]: expected a number in [-1000, 1000]"),
    (SENSORS, ("ranges", 0), -0.01, "sensors.ranges[0]: expected a number in [0, 10000]"),
    (SENSORS, ("ranges", 0), 1e5, "sensors.ranges[0]: expected a number in [0, 10000]"),
    (STATE, ("arb", "A"), 1.5, "state.arb.A: expected a number in [0, 1], got 1.5"),
    (STATE, ("arb", "B"), -0.1, "state.arb.B: expected a number in [0, 1]"),
    (STATE, ("arb", "v_ref"), 5e3, "state.arb.v_ref: expected a number in [-1000, 1000]"),
    (WORLD_STATE, ("movers", 0, 2), -0.3, "world.state.movers[0][2]: expected a number in [0,"),
    (WORLD_INFO, ("dt",), 0, "world.info.dt: expected a number in (0, 10], got 0"),
    (WORLD_INFO, ("dt",), 10.5, "world.info.dt: expected a number in (0, 10]"),
    (WORLD_INFO, ("size", 0), 0.0, "world.info.size[0]: expected a number in (0, 1e+06]"),
    (WORLD_INFO, ("agents", "a1", "body", "radius"), 0, "world.info.agents.a1.body.radius"),
    (WORLD_INFO, ("agents", "a1", "sensors", "range"), -2.0, "agents.a1.sensors.range"),
    (WORLD_INFO, ("agents", "a1", "sensors", "fov"), 7.0, "agents.a1.sensors.fov"),
    (WORLD_INFO, ("agents", "a1", "sensors", "angles", 3), NAN, "sensors.angles[3]"),
    # missing field
    (SENSORS, ("pose",), DELETE, "sensors: missing field 'pose'"),
    (WHEELS, ("tick",), DELETE, "wheels: missing field 'tick'"),
    (STATE, ("arb", "dphi_oa"), DELETE, "state.arb: missing field 'dphi_oa'"),
    (STATE, ("enables", "drive"), DELETE, "state.enables: missing field 'drive'"),
    (WORLD_STATE, ("agents",), DELETE, "world.state: missing field 'agents'"),
    (EVENT, ("kind",), DELETE, "event: missing field 'kind'"),
    (LOG, ("seq",), DELETE, "log: missing field 'seq'"),
    (WORLD_INFO, ("agents", "a1", "body"), DELETE, "world.info.agents.a1: missing field 'body'"),
    (WORLD_INFO, ("obstacles", 0, "type"), DELETE, "world.info.obstacles[0]: missing field"),
    (REPLY_OK, ("ok",), DELETE, "reply: missing field 'ok'"),
    (REPLY_ERROR, ("error",), DELETE, "reply.error: missing for a failed command"),
    # bad id, status, strings
    (STATE, ("id",), "a/b", "state.id: invalid agent id 'a/b'"),
    (STATE, ("id",), "", "state.id: invalid agent id"),
    (STATE, ("id",), 5, "state.id: agent id must be a string"),
    (REPLY_OK, ("id",), "x" * 65, "reply.id: invalid agent id"),
    (WORLD_STATE, ("contacts", 0, 0), "*", "world.state.contacts[0][0]: invalid agent id"),
    (WORLD_STATE, ("contacts", 0, 1), "w" * 81, "contacts[0][1]: expected at most 80 characters"),
    (WORLD_STATE, ("contacts", 0, 1), "", "contacts[0][1]: expected a non-empty string"),
    (STATE, ("status",), "flying", "state.status: expected one of idle, driving, arrived,"),
    (STATE, ("status",), None, "state.status: expected one of"),
    (STATE, ("controller",), "", "state.controller: expected a non-empty string"),
    (STATE, ("controller",), "c" * 257, "state.controller: expected at most 256 characters"),
    (EVENT, ("kind",), "", "event.kind: expected a non-empty string"),
    (WORLD_INFO, ("mode",), "fast", "world.info.mode: expected one of realtime, lockstep"),
    (WORLD_INFO, ("fields", 0), "", "world.info.fields[0]: expected a non-empty string"),
    # free-form data
    (EVENT, ("data",), "x", "event.data: expected a map, got 'x'"),
    (EVENT, ("data", "blob"), b"\x00\x01", "event.data.blob: expected nil, boolean, number,"),
    (EVENT, ("data", "t"), msgpack.ExtType(3, b"x"), "event.data.t: expected nil, boolean"),
    (LOG, ("data", "args", "x"), NAN, "log.data.args.x: expected a finite number, got nan"),
    (REPLY_OK, ("goal", 1), INF, "reply.goal[1]: expected a finite number, got inf"),
    (EVENT, ("data", "deep"), [[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]], "nested deeper than 16"),
    (EVENT, ("data", "bad key"), {b"bin": 1}, "expected string keys, got 3 bytes of binary"),
]


@pytest.mark.parametrize(
    ("message", "path", "value", "expected"),
    FIELD_ERRORS,
    ids=[
        f"{_id(m)}-{'.'.join(map(str, p))}-{e.split(': ')[-1][:30]}" for m, p, _, e in FIELD_ERRORS
    ],
)
def test_bad_field_is_rejected_and_named(
    message: Any, path: tuple[Any, ...], value: object, expected: str
) -> None:
    reject(type(message), edited(message, path, value), expected)


def test_depth_limit_allows_sixteen_levels() -> None:
    fifteen_lists: object = 1
    for _ in range(15):
        fifteen_lists = [fifteen_lists]
    event = AgentEvent(1, 1, 0.0, "deep", {"x": fifteen_lists})
    assert AgentEvent.decode(event.encode()) == event
    reject(AgentEvent, AgentEvent(1, 1, 0.0, "deep", {"x": [fifteen_lists]}).encode(), "deeper")


def test_bad_agent_id_as_map_key() -> None:
    raw = wire(WORLD_STATE)
    raw["agents"]["a 1"] = [0.0, 0.0, 0.0]
    reject(WorldState, pack(raw), "world.state.agents['a 1']: invalid agent id 'a 1'")
    raw = wire(WORLD_INFO)
    raw["agents"]["bad/id"] = raw["agents"]["a1"]
    reject(WorldInfo, pack(raw), "world.info.agents['bad/id']: invalid agent id")


@pytest.mark.parametrize(
    ("version", "expected"),
    [
        (DELETE, "sensors: missing field 'v' (schema version)"),
        (2, "sensors.v: unsupported schema version 2, expected 1"),
        (0, "sensors.v: unsupported schema version 0"),
        ("1", "sensors.v: expected an integer schema version, got '1'"),
        (True, "sensors.v: expected an integer schema version, got boolean true"),
        (1.0, "sensors.v: expected an integer schema version, got 1.0"),
    ],
)
def test_wrong_version_is_rejected(version: object, expected: str) -> None:
    reject(SensorPacket, edited(SENSORS, ("v",), version), expected)


@pytest.mark.parametrize(
    ("payload", "expected"),
    [
        (pack([1, 2, 3]), "state: expected a map, got a list of 3"),
        (pack(7), "state: expected a map, got 7"),
        (pack("state"), "state: expected a map, got 'state'"),
        (pack(None), "state: expected a map, got nil"),
        (b"", "state: empty payload"),
        (b"\xc1", "state: not valid msgpack (FormatError"),
        (STATE.encode()[:-3], "state: not valid msgpack"),
        (STATE.encode() + b"\x00", "state: not valid msgpack (ExtraData"),
        (b"\x81\xa1v\xc4\x01", "state: not valid msgpack"),
        (pack({1: 2}), "state: not valid msgpack"),
        (b"\x81\xa2\xff\xfe\x01", "state: not valid msgpack"),
        (b"\x91" * 100_000, "state: not valid msgpack"),
        (b"\xdd\xff\xff\xff\xff", "state: not valid msgpack"),
        ("text", "state: expected a bytes payload, got str"),
        (None, "state: expected a bytes payload, got NoneType"),
    ],
    ids=lambda x: repr(x)[:30],
)
def test_non_message_payload_is_rejected(payload: object, expected: str) -> None:
    reject(AgentState, payload, expected)


@pytest.mark.parametrize("message", MESSAGES, ids=_id)
def test_every_decoder_rejects_garbage(message: Any) -> None:
    for payload in (b"", b"\x00", b"{}", pack({}), pack({"v": 1}), pack([]), b"\xff" * 10):
        reject(type(message), payload, type(message)._KIND)


# -- commands -----------------------------------------------------------------------------------


def test_command_payload_json_msgpack_and_empty() -> None:
    expected = Command("goto", {"x": 3.0, "y": -1.5, "tolerance": 0.1})
    assert decode_command("goto", pack({"x": 3, "y": -1.5, "tolerance": 0.1})) == expected
    assert decode_command("goto", b'{"x": 3, "y": -1.5, "tolerance": 0.1}') == expected
    assert decode_command("goto", b' \n\t{"x": 3.0, "y": -1.5, "tolerance": 0.1}\n') == expected
    assert decode_command("goto", bytearray(b'{"x": 3, "y": -1.5, "tolerance": 0.1}')) == expected
    assert decode_command("stop", b"") == Command("stop", {})
    assert decode_command("start", b"  ") == Command("start", {})
    assert decode_command("stop", b"{}") == Command("stop", {})
    assert decode_command("stop", pack({})) == Command("stop", {})
    assert Command.decode("goto", memoryview(expected.encode())) == expected


@pytest.mark.parametrize(
    "command",
    [
        Command("goto", {"x": 1.0, "y": 2.0}),
        Command("goto", {"x": -1.0, "y": 2.0, "tolerance": 0.05}),
        Command("stop", {}),
        Command("start", {}),
        Command("enable", {"layer": "oa"}),
        Command("disable", {"layer": "dtg"}),
        Command("set", {"name": "k_oa", "value": 1.5}),
        Command("set", {"name": "max_count", "value": 3}),
        Command("set", {"name": "verbose", "value": True}),
        Command("set", {"name": "mode", "value": "fast"}),
        Command("gripper", {"action": "close"}),
        Command("layer", {"name": "patrol", "verb": "add", "args": {"points": [[1, 2], [3, 4]]}}),
        Command("layer", {"name": "patrol", "verb": "clear"}),
    ],
    ids=lambda c: f"{c.verb}-{'-'.join(map(str, c.args.values()))}"[:40],
)
def test_every_verb_round_trips_in_msgpack_and_json(command: Command) -> None:
    assert decode_command(command.verb, command.encode()) == command
    assert decode_command(command.verb, json.dumps(command.args).encode()) == command


def test_set_keeps_the_value_type() -> None:
    for value in (True, 3, 2.5, "s"):
        decoded = decode_command("set", pack({"name": "n", "value": value})).args["value"]
        assert type(decoded) is type(value)
        assert decoded == value


COMMAND_ERRORS: list[tuple[str, object, str]] = [
    ("goto", {"y": 1.0}, "goto: missing argument 'x'"),
    ("goto", {"x": 1.0}, "goto: missing argument 'y'"),
    ("goto", {"x": "1", "y": 2}, "goto.x: expected a finite number, got '1'"),
    ("goto", {"x": True, "y": 2}, "goto.x: expected a finite number, got boolean true"),
    ("goto", {"x": NAN, "y": 2}, "goto.x: expected a finite number, got nan"),
    ("goto", {"x": 1, "y": 1e7}, "goto.y: expected a number in [-1e+06, 1e+06]"),
    ("goto", {"x": 1, "y": 2, "tolerance": 0}, "goto.tolerance: expected a number in (0, "),
    ("goto", {"x": 1, "y": 2, "tolerance": -1}, "goto.tolerance: expected a number in (0, "),
    ("goto", {"x": 1, "y": 2, "z": 3}, "goto: unknown argument 'z'"),
    ("goto", [1, 2], "goto: expected a map, got a list of 2"),
    ("stop", {"now": True}, "stop: unknown argument 'now'"),
    ("start", {"x": 1}, "start: unknown argument 'x'"),
    ("enable", {}, "enable: missing argument 'layer'"),
    ("enable", {"layer": "xyz"}, "enable.layer: expected one of drive, dtg, oa, got 'xyz'"),
    ("enable", {"layer": 1}, "enable.layer: expected one of drive, dtg, oa, got 1"),
    ("disable", {"layer": "OA"}, "disable.layer: expected one of drive, dtg, oa, got 'OA'"),
    ("disable", {"layers": "oa"}, "disable: unknown argument 'layers'"),
    ("set", {"value": 1}, "set: missing argument 'name'"),
    ("set", {"name": "k"}, "set: missing argument 'value'"),
    ("set", {"name": "", "value": 1}, "set.name: expected a non-empty string"),
    ("set", {"name": "k", "value": [1]}, "set.value: expected a number, boolean or string"),
    ("set", {"name": "k", "value": None}, "set.value: expected a number, boolean or string"),
    ("set", {"name": "k", "value": {"a": 1}}, "set.value: expected a number, boolean or string"),
    ("set", {"name": "k", "value": INF}, "set.value: expected a finite number, got inf"),
    ("set", {"name": "k", "value": "x" * 5000}, "set.value: expected at most 4096 characters"),
    ("gripper", {"action": "grab"}, "gripper.action: expected one of open, close, got 'grab'"),
    ("gripper", {}, "gripper: missing argument 'action'"),
    ("layer", {"verb": "add"}, "layer: missing argument 'name'"),
    ("layer", {"name": "patrol"}, "layer: missing argument 'verb'"),
    ("layer", {"name": "p", "verb": "v", "args": [1]}, "layer.args: expected a map"),
    ("layer", {"name": "p", "verb": "v", "args": {"x": NAN}}, "layer.args.x: expected a finite"),
    ("layer", {"name": "p", "verb": 3}, "layer.verb: expected a string, got 3"),
    ("layer", {"name": "p", "verb": "v", "extra": 1}, "layer: unknown argument 'extra'"),
]


@pytest.mark.parametrize(
    ("verb", "args", "expected"),
    COMMAND_ERRORS,
    ids=[f"{v}-{e.split(': ', 1)[-1][:36]}" for v, _, e in COMMAND_ERRORS],
)
def test_bad_command_arguments_are_named(verb: str, args: object, expected: str) -> None:
    with pytest.raises(ProtocolError) as info:
        decode_command(verb, pack(args))
    assert expected in str(info.value)


@pytest.mark.parametrize(
    ("verb", "payload", "expected"),
    [
        ("fly", b"", "unknown verb 'fly'"),
        ("Goto", b"", "invalid verb 'Goto'"),
        ("", b"", "invalid verb ''"),
        ("goto", b'{"x": 1, "y": ', "goto: not valid JSON"),
        ("goto", b'{"x": NaN, "y": 1}', "goto: not valid JSON (ValueError: NaN is not a finite"),
        ("goto", b'{"x": 1e999, "y": 1}', "goto.x: expected a finite number, got inf"),
        ("goto", b'{"x": -Infinity, "y": 1}', "goto: not valid JSON"),
        ("goto", b'{"x": 1, "y": 2} trailing', "goto: not valid JSON"),
        ("goto", b'{"x": "\xff", "y": 2}', "goto: not valid JSON (UnicodeDecodeError"),
        ("layer", b'{"name": "p", "verb": "v", "args": ' + b"[" * 100_000, "layer: not valid JSON"),
        ("set", b'{"name": "k", "value": ' + b"9" * 5000 + b"}", "set: not valid JSON"),
        ("set", b'{"name": "k", "value": 18446744073709551616}', "set.value: expected an integer"),
        ("stop", b"\xc1", "stop: not valid msgpack"),
        ("stop", b"[]", "stop: not valid msgpack"),
        ("stop", pack(None), "stop: expected a map, got nil"),
        ("stop", "{}", "stop: expected a bytes payload, got str"),
    ],
    ids=lambda x: repr(x)[:30],
)
def test_bad_command_payloads(verb: str, payload: object, expected: str) -> None:
    with pytest.raises(ProtocolError) as info:
        decode_command(verb, payload)  # type: ignore[arg-type]
    assert expected in str(info.value)
    assert "\n" not in str(info.value)


def test_verbs_are_the_design_verbs() -> None:
    assert set(VERBS) == {"goto", "stop", "start", "enable", "disable", "set", "gripper", "layer"}
