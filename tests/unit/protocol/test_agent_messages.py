"""The protocol additions of the agent runtime: AgentState.layers, LogChunk, free-form data."""

from __future__ import annotations

import contextlib
import dataclasses

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_protocol.messages import (
    AgentState,
    Arbitration,
    Enables,
    LogChunk,
    LogRecord,
    ProtocolError,
    check_data,
    decode_data,
)

STATE = AgentState(
    tick=3, t=0.15, id="a1", pose=(1.0, 2.0, 0.5), status="driving", goal=(4.0, 4.0),
    enables=Enables(), arb=Arbitration(), wheels_ref=(0.1, 0.2), controller="paper",
)  # fmt: skip


def test_layers_round_trip_and_are_absent_when_empty() -> None:
    with_layers = dataclasses.replace(STATE, layers={"gripper": {"state": "open"}})
    assert AgentState.decode(with_layers.encode()) == with_layers
    assert "layers" not in msgpack.unpackb(STATE.encode())
    assert AgentState.decode(STATE.encode()).layers == {}
    wire = msgpack.unpackb(with_layers.encode())
    wire["layers"] = {"gripper": float("nan")}
    with pytest.raises(ProtocolError, match=r"state\.layers"):
        AgentState.decode(msgpack.packb(wire))


def test_log_chunk_round_trip_and_errors() -> None:
    records = tuple(LogRecord(seq=s, tick=s, t=0.0, kind="k", data={"s": s}) for s in (4, 5))
    chunk = LogChunk(id="a1", records=records, next=6, more=True, oldest=0)
    assert LogChunk.decode(chunk.encode()) == chunk
    empty = LogChunk(id="a1", records=(), next=0, more=False)
    assert LogChunk.decode(empty.encode()) == empty
    wire = msgpack.unpackb(chunk.encode())
    wire["records"][1]["seq"] = -1
    with pytest.raises(ProtocolError, match=r"records\[1\]"):
        LogChunk.decode(msgpack.packb(wire))
    wire = msgpack.unpackb(chunk.encode())
    del wire["more"]
    with pytest.raises(ProtocolError, match="missing field 'more'"):
        LogChunk.decode(msgpack.packb(wire))


def test_free_form_payloads() -> None:
    assert decode_data(b"", "msg/x") == {}
    assert decode_data(b'{"a": [1, 2]}', "msg/x") == {"a": [1, 2]}
    assert decode_data(msgpack.packb({"a": None}), "msg/x") == {"a": None}
    for bad, reason in [
        (b"{oops", "not valid JSON"),
        (msgpack.packb([1]), "expected a map"),
        (msgpack.packb({1: 2}), "not valid msgpack"),
        (msgpack.packb({"b": b"\x00"}), "msg/x.b"),
    ]:
        with pytest.raises(ProtocolError, match=None) as info:
            decode_data(bad, "msg/x")
        assert reason in str(info.value)
    with pytest.raises(ProtocolError, match=r"where\.x"):
        check_data({"x": float("inf")}, "where")


@settings(max_examples=500, deadline=None)
@given(payload=st.binary(max_size=200))
def test_random_bytes_only_ever_raise_protocol_error(payload: bytes) -> None:
    for decode in (lambda p: decode_data(p, "msg/x"), LogChunk.decode):
        with contextlib.suppress(ProtocolError):
            decode(payload)
