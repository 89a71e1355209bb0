"""The world's Zenoh adapter (realtime mode): the clock of the fleet.

Each tick k it (1) applies what arrived since the last tick — agents joining or leaving by
liveliness, wheel commands, world/info queries — (2) publishes every live agent's sensor packet
and ``zenfleet/world/state`` for tick k, and (3) integrates k → k+1 with the newest wheel
command of each live agent. A command older than ``command_timeout_s`` counts as wheels 0
(the world-side half of "a robot that loses its commands stops"), and a body whose agent is
not alive does not move: it stays where it stopped, as an obstacle.

Callbacks only store samples in inboxes; all decoding and work happens in the loop.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import (
    BodyInfo,
    Enables,
    ProtocolError,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WheelCommand,
    WorldInfo,
    WorldState,
)
from zenfleet_protocol.process import StopFlag
from zenfleet_world.engine import WorldEngine
from zenfleet_world.scenario import Scenario

log = logging.getLogger("zenfleet.world")


@dataclass(frozen=True, slots=True)
class RealtimeOptions:
    rate_hz: float
    command_timeout_s: float = 0.5


def world_info(scenario: Scenario, *, mode: str) -> WorldInfo:
    """The ``zenfleet/world/info`` message of ``scenario``."""
    body, sensors = scenario.body, scenario.sensors
    return WorldInfo(
        name=scenario.name,
        size=scenario.world.size_m,
        dt=scenario.world.dt_s,
        mode=mode,
        obstacles=tuple(obstacle.to_dict() for obstacle in scenario.obstacles),
        movers=(),
        fields=(),
        defaults={
            "body": {
                "radius": body.radius_m,
                "wheel_base": body.wheel_base_m,
                "max_wheel_speed": body.max_wheel_speed_mps,
            },
            "sensors": {
                "angles": list(sensors.angles_rad),
                "range": sensors.range_m,
                "fov": sensors.fov_rad,
            },
        },
        agents={
            agent.id: SlotInfo(
                start=agent.start,
                goal=agent.goal,
                enable=Enables(drive=agent.enable.drive, dtg=agent.enable.dtg, oa=agent.enable.oa),
                body=BodyInfo(
                    radius=agent.body.radius_m,
                    wheel_base=agent.body.wheel_base_m,
                    max_wheel_speed=agent.body.max_wheel_speed_mps,
                ),
                sensors=SensorLayout(
                    angles=agent.sensors.angles_rad,
                    range=agent.sensors.range_m,
                    fov=agent.sensors.fov_rad,
                ),
            )
            for agent in scenario.agents
        },
    )


class _Rejections:
    """Counts rejected input and logs it once per (what, sender)."""

    def __init__(self) -> None:
        self.counts: Counter[tuple[str, str]] = Counter()

    def report(self, what: str, sender: str, reason: object) -> None:
        self.counts[(what, sender)] += 1
        if self.counts[(what, sender)] == 1:
            log.warning("rejected %s from %s: %s (further ones are counted)", what, sender, reason)


@dataclass(slots=True)
class _Command:
    wheels: tuple[float, float]
    received_s: float


def run_realtime(
    session: zenoh.Session,
    engine: WorldEngine,
    stop: StopFlag,
    options: RealtimeOptions,
    *,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Run the world in realtime on ``session`` until ``stop`` is set."""
    info_payload = world_info(engine.scenario, mode="realtime").encode()
    slots = set(engine.agent_ids)
    wheel_inbox: Inbox[tuple[str, bytes]] = Inbox(max(1024, 8 * len(slots)))
    alive_inbox: Inbox[tuple[str, zenoh.SampleKind]] = Inbox(max(1024, 4 * len(slots)))
    rejected = _Rejections()
    live: set[str] = set()
    commands: dict[str, _Command] = {}

    info_queryable = session.declare_queryable(keys.WORLD_INFO)
    wheels_sub = session.declare_subscriber(
        keys.ALL_AGENT_WHEELS,
        lambda s: wheel_inbox.put((str(s.key_expr), s.payload.to_bytes())),
    )
    alive_sub = session.liveliness().declare_subscriber(
        keys.ALL_ALIVE_AGENTS,
        lambda s: alive_inbox.put((str(s.key_expr), s.kind)),
        history=True,
    )
    sensor_pubs = {
        agent_id: session.declare_publisher(
            keys.agent_sensors(agent_id), congestion_control=zenoh.CongestionControl.DROP
        )
        for agent_id in engine.agent_ids
    }
    state_pub = session.declare_publisher(
        keys.WORLD_STATE, congestion_control=zenoh.CongestionControl.DROP
    )
    token = session.liveliness().declare_token(keys.ALIVE_WORLD)

    def apply_membership() -> None:
        for key, kind in alive_inbox.drain():
            try:
                agent_id = keys.parse_alive_agent(key)
            except keys.InvalidIdError as exc:
                rejected.report("liveliness token", key, exc)
                continue
            if agent_id not in slots:
                rejected.report("agent", agent_id, "no slot in this scenario")
                continue
            if kind == zenoh.SampleKind.PUT:
                if agent_id not in live:
                    log.info("agent %s joined", agent_id)
                live.add(agent_id)
            else:
                log.info("agent %s left; its body stays as an obstacle", agent_id)
                live.discard(agent_id)
                commands.pop(agent_id, None)

    def apply_wheels(now_s: float) -> None:
        for key, payload in wheel_inbox.drain():
            try:
                agent_id = keys.parse_agent_key(key).agent_id
            except keys.InvalidIdError as exc:
                rejected.report("wheel command", key, exc)
                continue
            if agent_id not in slots:
                rejected.report("wheel command", agent_id, "no slot in this scenario")
                continue
            try:
                command = WheelCommand.decode(payload)
            except ProtocolError as exc:
                rejected.report("wheel command", agent_id, exc)
                continue
            if command.tick > engine.tick:
                rejected.report("wheel command", agent_id, f"tick {command.tick} is in the future")
                continue
            commands[agent_id] = _Command(command.wheels, now_s)

    def answer_queries() -> None:
        while (query := info_queryable.try_recv()) is not None:
            query.reply(keys.WORLD_INFO, info_payload)

    period_s = 1.0 / options.rate_hz
    next_tick_s = clock()
    last_contacts: list[tuple[str, str]] = []
    try:
        while not stop.is_set():
            now = clock()
            apply_membership()
            apply_wheels(now)
            answer_queries()
            readings = engine.sense()
            for agent_id in sorted(live):
                reading = readings[agent_id]
                packet = SensorPacket(
                    tick=engine.tick,
                    t=engine.t_s,
                    pose=reading.pose,
                    wheels=reading.wheels,
                    ranges=reading.ranges,
                    contact=reading.contact,
                    fields={},
                )
                sensor_pubs[agent_id].put(packet.encode())
            state_pub.put(
                WorldState(
                    tick=engine.tick,
                    t=engine.t_s,
                    agents=engine.poses(),
                    movers=(),
                    contacts=tuple(last_contacts),
                ).encode()
            )
            wheels = {
                agent_id: cmd.wheels
                for agent_id, cmd in commands.items()
                if agent_id in live and now - cmd.received_s <= options.command_timeout_s
            }
            last_contacts = engine.step(wheels, frozen=slots - live)
            next_tick_s += period_s
            delay = next_tick_s - clock()
            if delay < -period_s:
                # Too far behind (a stall): drop the backlog instead of racing to catch up.
                next_tick_s = clock()
            elif delay > 0:
                stop.wait(delay)
    finally:
        token.undeclare()
        wheels_sub.undeclare()
        alive_sub.undeclare()
        info_queryable.undeclare()
        for pub in (*sensor_pubs.values(), state_pub):
            pub.undeclare()
