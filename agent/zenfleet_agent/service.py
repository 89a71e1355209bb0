"""The agent's Zenoh adapter: subscriptions in, publications out, the runtime in between.

Callbacks only hand samples over (:class:`~zenfleet_protocol.channels.Latest` for the periodic
sensor stream, an :class:`~zenfleet_protocol.channels.Inbox` for the world's liveliness); the
main loop decodes, steps the runtime and publishes. A bad message is counted and reported once
per kind, never fatal.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from zenfleet_agent.runtime import AgentRuntime, Outputs, SlotError
from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox, Latest
from zenfleet_protocol.messages import ProtocolError, SensorPacket, WorldInfo
from zenfleet_protocol.process import RuntimeFailure, StopFlag

log = logging.getLogger("zenfleet.agent")


@dataclass(frozen=True, slots=True)
class AgentTiming:
    #: Heartbeat period while no sensor packet arrives (the state message is the heartbeat).
    heartbeat_s: float = 0.1
    #: How long one world/info query may take.
    info_timeout_s: float = 1.0


class _BadInput:
    """Counts rejected messages and logs the first of each kind."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def report(self, what: str, error: Exception) -> None:
        self.counts[what] += 1
        if self.counts[what] == 1:
            log.warning("rejected %s: %s (further ones are counted, not logged)", what, error)


def run_agent(
    session: zenoh.Session,
    runtime: AgentRuntime,
    stop: StopFlag,
    *,
    timing: AgentTiming = AgentTiming(),
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Serve one agent on ``session`` until ``stop`` is set.

    Raises RuntimeFailure if the world has no slot for this agent.
    """
    agent_id = runtime.agent_id
    sensors: Latest[bytes] = Latest()
    world_liveliness: Inbox[zenoh.SampleKind] = Inbox(64)
    bad = _BadInput()
    state_pub = session.declare_publisher(keys.agent_state(agent_id))
    wheels_pub = session.declare_publisher(
        keys.agent_wheels(agent_id), congestion_control=zenoh.CongestionControl.DROP
    )
    events_pub = session.declare_publisher(keys.agent_events(agent_id))
    sensor_sub = session.declare_subscriber(
        keys.agent_sensors(agent_id), lambda sample: sensors.put(sample.payload.to_bytes())
    )
    world_sub = session.liveliness().declare_subscriber(
        keys.ALIVE_WORLD, lambda sample: world_liveliness.put(sample.kind), history=True
    )
    token = session.liveliness().declare_token(keys.alive_agent(agent_id))

    def publish(out: Outputs) -> None:
        if out.wheels is not None:
            wheels_pub.put(out.wheels.encode())
        state_pub.put(out.state.encode())
        for event in out.events:
            events_pub.put(event.encode())

    def fetch_info() -> None:
        for reply in session.get(keys.WORLD_INFO, timeout=timing.info_timeout_s):
            if reply.ok is None:
                continue
            try:
                info = WorldInfo.decode(reply.ok.payload.to_bytes())
            except ProtocolError as exc:
                bad.report("world info", exc)
                continue
            try:
                runtime.on_world_info(info)
            except SlotError as exc:
                raise RuntimeFailure(str(exc)) from None
            log.info("joined world %r", info.name)
            return

    world_alive = False
    try:
        last_heartbeat = -1.0
        while not stop.is_set():
            for kind in world_liveliness.drain():
                alive = kind == zenoh.SampleKind.PUT
                if world_alive and not alive:
                    publish(runtime.on_world_lost())
                world_alive = alive
            if not runtime.has_world and world_alive:
                fetch_info()
            payload = sensors.wait(timing.heartbeat_s)
            now = clock()
            out: Outputs | None = None
            if payload is not None and runtime.has_world:
                try:
                    out = runtime.on_sensors(SensorPacket.decode(payload), now)
                except (ProtocolError, SlotError) as exc:
                    bad.report("sensor packet", exc)
            if out is None and now - last_heartbeat >= timing.heartbeat_s:
                out = runtime.on_idle(now)
            if out is not None:
                publish(out)
                last_heartbeat = now
    finally:
        # Stop the wheels on the way out, whatever the reason, then undeclare everything
        # before the session closes (a callback subscriber left declared can hang exit).
        publish(runtime.on_shutdown())
        token.undeclare()
        sensor_sub.undeclare()
        world_sub.undeclare()
        for pub in (state_pub, wheels_pub, events_pub):
            pub.undeclare()
