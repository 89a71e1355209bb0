"""The agent's Zenoh adapter: subscriptions in, publications out, the runtime in between.

One pass of the loop is a pipeline of named phases: **wait** for a sensor packet (or a wake),
**take** what arrived (the packet, commands, messages, the neighbours' near states), **step**
the runtime, **commit** the iteration's Layer-4 records (one transaction), and only then
**publish** and **answer** the commands, so whatever anyone saw is in memory; then **follow**
the agent's pose with its cell subscriptions.

Where the time goes matters at a hundred agents on a machine: the main thread blocks in the
sensor subscription's own channel (no Python thread is woken per packet), and the near states
of the cells it listens to wait in channels it drains each pass. Everything rare — commands,
messages, the world's liveliness — is handed over by a callback that also *wakes* the loop: a
session-local put of an empty payload on the sensor key, which lands in the same channel the
loop waits on. A watchdog thread wakes it when no packet came for a heartbeat period, so the
agent still publishes its heartbeat, notices silent sensors (and stops), and sees a stop
signal. ``@log`` queries are answered on their own thread (:mod:`zenfleet_agent.memory.server`).
A bad message is counted and reported once per kind, never fatal.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import msgpack
import zenoh

from zenfleet_agent.comms.neighbours import Listening
from zenfleet_agent.memory.server import LogServer
from zenfleet_agent.memory.store import Memory
from zenfleet_agent.runtime import AgentRuntime, Outputs, SlotError
from zenfleet_protocol import keys
from zenfleet_protocol.cells import Cell, Coverage
from zenfleet_protocol.channels import Inbox, Latest
from zenfleet_protocol.messages import (
    AgentState,
    CommandReply,
    NearState,
    ProtocolError,
    SensorPacket,
    WorldInfo,
    decode_data,
)
from zenfleet_protocol.process import RuntimeFailure, StopFlag

log = logging.getLogger("zenfleet.agent")

_MSG_MARK = "/msg/"
#: Samples the sensor channel holds: the newest packet is taken, older ones are late, and an
#: empty payload is a wake.
_SENSOR_CHANNEL = 8
#: Near states one cell's channel holds between two passes (the oldest go first beyond).
_CELL_CHANNEL = 256
#: While a lockstep packet waits for a neighbour's late state, the cells are drained this often.
_NEIGHBOUR_POLL_S = 0.001


@dataclass(frozen=True, slots=True)
class AgentTiming:
    #: Heartbeat period while no sensor packet arrives (the state message is the heartbeat);
    #: also how soon a silent loop sees a stop signal.
    heartbeat_s: float = 0.1
    #: How long one world/info query may take.
    info_timeout_s: float = 1.0
    #: Lockstep: how long a packet waits for a neighbour's late state of the tick before. As
    #: long as a lockstep world waits for a late agent's wheels (its --step-timeout default):
    #: on a loaded machine a neighbour may be off the CPU for half a second, and a step
    #: without its state would not be the in-process run's.
    neighbour_wait_s: float = 5.0


class _BadInput:
    """Counts rejected messages and logs the first of each kind."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def report(self, what: str, error: Exception) -> None:
        self.counts[what] += 1
        if self.counts[what] == 1:
            log.warning("rejected %s: %s (further ones are counted, not logged)", what, error)


