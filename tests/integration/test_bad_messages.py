"""Garbage on the bus never crashes, stalls or misleads the world or an agent.

Hypothesis generates the payloads (random bytes, msgpack of random structures, valid messages
with one field replaced by junk); they are published on the keys the world and the agent
read (its sensors, wheels, and another agent's state, which the agent hears as a Layer-6
neighbour), while the fleet runs. Afterwards both processes must still be alive, still ticking,
and the agent's state must still be valid and sensible.
"""

from __future__ import annotations

import math

import msgpack
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleet_harness import Fleet, wait_until
from message_fixtures import agent_state
from zenfleet_protocol import keys
from zenfleet_protocol.messages import AgentState, SensorPacket, WheelCommand, WorldState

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

VALID_SENSORS = SensorPacket(
    tick=1, t=0.05, pose=(1.0, 1.5, 0.0), wheels=(0.0, 0.0), ranges=(2.0,) * 16, contact=False
).encode()
VALID_WHEELS = WheelCommand(tick=0, wheels=(0.5, 0.5)).encode()
# Another agent's state, far away (the agent listens to every agent's state: Layer 6).
VALID_STATE = agent_state("ghost", 1, (50.0, 50.0, 0.0)).encode()


def _mutated(valid: bytes) -> st.SearchStrategy[bytes]:
    fields = sorted(msgpack.unpackb(valid))

    def mutate(key: str, value: object, drop: bool) -> bytes:
        message = msgpack.unpackb(valid)
        if drop:
            message.pop(key)
        else:
            message[key] = value
        return bytes(msgpack.packb(message, use_bin_type=True))

    return st.builds(mutate, st.sampled_from(fields), JUNK, st.booleans())


PAYLOADS = st.one_of(
    st.binary(max_size=200),
    JUNK.map(lambda x: bytes(msgpack.packb(x, use_bin_type=True))),
    _mutated(VALID_SENSORS),
    _mutated(VALID_WHEELS),
    _mutated(VALID_STATE),
)


def test_the_world_and_an_agent_survive_garbage_on_their_keys(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    states = probe.watch(keys.agent_state("a1"))
    world_states = probe.watch(keys.WORLD_STATE)
    world = fleet.start_world("lanes")
    wait_until(
        world_alive,
        lambda s: any(x.kind == zenoh.SampleKind.PUT for x in s),
        timeout_s=30,
        what="the world",
    )
    agent = fleet.start_agent("a1")
    wait_until(
        states,
        lambda s: any(AgentState.decode(x.payload.to_bytes()).status == "driving" for x in s),
        timeout_s=30,
        what="a1 driving",
    )
    targets = [
        keys.agent_sensors("a1"),
        keys.agent_wheels("a1"),
        keys.agent_wheels("ghost"),
        keys.agent_state("ghost"),
    ]

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
    @given(payload=PAYLOADS, target=st.sampled_from(targets))
    def publish(payload: bytes, target: str) -> None:
        probe.session.put(target, payload)

    publish()
    states.drain()
    world_states.drain()

    last_tick = -1

    def world_ticks(samples: list[zenoh.Sample]) -> bool:
        nonlocal last_tick
        for sample in samples:
            tick = WorldState.decode(sample.payload.to_bytes()).tick
            assert tick > last_tick
            last_tick = tick
        return last_tick >= 0 and len(samples) > 0

    wait_until(world_states, world_ticks, timeout_s=10, what="the world to keep ticking")
    seen: list[AgentState] = []

    def agent_fine(samples: list[zenoh.Sample]) -> bool:
        seen.extend(AgentState.decode(s.payload.to_bytes()) for s in samples)
        return len(seen) >= 20

    wait_until(states, agent_fine, timeout_s=10, what="a1 to keep publishing its state")
    assert world.exited() is None and agent.exited() is None
    # The garbage never moved a1 off its lane: poses stay finite and on y = 1.5.
    for state in seen:
        assert all(math.isfinite(v) for v in state.pose)
        assert state.pose[1] == pytest.approx(1.5, abs=0.05)
        assert state.status in ("driving", "arrived")
