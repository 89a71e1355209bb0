"""Layer 5: the user-layer contract (pure: no I/O) and the arbitration of motion requests.

A user layer (paper §3.7) is an object with a unique ``name`` that the agent steps once per
sensor packet, *before* the controller. It sees the sensor data and the outputs of the lower
layers (:class:`LayerInput`), can write Layer-4 records and send agent-to-agent messages
through its :class:`LayerContext`, receives its own commands through the ``layer`` verb
(:meth:`UserLayer.command`), and changes motion **only** by returning a
:class:`MotionRequest`. The runtime combines the requests of all layers (:func:`combine`) and
applies the result between the layers and the controller:

* ``goal`` replaces the goal the controller drives to (the highest layer that asks wins);
* ``hold`` makes the agent stand still: the controller sees ``enables.drive = False`` and the
  runtime forces the wheels to 0 (any layer that asks wins — safety first);
* ``speed_scale`` in [0, 1] scales both wheel references (same arc, slower; the smallest wins).

Layers are stacked in ``--layer`` order, the first lowest; each sees in ``below`` the combined
request of the layers under it. See docs/layers.md for how to write one.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from zenfleet_agent.controllers.contract import ControlOutput, Platform
from zenfleet_protocol.messages import AgentState, Enables, check_data

__all__ = [
    "NAME_PATTERN",
    "NO_REQUEST",
    "LayerCommandError",
    "LayerContext",
    "LayerInput",
    "MotionRequest",
    "Outgoing",
    "PeerState",
    "UserLayer",
    "combine",
    "only_args",
    "require_number",
    "require_points",
]

_SUBJECT = re.compile(r"[A-Za-z0-9_-]{1,64}(/[A-Za-z0-9_-]{1,64}){0,7}")
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_-]{0,31}")


class LayerCommandError(Exception):
    """A layer refuses a command; the message becomes the reply's ``error`` (one line)."""


@dataclass(frozen=True, slots=True)
class MotionRequest:
    """What a layer asks of the arbitration this tick (the default asks nothing).

    ``goal`` (x m, y m) overrides the goal; ``hold`` stands the agent still; ``speed_scale``
    in [0, 1] scales the wheel references; ``reason`` says why (shown in the layer status).
    """

    goal: tuple[float, float] | None = None
    hold: bool = False
    speed_scale: float = 1.0
    reason: str = ""

    def __post_init__(self) -> None:
        if not (0.0 <= self.speed_scale <= 1.0):
            raise ValueError(f"speed_scale must be in [0, 1], got {self.speed_scale!r}")
        if self.goal is not None and not all(math.isfinite(v) for v in self.goal):
            raise ValueError(f"goal must be finite, got {self.goal!r}")


NO_REQUEST = MotionRequest()


def combine(lower: MotionRequest, upper: MotionRequest) -> MotionRequest:
    """Stack ``upper`` on ``lower``: upper's goal wins, any hold holds, the smaller scale wins."""
    return MotionRequest(
        goal=upper.goal if upper.goal is not None else lower.goal,
        hold=lower.hold or upper.hold,
        speed_scale=min(lower.speed_scale, upper.speed_scale),
        reason=upper.reason if upper.reason else lower.reason,
    )


@dataclass(frozen=True, slots=True)
class PeerState:
    """The newest broadcast state of a watched agent and how old it is (s, wall clock)."""

    state: AgentState
    age_s: float


@dataclass(frozen=True, slots=True)
class LayerInput:
    """What a layer sees at tick ``tick``.

    Sensor data: ``pose`` (x m, y m, heading rad), ``wheels_mps`` (vR, vL), ``ranges_m`` shape
    (S,) as in ``platform.sensor_angles_rad``, ``contact``, ``fields`` (name → value).
    Lower layers: ``goal`` the operator's goal, ``goal_tolerance_m``, ``enables`` (Layer 3),
    ``running`` (false after a ``stop`` command), ``previous`` the controller's output of the
    previous tick (Layers 0–2 and the arbitration; None right after a (re)start), and
    ``below`` the combined request of the user layers under this one. ``peers`` holds the
    states of the agents this layer watches (see :meth:`UserLayer.watched_agents`).
    """

    tick: int
    t_s: float
    pose: tuple[float, float, float]
    wheels_mps: tuple[float, float]
    ranges_m: npt.NDArray[np.float64]
    contact: bool
    fields: Mapping[str, float]
    goal: tuple[float, float] | None
    goal_tolerance_m: float
    enables: Enables
    running: bool
    previous: ControlOutput | None
    platform: Platform
    below: MotionRequest = NO_REQUEST
    peers: Mapping[str, PeerState] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Outgoing:
    """An agent-to-agent message: published on ``zenfleet/agent/<to>/msg/<subject>``."""

    to: str
    subject: str
    data: dict[str, Any]


