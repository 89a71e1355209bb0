"""Property tests of zenfleet_protocol.messages: round trips, random bytes, mutated messages."""

from __future__ import annotations

import json
import math
from typing import Any

import msgpack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zenfleet_protocol.messages import (
    LAYERS,
    MODES,
    STATUSES,
    VERBS,
    AgentEvent,
    AgentState,
    Arbitration,
    BodyInfo,
    Command,
    CommandReply,
    CommStats,
    Enables,
    LogRecord,
    NearState,
    ProtocolError,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    TickTiming,
    WheelCommand,
    WorldInfo,
    WorldState,
    decode_command,
)

FAST = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# -- valid values -------------------------------------------------------------------------------

counters = st.integers(0, 2**53)
times = floats(0.0, 1e9)
coords = floats(-1e6, 1e6)
speeds = floats(-1e3, 1e3)
unit = floats(0.0, 1.0)
positive = floats(1e-9, 1e6)
poses = st.tuples(coords, coords, coords)
points = st.tuples(coords, coords)
wheels = st.tuples(speeds, speeds)
ids = st.text("abcXYZ019_-", min_size=1, max_size=12)
names = st.text(min_size=1, max_size=24)
labels = st.one_of(ids, st.sampled_from(["wall", "obstacle:3", "mover:0"]))


def _depth(value: object) -> int:
    if isinstance(value, dict):
        return 1 + max(map(_depth, value.values()), default=0)
    if isinstance(value, list):
        return 1 + max(map(_depth, value), default=0)
    return 0


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=12),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=6,
)
free_maps = st.dictionaries(st.text(max_size=8), json_values, max_size=3).filter(
    lambda d: _depth(d) <= 16
)

enables = st.builds(Enables, st.booleans(), st.booleans(), st.booleans())
arbitrations = st.builds(Arbitration, unit, unit, coords, coords, coords, speeds)
bodies = st.builds(BodyInfo, positive, positive, floats(1e-9, 1e3))
layouts = st.builds(
    SensorLayout,
    st.lists(coords, max_size=8).map(tuple),
    floats(1e-9, 1e4),
    floats(0.0, math.tau),
)
slots = st.builds(
    SlotInfo, poses, st.none() | points, enables, bodies, layouts, st.none() | floats(1e-6, 1e4)
)

sensor_packets = st.builds(
    SensorPacket,
    tick=counters,
    t=times,
    pose=poses,
    wheels=wheels,
    ranges=st.lists(floats(0.0, 1e4), max_size=24).map(tuple),
    contact=st.booleans(),
    fields=st.dictionaries(names, st.floats(allow_nan=False, allow_infinity=False), max_size=3),
    run=counters,
)
wheel_commands = st.builds(WheelCommand, counters, wheels)
world_states = st.builds(
    WorldState,
    tick=counters,
    t=times,
    agents=st.dictionaries(ids, poses, max_size=4),
    movers=st.lists(st.tuples(coords, coords, floats(0.0, 1e6)), max_size=3).map(tuple),
    contacts=st.lists(st.tuples(ids, labels), max_size=3).map(tuple),
    timing=st.none()
    | st.builds(
        TickTiming,
        st.none() | floats(0.0, 1e6),
        st.none() | floats(0.0, 1e6),
        counters,
        counters,
        counters,
        counters,
        counters,
    ),
)
agent_states = st.builds(
    AgentState,
    tick=counters,
    t=times,
    id=ids,
    pose=poses,
    status=st.sampled_from(STATUSES),
    goal=st.none() | points,
    enables=enables,
    arb=arbitrations,
    wheels_ref=wheels,
    controller=names,
    comm=st.none() | st.builds(CommStats, counters, counters, counters),
)
near_states = st.builds(
    NearState,
    tick=counters,
    t=times,
    id=ids,
    pose=poses,
    radius=floats(1e-6, 1e6),
    oa=st.booleans(),
    run=counters,
)
agent_events = st.builds(AgentEvent, counters, counters, times, names, free_maps)
log_records = st.builds(LogRecord, counters, counters, times, names, free_maps)
obstacles = st.builds(lambda kind, rest: {**rest, "type": kind}, names, free_maps)
world_infos = st.builds(
    WorldInfo,
    name=names,
    size=st.tuples(positive, positive),
    dt=floats(1e-6, 10.0),
    mode=st.sampled_from(MODES),
    obstacles=st.lists(obstacles, max_size=2).map(tuple),
    movers=st.lists(free_maps, max_size=2).map(tuple),
    fields=st.lists(names, max_size=2).map(tuple),
    defaults=free_maps,
    agents=st.dictionaries(ids, slots, max_size=2),
    period_s=st.none() | floats(1e-6, 1000.0),
    comm_cell=st.none() | floats(1e-6, 1e4),
)
replies = st.builds(
    CommandReply,
    ok=st.booleans(),
    id=ids,
    verb=st.sampled_from(VERBS),
    error=st.text(max_size=40),
    data=free_maps.map(lambda d: {k: v for k, v in d.items() if k not in CommandReply._RESERVED}),
) | st.builds(CommandReply, ok=st.just(True), id=ids, verb=st.sampled_from(VERBS))

MESSAGES: list[tuple[Any, st.SearchStrategy[Any]]] = [
    (SensorPacket, sensor_packets),
    (WheelCommand, wheel_commands),
    (WorldState, world_states),
    (AgentState, agent_states),
    (NearState, near_states),
    (AgentEvent, agent_events),
    (LogRecord, log_records),
    (WorldInfo, world_infos),
    (CommandReply, replies),
]
CLASSES = [cls for cls, _ in MESSAGES]
any_message = st.one_of([strategy for _, strategy in MESSAGES])

