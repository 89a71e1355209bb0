"""The world's Zenoh adapter: the clock of the fleet, in realtime or lockstep.

Each tick k it (1) applies what arrived since the last tick — agents joining or leaving by
liveliness, wheel commands, ``world/info`` queries and ``world/@ctl/<verb>`` commands — (2)
publishes every live agent's sensor packet and ``zenfleet/world/state`` for tick k, and (3)
integrates k → k+1 with each live agent's command.

- **realtime**: ticks at a fixed rate; (2) comes at the start of the period and (3) at its
  end, so a command that answers packet k in time drives tick k; a command that arrived more
  than ``command_timeout_s`` (and 1.5 periods) ago counts as wheels 0 (the world-side half of
  "a robot that loses its commands stops"). With ``wait_for_agents_s`` the clock holds at tick
  0 (its packets sent every period, as in a pause) until every scenario slot's agent is live
  and has its info, or that long, so times measure driving, not booting.
- **lockstep**: starts at tick 0 once every scenario slot has joined — its liveliness token
  is up and it asked ``world/info?id=<ID>`` (so it holds the info before its first packet) —
  or fails after ``join_timeout_s`` naming who is missing; then for each tick waits until
  every such agent has answered with wheels *for that tick* (up to ``step_timeout_s``; a late
  agent drives 0 for that tick), and steps at once. While it waits (or is paused) it sends
  the tick's packets again every ``LOCKSTEP_RESEND_S``, so the agents that answered do not take
  their world for lost and answer again with the same wheels. Same scenario, seed and agents
  -> the in-process run, bit for bit, with or without a pause.

Membership: a scenario slot is taken by the agent with its id; an id without a slot gets a new
body at a free spot when its liveliness token appears or when it asks ``world/info?id=<ID>``
(so its slot is in the info it receives). A body whose agent is not alive does not move: it
stays where it stopped, as an obstacle, until an agent with that id rejoins and takes it over.

Callbacks only store samples in inboxes; all decoding and work happens in the loop. Bad wheel
samples go through :class:`~zenfleet_world.admission.WheelGate`: rejected, counted, logged
once per sender; the body keeps its last valid command (then the watchdog).

Overload is never silent (:mod:`zenfleet_world.timing`): the world measures its real-time
factor, its late ticks and, per agent, the ticks stepped without a fresh command; it warns
(rate-limited) when it falls behind, and carries the figures in every world state
(``timing``) and in its status.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import (
    LOCKSTEP_RESEND_S,
    CommandReply,
    WorldState,
)
from zenfleet_protocol.process import RuntimeFailure, StopFlag
from zenfleet_world.admission import Accepted, Rejected, WheelGate
from zenfleet_world.engine import NoFreeSpotError, WorldEngine
from zenfleet_world.info import sensor_packet, world_info
from zenfleet_world.timing import WorldTiming

__all__ = ["CTL_VERBS", "WorldOptions", "run_world", "world_info"]

log = logging.getLogger("zenfleet.world")

#: Verbs answered on ``zenfleet/world/@ctl/<verb>``.
CTL_VERBS = ("pause", "resume", "reset", "status")
#: ``id`` of the world's command replies.
WORLD_ID = "world"
#: Joiners placed by their query alone (no token yet) at most at once: a flood of queries
#: for fresh ids is answered without placing more.
MAX_PLACED_BY_QUERY = 64


@dataclass(frozen=True, slots=True)
class WorldOptions:
    """How the world runs.

    ``rate_hz``: realtime tick rate (lockstep: an upper bound, ``None`` = as fast as the agents
    answer); ``command_timeout_s``: realtime watchdog; ``step_timeout_s``: lockstep wait for the
    wheels of one tick; ``join_timeout_s``: lockstep wait for every slot before tick 0;
    ``join_grace_s``: how long a joiner placed by its ``world/info?id=`` query has to show its
    liveliness token before its body is withdrawn; ``max_ticks``: stop (exit 0) after
    integrating this many ticks and publishing the state of tick ``max_ticks``; ``None`` = run
    until stopped; ``wait_for_agents_s``: realtime, hold the clock at tick 0 until every
    scenario slot's agent is live and asked for its info, at most this long (None: start at
    once).
    """

    mode: str = "realtime"
    rate_hz: float | None = 20.0
    command_timeout_s: float = 0.5
    step_timeout_s: float = 5.0
    join_timeout_s: float = 60.0
    join_grace_s: float = 10.0
    max_ticks: int | None = None
    wait_for_agents_s: float | None = None

    @property
    def period_s(self) -> float | None:
        """The shortest wall time between two ticks: the realtime period (20 Hz without a
        rate), lockstep's 1/rate, or None (lockstep as fast as the agents answer)."""
        if self.rate_hz:
            return 1.0 / self.rate_hz
        return 1.0 / 20.0 if self.mode == "realtime" else None

    @property
    def watchdog_s(self) -> float:
        """The realtime watchdog: ``command_timeout_s``, but never under 1.5 periods. A
        command is aged from its arrival, and one answering packet k arrives up to a period
        before the step it drives; one answering k − 1 is then more than 1.5 periods old."""
        return max(self.command_timeout_s, 1.5 * (self.period_s or 0.0))


