"""The agent's Zenoh adapter: subscriptions in, publications out, the runtime in between.

Callbacks only hand samples over (:class:`~zenfleet_protocol.channels.Latest` for the periodic
sensor stream and the watched agents' states, :class:`~zenfleet_protocol.channels.Inbox` for
the world's liveliness, ``@ctl`` queries, ``msg/**`` messages and, for controllers that read
them, every other agent's state); the main loop decodes,
steps the runtime, commits the Layer-4 records of the iteration (one transaction) and only
then publishes and answers the commands, so whatever anyone saw is in memory. ``@log``
queries are answered on their own thread (:mod:`zenfleet_agent.memory.server`). A bad message is
counted and reported once per kind, never fatal.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import msgpack
import zenoh

from zenfleet_agent.controllers.registry import uses_neighbours
from zenfleet_agent.memory.server import LogServer
from zenfleet_agent.memory.store import Memory
from zenfleet_agent.runtime import AgentRuntime, Outputs, SlotError
from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox, Latest
from zenfleet_protocol.messages import (
    AgentState,
    CommandReply,
    ProtocolError,
    SensorPacket,
    WorldInfo,
    decode_data,
)
from zenfleet_protocol.process import RuntimeFailure, StopFlag

log = logging.getLogger("zenfleet.agent")

_MSG_MARK = "/msg/"
#: Other agents' states held between two loop passes (one per agent and tick; beyond, the
#: oldest go first).
_NEIGHBOUR_INBOX = 8192
T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class AgentTiming:
    #: Heartbeat period while no sensor packet arrives (the state message is the heartbeat).
    #: The loop also wakes at once for each sensor packet and each command.
    heartbeat_s: float = 0.1
    #: How long one world/info query may take.
    info_timeout_s: float = 1.0
    #: Lockstep: how long a packet waits for a neighbour's late state of the tick before.
    neighbour_wait_s: float = 0.5


class _BadInput:
    """Counts rejected messages and logs the first of each kind."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def report(self, what: str, error: Exception) -> None:
        self.counts[what] += 1
        if self.counts[what] == 1:
            log.warning("rejected %s: %s (further ones are counted, not logged)", what, error)


def _put_payload(latest: Latest[bytes]) -> Callable[[zenoh.Sample], None]:
    def put(sample: zenoh.Sample) -> None:
        latest.put(sample.payload.to_bytes())

    return put


class _Peers:
    """Subscriptions to the state of the agents the layers watch (follow-the-leader)."""

    def __init__(self, session: zenoh.Session) -> None:
        self._session = session
        self._subs: dict[str, tuple[zenoh.Subscriber[None], Latest[bytes]]] = {}

    def sync(self, wanted: frozenset[str]) -> None:
        for agent_id in set(self._subs) - wanted:
            self._subs.pop(agent_id)[0].undeclare()
        for agent_id in wanted - set(self._subs):
            latest: Latest[bytes] = Latest()
            sub = self._session.declare_subscriber(keys.agent_state(agent_id), _put_payload(latest))
            self._subs[agent_id] = (sub, latest)

    def take(self) -> list[tuple[str, bytes]]:
        out = []
        for agent_id, (_, latest) in self._subs.items():
            payload = latest.take()
            if payload is not None:
                out.append((agent_id, payload))
        return out

    def close(self) -> None:
        self.sync(frozenset())


