"""What ``zenfleet echo`` makes of a sample: every protocol key decoded, anything else one line."""

from __future__ import annotations

import json

import msgpack
from hypothesis import given
from hypothesis import strategies as st

from message_fixtures import agent_state
from zenfleet.bus_decode import RAW_BYTES_SHOWN, decode_sample, dumps, message_type
from zenfleet_protocol import keys
from zenfleet_protocol.messages import Command, WheelCommand, WorldState

PROTOCOL_KEYS = (
    keys.WORLD_STATE,
    keys.WORLD_INFO,
    keys.agent_sensors("a1"),
    keys.agent_wheels("a1"),
    keys.agent_state("a1"),
    keys.agent_events("a1"),
    keys.agent_ctl("a1", "goto"),
    keys.agent_log("a1"),
    keys.agent_msg("a1", "hello"),
    "zenfleet/something/else",
)


def test_each_protocol_key_names_its_message() -> None:
    names = [message_type(k)[0] for k in PROTOCOL_KEYS]
    assert names == [
        "world-state",
        "world-info",
        "sensors",
        "wheels",
        "state",
        "event",
        "command goto",
        "log-chunk",
        "data",
        "data",
    ]


def test_a_state_decodes_to_its_fields() -> None:
    state = agent_state("a1", 7, (1.0, 2.0, 0.5))
    decoded = decode_sample(keys.agent_state(state.id), state.encode())
    assert decoded.error is None and decoded.message is not None
    assert decoded.message["id"] == state.id and decoded.message["status"] == state.status
    line = json.loads(decoded.json_line())
    assert line["type"] == "state" and line["message"]["pose"] == list(state.pose)
    assert decoded.text_line().startswith(f"{keys.agent_state(state.id)} state {{")


def test_world_state_wheels_and_a_json_command_decode() -> None:
    world = WorldState(tick=3, t=0.15, agents={"a1": (1.0, 2.0, 0.5)}, movers=(), contacts=())
    assert decode_sample(keys.WORLD_STATE, world.encode()).message == world._to_wire()
    wheels = WheelCommand(tick=3, wheels=(0.1, -0.1))
    assert decode_sample(keys.agent_wheels("a1"), wheels.encode()).message == wheels._to_wire()
    goto = decode_sample(keys.agent_ctl("a1", "goto"), b'{"x": 1, "y": 2}')
    assert goto.message == {"verb": "goto", "args": Command("goto", {"x": 1.0, "y": 2.0}).args}


def test_a_message_of_the_wrong_kind_is_one_line_with_its_reason_and_bytes() -> None:
    payload = WheelCommand(tick=1, wheels=(0.0, 0.0)).encode()
    decoded = decode_sample(keys.agent_state("a1"), payload)
    assert decoded.message is None and decoded.error
    assert decoded.raw_hex == payload.hex()
    line = decoded.text_line()
    assert "\n" not in line and "error:" in line and payload.hex() in line


def test_free_form_data_is_shown_as_the_protocol_reads_it() -> None:
    ok = decode_sample("zenfleet/agent/a1/msg/hello", msgpack.packb({"x": 1.5, "n": [1, 2]}))
    assert ok.message == {"x": 1.5, "n": [1, 2]}
    # The protocol refuses binary in free-form data: the line says so rather than crash.
    refused = decode_sample("zenfleet/agent/a1/msg/blob", msgpack.packb({"blob": b"\x00"}))
    assert refused.message is None and "binary" in (refused.error or "")
    assert json.loads(dumps({"x": float("inf"), "b": b"\x01"})) == {
        "x": "inf",
        "b": {"base64": "AQ=="},
    }


@given(key=st.sampled_from(PROTOCOL_KEYS), payload=st.binary(max_size=4 * RAW_BYTES_SHOWN))
def test_any_bytes_on_any_key_give_one_line_never_an_exception(key: str, payload: bytes) -> None:
    decoded = decode_sample(key, payload)
    for line in (decoded.text_line(), decoded.json_line()):
        assert "\n" not in line
    parsed = json.loads(decoded.json_line())
    assert parsed["key"] == key and parsed["bytes"] == len(payload)
    assert ("message" in parsed) != ("error" in parsed)
    if decoded.error is not None:
        assert len(decoded.raw_hex or "") <= 2 * RAW_BYTES_SHOWN + 1
