"""Random payloads on an agent's @ctl queryable and msg/** key never crash it (hypothesis).

Every query still gets exactly one well-formed reply, the agent keeps publishing valid
state, and afterwards it still obeys commands.
"""

from __future__ import annotations

import json

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agent_probe import States, ctl, get_replies, start_fleet
from fleet_harness import Fleet
from zenfleet_protocol import keys
from zenfleet_protocol.messages import VERBS

pytestmark = pytest.mark.integration

JUNK = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=20,
)
ARG_NAMES = st.sampled_from(
    ["x", "y", "tolerance", "layer", "name", "value", "action", "verb", "args"]
)
PLAUSIBLE = st.dictionaries(ARG_NAMES, JUNK, max_size=4)
PAYLOADS = st.one_of(
    st.binary(max_size=100),
    JUNK.map(lambda x: bytes(msgpack.packb(x, use_bin_type=True))),
    PLAUSIBLE.map(lambda x: bytes(msgpack.packb(x, use_bin_type=True))),
    PLAUSIBLE.map(lambda x: json.dumps(x, default=repr).encode()),
    st.text(max_size=60).map(lambda s: ("{" + s).encode()),
)
VERB_WORDS = st.sampled_from([*VERBS, "fly", "x", "goto-now", "a" * 32])


def test_random_commands_and_messages_never_crash_the_agent(fleet: Fleet) -> None:
    probe = start_fleet(
        fleet, {"a1": ["--layer", "gripper", "--layer", "patrol", "--layer", "follow"]}
    )
    states = States(probe, "a1")
    states.wait(lambda s: s.status == "driving", "driving")
    agent = next(c for c in fleet.group.children if c.name == "agent-a1")

    @settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
    @given(verb=VERB_WORDS, payload=PAYLOADS, subject=st.sampled_from(["a", "b/c", "x/y/z"]))
    def hit(verb: str, payload: bytes, subject: str) -> None:
        probe.session.put(keys.agent_msg("a1", subject), payload)
        replies = get_replies(probe, keys.agent_ctl("a1", verb), payload)
        assert len(replies) == 1, (verb, payload)
        reply = replies[0].reply
        assert reply.id == "a1" and reply.verb == verb
        assert reply.ok or (reply.error and "\n" not in reply.error)
        if verb not in VERBS:
            assert not reply.ok and "unknown verb" in (reply.error or "")

    hit()
    assert agent.exited() is None, agent.last_line()
    # Whatever the junk switched, the agent still obeys and still drives.
    for verb, args in [
        ("start", {}),
        ("enable", {"layer": "drive"}),
        ("enable", {"layer": "dtg"}),
        ("enable", {"layer": "oa"}),
        ("set", {"name": "speed_scale", "value": 1.0}),
        ("set", {"name": "sensor_timeout", "value": 0.5}),
        ("set", {"name": "goal_tolerance", "value": 0.1}),
        ("gripper", {"action": "open"}),
        ("layer", {"name": "patrol", "verb": "cancel"}),
        ("layer", {"name": "follow", "verb": "cancel"}),
        ("goto", {"x": 5.0, "y": 4.0}),
    ]:
        assert ctl(probe, "a1", verb, args).ok, verb
    states.fresh(lambda s: s.status == "driving" and s.wheels_ref != (0.0, 0.0), "driving again")
    assert agent.exited() is None
