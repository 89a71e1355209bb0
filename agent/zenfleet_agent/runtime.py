"""The agent's pure runtime: decoded messages in, messages to publish out (no I/O).

The Zenoh adapter (:mod:`zenfleet_agent.service`) feeds it world info, sensor packets and the
passage of time; it answers with the wheel command, the state (which doubles as the agent's
heartbeat) and events. Safety lives here so it is testable without a network: when sensor
packets stop for ``sensor_timeout_s`` the wheels go to 0 and the status becomes ``no-world``,
and the agent recovers by itself when packets return.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zenfleet_agent.controller import Controller, ControlOutput, Observation, Platform
from zenfleet_protocol.messages import (
    AgentEvent,
    AgentState,
    Arbitration,
    Enables,
    SensorPacket,
    SlotInfo,
    WheelCommand,
    WorldInfo,
)

DEFAULT_GOAL_TOLERANCE_M = 0.1


class SlotError(Exception):
    """The world has no slot for this agent, or the slot does not fit the sensor packets."""


@dataclass(frozen=True, slots=True)
class Outputs:
    """What the service publishes after one runtime call."""

    state: AgentState
    wheels: WheelCommand | None = None
    events: tuple[AgentEvent, ...] = ()


@dataclass(slots=True)
class _Slot:
    platform: Platform
    controller: Controller[Any]
    controller_state: Any
    enables: Enables


@dataclass(slots=True)
class AgentRuntime:
    """One agent's runtime state machine.

    ``make_controller`` builds the controller once the world has told the agent its platform
    (body and sensor layout); a new world (different info) rebuilds it.
    """

    agent_id: str
    controller_name: str
    make_controller: Callable[[Platform], Controller[Any]]
    sensor_timeout_s: float = 0.5
    goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M
    goal: tuple[float, float] | None = None
    _slot: _Slot | None = None
    _info: WorldInfo | None = None
    _last_packet_s: float | None = None
    _tick: int = 0
    _t_s: float = 0.0
    _pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _status: str = "no-world"
    _next_seq: int = 0
    _last: ControlOutput | None = None
    _events: list[AgentEvent] = field(default_factory=list)

    @property
    def status(self) -> str:
        return self._status

    @property
    def has_world(self) -> bool:
        return self._info is not None

    def on_world_info(self, info: WorldInfo) -> None:
        """Take this agent's slot from the world's info; raise SlotError if there is none."""
        if info == self._info:
            return
        slot = info.agents.get(self.agent_id)
        if slot is None:
            known = ", ".join(sorted(info.agents)) or "none"
            raise SlotError(
                f"world {info.name!r} has no slot for agent {self.agent_id!r} (slots: {known})"
            )
        platform = _platform(slot, dt_s=info.dt)
        controller = self.make_controller(platform)
        self._slot = _Slot(platform, controller, controller.initial_state(), slot.enable)
        first_world = self._info is None
        self._info = info
        if first_world and self.goal is None:
            self.goal = slot.goal
        self._event("world", {"name": info.name, "dt": info.dt, "mode": info.mode})

    def on_world_lost(self) -> Outputs:
        """The world's liveliness token went away: stop now, and forget its info."""
        self._info = None
        self._slot = None
        return self._stop("no-world")

    def on_shutdown(self) -> Outputs:
        """The agent process is stopping: wheels to 0, status ``stopped``."""
        return self._stop("stopped")

    def on_sensors(self, packet: SensorPacket, now_s: float) -> Outputs:
        """Run one control step for ``packet``; answer with wheels for the same tick."""
        slot = self._slot
        if slot is None:
            raise SlotError("sensor packet before world info")
        ranges = np.asarray(packet.ranges, dtype=np.float64)
        if ranges.shape != slot.platform.sensor_angles_rad.shape:
            raise SlotError(
                f"sensor packet has {ranges.size} ranges, slot has "
                f"{slot.platform.sensor_angles_rad.size} sensors"
            )
        self._last_packet_s = now_s
        self._tick, self._t_s, self._pose = packet.tick, packet.t, packet.pose
        obs = Observation(
            tick=packet.tick,
            t_s=packet.t,
            pose=packet.pose,
            wheels_mps=packet.wheels,
            ranges_m=ranges,
            goal=self.goal,
            goal_tolerance_m=self.goal_tolerance_m,
            enables=slot.enables,
        )
        slot.controller_state, output = slot.controller.step(slot.controller_state, obs)
        self._last = output
        self._set_status(output.status)
        wheels = WheelCommand(tick=packet.tick, wheels=output.wheels_ref_mps)
        return Outputs(state=self._state(), wheels=wheels, events=self._take_events())

    def on_idle(self, now_s: float) -> Outputs:
        """No packet arrived in time: keep the heartbeat, and stop if sensors went silent."""
        silent = self._last_packet_s is None or now_s - self._last_packet_s > self.sensor_timeout_s
        if silent and self._status != "no-world":
            return self._stop("no-world")
        return Outputs(state=self._state(), events=self._take_events())

    def _stop(self, status: str) -> Outputs:
        self._last = None
        self._set_status(status)
        wheels = WheelCommand(tick=self._tick, wheels=(0.0, 0.0))
        return Outputs(state=self._state(), wheels=wheels, events=self._take_events())

    def _set_status(self, status: str) -> None:
        if status != self._status:
            previous, self._status = self._status, status
            self._event("status", {"from": previous, "to": status})
            if status == "arrived" and self.goal is not None:
                self._event("goal_reached", {"goal": list(self.goal)})

    def _event(self, kind: str, data: dict[str, Any]) -> None:
        self._events.append(
            AgentEvent(seq=self._next_seq, tick=self._tick, t=self._t_s, kind=kind, data=data)
        )
        self._next_seq += 1

    def _take_events(self) -> tuple[AgentEvent, ...]:
        events, self._events = tuple(self._events), []
        return events

    def _state(self) -> AgentState:
        output = self._last
        enables = self._slot.enables if self._slot is not None else Enables()
        return AgentState(
            tick=self._tick,
            t=self._t_s,
            id=self.agent_id,
            pose=self._pose,
            status=self._status,
            goal=self.goal,
            enables=enables,
            arb=output.arb if output is not None else Arbitration(),
            wheels_ref=output.wheels_ref_mps if output is not None else (0.0, 0.0),
            controller=self.controller_name,
        )


def _platform(slot: SlotInfo, *, dt_s: float) -> Platform:
    return Platform(
        radius_m=slot.body.radius,
        wheel_base_m=slot.body.wheel_base,
        max_wheel_speed_mps=slot.body.max_wheel_speed,
        sensor_angles_rad=np.asarray(slot.sensors.angles, dtype=np.float64),
        sensor_range_m=slot.sensors.range,
        sensor_fov_rad=slot.sensors.fov,
        dt_s=dt_s,
    )
