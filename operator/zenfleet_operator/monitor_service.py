"""The Zenoh adapter of ``zenfleet monitor``: subscriptions in, :class:`Recorder` calls out.

It subscribes to ``world/state``, every agent's ``state`` and ``events`` (and ``sensors`` when
rays are wanted), watches the world's liveliness token and queries ``world/info`` whenever a
world (re)appears. Callbacks only stamp and queue what arrived; the loop decodes, folds it into
:mod:`zenfleet_operator.monitor_model` and logs it. A bad message is counted and logged once
per kind, never fatal. Nothing here waits on the fleet: a monitor that falls behind drops the
oldest queued samples, the fleet never notices.
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from zenfleet_operator.fleetview import FleetView, SilenceWatch
from zenfleet_operator.monitor import Recorder
from zenfleet_operator.monitor_model import MapModel, SeriesAssembler, event_line, static_scene
from zenfleet_operator.monitor_timing import RealTimeWatch, timing_row
from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import (
    AgentEvent,
    AgentState,
    ProtocolError,
    SensorPacket,
    WorldInfo,
    WorldState,
)
from zenfleet_protocol.process import StopFlag

log = logging.getLogger("zenfleet.monitor")

INFO_RETRY_S = 2.0
MAX_LATENCY_RECORDS = 200_000

Stamped = tuple[float, str, bytes]  # (monotonic arrival time, key, payload)


@dataclass(frozen=True, slots=True)
class MonitorOptions:
    """``rays``: also draw sensor rays (subscribes to every agent's sensors);
    ``stats``: write counters and per-tick latencies as JSON there on exit;
    ``status_every_s``: call ``on_status`` that often with the counters so far;
    ``name``: of the liveliness token ``zenfleet/alive/monitor/<name>`` held while following."""

    rays: bool = False
    stats: Path | None = None
    hold_s: float = 0.25
    status_every_s: float | None = None
    name: str = "monitor"


@dataclass
class MonitorStats:
    """What the monitor received, logged and rejected; ``world_ticks`` holds
    ``(tick, arrived_s, logged_s)`` per world state (monotonic clock, system-wide on Linux)."""

    received: Counter[str] = field(default_factory=Counter)
    logged: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)
    world_ticks: list[tuple[int, float, float]] = field(default_factory=list)
    series_ticks: list[tuple[int, float]] = field(default_factory=list)
    worlds: int = 0

    def to_json(self, *, late: int, dropped: dict[str, int]) -> dict[str, Any]:
        return {
            "received": dict(self.received),
            "logged": dict(self.logged),
            "rejected": dict(self.rejected),
            "late_agent_states": late,
            "dropped_in_queue": dropped,
            "worlds": self.worlds,
            "world_ticks": self.world_ticks,
            "series_ticks": self.series_ticks,
        }


class _Feeds:
    """The monitor's subscriptions; each callback only stamps the sample and queues it."""

    def __init__(self, session: zenoh.Session, *, rays: bool) -> None:
        self.world: Inbox[Stamped] = Inbox(2_000)
        self.states: Inbox[Stamped] = Inbox(50_000)
        self.events: Inbox[Stamped] = Inbox(10_000)
        self.sensors: Inbox[Stamped] = Inbox(20_000)
        self.world_alive: Inbox[zenoh.SampleKind] = Inbox(256)
        self.agents_alive: Inbox[tuple[str, zenoh.SampleKind]] = Inbox(10_000)
        self.info: Inbox[bytes] = Inbox(64)
        self._session = session

        def into(inbox: Inbox[Stamped]) -> Callable[[zenoh.Sample], None]:
            return lambda s: inbox.put((time.monotonic(), str(s.key_expr), s.payload.to_bytes()))

        self._handles: list[Any] = [
            session.declare_subscriber(keys.WORLD_STATE, into(self.world)),
            session.declare_subscriber(keys.ALL_AGENT_STATES, into(self.states)),
            session.declare_subscriber(keys.ALL_AGENT_EVENTS, into(self.events)),
            session.liveliness().declare_subscriber(
                keys.ALIVE_WORLD, lambda s: self.world_alive.put(s.kind), history=True
            ),
            session.liveliness().declare_subscriber(
                keys.ALL_ALIVE_AGENTS,
                lambda s: self.agents_alive.put((str(s.key_expr), s.kind)),
                history=True,
            ),
        ]
        if rays:
            self._handles.append(
                session.declare_subscriber(f"{keys.ROOT}/agent/*/sensors", into(self.sensors))
            )

    def query_info(self) -> None:
        """Ask for ``world/info``; the reply lands in :attr:`info` (never blocks the loop)."""

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                self.info.put(reply.ok.payload.to_bytes())

        self._session.get(keys.WORLD_INFO, on_reply, timeout=INFO_RETRY_S)

    def dropped(self) -> dict[str, int]:
        return {
            "world": self.world.dropped,
            "states": self.states.dropped,
            "events": self.events.dropped,
            "sensors": self.sensors.dropped,
        }

    def close(self) -> None:
        for handle in self._handles:
            handle.undeclare()


class _Rejections:
    def __init__(self, stats: MonitorStats) -> None:
        self.stats = stats
        self._seen: set[tuple[str, str]] = set()

    def report(self, what: str, sender: str, reason: object) -> None:
        self.stats.rejected[what] += 1
        if (what, sender) not in self._seen:
            self._seen.add((what, sender))
            log.warning("rejected %s from %s: %s (further ones are counted)", what, sender, reason)


def _agent_of(key: str) -> str:
    return keys.parse_agent_key(key).agent_id


class _Follower:
    """The monitor's state between loop turns; one method per kind of input."""

    def __init__(
        self,
        feeds: _Feeds,
        recorder: Recorder,
        options: MonitorOptions,
        clock: Callable[[], float],
    ) -> None:
        self.feeds = feeds
        self.recorder = recorder
        self.options = options
        self.clock = clock
        self.model = MapModel()
        self.series = SeriesAssembler(self.model.index, hold_s=options.hold_s)
        self.stats = MonitorStats()
        self.rejected = _Rejections(self.stats)
        self.sensors: dict[str, SensorPacket] = {}
        self.world_alive = False
        self.info_wanted_since: float | None = clock()
        self.last_tick, self.last_t = 0, 0.0
        self.logged_tick: int | None = None
        self.goals_logged = -1
        self.fleet = FleetView()
        self.silence = SilenceWatch(self.fleet)
        self.realtime = False  # the world's mode: its real-time factor only matters in realtime
        self.real_time_watch = RealTimeWatch()

    def note(self, text: str, level: str = "INFO") -> None:
        """A line in ``events/monitor`` (and the process log: a WARN one at warning level, so
        it shows at the default ``--log-level``)."""
        self.recorder.log_event(self.last_tick, self.last_t, "monitor", text, level)
        log.log(logging.WARNING if level == "WARN" else logging.INFO, "%s", text)

    def turn(self, now: float) -> None:
        """Everything that arrived since the last turn, in dependency order."""
        self.world_liveliness(now)
        self.world_info()
        self.membership(now)
        self.agent_states(now)
        self.silences(now)
        self.agent_events()
        self.sensor_packets()
        self.world_states()
        self.cut_series()

    def world_liveliness(self, now: float) -> None:
        """(Re)query ``world/info`` whenever a world appears, and retry while unanswered."""
        for kind in self.feeds.world_alive.drain():
            if kind == zenoh.SampleKind.PUT:
                if not self.world_alive:
                    self.world_alive = True
                    if self.stats.worlds > 0:
                        self.model.on_world_restart()
                        self.series.reset()
                    self.feeds.query_info()
                    self.info_wanted_since = now
            else:
                if self.world_alive:
                    self.note("the world left", "WARN")
                self.world_alive = False
        wanted = self.info_wanted_since
        if wanted is not None and self.world_alive and now - wanted > INFO_RETRY_S:
            self.feeds.query_info()
            self.info_wanted_since = now

    def world_info(self) -> None:
        for payload in self.feeds.info.drain():
            try:
                info = WorldInfo.decode(payload)
            except ProtocolError as exc:
                self.rejected.report("world info", "world", exc)
                continue
            if self.info_wanted_since is None:
                continue  # a second reply to one question
            self.info_wanted_since = None
            self.stats.worlds += 1
            self.model.on_world_info(info)
            self.realtime = info.mode == "realtime"
            self.real_time_watch.reset()
            scene = static_scene(info)
            for problem in scene.problems:
                self.rejected.report("obstacle", "world", problem)
            self.recorder.log_scene(scene)
            self.note(
                f"world {info.name!r}: {len(info.agents)} slots, {info.mode}, dt={info.dt:g} s"
            )

    def membership(self, now: float) -> None:
        for key, kind in self.feeds.agents_alive.drain():
            try:
                agent_id = keys.parse_alive_agent(key)
            except keys.InvalidIdError as exc:
                self.rejected.report("liveliness token", key, exc)
                continue
            joined = kind == zenoh.SampleKind.PUT
            self.fleet.on_alive(agent_id, joined, now)
            self.note(f"{agent_id} {'joined' if joined else 'left'}", "INFO" if joined else "WARN")

    def silences(self, now: float) -> None:
        """A note when a live agent stops being heard (a frozen or wedged process keeps its
        liveliness token) and when it is heard again."""
        for agent_id, silent_s in self.silence.changes(now):
            if silent_s is None:
                self.note(f"{agent_id} heard again")
            else:
                self.note(f"{agent_id} silent: alive, but no state for {silent_s:.1f} s", "WARN")

    def agent_states(self, now: float) -> None:
        for _arrived, key, payload in self.feeds.states.drain():
            self.stats.received["agent_state"] += 1
            try:
                state = AgentState.decode(payload)
                if state.id != _agent_of(key):
                    raise ProtocolError(f"state.id {state.id!r} does not match key {key!r}")
            except (ProtocolError, keys.InvalidIdError) as exc:
                self.rejected.report("agent state", key, exc)
                continue
            self.model.on_agent_state(state)
            self.series.push(state, now)
            self.fleet.on_state(state, now)

    def agent_events(self) -> None:
        for _arrived, key, payload in self.feeds.events.drain():
            self.stats.received["agent_event"] += 1
            try:
                agent_id = _agent_of(key)
                event = AgentEvent.decode(payload)
            except (ProtocolError, keys.InvalidIdError) as exc:
                self.rejected.report("agent event", key, exc)
                continue
            text, level = event_line(agent_id, event)
            self.recorder.log_event(event.tick, event.t, agent_id, text, level)
            self.stats.logged["event"] += 1

    def sensor_packets(self) -> None:
        for _arrived, key, payload in self.feeds.sensors.drain():
            try:
                self.sensors[_agent_of(key)] = SensorPacket.decode(payload)
            except (ProtocolError, keys.InvalidIdError) as exc:
                self.rejected.report("sensor packet", key, exc)

    def world_states(self) -> None:
        """The map: one row per world tick, in the order they arrived."""
        for arrived, _key, payload in self.feeds.world.drain():
            self.stats.received["world_state"] += 1
            try:
                state = WorldState.decode(payload)
            except ProtocolError as exc:
                self.rejected.report("world state", "world", exc)
                continue
            self.log_world_state(state, arrived)

    def log_world_state(self, state: WorldState, arrived: float) -> None:
        if state.tick == self.logged_tick:
            return  # a paused world, or a clock waiting for its agents, sends its tick again
        model, recorder = self.model, self.recorder
        if state.tick < self.last_tick:
            self.series.reset()  # ticks started over: a new world
        frame = model.frame(state)
        recorder.log_series_styles(model.index)
        recorder.log_frame(frame, model.index.ids)
        trail = model.trail_step(state)
        if trail is not None:
            recorder.log_trail(state.tick, state.t, trail)
        if self.options.rays and self.sensors:
            recorder.log_rays(state.tick, state.t, model.rays(self.sensors))
        if model.goals_version != self.goals_logged:
            self.goals_logged = model.goals_version
            ids, goals = model.goals()
            recorder.log_goals(state.tick, state.t, ids, goals, model.goal_colors(ids))
        self.log_timing(state)
        self.last_tick, self.last_t = state.tick, state.t
        self.logged_tick = state.tick
        self.stats.logged["world_state"] += 1
        if len(self.stats.world_ticks) < MAX_LATENCY_RECORDS:
            self.stats.world_ticks.append((state.tick, arrived, self.clock()))

    def log_timing(self, state: WorldState) -> None:
        """The world's real-time factor on its plot, and a line when it falls behind."""
        row = timing_row(state.timing)
        if row is None:
            return
        self.recorder.log_timing(state.tick, state.t, row)
        crossing = self.real_time_watch.update(row) if self.realtime else None
        if crossing is not None:
            text, level = crossing
            self.recorder.log_event(state.tick, state.t, "world", text, level)
            log.log(logging.WARNING if level == "WARN" else logging.INFO, "%s", text)

    def cut_series(self, *, flush: bool = False) -> None:
        """Controller internals, a whole tick at a time."""
        rows = self.series.pop_ready(self.clock(), flush=flush)
        if rows is None:
            return
        self.recorder.log_series_styles(self.model.index)
        self.recorder.log_series(rows)
        self.stats.logged["series_row"] += len(rows)
        done = self.clock()
        if len(self.stats.series_ticks) < MAX_LATENCY_RECORDS:
            self.stats.series_ticks.extend((int(t), done) for t in rows.ticks)


def run_monitor(
    session: zenoh.Session,
    recorder: Recorder,
    stop: StopFlag,
    options: MonitorOptions,
    *,
    on_ready: Callable[[], None] | None = None,
    on_status: Callable[[MonitorStats], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> MonitorStats:
    """Follow the fleet on ``session`` and log it to ``recorder`` until ``stop`` is set."""
    feeds = _Feeds(session, rays=options.rays)
    follower = _Follower(feeds, recorder, options, clock)
    feeds.query_info()
    next_status = clock() + (options.status_every_s or 0.0)
    token = session.liveliness().declare_token(keys.alive_monitor(options.name))
    if on_ready is not None:
        on_ready()
    try:
        while not stop.is_set():
            feeds.world.wait(0.05)  # wake on the world's tick (or every 50 ms)
            now = clock()
            follower.turn(now)
            if options.status_every_s is not None and on_status is not None and now >= next_status:
                next_status = now + options.status_every_s
                on_status(follower.stats)
        follower.turn(clock())  # what already arrived still goes into the recording
        follower.cut_series(flush=True)
    finally:
        token.undeclare()
        feeds.close()
        if options.stats is not None:
            options.stats.parent.mkdir(parents=True, exist_ok=True)
            late, dropped = follower.series.late, feeds.dropped()
            options.stats.write_text(
                json.dumps(follower.stats.to_json(late=late, dropped=dropped)) + "\n"
            )
    return follower.stats