@dataclass(slots=True)
class _Command:
    wheels: tuple[float, float]
    tick: int
    received_s: float


class _World:
    """One world service on one session; see the module docstring."""

    def __init__(
        self,
        session: zenoh.Session,
        engine: WorldEngine,
        stop: StopFlag,
        options: WorldOptions,
        clock: Callable[[], float],
    ) -> None:
        self.session = session
        self.engine = engine
        self.stop = stop
        self.options = options
        self.clock = clock
        self.lockstep = options.mode == "lockstep"
        n = max(1, len(engine.agent_ids))
        # (key, payload, when it arrived): the watchdog ages a command from its arrival.
        self.wheel_inbox: Inbox[tuple[str, bytes, float]] = Inbox(max(4096, 16 * n))
        self.alive_inbox: Inbox[tuple[str, zenoh.SampleKind]] = Inbox(max(1024, 4 * n))
        self.gate = WheelGate()
        self.other_rejections: Counter[str] = Counter()
        self.live: set[str] = set()
        # Agents that asked world/info?id=<ID>: they hold the info, so a sensor packet sent
        # now is not dropped for want of it. Lockstep starts with, and waits for, these only.
        self.ready: set[str] = set()
        # Joiners placed by a world/info?id= query whose token is not seen yet, and when:
        # one still not live after join_grace_s is withdrawn (any client's query would else
        # leave a body behind for good: 300 queries filled an arena, 2026-12-23).
        self.placed_by_query: dict[str, float] = {}
        # Agents whose token is up but that found no free spot (placed once one frees).
        self.unplaced: set[str] = set()
        self.commands: dict[str, _Command] = {}
        self.paused = False
        # The run the ticks belong to (SensorPacket.run): from the wall clock, so a restarted
        # world's runs come after its predecessor's; one more at each reset.
        self.run = time.time_ns() // 1_000_000
        self.timing = WorldTiming(options.period_s)
        #: When the tick being published was due (realtime), for the late-tick count.
        self.due_s: float | None = None
        self.last_contacts: list[tuple[str, str]] = []
        self.info_payload = b""
        self._refresh_info()
        self.info_queryable = session.declare_queryable(keys.WORLD_INFO)
        self.ctl_queryable = session.declare_queryable(f"{keys.ROOT}/world/@ctl/*")
        self.wheels_sub = session.declare_subscriber(
            keys.ALL_AGENT_WHEELS,
            lambda s: self.wheel_inbox.put((str(s.key_expr), s.payload.to_bytes(), clock())),
        )
        self.alive_sub = session.liveliness().declare_subscriber(
            keys.ALL_ALIVE_AGENTS,
            lambda s: self.alive_inbox.put((str(s.key_expr), s.kind)),
            history=True,
        )
        self.sensor_pubs: dict[str, Any] = {}
        self.state_pub = session.declare_publisher(
            keys.WORLD_STATE, congestion_control=zenoh.CongestionControl.DROP
        )
        self.token = session.liveliness().declare_token(keys.ALIVE_WORLD)

    def close(self) -> None:
        self.token.undeclare()
        self.wheels_sub.undeclare()
        self.alive_sub.undeclare()
        self.info_queryable.undeclare()
        self.ctl_queryable.undeclare()
        for pub in (*self.sensor_pubs.values(), self.state_pub):
            pub.undeclare()

    # ---- membership -------------------------------------------------------------------------

    def _refresh_info(self) -> None:
        self.info_payload = world_info(
            self.engine.scenario,
            mode=self.options.mode,
            slots=self.engine.slots,
            period_s=self.options.period_s,
        ).encode()

    def _reject_other(self, what: str, sender: str, reason: object) -> None:
        self.other_rejections[sender] += 1
        if self.other_rejections[sender] == 1:
            log.warning("rejected %s from %s: %s (further ones are counted)", what, sender, reason)

    def _admit(self, agent_id: str) -> bool:
        """Make sure ``agent_id`` has a body (a dynamic joiner gets one); False if impossible."""
        if self.engine.slot(agent_id) is not None:
            return True
        try:
            spec = self.engine.admit(agent_id)
        except NoFreeSpotError as exc:
            self._reject_other("agent", agent_id, exc)
            return False
        log.info("agent %s has no slot: placed at (%.2f, %.2f)", agent_id, *spec.start[:2])
        self._refresh_info()
        return True

    def _join(self, agent_id: str) -> bool:
        """``agent_id``'s token is up: give it its body and count it live (False: no room)."""
        if not self._admit(agent_id):
            return False
        log.info("agent %s joined", agent_id)
        self.live.add(agent_id)
        return True

    def apply_membership(self) -> None:
        for key, kind in self.alive_inbox.drain():
            try:
                agent_id = keys.parse_alive_agent(key)
            except keys.InvalidIdError as exc:
                self._reject_other("liveliness token", key[:120], exc)
                continue
            if kind == zenoh.SampleKind.PUT:
                self.placed_by_query.pop(agent_id, None)  # its token came: a join
                self.unplaced.discard(agent_id)
                if agent_id not in self.live and not self._join(agent_id):
                    self.unplaced.add(agent_id)  # no free spot now: tried again as one frees
            elif agent_id in self.unplaced:
                self.unplaced.discard(agent_id)  # it left before a spot freed: no body
            elif agent_id in self.live:
                log.info("agent %s left; its body stays as an obstacle", agent_id)
                self.live.discard(agent_id)
                self.ready.discard(agent_id)
                self.commands.pop(agent_id, None)
                self.gate.forget(agent_id)

    # ---- input ------------------------------------------------------------------------------

    def apply_wheels(self) -> None:
        for key, payload, arrived_s in self.wheel_inbox.drain():
            verdict = self.gate.check(
                key, payload, tick=self.engine.tick, bodies=self.engine, exact_tick=self.lockstep
            )
            if isinstance(verdict, Accepted):
                if verdict.agent_id in self.live:
                    answers_now = verdict.command.tick == self.engine.tick
                    previous = self.commands.get(verdict.agent_id)
                    if answers_now and (previous is None or previous.tick != self.engine.tick):
                        self.timing.answered(arrived_s=arrived_s)
                    self.commands[verdict.agent_id] = _Command(
                        verdict.command.wheels, verdict.command.tick, arrived_s
                    )
            elif isinstance(verdict, Rejected) and verdict.first:
                log.warning(
                    "rejected wheel command from %s: %s (further ones are counted)",
                    verdict.sender,
                    verdict.reason,
                )

    def answer_info(self) -> None:
        while (query := self.info_queryable.try_recv()) is not None:
            wanted = query.parameters.get("id")
            if wanted:
                try:
                    agent_id = keys.validate_agent_id(wanted)
                    joiner = agent_id not in self.engine and agent_id not in self.live
                    if joiner and len(self.placed_by_query) >= MAX_PLACED_BY_QUERY:
                        # A flood of queries for fresh ids: answered, but not placed (logged
                        # once for the flood, counted per query).
                        self._reject_other(
                            "world/info query",
                            "fresh ids beyond the pending joins",
                            f"{MAX_PLACED_BY_QUERY} joins pending: {agent_id} not placed",
                        )
                    elif self._admit(agent_id):
                        self.ready.add(agent_id)
                        if joiner:
                            self.placed_by_query[agent_id] = self.clock()
                except keys.InvalidIdError as exc:
                    self._reject_other("world/info query", wanted[:80], exc)
            query.reply(keys.WORLD_INFO, self.info_payload)

    def answer_ctl(self) -> None:
        while (query := self.ctl_queryable.try_recv()) is not None:
            key = str(query.key_expr)
            try:
                verb = keys.parse_ctl_verb(key)
            except keys.InvalidIdError as exc:
                reply = CommandReply(ok=False, id=WORLD_ID, verb="?", error=str(exc))
            else:
                reply = self.command(verb)
            query.reply(key, reply.encode())

    def command(self, verb: str) -> CommandReply:
        """Apply one ``@ctl`` verb; the reply carries the world's status."""
        if verb == "pause":
            self.paused = True
        elif verb == "resume":
            self.paused = False
        elif verb == "reset":
            self.engine.reset()
            self.run += 1
            self.commands.clear()
            self.gate.reset()
            self.timing.restart()
            self.last_contacts = []
            log.info("reset to tick 0")
        elif verb != "status":
            return CommandReply(
                ok=False,
                id=WORLD_ID,
                verb=verb,
                error=f"unknown verb {verb!r} (known: {', '.join(CTL_VERBS)})",
            )
        return CommandReply(ok=True, id=WORLD_ID, verb=verb, data=self.status())

    def status(self) -> dict[str, Any]:
        return {
            "name": self.engine.scenario.name,
            "mode": self.options.mode,
            "tick": self.engine.tick,
            "t": self.engine.t_s,
            "paused": self.paused,
            "live": sorted(self.live),
            "ready": sorted(self.ready),
            "bodies": list(self.engine.agent_ids),
            "rejected": self.gate.total + sum(self.other_rejections.values()),
            **self.timing.report().to_dict(),
        }

    def withdraw_unjoined(self) -> None:
        """Withdraw the bodies placed by a query whose agent's token never came (and place the
        live agents that found no free spot, if that made room)."""
        # A token's PUT ends the entry (apply_membership), so every entry here is not live.
        grace = self.options.join_grace_s
        now = self.clock()
        expired = [a for a, placed_s in self.placed_by_query.items() if now - placed_s > grace]
        if not expired:
            return
        for agent_id in expired:
            del self.placed_by_query[agent_id]
            self.ready.discard(agent_id)
            self.gate.forget(agent_id)
            self.engine.withdraw(agent_id)
            log.info(
                "agent %s asked for world info but never joined within %g s: its body is withdrawn",
                agent_id,
                grace,
            )
        # Room again for the live agents that found none; the info once for all of it (the
        # joins refresh it themselves).
        self.unplaced -= {a for a in sorted(self.unplaced) if self._join(a)}
        self._refresh_info()

    def poll(self) -> None:
        self.apply_membership()
        self.withdraw_unjoined()
        self.apply_wheels()
        self.answer_info()
        self.answer_ctl()

    # ---- output -----------------------------------------------------------------------------

    def publish(self) -> None:
        engine = self.engine
        readings = engine.sense()
        self.timing.sent(now_s=self.clock(), due_s=self.due_s)
        for agent_id in sorted(self.live):
            reading = readings[agent_id]
            pub = self.sensor_pubs.get(agent_id)
            if pub is None:
                pub = self.session.declare_publisher(
                    keys.agent_sensors(agent_id), congestion_control=zenoh.CongestionControl.DROP
                )
                self.sensor_pubs[agent_id] = pub
            packet = sensor_packet(reading, tick=engine.tick, t_s=engine.t_s, run=self.run)
            pub.put(packet.encode())
        self.state_pub.put(
            WorldState(
                tick=engine.tick,
                t=engine.t_s,
                agents=engine.poses(),
                movers=engine.movers(),
                contacts=tuple(self.last_contacts),
                timing=self.timing.summary(),
            ).encode()
        )

    def step(self, wheels: dict[str, tuple[float, float]]) -> None:
        """Integrate the tick with ``wheels`` (the live agents' commands in force), and count
        who drove it on a fresh command."""
        tick = self.engine.tick
        fresh = {a for a in wheels if self.commands[a].tick == tick}
        stale = set(wheels) - fresh
        missing = (self.live & self.ready) - set(wheels)  # joined, so expected to answer
        frozen = set(self.engine.agent_ids) - self.live
        self.last_contacts = self.engine.step(wheels, frozen=frozen)
        now = self.clock()
        self.timing.stepped(
            now_s=now, sim_t_s=self.engine.t_s, fresh=len(fresh), stale=stale, missing=missing
        )
        warning = self.timing.warning(now_s=now, realtime=not self.lockstep)
        if warning is not None:
            log.warning("%s", warning)

    def done(self) -> bool:
        limit = self.options.max_ticks
        return self.stop.is_set() or (limit is not None and self.engine.tick >= limit)

    # ---- realtime ---------------------------------------------------------------------------

    def run_realtime(self) -> None:
        """Each tick: publish tick k, wait out the period while the agents answer it, then
        integrate k → k + 1 with each live agent's newest command. A command that answers
        packet k within the period drives tick k, as in lockstep; integrating first and
        waiting after put a period of latency into every loop (at dt = 0.8 s the robot
        circled its goal)."""
        period_s = self.options.period_s or 1.0 / 20.0
        # A command is aged from its arrival (stamped in the subscriber's callback): one that
        # came before a stall, polled after it, is as old as the stall.
        watchdog_s = self.options.watchdog_s
        next_tick_s = self.clock()
        wait_s = self.options.wait_for_agents_s
        hold_until = None if wait_s is None else next_tick_s + wait_s
        while not self.done():
            self.poll()
            tick = self.engine.tick
            if hold_until is not None and not self.holding(hold_until):
                hold_until = None
            self.due_s = None if self.paused or hold_until is not None else next_tick_s
            self.publish()
            next_tick_s += period_s
            delay = next_tick_s - self.clock()
            if delay < -period_s:
                # Too far behind (a stall): drop the backlog instead of racing to catch up, and
                # give the agents a whole period to answer the packet just sent (it may have
                # left only now: a step at once would use their answers to an older one).
                next_tick_s = self.clock() + period_s
                delay = period_s
            if delay > 0:
                self.stop.wait(delay)
            if self.stop.is_set():
                return
            self.poll()
            if self.paused or hold_until is not None or self.engine.tick != tick:
                continue  # paused, holding, or reset: publish afresh
            now = self.clock()
            self.step(
                {
                    agent_id: cmd.wheels
                    for agent_id, cmd in self.commands.items()
                    if agent_id in self.live and now - cmd.received_s <= watchdog_s
                }
            )

    def holding(self, until_s: float) -> bool:
        """Whether a realtime clock still holds at tick 0: until every scenario slot's agent
        is live and asked for its info, or ``until_s``."""
        missing = sorted({a.id for a in self.engine.scenario.agents} - (self.live & self.ready))
        if not missing:
            log.info("all %d slots live: the clock starts", len(self.engine.scenario.agents))
            return False
        if self.clock() >= until_s:
            log.warning(
                "the clock starts without %d agents not live after %g s: %s",
                len(missing),
                self.options.wait_for_agents_s,
                ", ".join(missing[:8]) + (" …" if len(missing) > 8 else ""),
            )
            return False
        return True

    # ---- lockstep ---------------------------------------------------------------------------

    def wait_for_slots(self) -> None:
        slots = {agent.id for agent in self.engine.scenario.agents}
        deadline = self.clock() + self.options.join_timeout_s
        while not self.stop.is_set():
            self.poll()
            missing = sorted(slots - (self.live & self.ready))
            if not missing:
                log.info("lockstep: all %d slots joined, starting at tick 0", len(slots))
                return
            if self.clock() >= deadline:
                # Name why: no liveliness token, or a token but no world/info?id= query (the
                # handshake: the agent has its slot and its subscriptions before tick 0).
                why = [
                    f"{agent_id} (alive, but never asked {keys.WORLD_INFO}?id={agent_id})"
                    if agent_id in self.live
                    else agent_id
                    for agent_id in missing
                ]
                raise RuntimeFailure(
                    f"lockstep: {len(missing)} of {len(slots)} agents did not join within "
                    f"{self.options.join_timeout_s:g} s: {', '.join(why)}"
                )
            self.alive_inbox.wait(0.05)

    def run_lockstep(self) -> None:
        self.wait_for_slots()
        min_period = 1.0 / self.options.rate_hz if self.options.rate_hz else 0.0
        late: Counter[str] = Counter()
        while not self.done():
            started = self.clock()
            self.poll()
            self.publish()
            tick = self.engine.tick
            deadline = started + self.options.step_timeout_s
            resend_s = self.clock() + LOCKSTEP_RESEND_S
            while not self.stop.is_set():
                self.poll()
                if self.engine.tick != tick:  # a reset arrived: publish tick 0 afresh
                    break
                if self.clock() >= resend_s:
                    # The same packets (sensed once per tick); a sensor packet is published
                    # with DROP, so this also recovers one that was lost.
                    self.publish()
                    resend_s = self.clock() + LOCKSTEP_RESEND_S
                waiting = [
                    agent_id
                    for agent_id in self.live & self.ready
                    if (cmd := self.commands.get(agent_id)) is None or cmd.tick != tick
                ]
                if not waiting and not self.paused:
                    break
                if self.clock() >= deadline and not self.paused:
                    for agent_id in waiting:
                        late[agent_id] += 1
                        if late[agent_id] == 1:
                            log.warning(
                                "lockstep: no wheels from %s for tick %d within %g s: wheels 0 "
                                "(further ones are counted)",
                                agent_id,
                                tick,
                                self.options.step_timeout_s,
                            )
                    break
                self.wheel_inbox.wait(0.005)
            if self.engine.tick != tick or self.stop.is_set():
                continue
            self.step(
                {
                    agent_id: cmd.wheels
                    for agent_id, cmd in self.commands.items()
                    if agent_id in self.live and cmd.tick == tick
                }
            )
            delay = started + min_period - self.clock()
            if delay > 0:
                self.stop.wait(delay)


def run_world(
    session: zenoh.Session,
    engine: WorldEngine,
    stop: StopFlag,
    options: WorldOptions,
    *,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Run the world on ``session`` until ``stop`` is set (or ``options.max_ticks``).

    Raises RuntimeFailure when a lockstep run's slots do not all join in time.
    """
    world = _World(session, engine, stop, options, clock)
    try:
        if world.lockstep:
            world.run_lockstep()
        else:
            world.run_realtime()
        if not stop.is_set():
            world.publish()  # the state of the last tick, max_ticks, as integrated
    finally:
        world.close()