class LayerContext:
    """A layer's handle on memory (Layer 4) and communication (Layer 6).

    Records and messages are queued; the agent commits the records with the rest of the tick
    (one SQLite transaction) and publishes the messages after that.
    """

    def __init__(
        self,
        layer: str,
        *,
        log: Callable[[str, dict[str, Any]], None],
        send: Callable[[Outgoing], None],
        goal_error: Callable[[float, float], str | None] = lambda x_m, y_m: None,
    ) -> None:
        self._layer = layer
        self._log = log
        self._send = send
        self._goal_error = goal_error

    def check_goal(self, x_m: float, y_m: float, *, what: str) -> None:
        """LayerCommandError (``<what>: <why>``) unless the agent's ``goto`` would take
        ``(x_m, y_m)`` as its goal: inside the arena, the body's radius clear of its border
        (unchecked before the world's info has arrived)."""
        error = self._goal_error(x_m, y_m)
        if error is not None:
            raise LayerCommandError(f"{what}: {error}")

    def log(self, kind: str, data: Mapping[str, Any]) -> None:
        """Append a Layer-4 record of kind ``<layer>.<kind>``; ``data`` must be free-form data."""
        if NAME_PATTERN.fullmatch(kind) is None:
            raise ValueError(f"record kind {kind[:40]!r}: use a lower-case word")
        self._log(f"{self._layer}.{kind}", check_data(dict(data), f"{self._layer}.{kind}"))

    def send(self, to: str, subject: str, data: Mapping[str, Any]) -> None:
        """Send ``data`` to agent ``to`` on ``msg/<subject>`` (subject: up to 8 id-like chunks)."""
        if _SUBJECT.fullmatch(subject) is None:
            raise ValueError(f"invalid message subject {subject[:80]!r}")
        self._send(Outgoing(to, subject, check_data(dict(data), f"msg/{subject}")))


class UserLayer:
    """Base class of a user layer; override what you need (every method has a safe default).

    Contract: ``name`` is a class attribute, a lower-case word, unique among loaded layers.
    The agent builds the layer with no arguments; it calls ``step`` once per sensor packet,
    ``command`` for each ``layer {name, verb, args}`` command (and ``configure`` with the
    ``--layer SPEC=JSON`` arguments at start), ``on_message`` for each agent-to-agent message,
    ``status`` for the agent's state message, ``snapshot`` / ``restore`` to survive a
    restart, and ``on_world_reset`` when the world went back to its start. None of them may
    block or do I/O; an
    exception in ``step`` makes the agent hold still until the layer steps cleanly again.
    """

    name: ClassVar[str] = ""

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        """This tick's request to the arbitration (default: none)."""
        return NO_REQUEST

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        """Handle a command; return reply data or raise :class:`LayerCommandError`."""
        raise LayerCommandError(f"layer {self.name!r} takes no commands (got {verb!r})")

    def on_message(self, subject: str, data: Mapping[str, Any], ctx: LayerContext) -> None:
        """An agent-to-agent message arrived on ``msg/<subject>`` (default: ignore)."""

    def on_world_reset(self, ctx: LayerContext) -> None:
        """The world went back to its start (its ticks went back; world time starts again at
        the next step's ``t_s``), called before that step. The goal, enables and the layers'
        own state stay: reset what was timed or measured in the run that is gone (default:
        nothing)."""

    def watched_agents(self) -> frozenset[str]:
        """Ids of the agents whose broadcast state this layer needs in ``LayerInput.peers``."""
        return frozenset()

    def status(self) -> dict[str, Any]:
        """A small free-form map shown under ``state.layers[name]`` (default: empty)."""
        return {}

    def snapshot(self) -> dict[str, Any] | None:
        """What to remember across a crash (free-form data), or None for nothing (default).

        The agent persists it with the control snapshot whenever it changes, and hands it to
        :meth:`restore` after a restart, before the first step."""
        return None

    def restore(self, data: Mapping[str, Any]) -> None:
        """Take back a :meth:`snapshot` of a previous run (default: ignore it)."""


def require_number(args: Mapping[str, Any], key: str, lo: float, hi: float) -> float:
    """``args[key]`` as a float in [lo, hi], else LayerCommandError naming the argument."""
    value = args.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise LayerCommandError(f"argument {key!r}: expected a number, got {value!r:.60}")
    if not lo <= value <= hi:
        raise LayerCommandError(f"argument {key!r}: {value} is outside [{lo}, {hi}]")
    return float(value)


def require_points(args: Mapping[str, Any], key: str, max_points: int) -> list[tuple[float, float]]:
    """``args[key]`` as 1..max_points finite [x, y] pairs, else LayerCommandError."""
    value = args.get(key)
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        raise LayerCommandError(f"argument {key!r}: expected a list of [x, y] points")
    if len(value) > max_points:
        raise LayerCommandError(f"argument {key!r}: at most {max_points} points")
    points = []
    for i, point in enumerate(value):
        ok = (
            isinstance(point, Sequence)
            and not isinstance(point, str)
            and len(point) == 2
            and all(
                not isinstance(c, bool) and isinstance(c, int | float) and abs(c) <= 1e6
                for c in point
            )
        )
        if not ok:
            raise LayerCommandError(f"argument {key!r}[{i}]: expected [x, y], got {point!r:.60}")
        points.append((float(point[0]), float(point[1])))
    return points


def only_args(args: Mapping[str, Any], allowed: Sequence[str]) -> None:
    """Raise LayerCommandError on an argument not in ``allowed``."""
    unknown = sorted(set(args) - set(allowed))
    if unknown:
        known = ", ".join(allowed) or "none"
        raise LayerCommandError(f"unknown argument {unknown[0]!r:.40} (known: {known})")