def run_agent(
    session: zenoh.Session,
    runtime: AgentRuntime,
    stop: StopFlag,
    *,
    memory: Memory,
    timing: AgentTiming = AgentTiming(),
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Serve one agent on ``session`` until ``stop`` is set; ``memory`` is its Layer-4 log.

    Raises RuntimeFailure if the world has no slot for this agent or memory fails.
    """
    agent_id = runtime.agent_id
    sensors: Latest[bytes] = Latest()
    world_liveliness: Inbox[zenoh.SampleKind] = Inbox(64)
    commands: Inbox[zenoh.Query] = Inbox(256)
    messages: Inbox[tuple[str, bytes]] = Inbox(256)
    # Every other agent's state each tick, when the controller reads them (Layer 6).
    neighbour_states: Inbox[tuple[str, bytes]] = Inbox(_NEIGHBOUR_INBOX)
    bad = _BadInput()
    wake = threading.Event()

    def wake_after(put: Callable[[T], None], item: T) -> None:
        put(item)
        wake.set()

    state_pub = session.declare_publisher(keys.agent_state(agent_id))
    wheels_pub = session.declare_publisher(
        keys.agent_wheels(agent_id), congestion_control=zenoh.CongestionControl.DROP
    )
    events_pub = session.declare_publisher(keys.agent_events(agent_id))
    sensor_sub = session.declare_subscriber(
        keys.agent_sensors(agent_id),
        lambda sample: wake_after(sensors.put, sample.payload.to_bytes()),
    )
    world_sub = session.liveliness().declare_subscriber(
        keys.ALIVE_WORLD, lambda sample: world_liveliness.put(sample.kind), history=True
    )
    ctl = session.declare_queryable(
        keys.agent_ctl_queryable(agent_id), lambda query: wake_after(commands.put, query)
    )
    msg_sub = session.declare_subscriber(
        keys.agent_msg(agent_id),
        lambda sample: messages.put((str(sample.key_expr), sample.payload.to_bytes())),
    )
    # Declared before the liveliness token: a lockstep world starts once every slot's token is
    # up, so no state of tick 0 is missed.
    neighbour_sub = (
        session.declare_subscriber(
            keys.ALL_AGENT_STATES,
            lambda sample: neighbour_states.put((str(sample.key_expr), sample.payload.to_bytes())),
        )
        if uses_neighbours(runtime.controller_name)
        else None
    )
    peers = _Peers(session)
    log_server = LogServer(session, agent_id, memory.path)
    token = session.liveliness().declare_token(keys.alive_agent(agent_id))

    def commit(out: Outputs) -> None:
        try:
            memory.write(out.records, out.control.to_dict() if out.control else None, out.layers)
        except (sqlite3.Error, OSError) as exc:
            raise RuntimeFailure(f"memory {memory.path}: cannot write: {exc}") from None

    def publish(out: Outputs) -> None:
        # The state before the wheels: the world's next packet follows from the wheels, so
        # through one router every agent hears this state before that packet (lockstep
        # neighbours, zenfleet_agent.comms.neighbours).
        state_pub.put(out.state.encode())
        if out.wheels is not None:
            wheels_pub.put(out.wheels.encode())
        for event in out.events:
            events_pub.put(event.encode())
        for message in out.messages:
            try:
                key = keys.agent_msg(message.to, message.subject)
            except keys.InvalidIdError as exc:
                bad.report("outgoing message", exc)
                continue
            session.put(key, msgpack.packb(message.data, use_bin_type=True))

    def fetch_info() -> None:
        # `?id=` lets the world admit an id it has no slot for (a dynamic joiner) at query time.
        selector = f"{keys.WORLD_INFO}?id={agent_id}"
        for reply in session.get(selector, timeout=timing.info_timeout_s):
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

    def take_commands() -> list[tuple[zenoh.Query, CommandReply]]:
        answered = []
        for query in commands.drain():
            verb = str(query.key_expr).rpartition("/")[2]
            payload = query.payload.to_bytes() if query.payload is not None else b""
            answered.append((query, runtime.on_command(verb, payload)))
        return answered

    def answer(replies: list[tuple[zenoh.Query, CommandReply]]) -> None:
        for query, reply in replies:
            try:
                query.reply(keys.agent_ctl(agent_id, reply.verb), reply.encode())
            except (keys.InvalidIdError, zenoh.ZError):
                # Not a verb-shaped key chunk (e.g. a wildcard): no concrete key to reply on.
                query.reply_err(reply.encode())
            finally:
                query.drop()

    def take_neighbour_states() -> None:
        for key, payload in neighbour_states.drain():
            try:
                sender = keys.parse_agent_key(key).agent_id
                state = AgentState.decode(payload)
                if state.id != sender:
                    raise ProtocolError(f"state of {state.id!r} published as {sender!r}")
            except (keys.InvalidIdError, ProtocolError) as exc:
                bad.report("neighbour state", exc)
                continue
            runtime.on_neighbour_state(state)

    def await_neighbours(tick: int) -> None:
        # Lockstep: the states of tick - 1 normally arrive before the packet of tick (see
        # publish()); if one is late, wait for it a moment rather than run without it.
        deadline = clock() + timing.neighbour_wait_s
        while runtime.missing_neighbours(tick) and not stop.is_set():
            left = deadline - clock()
            if left <= 0.0:
                missing = ", ".join(sorted(runtime.missing_neighbours(tick))[:5])
                log.info(
                    "tick %d: no state of tick %d from %s; going on without",
                    tick,
                    tick - 1,
                    missing,
                )
                return
            neighbour_states.wait(left)
            take_neighbour_states()

    def take_messages(now: float) -> None:
        for key, payload in messages.drain():
            subject = key.partition(_MSG_MARK)[2]
            try:
                data = decode_data(payload, f"msg/{subject[:80]}")
            except ProtocolError as exc:
                bad.report("agent message", exc)
                continue
            runtime.on_message(subject, data)
        for peer_id, payload in peers.take():
            try:
                state = AgentState.decode(payload)
            except ProtocolError as exc:
                bad.report(f"state of {peer_id}", exc)
                continue
            if state.id == peer_id:
                runtime.on_peer_state(state, now)

    world_alive = False
    try:
        last_heartbeat = -1.0
        while not stop.is_set():
            for kind in world_liveliness.drain():
                alive = kind == zenoh.SampleKind.PUT
                if world_alive and not alive:
                    out_lost = runtime.on_world_lost()
                    commit(out_lost)
                    publish(out_lost)
                world_alive = alive
            if not runtime.has_world and world_alive:
                fetch_info()
            # Wake on a sensor packet or a command, or after a heartbeat period. The flag is
            # cleared before taking, so nothing put after the wake-up is missed.
            wake.wait(timing.heartbeat_s)
            wake.clear()
            payload = sensors.take()
            now = clock()
            replies = take_commands()
            take_messages(now)
            take_neighbour_states()
            out: Outputs | None = None
            if payload is not None and runtime.has_world:
                try:
                    packet = SensorPacket.decode(payload)
                    if neighbour_sub is not None and not runtime.repeats(packet):
                        await_neighbours(packet.tick)
                    out = runtime.on_sensors(packet, clock())
                except (ProtocolError, SlotError) as exc:
                    bad.report("sensor packet", exc)
            if out is None and (replies or now - last_heartbeat >= timing.heartbeat_s):
                out = runtime.on_idle(now)
            if out is not None:
                commit(out)  # durable first: nothing published below can be lost by a crash
                publish(out)
                last_heartbeat = now
            answer(replies)
            peers.sync(runtime.watched_agents())
    finally:
        # Stop the wheels on the way out, whatever the reason, then undeclare everything
        # before the session closes (a callback subscriber left declared can hang exit).
        out = runtime.on_shutdown()
        try:
            commit(out)
        except RuntimeFailure as exc:
            log.warning("%s", exc)
        publish(out)
        token.undeclare()
        log_server.close()
        peers.close()
        for handle in (sensor_sub, world_sub, msg_sub):
            handle.undeclare()
        if neighbour_sub is not None:
            neighbour_sub.undeclare()
        ctl.undeclare()
        for query in commands.drain():
            query.drop()
        for pub in (state_pub, wheels_pub, events_pub):
            pub.undeclare()