class _Waker:
    """Wakes the loop blocked on the sensor channel: on demand (a command, a message, a change
    of the world's liveliness) and, from its own thread, when the loop saw no packet for a
    heartbeat period. At most one wake is in flight."""

    def __init__(self, session: zenoh.Session, key: str, stop: StopFlag, period_s: float) -> None:
        self._session = session
        self._key = key
        self._stop = stop
        self._period_s = period_s
        self._pending = False
        self._done = threading.Event()
        self.last_pass_s = time.monotonic()
        self._thread = threading.Thread(target=self._watch, name="agent-watchdog", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def wake(self) -> None:
        if not self._pending:
            self._pending = True
            self._session.put(self._key, b"", allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def woken(self) -> None:
        """The loop is taking what arrived: a wake asked for after this is sent again."""
        self._pending = False

    def _watch(self) -> None:
        while not self._done.wait(self._period_s):
            if self._stop.is_set():
                self._pending = False
                self.wake()  # the loop sees the stop
            elif time.monotonic() - self.last_pass_s >= self._period_s:
                self.wake()

    def close(self) -> None:
        self._done.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0 * self._period_s + 1.0)


def _matching(status: object) -> bool:
    """A publisher's matching status (zenoh's stub says bool; the binding gives an object)."""
    return bool(getattr(status, "matching", status))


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


class _Cells:
    """The near states: this agent's, put on the key of the cell under it, and the others',
    from the cells of its coverage (:mod:`zenfleet_protocol.cells`), each in its own channel."""

    def __init__(self, session: zenoh.Session, agent_id: str) -> None:
        self._session = session
        self._agent_id = agent_id
        self._coverage: Coverage | None = None
        self._subs: dict[Cell | None, zenoh.Subscriber[zenoh.Handler[zenoh.Sample]]] = {}
        # A key per cell the agent stood in (parsed once). Put on the session, not on a
        # publisher declared when the agent enters a cell: a new publisher's first puts may
        # go out before it learns of the subscribers, and a neighbour would miss that tick.
        self._keys: dict[Cell, zenoh.KeyExpr] = {}

    @property
    def count(self) -> int:
        return len(self._subs)

    def listen(self, listening: Listening) -> None:
        """Start listening as ``listening`` says (its home cells now, or every cell)."""
        self.close()
        if listening.everything:
            self._subscribe(None)
            return
        self._coverage = listening.coverage()
        for cell in sorted(self._coverage.cells):
            self._subscribe(cell)

    def follow(self, x_m: float, y_m: float) -> None:
        """Move the coverage to the agent at ``(x_m, y_m)``: the new cells are declared before
        the cells left behind are undeclared."""
        if self._coverage is None:
            return
        added, dropped = self._coverage.update(x_m, y_m)
        for cell in sorted(added):
            self._subscribe(cell)
        for cell in dropped:
            self._subs.pop(cell).undeclare()

    def _subscribe(self, cell: Cell | None) -> None:
        key = keys.ALL_NEAR_STATES if cell is None else keys.near_cell(cell)
        self._subs[cell] = self._session.declare_subscriber(
            key, zenoh.handlers.RingChannel(_CELL_CHANNEL)
        )

    def drain(self) -> list[zenoh.Sample]:
        """Every near state received since the last drain."""
        out = []
        for sub in self._subs.values():
            handler = sub.handler
            while (sample := handler.try_recv()) is not None:
                out.append(sample)
        return out

    def publish(self, near: NearState, cell: Cell) -> None:
        key = self._keys.get(cell)
        if key is None:
            key = self._keys[cell] = zenoh.KeyExpr(keys.near_state(cell, self._agent_id))
        self._session.put(key, near.encode())

    def close(self) -> None:
        for sub in self._subs.values():
            sub.undeclare()
        self._subs.clear()
        self._coverage = None


class AgentService:
    """One agent served on one session until ``stop`` is set; ``memory`` is its Layer-4 log.

    :meth:`run` raises RuntimeFailure if the world has no slot for this agent or memory fails.
    """

    def __init__(
        self,
        session: zenoh.Session,
        runtime: AgentRuntime,
        stop: StopFlag,
        *,
        memory: Memory,
        timing: AgentTiming = AgentTiming(),
    ) -> None:
        self.session = session
        self.runtime = runtime
        self.stop = stop
        self.memory = memory
        self.timing = timing
        self.bad = _BadInput()
        agent_id = runtime.agent_id
        self.commands: Inbox[zenoh.Query] = Inbox(256)
        self.messages: Inbox[tuple[str, bytes]] = Inbox(256)
        self.world_liveliness: Inbox[zenoh.SampleKind] = Inbox(64)
        self.waker = _Waker(session, keys.agent_sensors(agent_id), stop, timing.heartbeat_s)
        self.cells = _Cells(session, agent_id)
        self.peers = _Peers(session)
        self.world_alive = False
        self.last_heartbeat_s = -1.0
        self._declare()

    # ---- setup and teardown ---------------------------------------------------------------

    def _declare(self) -> None:
        session, agent_id, wake = self.session, self.runtime.agent_id, self.waker.wake

        def on_world(sample: zenoh.Sample) -> None:
            self.world_liveliness.put(sample.kind)
            wake()

        def on_command(query: zenoh.Query) -> None:
            self.commands.put(query)
            wake()

        def on_message(sample: zenoh.Sample) -> None:
            self.messages.put((str(sample.key_expr), sample.payload.to_bytes()))
            wake()

        self.state_pub = session.declare_publisher(keys.agent_state(agent_id))
        # Whether anyone (a monitor, an operator, a tool) subscribes to the full state: while
        # nobody does, it is neither encoded nor put.
        self.state_watched = _matching(self.state_pub.matching_status)

        def on_matching(status: zenoh.MatchingStatus) -> None:
            self.state_watched = status.matching

        self.state_matching = self.state_pub.declare_matching_listener(on_matching)
        self.wheels_pub = session.declare_publisher(
            keys.agent_wheels(agent_id), congestion_control=zenoh.CongestionControl.DROP
        )
        self.events_pub = session.declare_publisher(keys.agent_events(agent_id))
        self.sensor_sub = session.declare_subscriber(
            keys.agent_sensors(agent_id), zenoh.handlers.RingChannel(_SENSOR_CHANNEL)
        )
        self.world_sub = session.liveliness().declare_subscriber(
            keys.ALIVE_WORLD, on_world, history=True
        )
        self.ctl = session.declare_queryable(keys.agent_ctl_queryable(agent_id), on_command)
        self.msg_sub = session.declare_subscriber(keys.agent_msg(agent_id), on_message)
        self.log_server = LogServer(session, agent_id, self.memory.path)
        self.token = session.liveliness().declare_token(keys.alive_agent(agent_id))

    def close(self) -> None:
        """Stop the wheels, whatever the reason, then undeclare everything before the session
        closes (a callback subscriber left declared can hang exit)."""
        out = self.runtime.on_shutdown()
        try:
            self.commit(out)
        except RuntimeFailure as exc:
            log.warning("%s", exc)
        self.publish(out)
        self.token.undeclare()
        self.log_server.close()
        self.peers.close()
        self.cells.close()
        self.sensor_sub.undeclare()
        self.world_sub.undeclare()
        self.msg_sub.undeclare()
        self.ctl.undeclare()
        for query in self.commands.drain():
            query.drop()
        self.state_matching.undeclare()
        for pub in (self.state_pub, self.wheels_pub, self.events_pub):
            pub.undeclare()
        self.waker.close()

    # ---- the loop -------------------------------------------------------------------------

    def run(self) -> None:
        self.waker.start()
        try:
            while not self.stop.is_set():
                self.follow_world()
                payload = self.wait()
                if self.stop.is_set():
                    break
                now = time.monotonic()
                replies = self.take_commands()
                self.take_messages(now)
                self.take_near_states()
                out = self.step(payload, now, answering=bool(replies))
                if out is not None:
                    self.commit(out)  # durable first: nothing published below is lost by a crash
                    self.publish(out)
                    self.last_heartbeat_s = now
                self.answer(replies)
                self.peers.sync(self.runtime.watched_agents())
        finally:
            self.close()

    def follow_world(self) -> None:
        """The world's liveliness: when it goes, stop at once and forget its info; while it
        is up without info (joining, or back after a restart), ask for the info."""
        for kind in self.world_liveliness.drain():
            alive = kind == zenoh.SampleKind.PUT
            if self.world_alive and not alive:
                out = self.runtime.on_world_lost()
                self.cells.close()
                self.commit(out)
                self.publish(out)
            self.world_alive = alive
        if not self.runtime.has_world and self.world_alive:
            self.join_world()

    def wait(self) -> bytes | None:
        """Block until a sensor packet or a wake arrives; the newest packet's payload, or None
        for a wake alone. Older packets still queued are late and dropped."""
        handler = self.sensor_sub.handler
        sample: zenoh.Sample | None = handler.recv()
        self.waker.woken()  # before taking: a wake asked for from here on is sent again
        payload = None
        while sample is not None:
            data = sample.payload.to_bytes()
            if data:
                payload = data
            sample = handler.try_recv()
        self.waker.last_pass_s = time.monotonic()
        return payload

    def step(self, payload: bytes | None, now: float, *, answering: bool) -> Outputs | None:
        """The runtime's answer to a packet, or its heartbeat (None: nothing to send). With
        commands to answer there is always an answer: their records are committed with it,
        before the acks go out."""
        runtime = self.runtime
        out: Outputs | None = None
        if payload is not None and runtime.has_world:
            try:
                packet = SensorPacket.decode(payload)
                if not runtime.repeats(packet):
                    self.await_neighbours(packet)
                out = runtime.on_sensors(packet, time.monotonic())
            except (ProtocolError, SlotError) as exc:
                self.bad.report("sensor packet", exc)
            else:
                x, y, _ = packet.pose
                self.cells.follow(x, y)
                runtime.cells = self.cells.count
        if out is None and (answering or now - self.last_heartbeat_s >= self.timing.heartbeat_s):
            out = runtime.on_idle(now)
        return out

    # ---- joining the world ----------------------------------------------------------------

    def join_world(self) -> None:
        """Ask for the world's info and take this agent's slot.

        The agent listens to the cells around its slot's start before it asks with ``?id=``:
        that query is what a lockstep world waits for before tick 0, so every near state of
        tick 0 from those cells reaches it. A dynamic joiner (no slot yet) asks with ``?id=``
        at once, which gives it one."""
        agent_id = self.runtime.agent_id
        info = self.query_info(keys.WORLD_INFO)
        if info is not None and agent_id in info.agents:
            self.take_slot(info)
        info = self.query_info(f"{keys.WORLD_INFO}?id={agent_id}")
        if info is not None:
            self.take_slot(info)
            log.info("joined world %r", info.name)

    def query_info(self, selector: str) -> WorldInfo | None:
        for reply in self.session.get(selector, timeout=self.timing.info_timeout_s):
            if reply.ok is None:
                continue
            try:
                return WorldInfo.decode(reply.ok.payload.to_bytes())
            except ProtocolError as exc:
                self.bad.report("world info", exc)
        return None

    def take_slot(self, info: WorldInfo) -> None:
        before = self.runtime.listening
        try:
            self.runtime.on_world_info(info)
        except SlotError as exc:
            raise RuntimeFailure(str(exc)) from None
        listening = self.runtime.listening
        if listening is not None and listening != before:
            self.cells.listen(listening)
            self.runtime.cells = self.cells.count

    # ---- taking what arrived --------------------------------------------------------------

    def take_commands(self) -> list[tuple[zenoh.Query, CommandReply]]:
        answered = []
        for query in self.commands.drain():
            verb = str(query.key_expr).rpartition("/")[2]
            payload = query.payload.to_bytes() if query.payload is not None else b""
            answered.append((query, self.runtime.on_command(verb, payload)))
        return answered

    def take_messages(self, now: float) -> None:
        for key, payload in self.messages.drain():
            subject = key.partition(_MSG_MARK)[2]
            try:
                data = decode_data(payload, f"msg/{subject[:80]}")
            except ProtocolError as exc:
                self.bad.report("agent message", exc)
                continue
            self.runtime.on_message(subject, data)
        for peer_id, payload in self.peers.take():
            try:
                state = AgentState.decode(payload)
            except ProtocolError as exc:
                self.bad.report(f"state of {peer_id}", exc)
                continue
            if state.id == peer_id:
                self.runtime.on_peer_state(state, now)

    def take_near_states(self) -> None:
        """Hand the runtime every near state received (in any order: two cells' channels may
        hand one agent's states over out of order, and the runtime's table does not care).
        A state is the agent's its key names (the key's last chunk), or refused."""
        for sample in self.cells.drain():
            try:
                state = NearState.decode(sample.payload.to_bytes())
                if not str(sample.key_expr).endswith(f"/{state.id}"):
                    raise ProtocolError(f"near state of {state.id!r} on {sample.key_expr}")
            except ProtocolError as exc:
                self.bad.report("near state", exc)
                continue
            self.runtime.on_neighbour_state(state)

    def await_neighbours(self, packet: SensorPacket) -> None:
        """Lockstep: the near states of the tick before normally arrive before the packet
        (see :meth:`publish`); if one is late, wait for it a moment rather than run without."""
        runtime = self.runtime
        deadline = time.monotonic() + self.timing.neighbour_wait_s
        while runtime.missing_neighbours(packet) and not self.stop.is_set():
            if time.monotonic() >= deadline:
                missing = ", ".join(sorted(runtime.missing_neighbours(packet))[:5])
                log.info(
                    "tick %d: no state of tick %d from %s; going on without",
                    packet.tick,
                    packet.tick - 1,
                    missing,
                )
                return
            self.stop.wait(_NEIGHBOUR_POLL_S)
            self.take_near_states()

    # ---- output ---------------------------------------------------------------------------

    def commit(self, out: Outputs) -> None:
        try:
            self.memory.write(
                out.records, out.control.to_dict() if out.control else None, out.layers
            )
        except (sqlite3.Error, OSError) as exc:
            raise RuntimeFailure(f"memory {self.memory.path}: cannot write: {exc}") from None

    def publish(self, out: Outputs) -> None:
        # The states and events before the wheels: the world's next packet (and world state)
        # follows from the wheels, so through one router every agent hears this tick's near
        # state before that packet (lockstep neighbours, zenfleet_agent.comms.neighbours), and
        # a launcher hears this tick's events before the next world state (zenfleet.progress).
        if self.state_watched:
            self.state_pub.put(out.state.encode())
        listening = self.runtime.listening
        if out.near is not None and listening is not None:
            self.cells.publish(out.near, listening.grid.cell_of(out.near.pose[0], out.near.pose[1]))
        for event in out.events:
            self.events_pub.put(event.encode())
        if out.wheels is not None:
            self.wheels_pub.put(out.wheels.encode())
        for message in out.messages:
            try:
                key = keys.agent_msg(message.to, message.subject)
            except keys.InvalidIdError as exc:
                self.bad.report("outgoing message", exc)
                continue
            self.session.put(key, msgpack.packb(message.data, use_bin_type=True))

    def answer(self, replies: list[tuple[zenoh.Query, CommandReply]]) -> None:
        agent_id = self.runtime.agent_id
        for query, reply in replies:
            try:
                query.reply(keys.agent_ctl(agent_id, reply.verb), reply.encode())
            except (keys.InvalidIdError, zenoh.ZError):
                # Not a verb-shaped key chunk (e.g. a wildcard): no concrete key to reply on.
                query.reply_err(reply.encode())
            finally:
                query.drop()


def run_agent(
    session: zenoh.Session,
    runtime: AgentRuntime,
    stop: StopFlag,
    *,
    memory: Memory,
    timing: AgentTiming = AgentTiming(),
) -> None:
    """Serve one agent on ``session`` until ``stop`` is set (see :class:`AgentService`)."""
    AgentService(session, runtime, stop, memory=memory, timing=timing).run()
