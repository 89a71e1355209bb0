"""Messages of docs/design.md §4 (contract): frozen dataclasses with a msgpack codec and validation.

Every message is a msgpack map carrying the schema version ``v``; units are SI (m, s, m/s) and
angles are radians. ``encode()`` packs a message as it is; ``decode()`` checks everything a peer
could get wrong — types (a bool is never a number), shapes, finiteness and ranges — and raises
:class:`ProtocolError`, one readable line naming the message kind and the field, such as
``"sensors.pose: expected 3 finite numbers, got 2"``. Nothing else escapes a decoder.

Wire rules: unknown keys are ignored (extend freely, never rename); a field with a default may
be omitted; ``nil`` and a missing key mean the same for optional fields. Fixed vectors and
``ranges`` decode to tuples, maps to dicts; free-form ``data`` keeps its lists as lists, so
``decode(encode(m)) == m`` for every valid ``m``.

Limits: tick and seq in ``[0, 2**53]``; ``t >= 0``; coordinates and angles ``|x| <= 1e6``;
wheel speeds ``|v| <= 1e3`` m/s; ranges in ``[0, 1e4]`` m, at most 1024 per body; names at
most 256 characters; free-form data nested at most 16 deep, ints within 64 bits.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Final, Self

from zenfleet_protocol import _validate as _v
from zenfleet_protocol._validate import (
    MAX_COORD,
    MAX_LABEL_LEN,
    MAX_RANGE,
    MAX_RANGES,
    MAX_TEXT_LEN,
    MAX_WHEEL_SPEED,
    SCHEMA_VERSION,
    ProtocolError,
    Reader,
)
from zenfleet_protocol.keys import InvalidIdError, is_agent_id, validate_verb

__all__ = [
    "GRIPPER_ACTIONS",
    "LAYERS",
    "LOCKSTEP_RESEND_S",
    "MODES",
    "SCHEMA_VERSION",
    "STATUSES",
    "VERBS",
    "AgentEvent",
    "AgentState",
    "Arbitration",
    "BodyInfo",
    "CommStats",
    "Command",
    "CommandReply",
    "Enables",
    "LogChunk",
    "LogRecord",
    "NearState",
    "Payload",
    "Point",
    "Pose",
    "ProtocolError",
    "SensorLayout",
    "SensorPacket",
    "SlotInfo",
    "TickTiming",
    "WheelCommand",
    "Wheels",
    "WorldInfo",
    "WorldState",
    "check_data",
    "decode_command",
    "decode_data",
]

STATUSES: Final = ("idle", "driving", "arrived", "stopped", "blocked", "no-world")
LAYERS: Final = ("drive", "dtg", "oa")
MODES: Final = ("realtime", "lockstep")
GRIPPER_ACTIONS: Final = ("open", "close")
#: A lockstep world that waits on a tick (for a slow agent, or paused) sends that tick's
#: sensor packets again at least this often (s), so the agents that answered it are not left
#: silent long enough to take their world for lost; they answer a repeat without stepping.
LOCKSTEP_RESEND_S: Final = 0.05

Payload = bytes | bytearray | memoryview

Pose = tuple[float, float, float]  # x (m), y (m), heading phi (rad)
Point = tuple[float, float]  # x (m), y (m)
Wheels = tuple[float, float]  # right, left wheel surface speed (m/s)


class _Message:
    """The codec shared by every top-level message.

    A subclass names its kind (the prefix of its error messages) and maps itself to and from
    the wire map without ``v``.
    """

    __slots__ = ()
    _KIND: ClassVar[str] = "message"

    def _to_wire(self) -> dict[str, Any]:
        raise NotImplementedError

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        raise NotImplementedError

    def encode(self) -> bytes:
        """msgpack bytes of this message (schema version ``v`` included); no validation."""
        return _v.pack({"v": SCHEMA_VERSION, **self._to_wire()}, self._KIND)

    @classmethod
    def decode(cls, payload: Payload) -> Self:
        """Decode and validate ``payload``; raise :class:`ProtocolError` on any defect."""
        return cls._read(payload)

    @classmethod
    def _read(cls, payload: Payload) -> Self:
        """The full reader: every field checked, a defect named in the error."""
        return _v.guarded(cls._KIND, lambda: cls._from_wire(_v.open_message(payload, cls._KIND)))


# -- value types nested in messages -------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Enables:
    """Layer-3 switches: ``drive`` (motors), ``dtg`` (drive toward goal), ``oa`` (avoidance)."""

    drive: bool = True
    dtg: bool = True
    oa: bool = True

    def with_layer(self, layer: str, on: bool) -> Enables:
        """A copy with ``layer`` (one of :data:`LAYERS`) switched ``on`` or off."""
        if layer not in LAYERS:
            raise ValueError(f"unknown layer {layer!r}, expected one of {', '.join(LAYERS)}")
        return dataclasses.replace(self, **{layer: on})

    def to_dict(self) -> dict[str, bool]:
        return {"drive": self.drive, "dtg": self.dtg, "oa": self.oa}

    @classmethod
    def from_map(cls, value: object, where: str = "enables") -> Self:
        r = Reader(value, where)
        return cls(drive=r.boolean("drive"), dtg=r.boolean("dtg"), oa=r.boolean("oa"))


@dataclass(frozen=True, slots=True)
class Arbitration:
    """Behaviour arbitration of one tick: ``phi_ref = phi + A²·dphi_oa + B²·dphi_dtg``.

    ``A``, ``B`` are weights in [0, 1]; ``dphi_oa``, ``dphi_dtg`` and ``phi_ref`` are angles
    (rad); ``v_ref`` is the reference forward speed (m/s).
    """

    A: float = 0.0
    B: float = 0.0
    dphi_oa: float = 0.0
    dphi_dtg: float = 0.0
    phi_ref: float = 0.0
    v_ref: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {
            "A": self.A,
            "B": self.B,
            "dphi_oa": self.dphi_oa,
            "dphi_dtg": self.dphi_dtg,
            "phi_ref": self.phi_ref,
            "v_ref": self.v_ref,
        }

    @classmethod
    def from_map(cls, value: object, where: str = "arb") -> Self:
        r = Reader(value, where)
        return cls(
            A=r.number("A", 0.0, 1.0),
            B=r.number("B", 0.0, 1.0),
            dphi_oa=r.number("dphi_oa", -MAX_COORD, MAX_COORD),
            dphi_dtg=r.number("dphi_dtg", -MAX_COORD, MAX_COORD),
            phi_ref=r.number("phi_ref", -MAX_COORD, MAX_COORD),
            v_ref=r.number("v_ref", -MAX_WHEEL_SPEED, MAX_WHEEL_SPEED),
        )


@dataclass(frozen=True, slots=True)
class BodyInfo:
    """A differential-drive body: ``radius`` (m), ``wheel_base`` L (m), ``max_wheel_speed``
    (m/s); all positive."""

    radius: float
    wheel_base: float
    max_wheel_speed: float

    def to_dict(self) -> dict[str, float]:
        return {
            "radius": self.radius,
            "wheel_base": self.wheel_base,
            "max_wheel_speed": self.max_wheel_speed,
        }

    @classmethod
    def from_map(cls, value: object, where: str = "body") -> Self:
        r = Reader(value, where)
        return cls(
            radius=r.number("radius", 0.0, MAX_COORD, lo_open=True),
            wheel_base=r.number("wheel_base", 0.0, MAX_COORD, lo_open=True),
            max_wheel_speed=r.number("max_wheel_speed", 0.0, MAX_WHEEL_SPEED, lo_open=True),
        )


@dataclass(frozen=True, slots=True)
class SensorLayout:
    """A range-sensor ring: mounting ``angles`` from the heading (rad, at most 1024), maximum
    ``range`` (m, in (0, 1e4]) and cone width ``fov`` of one sensor (rad, in [0, 2π])."""

    angles: tuple[float, ...]
    range: float
    fov: float

    def to_dict(self) -> dict[str, Any]:
        return {"angles": self.angles, "range": self.range, "fov": self.fov}

    @classmethod
    def from_map(cls, value: object, where: str = "sensors") -> Self:
        r = Reader(value, where)
        return cls(
            angles=r.numbers("angles", MAX_RANGES, -MAX_COORD, MAX_COORD),
            range=r.number("range", 0.0, MAX_RANGE, lo_open=True),
            fov=r.number("fov", 0.0, math.tau),
        )


@dataclass(frozen=True, slots=True)
class SlotInfo:
    """One agent slot of the world: ``start`` pose, optional ``goal``, enables, body, sensors,
    and ``comm_radius`` (m, centre to centre): whose near states the agent hears (None: a
    world that does not say; the agent then takes
    :data:`zenfleet_protocol.cells.DEFAULT_RADIUS_M`)."""

    start: Pose
    goal: Point | None
    enable: Enables
    body: BodyInfo
    sensors: SensorLayout
    comm_radius: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": self.start,
            "goal": self.goal,
            "enable": self.enable.to_dict(),
            "body": self.body.to_dict(),
            "sensors": self.sensors.to_dict(),
            "comm_radius": self.comm_radius,
        }

    @classmethod
    def from_map(cls, value: object, where: str = "slot") -> Self:
        r = Reader(value, where)
        return cls(
            start=r.vec3("start"),
            goal=r.vec2("goal") if r.has("goal") else None,
            enable=r.nested("enable", Enables.from_map),
            body=r.nested("body", BodyInfo.from_map),
            sensors=r.nested("sensors", SensorLayout.from_map),
            comm_radius=(
                r.number("comm_radius", 0.0, MAX_RANGE, lo_open=True)
                if r.has("comm_radius")
                else None
            ),
        )


# -- per-tick messages --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SensorPacket(_Message):
    """``agent/<id>/sensors``, world → agent every tick.

    ``pose`` (x m, y m, phi rad) and ``wheels`` (vR, vL m/s) are the body's true state;
    ``ranges[i]`` (m) is the distance from sensor ``i`` to the nearest echo in its cone,
    exactly the sensor's range when nothing is seen, 0 when touching; ``contact`` is true while
    the body touches something; ``fields`` maps environmental field names to sampled values;
    ``run`` names the world's run the tick belongs to: it grows when the world is reset (or
    restarted), so two runs' ticks of one number are never confused (0: a world that does not
    say).
    """

    _KIND: ClassVar[str] = "sensors"

    tick: int
    t: float
    pose: Pose
    wheels: Wheels
    ranges: tuple[float, ...]
    contact: bool
    fields: dict[str, float] = field(default_factory=dict)
    run: int = 0

    def _to_wire(self) -> dict[str, Any]:
        wire = {
            "tick": self.tick,
            "t": self.t,
            "pose": self.pose,
            "wheels": self.wheels,
            "ranges": self.ranges,
            "contact": self.contact,
            "fields": self.fields,
        }
        if self.run:
            wire["run"] = self.run
        return wire

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        fields = {}
        if r.has("fields"):
            fields = {
                _v.text(name, where): _v.number(value, where)
                for name, value, where in r.entries("fields")
            }
        return cls(
            tick=r.integer("tick"),
            t=r.number("t", 0.0),
            pose=r.vec3("pose"),
            wheels=r.vec2("wheels", MAX_WHEEL_SPEED),
            ranges=r.numbers("ranges", MAX_RANGES, 0.0, MAX_RANGE),
            contact=r.boolean("contact"),
            fields=fields,
            run=r.integer("run") if r.has("run") else 0,
        )


@dataclass(frozen=True, slots=True)
class WheelCommand(_Message):
    """``agent/<id>/wheels``, agent → world: wheel surface speeds (vR, vL) in m/s for ``tick``."""

    _KIND: ClassVar[str] = "wheels"

    tick: int
    wheels: Wheels

    def _to_wire(self) -> dict[str, Any]:
        return {"tick": self.tick, "wheels": self.wheels}

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        return cls(tick=r.integer("tick"), wheels=r.vec2("wheels", MAX_WHEEL_SPEED))


def _mover(value: object, where: str) -> tuple[float, float, float]:
    x, y, radius = _v.vec3(value, where)
    _v.number(radius, f"{where}[2]", 0.0, MAX_COORD)
    return (x, y, radius)


def _contact(value: object, where: str) -> tuple[str, str]:
    pair = _v.array(value, where, 2)
    if len(pair) != 2:
        _v.fail(where, f"expected [agent id, other], got a list of {len(pair)}")
    return (_v.ident(pair[0], f"{where}[0]"), _v.text(pair[1], f"{where}[1]", MAX_LABEL_LEN))


@dataclass(frozen=True, slots=True)
class TickTiming:
    """How well a world keeps time (``zenfleet_world.timing`` defines each figure): its
    real-time factor over the last few seconds (``rtf``) and since its clock started
    (``rtf_total``), None before two steps; the ``ticks`` stepped, the ``late_ticks`` among
    them, and the agent-ticks stepped on a ``fresh_commands``, a ``stale_commands`` or no
    (``missing_commands``) wheel command."""

    rtf: float | None = None
    rtf_total: float | None = None
    ticks: int = 0
    late_ticks: int = 0
    fresh_commands: int = 0
    stale_commands: int = 0
    missing_commands: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "rtf": self.rtf,
            "rtf_total": self.rtf_total,
            "ticks": self.ticks,
            "late_ticks": self.late_ticks,
            "fresh_commands": self.fresh_commands,
            "stale_commands": self.stale_commands,
            "missing_commands": self.missing_commands,
        }

    @classmethod
    def from_map(cls, value: object, where: str = "timing") -> Self:
        r = Reader(value, where)

        def factor(key: str) -> float | None:
            return r.number(key, 0.0, MAX_COORD) if r.has(key) else None

        def count(key: str) -> int:
            return r.integer(key, 0, _v.MAX_COUNTER)

        return cls(
            rtf=factor("rtf"),
            rtf_total=factor("rtf_total"),
            ticks=count("ticks"),
            late_ticks=count("late_ticks"),
            fresh_commands=count("fresh_commands"),
            stale_commands=count("stale_commands"),
            missing_commands=count("missing_commands"),
        )


@dataclass(frozen=True, slots=True)
class WorldState(_Message):
    """``world/state``, world → all every tick.

    ``agents`` maps ids to poses (x m, y m, phi rad); ``movers`` are (x m, y m, radius m);
    ``contacts`` are (agent id, other) where other is an agent id or a label such as
    ``"wall"``, ``"obstacle:3"`` or ``"mover:0"`` (at most 80 characters); ``timing`` how well
    the world keeps time (None: a world that does not say).
    """

    _KIND: ClassVar[str] = "world.state"

    tick: int
    t: float
    agents: dict[str, Pose]
    movers: tuple[tuple[float, float, float], ...] = ()
    contacts: tuple[tuple[str, str], ...] = ()
    timing: TickTiming | None = None

    def _to_wire(self) -> dict[str, Any]:
        wire = {
            "tick": self.tick,
            "t": self.t,
            "agents": self.agents,
            "movers": self.movers,
            "contacts": self.contacts,
        }
        if self.timing is not None:
            wire["timing"] = self.timing.to_dict()
        return wire

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        return cls(
            tick=r.integer("tick"),
            t=r.number("t", 0.0),
            agents={_v.ident(k, where): _v.vec3(v, where) for k, v, where in r.entries("agents")},
            movers=r.items("movers", _mover) if r.has("movers") else (),
            contacts=r.items("contacts", _contact) if r.has("contacts") else (),
            timing=r.nested("timing", TickTiming.from_map) if r.has("timing") else None,
        )


@dataclass(frozen=True, slots=True)
class CommStats:
    """What an agent heard of the others over Layer 6 for one tick: ``heard`` near states
    received since the tick before, ``near`` of them within its radius (the neighbours its
    controller got), over ``cells`` cell subscriptions (:mod:`zenfleet_protocol.cells`)."""

    heard: int = 0
    near: int = 0
    cells: int = 0

    def to_dict(self) -> dict[str, int]:
        return {"heard": self.heard, "near": self.near, "cells": self.cells}

    @classmethod
    def from_map(cls, value: object, where: str = "comm") -> Self:
        r = Reader(value, where)
        return cls(
            heard=r.integer("heard", 0, _v.MAX_COUNTER),
            near=r.integer("near", 0, _v.MAX_COUNTER),
            cells=r.integer("cells", 0, _v.MAX_COUNTER),
        )


@dataclass(frozen=True, slots=True)
class AgentState(_Message):
    """``agent/<id>/state``, agent → all every tick (also its heartbeat).

    ``pose`` (x m, y m, phi rad) as last sensed; ``status`` one of :data:`STATUSES`; ``goal``
    (x m, y m) or None; ``arb`` the arbitration of this tick; ``wheels_ref`` the commanded
    (vR, vL) in m/s; ``controller`` the controller's name; ``layers`` the status of each
    loaded user layer by name (free-form maps, Layer 5; empty when none is loaded); ``comm``
    what it heard of the others (None: an agent that does not listen to them).
    """

    _KIND: ClassVar[str] = "state"

    tick: int
    t: float
    id: str
    pose: Pose
    status: str
    goal: Point | None
    enables: Enables
    arb: Arbitration
    wheels_ref: Wheels
    controller: str
    layers: dict[str, Any] = field(default_factory=dict)
    comm: CommStats | None = None

    def _to_wire(self) -> dict[str, Any]:
        wire = {
            "tick": self.tick,
            "t": self.t,
            "id": self.id,
            "pose": self.pose,
            "status": self.status,
            "goal": self.goal,
            "enables": self.enables.to_dict(),
            "arb": self.arb.to_dict(),
            "wheels_ref": self.wheels_ref,
            "controller": self.controller,
        }
        if self.layers:  # absent, not empty, for an agent without user layers
            wire["layers"] = self.layers
        if self.comm is not None:
            wire["comm"] = self.comm.to_dict()
        return wire

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        return cls(
            tick=r.integer("tick"),
            t=r.number("t", 0.0),
            id=r.ident("id"),
            pose=r.vec3("pose"),
            status=r.choice("status", STATUSES),
            goal=r.vec2("goal") if r.has("goal") else None,
            enables=r.nested("enables", Enables.from_map),
            arb=r.nested("arb", Arbitration.from_map),
            wheels_ref=r.vec2("wheels_ref", MAX_WHEEL_SPEED),
            controller=r.text("controller"),
            layers=r.free_map("layers") if r.has("layers") else {},
            comm=r.nested("comm", CommStats.from_map) if r.has("comm") else None,
        )


@dataclass(frozen=True, slots=True)
class NearState(_Message):
    """``near/<i>/<j>/<id>``, agent → the agents near it, every tick (Layer 6).

    What another agent's controller needs of this one, and no more: the ``tick`` and time ``t``
    of the sensor packet it answers, its ``pose`` (x m, y m, phi rad) then, its body
    ``radius`` (m) and ``oa``, whether it avoids obstacles itself; ``run`` is the sensor
    packet's (the world's run the tick belongs to). ``(i, j)`` in the key is the cell under
    ``pose`` (:mod:`zenfleet_protocol.cells`); the full state stays on ``agent/<id>/state``.
    """

    _KIND: ClassVar[str] = "near"

    tick: int
    t: float
    id: str
    pose: Pose
    radius: float
    oa: bool
    run: int = 0

    def _to_wire(self) -> dict[str, Any]:
        return {
            "run": self.run,
            "tick": self.tick,
            "t": self.t,
            "id": self.id,
            "pose": self.pose,
            "radius": self.radius,
            "oa": self.oa,
        }

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        return cls(
            tick=r.integer("tick"),
            t=r.number("t", 0.0),
            id=r.ident("id"),
            pose=r.vec3("pose"),
            radius=r.number("radius", 0.0, MAX_COORD, lo_open=True),
            oa=r.boolean("oa"),
            run=r.integer("run") if r.has("run") else 0,
        )

    @classmethod
    def decode(cls, payload: Payload) -> Self:
        """Decode and validate ``payload`` (ProtocolError on any defect). An agent hears a
        dozen of these a tick, so a well-formed one is read in one pass; anything else takes
        the full reader, which names the defect."""
        return cls._well_formed(payload) or cls._read(payload)

    @classmethod
    def _well_formed(cls, payload: Payload) -> Self | None:
        """The message of a payload whose every field has the type and range a valid message
        carries (the value the full reader gives), else None."""
        if type(payload) is not bytes or not 0 < len(payload) <= _NEAR_MAX_BYTES:
            return None
        try:
            wire = _v.unpack(payload, cls._KIND)
        except ProtocolError:
            return None
        if type(wire) is not dict:
            return None
        version = wire.get("v")
        if type(version) is not int or version != SCHEMA_VERSION:  # True == 1: a bool is none
            return None
        tick, t, ident, pose = wire.get("tick"), wire.get("t"), wire.get("id"), wire.get("pose")
        radius, oa, run = wire.get("radius"), wire.get("oa"), wire.get("run", 0)
        if not (
            type(tick) is int
            and type(run) is int
            and 0 <= tick <= _v.MAX_COUNTER
            and 0 <= run <= _v.MAX_COUNTER
            and type(t) is float
            and 0.0 <= t <= _v.MAX_FLOAT
            and type(radius) is float
            and 0.0 < radius <= MAX_COORD
            and type(oa) is bool
            and type(ident) is str
            and is_agent_id(ident)
            and type(pose) is list
            and len(pose) == 3
        ):
            return None
        x, y, phi = pose
        if not (
            type(x) is float
            and type(y) is float
            and type(phi) is float
            and -MAX_COORD <= x <= MAX_COORD
            and -MAX_COORD <= y <= MAX_COORD
            and -MAX_COORD <= phi <= MAX_COORD
        ):
            return None
        return cls(tick=tick, t=t, id=ident, pose=(x, y, phi), radius=radius, oa=oa, run=run)


#: A near state is ~90 bytes: a larger payload takes the full reader (and its limits).
_NEAR_MAX_BYTES = 1024


@dataclass(frozen=True, slots=True)
class _Record(_Message):
    """``seq`` (strictly increasing per agent), ``tick``, ``t`` (s), ``kind`` and free ``data``."""

    seq: int
    tick: int
    t: float
    kind: str
    data: dict[str, Any] = field(default_factory=dict)

    def _to_wire(self) -> dict[str, Any]:
        return {
            "seq": self.seq,
            "tick": self.tick,
            "t": self.t,
            "kind": self.kind,
            "data": self.data,
        }

    def packed_size(self) -> int:
        """Bytes this record takes inside a message carrying it (a LogChunk's ``records``)."""
        return len(_v.pack(self._to_wire(), self._KIND))

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        return cls(
            seq=r.integer("seq"),
            tick=r.integer("tick"),
            t=r.number("t", 0.0),
            kind=r.text("kind"),
            data=r.free_map("data") if r.has("data") else {},
        )


@dataclass(frozen=True, slots=True)
class AgentEvent(_Record):
    """``agent/<id>/events``: goal reached, command applied, blocked, … (``kind`` says which)."""

    _KIND: ClassVar[str] = "event"


@dataclass(frozen=True, slots=True)
class LogRecord(_Record):
    """A Layer-4 log record, as answered on ``agent/<id>/@log``; ``seq`` is never reused."""

    _KIND: ClassVar[str] = "log"


# -- world info ---------------------------------------------------------------------------------


def _size(value: object, where: str) -> tuple[float, float]:
    width, height = _v.vec2(value, where)
    return (
        _v.number(width, f"{where}[0]", 0.0, MAX_COORD, lo_open=True),
        _v.number(height, f"{where}[1]", 0.0, MAX_COORD, lo_open=True),
    )


def _obstacle(value: object, where: str) -> dict[str, Any]:
    obstacle = _v.free_map(value, where)
    Reader(obstacle, where).text("type")
    return obstacle


@dataclass(frozen=True, slots=True)
class WorldInfo(_Message):
    """``world/info``: the arena, answered by the world's queryable.

    ``size`` (width m, height m; the border is a wall); ``dt`` the control period (s, in
    (0, 10]); ``mode`` one of :data:`MODES`; ``obstacles`` as in the scenario (each with a
    ``type``); ``movers`` as in the scenario; ``fields`` the names sampled into
    ``SensorPacket.fields``; ``defaults`` the scenario's ``body`` and ``sensors`` defaults;
    ``agents`` every slot by id; ``comm_cell`` the side (m) of the cells near states are
    keyed by (:mod:`zenfleet_protocol.cells`; None: a world that does not say, the agent then
    sizes them from its own radius); ``period_s`` the shortest wall time between two ticks (s, in
    (0, 1000]; the realtime period, lockstep's lower bound), or None (lockstep as fast as the
    agents answer, or a world that does not say): an agent never takes its sensors for lost
    before a few periods have passed (in lockstep, a few :data:`LOCKSTEP_RESEND_S`).
    """

    _KIND: ClassVar[str] = "world.info"

    name: str
    size: tuple[float, float]
    dt: float
    mode: str
    obstacles: tuple[dict[str, Any], ...] = ()
    movers: tuple[dict[str, Any], ...] = ()
    fields: tuple[str, ...] = ()
    defaults: dict[str, Any] = field(default_factory=dict)
    agents: dict[str, SlotInfo] = field(default_factory=dict)
    period_s: float | None = None
    comm_cell: float | None = None

    def _to_wire(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "size": self.size,
            "dt": self.dt,
            "mode": self.mode,
            "period_s": self.period_s,
            "comm_cell": self.comm_cell,
            "obstacles": self.obstacles,
            "movers": self.movers,
            "fields": self.fields,
            "defaults": self.defaults,
            "agents": {agent_id: slot.to_dict() for agent_id, slot in self.agents.items()},
        }

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        agents: dict[str, SlotInfo] = {}
        if r.has("agents"):
            agents = {
                _v.ident(k, where): SlotInfo.from_map(v, where)
                for k, v, where in r.entries("agents")
            }
        return cls(
            name=r.text("name"),
            size=r.nested("size", _size),
            dt=r.number("dt", 0.0, 10.0, lo_open=True),
            mode=r.choice("mode", MODES),
            obstacles=r.items("obstacles", _obstacle) if r.has("obstacles") else (),
            movers=r.items("movers", _v.free_map) if r.has("movers") else (),
            fields=r.items("fields", _v.text) if r.has("fields") else (),
            defaults=r.free_map("defaults") if r.has("defaults") else {},
            agents=agents,
            period_s=r.number("period_s", 0.0, 1000.0, lo_open=True) if r.has("period_s") else None,
            comm_cell=(
                r.number("comm_cell", 0.0, MAX_RANGE, lo_open=True) if r.has("comm_cell") else None
            ),
        )


# -- commands -----------------------------------------------------------------------------------


def _goto(r: Reader) -> dict[str, Any]:
    r.only(("x", "y", "tolerance"))
    args: dict[str, Any] = {
        "x": r.number("x", -MAX_COORD, MAX_COORD),
        "y": r.number("y", -MAX_COORD, MAX_COORD),
    }
    if r.has("tolerance"):
        args["tolerance"] = r.number("tolerance", 0.0, MAX_COORD, lo_open=True)
    return args


def _no_args(r: Reader) -> dict[str, Any]:
    r.only(())
    return {}


def _layer_switch(r: Reader) -> dict[str, Any]:
    r.only(("layer",))
    return {"layer": r.choice("layer", LAYERS)}


def _setting(value: object, where: str) -> bool | int | float | str:
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        return _v.text(value, where, MAX_TEXT_LEN, empty=True)
    if isinstance(value, int):
        return _v.integer(value, where, _v.INT_MIN, _v.INT_MAX)
    if isinstance(value, float):
        return _v.number(value, where)
    _v.fail(where, f"expected a number, boolean or string, got {_v.show(value)}")


def _set(r: Reader) -> dict[str, Any]:
    r.only(("name", "value"))
    return {"name": r.text("name"), "value": r.nested("value", _setting)}


def _gripper(r: Reader) -> dict[str, Any]:
    r.only(("action",))
    return {"action": r.choice("action", GRIPPER_ACTIONS)}


def _layer(r: Reader) -> dict[str, Any]:
    r.only(("name", "verb", "args"))
    args: dict[str, Any] = {"name": r.text("name"), "verb": r.text("verb")}
    if r.has("args"):
        args["args"] = r.free_map("args")
    return args


_COMMANDS: Final[MappingProxyType[str, Callable[[Reader], dict[str, Any]]]] = MappingProxyType(
    {
        "goto": _goto,
        "stop": _no_args,
        "start": _no_args,
        "enable": _layer_switch,
        "disable": _layer_switch,
        "set": _set,
        "gripper": _gripper,
        "layer": _layer,
    }
)
VERBS: Final = tuple(_COMMANDS)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a finite number")


def _command_map(payload: object, where: str) -> object:
    """The argument map of a command payload: JSON if it starts with ``{``, else msgpack."""
    if not isinstance(payload, bytes | bytearray | memoryview):
        _v.fail(where, f"expected a bytes payload, got {type(payload).__name__}")
    size = memoryview(payload).nbytes
    if size > _v.MAX_PAYLOAD_BYTES:
        _v.fail(where, f"payload of {size} bytes exceeds {_v.MAX_PAYLOAD_BYTES}")
    data = bytes(payload)
    head = data.lstrip()
    if not head:
        return {}
    if not head.startswith(b"{"):
        return _v.unpack(data, where)
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(f"{where}: not valid JSON ({_v.exc_reason(exc)})") from None


@dataclass(frozen=True, slots=True)
class Command:
    """An operator command: ``verb`` (one of :data:`VERBS`) and its validated ``args``.

    ``goto {x, y, tolerance?}`` (m; tolerance > 0), ``stop {}``, ``start {}``,
    ``enable {layer}`` / ``disable {layer}`` (layer one of :data:`LAYERS`),
    ``set {name, value}`` (value a number, boolean or string), ``gripper {action: open|close}``,
    ``layer {name, verb, args?}`` (a command for a user layer). Optional arguments are absent
    from ``args`` when not given.
    """

    verb: str
    args: dict[str, Any] = field(default_factory=dict)

    def encode(self) -> bytes:
        """msgpack bytes of ``args`` (the payload of ``agent/<id>/@ctl/<verb>``)."""
        return _v.pack(self.args, self.verb)

    @classmethod
    def decode(cls, verb: str, payload: Payload) -> Self:
        """Validate a command payload (msgpack, JSON if it starts with ``{``, empty = ``{}``)."""
        try:
            validate_verb(verb)
        except InvalidIdError as exc:
            raise ProtocolError(str(exc)) from None
        read = _COMMANDS.get(verb)
        if read is None:
            raise ProtocolError(f"unknown verb {verb!r} (known: {', '.join(VERBS)})")
        return _v.guarded(
            verb, lambda: cls(verb, read(Reader(_command_map(payload, verb), verb, "argument")))
        )


def decode_command(verb: str, payload: Payload) -> Command:
    """:meth:`Command.decode`: validate the payload of a ``@ctl/<verb>`` query."""
    return Command.decode(verb, payload)


@dataclass(frozen=True, slots=True)
class CommandReply(_Message):
    """The reply to a command: ``ok``, the replying ``id``, the ``verb``, ``error`` (a human
    readable reason, required when not ok) and any further ``data``, merged into the top level
    of the wire map (so ``data`` may not use the keys v, ok, id, verb, error)."""

    _KIND: ClassVar[str] = "reply"
    _RESERVED: ClassVar[frozenset[str]] = frozenset({"v", "ok", "id", "verb", "error"})

    ok: bool
    id: str
    verb: str
    error: str | None = None
    data: dict[str, Any] = field(default_factory=dict)

    def _to_wire(self) -> dict[str, Any]:
        clash = sorted(self._RESERVED.intersection(self.data))
        if clash:
            raise ProtocolError(f"reply.data: key {clash[0]!r} is reserved")
        wire: dict[str, Any] = {**self.data, "ok": self.ok, "id": self.id, "verb": self.verb}
        if self.error is not None:
            wire["error"] = self.error
        return wire

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        ok = r.boolean("ok")
        error = r.text("error", MAX_TEXT_LEN, empty=True) if r.has("error") else None
        if not ok and error is None:
            _v.fail(r.path("error"), "missing for a failed command (ok is false)")
        return cls(
            ok=ok,
            id=r.ident("id"),
            verb=r.text("verb", 64),
            error=error,
            data=r.rest(cls._RESERVED),
        )


def check_data(value: object, where: str) -> dict[str, Any]:
    """``value`` if it is valid free-form ``data`` (str keys; nil, bool, 64-bit int, finite
    float, str, list or map values; nested at most 16 deep), else ProtocolError naming it."""
    return _v.guarded(where, lambda: _v.free_map(value, where))


def decode_data(payload: Payload, where: str) -> dict[str, Any]:
    """A free-form map payload (msgpack, JSON if it starts with ``{``, empty = ``{}``), checked
    like the ``data`` of a record; e.g. the agent-to-agent messages on ``agent/<id>/msg/**``."""
    return _v.guarded(where, lambda: _v.free_map(_command_map(payload, where), where))


@dataclass(frozen=True, slots=True)
class LogChunk(_Message):
    """One reply to ``agent/<id>/@log?since=SEQ;limit=N``; a query gets one or more chunks.

    ``records`` hold consecutive Layer-4 records in ``seq`` order (possibly none); ``next`` is
    the ``since`` that continues after this chunk; ``more`` is true when the agent holds
    records from ``next`` on (so a reader pages until a chunk says ``more: false``);
    ``oldest`` is the oldest seq the agent still retains (records below it were dropped by
    the retention bound), or None when its log is empty.
    """

    _KIND: ClassVar[str] = "log.chunk"

    id: str
    records: tuple[LogRecord, ...]
    next: int
    more: bool
    oldest: int | None = None

    def _to_wire(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "records": [record._to_wire() for record in self.records],
            "next": self.next,
            "more": self.more,
            "oldest": self.oldest,
        }

    @classmethod
    def _from_wire(cls, r: Reader) -> Self:
        def record(value: object, where: str) -> LogRecord:
            return LogRecord._from_wire(Reader(value, where))

        return cls(
            id=r.ident("id"),
            records=r.items("records", record),
            next=r.integer("next"),
            more=r.boolean("more"),
            oldest=r.integer("oldest") if r.has("oldest") else None,
        )
