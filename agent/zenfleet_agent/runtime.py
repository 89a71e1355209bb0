"""The agent's pure runtime: decoded messages in, messages to publish out (no I/O).

The Zenoh adapter (:mod:`zenfleet_agent.service`) feeds it world info, sensor packets,
commands, agent-to-agent messages, watched agents' states and the passage of time; it answers
with the wheel command, the state (which doubles as the agent's heartbeat), events, the
Layer-4 records to commit, outgoing messages and, when they changed, the control and
user-layer snapshots to persist. Safety lives here so it is testable without a network:
when sensor packets stop for ``sensor_timeout`` (and at least three of the world's tick
periods) the wheels go to 0 and the status becomes ``no-world``, and the agent recovers by
itself when packets return.

Per sensor packet: user layers step (lowest first) and their motion requests are combined
(:func:`zenfleet_agent.user_layers.contract.combine`); the request's goal overrides the
operator's, a hold,
``stop`` or ``disable drive`` give the controller ``enables.drive = False`` *and* force the
wheels to 0 here (whatever the controller does), and the speed scales multiply both wheels.
A packet equal to the one last stepped on (a paused world, or a lockstep world waiting for a
slow agent, sends its tick again) is answered with the same wheels and not stepped, so a
pause leaves the trajectory as it was — in realtime unless a command or a message came
since; in lockstep what came acts from the next tick, as the world steps with the first
answer. A
packet whose tick is before the last one means the world was reset: the controller starts
afresh (a ``world_reset`` event), so a reset run is the run from the start.

Every record gets the next ``seq`` of this agent (``next_seq`` comes from memory on start);
events are records too, published with the same seq.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from zenfleet_agent.comms.commands import CommandError, Control
from zenfleet_agent.comms.neighbours import Listening, Neighbour, NeighbourTable
from zenfleet_agent.controllers.contract import (
    Controller,
    ControlOutput,
    Observation,
    Platform,
    stopped,
)
from zenfleet_agent.user_layers.contract import (
    NO_REQUEST,
    LayerCommandError,
    LayerInput,
    MotionRequest,
    Outgoing,
    UserLayer,
)
from zenfleet_agent.user_layers.stack import LayerStack, one_line
from zenfleet_protocol.messages import (
    LOCKSTEP_RESEND_S,
    AgentEvent,
    AgentState,
    Arbitration,
    Command,
    CommandReply,
    CommStats,
    LogRecord,
    NearState,
    ProtocolError,
    SensorPacket,
    SlotInfo,
    WheelCommand,
    WorldInfo,
    decode_command,
)

DEFAULT_GOAL_TOLERANCE_M = 0.1
#: Sensors are lost after ``sensor_timeout``, and never before this many of the world's tick
#: periods (``WorldInfo.period_s``).
SILENT_PERIODS = 3.0


class SlotError(Exception):
    """The world has no slot for this agent, or the slot does not fit the sensor packets."""


@dataclass(frozen=True, slots=True)
class Outputs:
    """What the service commits and publishes after one runtime call.

    ``records`` (seq order, events included) go to memory in one transaction together with
    ``control`` and ``layers`` (the new control and user-layer snapshots, None when
    unchanged); only then are ``wheels``, ``state``, ``near`` (for the agents near this one,
    with every answer to a sensor packet), ``events`` and ``messages`` published, so nothing
    seen outside can be lost by a crash.
    """

    state: AgentState
    wheels: WheelCommand | None = None
    near: NearState | None = None
    events: tuple[AgentEvent, ...] = ()
    records: tuple[LogRecord, ...] = ()
    messages: tuple[Outgoing, ...] = ()
    control: Control | None = None
    layers: dict[str, Any] | None = None


@dataclass(frozen=True, slots=True)
class _Answer:
    """The packet last stepped on and what the step made of it: a repeat of the packet is
    answered with these, and they are what the robot was doing at that tick."""

    packet: SensorPacket
    wheels: WheelCommand
    output: ControlOutput
    status: str
    goal: tuple[float, float] | None


@dataclass(slots=True)
class _Slot:
    platform: Platform
    controller: Controller[Any]
    controller_state: Any


@dataclass(slots=True)
class AgentRuntime:
    """One agent's runtime state machine.

    ``make_controller`` builds the controller once the world has told the agent its platform
    (body and sensor layout); a new world (different info) rebuilds it. ``layers`` are the
    user layers, lowest first. ``next_seq`` is the seq of the next record.
    """

    agent_id: str
    controller_name: str
    make_controller: Callable[[Platform], Controller[Any]]
    control: Control = field(default_factory=Control)
    layers: Sequence[UserLayer] = ()
    next_seq: int = 0
    _seeded: bool = False
    _enables_commanded: bool = False
    _control_dirty: bool = False
    _slot: _Slot | None = None
    _info: WorldInfo | None = None
    _last_packet_s: float | None = None
    _packets: int = 0
    _tick: int = 0
    _t_s: float = 0.0
    _pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _status: str = "no-world"
    _goal: tuple[float, float] | None = None  # the goal driven to (a layer may override)
    _last: ControlOutput | None = None
    #: The packet last stepped on and its answer (until the world's info changes).
    _answered: _Answer | None = None
    #: A command, a message or a layer's configuration arrived since that step.
    _heard_since: bool = False
    _records: list[LogRecord] = field(default_factory=list)
    _events: list[AgentEvent] = field(default_factory=list)
    _outgoing: list[Outgoing] = field(default_factory=list)
    _controller_failed: bool = False
    _neighbours: NeighbourTable = field(default_factory=NeighbourTable)
    #: Whom the agent hears (from the world's info), when its controller reads neighbours.
    _listening: Listening | None = None
    #: Near states heard since the last step, those of them that counted, cells listened to.
    _comm: CommStats | None = None
    _heard: int = 0
    _run: int = 0  # the world's run of the packet last stepped on
    cells: int = 0
    _layer_snapshot: dict[str, Any] = field(default_factory=dict)
    _stack: LayerStack = field(init=False)

    #: Whether the controller reads ``Observation.neighbours`` (the service then listens).
    listens: bool = False

    def __post_init__(self) -> None:
        self._stack = LayerStack(
            self.layers,
            log=self._log_record,
            send=self._outgoing.append,
            error=self._layer_error,
            goal_error=self._goal_error,
        )
        self._goal = self.control.goal

    @property
    def status(self) -> str:
        return self._status

    @property
    def goal(self) -> tuple[float, float] | None:
        """The operator's goal (a layer's override is in the state message, not here)."""
        return self.control.goal

    @property
    def has_world(self) -> bool:
        return self._info is not None

    @property
    def listening(self) -> Listening | None:
        """Whom this agent hears (None before world info, or when its controller does not read
        the others' states: nothing to subscribe to)."""
        return self._listening

    def restore(self, control: Control) -> None:
        """Resume from memory after a restart: the remembered goal, enables and settings win
        over the world's slot."""
        self.control = control
        self._goal = control.goal
        self._seeded = True
        self._answered = None
        self._event("resumed", control.to_dict())

    def restore_layers(self, snapshot: dict[str, Any]) -> None:
        """Hand the user layers their state of the previous run (from memory)."""
        self._stack.restore(snapshot)
        self._layer_snapshot = self._stack.snapshot()

    def watched_agents(self) -> frozenset[str]:
        """Agents whose state the layers need (the service subscribes to them)."""
        return self._stack.watched_agents() - {self.agent_id}

    def on_world_info(self, info: WorldInfo) -> None:
        """Take this agent's slot from the world's info; raise SlotError if there is none."""
        if info == self._info:
            return
        self._answered = None
        slot = info.agents.get(self.agent_id)
        if slot is None:
            known = ", ".join(sorted(info.agents)) or "none"
            raise SlotError(
                f"world {info.name!r} has no slot for agent {self.agent_id!r} (slots: {known})"
            )
        platform = _platform(slot, dt_s=info.dt)
        controller = self.make_controller(platform)
        self._slot = _Slot(platform, controller, controller.initial_state())
        first_world = self._info is None and not self._seeded
        self._info = info
        self._listening = Listening.from_info(info, self.agent_id) if self.listens else None
        if first_world:
            # The scenario's goal and enables are the starting point, unless a command given
            # before the world came already set them.
            self._seeded = True
            enables = self.control.enables if self._enables_commanded else slot.enable
            goal = self.control.goal or slot.goal
            self._set_control(dataclasses.replace(self.control, goal=goal, enables=enables))
            self._goal = self.control.goal
        self._event("world", {"name": info.name, "dt": info.dt, "mode": info.mode})

    def on_world_lost(self) -> Outputs:
        """The world's liveliness token went away: stop now, and forget its info."""
        self._info = None
        self._slot = None
        self._listening = None
        return self._stop("no-world")

    def on_shutdown(self) -> Outputs:
        """The agent process is stopping: wheels to 0, status ``stopped``."""
        return self._stop("stopped")

    def on_peer_state(self, state: AgentState, now_s: float) -> None:
        """The newest broadcast state of a watched agent."""
        self._stack.on_peer_state(state, now_s)

    def on_neighbour_state(self, state: NearState) -> None:
        """Another agent's near state (Layer 6), for the controller's
        ``Observation.neighbours``; this agent's own is ignored."""
        if state.id != self.agent_id:
            self._neighbours.hear(state)
            self._heard += 1

    def missing_neighbours(self, packet: SensorPacket) -> frozenset[str]:
        """In a lockstep world: the other agents near this one whose state of the tick before
        ``packet``'s should have arrived but has not (see ``NeighbourTable.missing``); empty in
        realtime."""
        info, listening = self._info, self._listening
        if info is None or listening is None or not self._lockstep or packet.tick < 1:
            return frozenset()  # (before tick 1 nobody has sent a state yet)
        # Until the states of tick 1 have been heard, "who broadcasts" is the world's slots.
        slots = (
            {i: s.start[:2] for i, s in info.agents.items() if i != self.agent_id}
            if packet.tick <= 2
            else None
        )
        near = listening.near(packet.pose[0], packet.pose[1])
        return self._neighbours.missing(packet.tick, run=packet.run, near=near, expected=slots)

    @property
    def _lockstep(self) -> bool:
        return self._info is not None and self._info.mode == "lockstep"

    def _hear_neighbours(self, packet: SensorPacket) -> tuple[Neighbour, ...]:
        """The neighbours at ``packet``'s tick, and the tick's :class:`CommStats`."""
        listening = self._listening
        if listening is None:
            return ()
        x, y, _ = packet.pose
        neighbours = self._neighbours.at(
            packet.tick,
            packet.t,
            run=packet.run,
            lockstep=self._lockstep,
            x_m=x,
            y_m=y,
            radius_m=listening.radius_m,
        )
        self._comm = CommStats(heard=self._heard, near=len(neighbours), cells=self.cells)
        self._heard = 0
        return neighbours

    def on_message(self, subject: str, data: dict[str, Any]) -> None:
        """An agent-to-agent message on ``msg/<subject>``: logged, then handed to every layer."""
        self._record("msg", {"subject": subject, "data": data})
        self._heard_since = True
        self._stack.on_message(subject, data)

    def on_command(self, verb: str, payload: bytes) -> CommandReply:
        """Validate and apply one ``@ctl/<verb>`` command; the reply is the ack.

        Every command received (applied or refused) is a ``command`` event and record.
        """
        verb = verb[:64]
        self._heard_since = True  # realtime answers even the same packet anew
        try:
            command = decode_command(verb, payload)
            data = self._apply(command)
        except (ProtocolError, CommandError, LayerCommandError) as exc:
            seq = self._event("command", {"verb": verb, "ok": False, "error": str(exc)})
            return CommandReply(
                ok=False, id=self.agent_id, verb=verb, error=str(exc), data={"seq": seq}
            )
        seq = self._event("command", {"verb": verb, "ok": True, "args": command.args})
        return CommandReply(ok=True, id=self.agent_id, verb=verb, data={**data, "seq": seq})

    def _apply(self, command: Command) -> dict[str, Any]:
        args = command.args
        if command.verb == "gripper":
            return self._stack.command("gripper", args["action"], {})
        if command.verb == "layer":
            return self._stack.command(args["name"], args["verb"], args.get("args", {}))
        if command.verb == "goto":
            self._check_goal(args["x"], args["y"])
        control, data = self.control.apply(command)
        self._enables_commanded |= command.verb in ("enable", "disable")
        self._set_control(control)
        if command.verb == "goto":
            changed = control.goal != self._goal
            self._goal = control.goal
            if changed and self._status == "arrived":
                # That was the old goal's: until the next step decides, the robot is on its
                # way (a state published now said `arrived` with the new goal, and
                # `goto --wait` took it for an arrival 0.9 m away).
                self._set_status("driving")
        return data

    def _check_goal(self, x_m: float, y_m: float) -> None:
        """CommandError unless the goal lies in the arena (see :meth:`_goal_error`)."""
        error = self._goal_error(x_m, y_m)
        if error is not None:
            raise CommandError(f"goto: goal {error}")

    def _goal_error(self, x_m: float, y_m: float) -> str | None:
        """Why ``(x_m, y_m)`` is no goal — it must lie in the arena as the scenario loader
        requires of its goals (the body's radius clear of the border) — or None; unchecked
        before world info."""
        info, slot = self._info, self._slot
        if info is None or slot is None:
            return None
        w, h = info.size
        r = slot.platform.radius_m
        if r <= x_m <= w - r and r <= y_m <= h - r:
            return None
        return f"({x_m:g}, {y_m:g}) is not inside the {w:g} x {h:g} m arena (radius {r:g} m)"

    def configure_layer(self, name: str, args: dict[str, Any]) -> None:
        """Send ``configure`` with the ``--layer SPEC=JSON`` arguments; CommandError or
        LayerCommandError on refusal."""
        self._heard_since = True
        self._stack.command(name, "configure", args)

    def repeats(self, packet: SensorPacket) -> bool:
        """Whether ``packet`` is answered again as before, not stepped (see
        :meth:`on_sensors`)."""
        return self._repeat_of(packet) is not None

    def _repeat_of(self, packet: SensorPacket) -> _Answer | None:
        """The answer to give ``packet`` again, if it is the packet last stepped on and
        nothing was heard since — or, in lockstep, whatever was heard: that world steps the
        tick with the first answer it got, so what was heard acts from the next tick (a
        second step would put the controller a tick ahead of the world)."""
        answered = self._answered
        if answered is None or answered.packet != packet:
            return None
        if self._heard_since and not self._lockstep:
            return None
        return answered

    def on_sensors(self, packet: SensorPacket, now_s: float) -> Outputs:
        """Run one control step for ``packet``; answer with wheels for the same tick.

        A repeat of the packet last stepped on (:meth:`repeats`) is answered with the same
        wheels, without a step or a log sample: the controller's filters and memory, the
        layers and the Layer-4 log see each tick once, however often a paused world sends it.
        In realtime, after a command or a message, the same packet is stepped again (the
        world takes the newer answer).
        """
        slot = self._slot
        if slot is None:
            raise SlotError("sensor packet before world info")
        answered = self._repeat_of(packet)
        if answered is not None:
            self._last_packet_s = now_s
            if self._status == "no-world":
                # It stopped for silence (a world stalled past the sensor timeout); the world
                # kept the answer it had, so the robot is back to it (its arrival, if it was
                # one, was announced when the tick was stepped).
                self._last = answered.output
                arrived_elsewhere = answered.status == "arrived" and answered.goal != self._goal
                self._set_status("driving" if arrived_elsewhere else answered.status, arrival=False)
            return self._outputs(self._state(), answered.wheels, near=self._near())
        ranges = np.asarray(packet.ranges, dtype=np.float64)
        ranges.setflags(write=False)  # layers and controller share it; neither may change it
        if ranges.shape != slot.platform.sensor_angles_rad.shape:
            raise SlotError(
                f"sensor packet has {ranges.size} ranges, slot has "
                f"{slot.platform.sensor_angles_rad.size} sensors"
            )
        self._last_packet_s = now_s
        before = self._tick
        self._tick, self._t_s, self._pose = packet.tick, packet.t, packet.pose
        self._run = packet.run
        if packet.tick < before:
            self._start_over(slot, before)
        control = self.control
        request = self._step_layers(packet, ranges, slot.platform, now_s)
        self._goal = request.goal if request.goal is not None else control.goal
        drive = control.enables.drive and control.running and not request.hold
        obs = Observation(
            tick=packet.tick,
            t_s=packet.t,
            pose=packet.pose,
            wheels_mps=packet.wheels,
            ranges_m=ranges,
            goal=self._goal,
            goal_tolerance_m=control.goal_tolerance_m,
            enables=dataclasses.replace(control.enables, drive=drive),
            neighbours=self._hear_neighbours(packet),
        )
        try:
            slot.controller_state, output = slot.controller.step(slot.controller_state, obs)
            self._controller_failed = False
        except Exception as exc:  # safety first: a controller bug stops the wheels, not the agent
            if not self._controller_failed:
                self._event("controller_error", {"error": one_line(exc)})
            self._controller_failed = True
            output, drive = stopped("stopped"), False
        status = output.status
        if not drive:
            output = dataclasses.replace(output, wheels_ref_mps=(0.0, 0.0))
            if not control.running or status not in ("arrived", "idle"):
                status = "stopped"
        else:
            scale = control.speed_scale * request.speed_scale
            if scale != 1.0:
                vr, vl = output.wheels_ref_mps
                output = dataclasses.replace(output, wheels_ref_mps=(vr * scale, vl * scale))
        self._last = output
        self._set_status(status)
        state = self._state()
        self._packets += 1
        if self._packets % control.log_every == 1 or control.log_every == 1:
            self._log_sample(packet, state)
        wheels = WheelCommand(tick=packet.tick, wheels=output.wheels_ref_mps)
        self._answered = _Answer(packet, wheels, output, status, self._goal)
        self._heard_since = False
        return self._outputs(state, wheels, near=self._near())

    def _start_over(self, slot: _Slot, from_tick: int) -> None:
        """Ticks went back: the world was reset to its start. The controller starts afresh
        (its filters and memory describe a run that is gone), and the log samples count from
        there, as in a new run; the goal, enables, settings and user layers are the
        operator's and stay (each layer is told, :meth:`UserLayer.on_world_reset`)."""
        self._event("world_reset", {"from_tick": from_tick, "to_tick": self._tick})
        self._stack.on_world_reset()
        slot.controller_state = slot.controller.initial_state()
        self._last = None
        self._packets = 0

    def _step_layers(
        self, packet: SensorPacket, ranges: Any, platform: Platform, now_s: float
    ) -> MotionRequest:
        if not self._stack:
            return NO_REQUEST
        control = self.control
        base = LayerInput(
            tick=packet.tick,
            t_s=packet.t,
            pose=packet.pose,
            wheels_mps=packet.wheels,
            ranges_m=ranges,
            contact=packet.contact,
            fields=MappingProxyType(packet.fields),
            goal=control.goal,
            goal_tolerance_m=control.goal_tolerance_m,
            enables=control.enables,
            running=control.running,
            previous=self._last,
            platform=platform,
        )
        return self._stack.step(base, now_s)

    def _log_sample(self, packet: SensorPacket, state: AgentState) -> None:
        self._record(
            "sensors",
            {
                "pose": list(packet.pose),
                "wheels": list(packet.wheels),
                "ranges": list(packet.ranges),
                "contact": packet.contact,
            },
        )
        if packet.fields:
            self._record("field", {"pose": list(packet.pose), "fields": dict(packet.fields)})
        self._record(
            "state",
            {
                "status": state.status,
                "goal": list(state.goal) if state.goal is not None else None,
                "enables": state.enables.to_dict(),
                "wheels_ref": list(state.wheels_ref),
                "arb": state.arb.to_dict(),
            },
        )

    @property
    def sensor_timeout_s(self) -> float:
        """The silence after which the wheels stop: the ``sensor_timeout`` setting, but never
        under :data:`SILENT_PERIODS` of the world's tick period (a world ticking every 0.8 s
        is not lost after 0.5 s), nor in lockstep of its resend period."""
        period = self._info.period_s if self._info is not None else None
        if self._lockstep:
            period = max(period or 0.0, LOCKSTEP_RESEND_S)
        return max(self.control.sensor_timeout_s, SILENT_PERIODS * (period or 0.0))

    def on_idle(self, now_s: float) -> Outputs:
        """No packet arrived in time: keep the heartbeat, and stop if sensors went silent."""
        silent = self._last_packet_s is None or now_s - self._last_packet_s > self.sensor_timeout_s
        if silent and self._status != "no-world":
            # The packet answered last is kept: a lockstep world that stalled (stopped,
            # swapped out) sends that tick again when it resumes, and stepping it twice would
            # leave the controller a tick ahead of the world, which kept the first answer.
            return self._stop("no-world", keep_answer=True)
        return self._outputs(self._state(), None)

    def _stop(self, status: str, *, keep_answer: bool = False) -> Outputs:
        self._last = None
        if not keep_answer:
            self._answered = None
        self._set_status(status)
        wheels = WheelCommand(tick=self._tick, wheels=(0.0, 0.0))
        return self._outputs(self._state(), wheels)

    def _near(self) -> NearState | None:
        """This agent's near state of the tick answered (None: nobody listens to it here, as
        its own controller does not read neighbours either)."""
        if self._listening is None or self._slot is None:
            return None
        return NearState(
            run=self._run,
            tick=self._tick,
            t=self._t_s,
            id=self.agent_id,
            pose=self._pose,
            radius=self._slot.platform.radius_m,
            oa=self.control.enables.oa,
        )

    def _outputs(
        self, state: AgentState, wheels: WheelCommand | None, *, near: NearState | None = None
    ) -> Outputs:
        records, self._records = tuple(self._records), []
        events, self._events = tuple(self._events), []
        messages = tuple(self._outgoing)
        self._outgoing.clear()  # in place: the layer contexts hold its append
        control = self.control if self._control_dirty else None
        self._control_dirty = False
        layers = None
        if self._stack:
            snapshot = self._stack.snapshot()
            if snapshot != self._layer_snapshot:
                layers = self._layer_snapshot = snapshot
        return Outputs(state, wheels, near, events, records, messages, control, layers)

    def _set_control(self, control: Control) -> None:
        if control != self.control:
            self.control = control
            self._control_dirty = True

    def _set_status(self, status: str, *, arrival: bool = True) -> None:
        """Set the status (a ``status`` event when it changes, and ``goal_reached`` when it
        becomes ``arrived``, unless ``arrival`` is False)."""
        if status != self._status:
            previous, self._status = self._status, status
            self._event("status", {"from": previous, "to": status})
            if status == "arrived" and arrival and self._goal is not None:
                self._event("goal_reached", {"goal": list(self._goal)})

    def _record(self, kind: str, data: dict[str, Any]) -> int:
        seq = self.next_seq
        self.next_seq += 1
        self._records.append(LogRecord(seq=seq, tick=self._tick, t=self._t_s, kind=kind, data=data))
        return seq

    def _log_record(self, kind: str, data: dict[str, Any]) -> None:
        self._record(kind, data)

    def _event(self, kind: str, data: dict[str, Any]) -> int:
        seq = self._record(kind, data)
        self._events.append(AgentEvent(seq=seq, tick=self._tick, t=self._t_s, kind=kind, data=data))
        return seq

    def _layer_error(self, layer: str, error: str) -> None:
        self._event("layer_error", {"layer": layer, "error": error})

    def _state(self) -> AgentState:
        output = self._last
        return AgentState(
            tick=self._tick,
            t=self._t_s,
            id=self.agent_id,
            pose=self._pose,
            status=self._status,
            goal=self._goal,
            enables=self.control.enables,
            arb=output.arb if output is not None else Arbitration(),
            wheels_ref=output.wheels_ref_mps if output is not None else (0.0, 0.0),
            controller=self.controller_name,
            layers=self._stack.status(),
            comm=self._comm,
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
