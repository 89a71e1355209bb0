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

from zenfleet_operator.monitor import Recorder
from zenfleet_operator.monitor_model import MapModel, SeriesAssembler, event_line, static_scene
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
    model = MapModel()
    series = SeriesAssembler(model.index, hold_s=options.hold_s)
    stats = MonitorStats()
    rejected = _Rejections(stats)
    feeds = _Feeds(session, rays=options.rays)
    sensors: dict[str, SensorPacket] = {}
    world_alive = False
    info_wanted_since: float | None = clock()
    feeds.query_info()
    last_tick, last_t = 0, 0.0
    goals_logged = -1
    next_status = clock() + (options.status_every_s or 0.0)
    token = session.liveliness().declare_token(keys.alive_monitor(options.name))
    if on_ready is not None:
        on_ready()

    def note(text: str, level: str = "INFO") -> None:
        recorder.log_event(last_tick, last_t, "monitor", text, level)
        log.info("%s", text)

    try:
        while not stop.is_set():
            feeds.world.wait(0.05)
            now = clock()
            # 1. the world's liveliness: (re)query its info when a world appears
            for kind in feeds.world_alive.drain():
                if kind == zenoh.SampleKind.PUT:
                    if not world_alive:
                        world_alive = True
                        if stats.worlds > 0:
                            model.on_world_restart()
                            series.reset()
                        feeds.query_info()
                        info_wanted_since = now
                else:
                    if world_alive:
                        note("the world left", "WARN")
                    world_alive = False
            if (
                info_wanted_since is not None
                and world_alive
                and now - info_wanted_since > INFO_RETRY_S
            ):
                feeds.query_info()
                info_wanted_since = now
            for payload in feeds.info.drain():
                try:
                    info = WorldInfo.decode(payload)
                except ProtocolError as exc:
                    rejected.report("world info", "world", exc)
                    continue
                if info_wanted_since is None:
                    continue  # a duplicate reply
                info_wanted_since = None
                stats.worlds += 1
                model.on_world_info(info)
                scene = static_scene(info)
                for problem in scene.problems:
                    rejected.report("obstacle", "world", problem)
                recorder.log_scene(scene)
                note(
                    f"world {info.name!r}: {len(info.agents)} slots, {info.mode}, dt={info.dt:g} s"
                )
            # 2. agents joining and leaving
            for key, kind in feeds.agents_alive.drain():
                try:
                    agent_id = keys.parse_alive_agent(key)
                except keys.InvalidIdError as exc:
                    rejected.report("liveliness token", key, exc)
                    continue
                joined = kind == zenoh.SampleKind.PUT
                note(f"{agent_id} {'joined' if joined else 'left'}", "INFO" if joined else "WARN")
            # 3. agent states and events
            for _arrived, key, payload in feeds.states.drain():
                stats.received["agent_state"] += 1
                try:
                    state = AgentState.decode(payload)
                    if state.id != _agent_of(key):
                        raise ProtocolError(f"state.id {state.id!r} does not match key {key!r}")
                except (ProtocolError, keys.InvalidIdError) as exc:
                    rejected.report("agent state", key, exc)
                    continue
                model.on_agent_state(state)
                series.push(state, now)
            for _arrived, key, payload in feeds.events.drain():
                stats.received["agent_event"] += 1
                try:
                    agent_id = _agent_of(key)
                    event = AgentEvent.decode(payload)
                except (ProtocolError, keys.InvalidIdError) as exc:
                    rejected.report("agent event", key, exc)
                    continue
                text, level = event_line(agent_id, event)
                recorder.log_event(event.tick, event.t, agent_id, text, level)
                stats.logged["event"] += 1
            for _arrived, key, payload in feeds.sensors.drain():
                try:
                    sensors[_agent_of(key)] = SensorPacket.decode(payload)
                except (ProtocolError, keys.InvalidIdError) as exc:
                    rejected.report("sensor packet", key, exc)
            # 4. the world's states: the map, one row per tick
            decoded: list[tuple[float, WorldState]] = []
            for arrived, _key, payload in feeds.world.drain():
                stats.received["world_state"] += 1
                try:
                    decoded.append((arrived, WorldState.decode(payload)))
                except ProtocolError as exc:
                    rejected.report("world state", "world", exc)
            for arrived, world_state in decoded:
                if world_state.tick < last_tick:
                    series.reset()
                frame = model.frame(world_state)
                recorder.log_series_styles(model.index)
                recorder.log_frame(frame, model.index.ids)
                trail = model.trail_step(world_state)
                if trail is not None:
                    recorder.log_trail(world_state.tick, world_state.t, trail)
                if options.rays and sensors:
                    recorder.log_rays(world_state.tick, world_state.t, model.rays(sensors))
                if model.goals_version != goals_logged:
                    goals_logged = model.goals_version
                    recorder.log_goals(world_state.tick, world_state.t, *model.goals())
                last_tick, last_t = world_state.tick, world_state.t
                stats.logged["world_state"] += 1
                if len(stats.world_ticks) < MAX_LATENCY_RECORDS:
                    stats.world_ticks.append((world_state.tick, arrived, clock()))
            # 5. controller internals, a whole tick at a time
            rows = series.pop_ready(clock())
            if rows is not None:
                recorder.log_series_styles(model.index)
                recorder.log_series(rows)
                stats.logged["series_row"] += len(rows)
                done = clock()
                if len(stats.series_ticks) < MAX_LATENCY_RECORDS:
                    stats.series_ticks.extend((int(t), done) for t in rows.ticks)
            if options.status_every_s is not None and on_status is not None and now >= next_status:
                next_status = now + options.status_every_s
                on_status(stats)
        rows = series.pop_ready(clock(), flush=True)
        if rows is not None:
            recorder.log_series(rows)
            stats.logged["series_row"] += len(rows)
    finally:
        token.undeclare()
        feeds.close()
        if options.stats is not None:
            options.stats.parent.mkdir(parents=True, exist_ok=True)
            options.stats.write_text(
                json.dumps(stats.to_json(late=series.late, dropped=feeds.dropped())) + "\n"
            )
    return stats
