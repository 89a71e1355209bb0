from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_protocol import keys

VALID_IDS = st.from_regex(r"[A-Za-z0-9_-]{1,64}", fullmatch=True)


def test_the_contract_keys() -> None:
    assert keys.WORLD_INFO == "zenfleet/world/info"
    assert keys.WORLD_STATE == "zenfleet/world/state"
    assert keys.world_ctl("pause") == "zenfleet/world/@ctl/pause"
    assert keys.agent_sensors("a1") == "zenfleet/agent/a1/sensors"
    assert keys.agent_wheels("a1") == "zenfleet/agent/a1/wheels"
    assert keys.agent_state("a1") == "zenfleet/agent/a1/state"
    assert keys.agent_events("a1") == "zenfleet/agent/a1/events"
    assert keys.agent_ctl("a1", "goto") == "zenfleet/agent/a1/@ctl/goto"
    assert keys.agent_ctl("*", "stop") == "zenfleet/agent/*/@ctl/stop"
    assert keys.agent_log("a1") == "zenfleet/agent/a1/@log"
    assert keys.agent_msg("a1") == "zenfleet/agent/a1/msg/**"
    assert keys.ALIVE_WORLD == "zenfleet/alive/world"
    assert keys.alive_agent("a1") == "zenfleet/alive/agent/a1"
    assert keys.alive_operator("ops") == "zenfleet/alive/operator/ops"


@given(VALID_IDS, st.sampled_from(keys.AGENT_TOPICS))
def test_agent_keys_round_trip(agent_id: str, topic: keys.AgentTopic) -> None:
    parsed = keys.parse_agent_key(keys.agent_topic(agent_id, topic))
    assert parsed == keys.AgentKey(agent_id, topic)
    assert keys.parse_alive_agent(keys.alive_agent(agent_id)) == agent_id


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "**", "@ctl", "a b", "é", "x" * 65, "a\n", "$*"])
def test_bad_ids_are_refused_by_every_builder(bad: str) -> None:
    for build in (keys.agent_sensors, keys.agent_state, keys.alive_agent, keys.agent_log):
        with pytest.raises(keys.InvalidIdError, match="invalid agent id"):
            build(bad)


@pytest.mark.parametrize("bad", [None, 3, b"a1", ["a1"]])
def test_non_string_ids_are_refused(bad: object) -> None:
    with pytest.raises(keys.InvalidIdError, match="must be a string"):
        keys.validate_agent_id(bad)


@pytest.mark.parametrize(
    "key",
    [
        "zenfleet/agent/a1",
        "zenfleet/agent/a1/state/x",
        "other/agent/a1/state",
        "zenfleet/world/a1/state",
        "zenfleet/agent/a1/teleport",
        "zenfleet/agent/a b/state",
    ],
)
def test_parse_agent_key_refuses_other_keys(key: str) -> None:
    with pytest.raises(keys.InvalidIdError):
        keys.parse_agent_key(key)


def test_ctl_verbs_parse_and_validate() -> None:
    assert keys.parse_ctl_verb("zenfleet/agent/a1/@ctl/goto") == "goto"
    assert keys.parse_ctl_verb("zenfleet/world/@ctl/pause") == "pause"
    with pytest.raises(keys.InvalidIdError):
        keys.parse_ctl_verb("zenfleet/agent/a1/state")
    with pytest.raises(keys.InvalidIdError):
        keys.agent_ctl("a1", "Go To")


@given(VALID_IDS, st.integers(-(10**9), 10**9), st.integers(-(10**9), 10**9))
def test_near_keys_name_the_cell_and_round_trip(agent_id: str, i: int, j: int) -> None:
    key = keys.near_state((i, j), agent_id)
    assert key == f"zenfleet/near/{i}/{j}/{agent_id}"
    assert keys.parse_near_key(key) == ((i, j), agent_id)
    assert keys.near_cell((i, j)) == f"zenfleet/near/{i}/{j}/*"


@pytest.mark.parametrize(
    "key",
    [
        "zenfleet/near/1/2",
        "zenfleet/near/1/2/a1/x",
        "zenfleet/near/1.5/2/a1",
        "zenfleet/near/ 1/2/a1",
        "zenfleet/near/1_000/2/a1",
        "zenfleet/near/*/2/a1",
        "zenfleet/near/1/2/a b",
        "zenfleet/agent/a1/state",
    ],
)
def test_parse_near_key_refuses_other_keys(key: str) -> None:
    with pytest.raises(keys.InvalidIdError):
        keys.parse_near_key(key)