commands = st.one_of(
    st.builds(lambda x, y: Command("goto", {"x": x, "y": y}), coords, coords),
    st.builds(
        lambda x, y, tol: Command("goto", {"x": x, "y": y, "tolerance": tol}),
        coords,
        coords,
        positive,
    ),
    st.sampled_from(["stop", "start"]).map(lambda verb: Command(verb, {})),
    st.builds(
        lambda verb, layer: Command(verb, {"layer": layer}),
        st.sampled_from(["enable", "disable"]),
        st.sampled_from(LAYERS),
    ),
    st.builds(
        lambda name, value: Command("set", {"name": name, "value": value}),
        names,
        st.booleans()
        | st.integers(-(2**63), 2**64 - 1)
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.text(max_size=20),
    ),
    st.sampled_from(["open", "close"]).map(lambda a: Command("gripper", {"action": a})),
    st.builds(lambda n, v: Command("layer", {"name": n, "verb": v}), names, names),
    st.builds(
        lambda n, v, a: Command("layer", {"name": n, "verb": v, "args": a}), names, names, free_maps
    ),
)

# -- junk ---------------------------------------------------------------------------------------

junk_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**64 - 1),
    st.sampled_from([2**53 + 1, -1, 2**64 - 1, -(2**63), 0, 1, 1024, 1025]),
    st.floats(),
    st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 1e300, 5e-324]),
    st.text(max_size=12),
    st.binary(max_size=8),
    st.builds(msgpack.ExtType, st.integers(0, 127), st.binary(max_size=4)),
)
junk = st.recursive(
    junk_scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.text(max_size=6) | st.binary(max_size=3), inner, max_size=4)
    ),
    max_leaves=8,
)


def _paths(node: object, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every position inside a decoded msgpack structure (the root included)."""
    found = [prefix]
    if isinstance(node, dict):
        for key, value in node.items():
            found += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            found += _paths(value, (*prefix, i))
    return found


def _mutate(root: Any, path: tuple[Any, ...], value: object, delete: bool) -> Any:
    if not path:
        return value
    node = root
    for step in path[:-1]:
        node = node[step]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return root


def _check_error(error: ProtocolError) -> None:
    text = str(error)
    assert text
    assert "\n" not in text
    assert "malformed message" not in text, "a decoder raised a stray exception"


# -- properties ---------------------------------------------------------------------------------


@FAST
@given(message=any_message)
def test_round_trip_identity(message: Any) -> None:
    decoded = type(message).decode(message.encode())
    assert decoded == message
    assert decoded.encode() == message.encode()


@FAST
@given(command=commands)
def test_command_round_trip_identity(command: Command) -> None:
    assert decode_command(command.verb, command.encode()) == command
    assert decode_command(command.verb, json.dumps(command.args).encode()) == command


@FAST
@given(payload=st.binary(max_size=200), cls=st.sampled_from(CLASSES))
def test_random_bytes_raise_only_protocol_error(payload: bytes, cls: Any) -> None:
    try:
        cls.decode(payload)
    except ProtocolError as error:
        _check_error(error)


@FAST
@given(value=junk, cls=st.sampled_from(CLASSES))
def test_random_msgpack_values_raise_only_protocol_error(value: object, cls: Any) -> None:
    try:
        cls.decode(msgpack.packb(value, use_bin_type=True))
    except ProtocolError as error:
        _check_error(error)


@FAST
@given(
    verb=st.sampled_from([*VERBS, "fly", "Bad", ""]),
    payload=st.binary(max_size=120) | junk.map(lambda v: msgpack.packb(v, use_bin_type=True)),
    as_json=st.booleans(),
)
def test_random_command_payloads_raise_only_protocol_error(
    verb: str, payload: bytes, as_json: bool
) -> None:
    if as_json:
        payload = b"{" + payload
    try:
        command = decode_command(verb, payload)
    except ProtocolError as error:
        _check_error(error)
    else:
        assert decode_command(verb, command.encode()) == command


@settings(FAST, max_examples=400)
@given(data=st.data())
def test_mutated_messages_raise_protocol_error_or_decode_validly(data: st.DataObject) -> None:
    message = data.draw(any_message, label="message")
    cls = type(message)
    root = msgpack.unpackb(message.encode())
    path = data.draw(st.sampled_from(_paths(root)), label="path")
    delete = bool(path) and data.draw(st.booleans(), label="delete")
    value = None if delete else data.draw(junk, label="value")
    payload = msgpack.packb(_mutate(root, path, value, delete), use_bin_type=True)
    try:
        decoded = cls.decode(payload)
    except ProtocolError as error:
        _check_error(error)
    else:
        assert type(decoded) is cls
        assert cls.decode(decoded.encode()) == decoded


@given(near_states, st.data())
def test_a_near_state_read_in_one_pass_equals_the_full_reader(
    message: NearState, data: st.DataObject
) -> None:
    payload = message.encode()
    assert NearState._well_formed(payload) == NearState._read(payload) == message
    # A mutated one: the fast path gives the full reader's value, or leaves it to the reader.
    wire = msgpack.unpackb(payload)
    key = data.draw(st.sampled_from(sorted(wire)))
    wire[key] = data.draw(
        st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text())
    )
    mutated = msgpack.packb(wire)
    fast = NearState._well_formed(mutated)
    if fast is not None:
        assert fast == NearState._read(mutated)
