"""``gripper``: the paper's carrier example (§3.5, §3.7) as a user layer.

The gripper is ``open`` or ``closed``; ``close`` and ``open`` take ``actuate_s`` seconds of
world time (states ``closing`` / ``opening``), and while it moves the agent stands still
(a ``hold`` request: a carrier must be stationary while it grasps or releases its load).
Commands: the ``gripper {action: open|close}`` verb, or ``layer {name: gripper, verb:
open|close|configure}``; ``configure {actuate_s}`` sets the actuation time (0–30 s). Every
change is a Layer-4 record ``gripper.change`` ({from, to}). The state survives a restart (a
carrier must know it still holds its load); a motion interrupted by a restart or a world
reset starts over.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from zenfleet_agent.user_layers.contract import (
    NO_REQUEST,
    LayerCommandError,
    LayerContext,
    LayerInput,
    MotionRequest,
    UserLayer,
    only_args,
    require_number,
)

_MOVING = {"closing": "closed", "opening": "open"}


class Gripper(UserLayer):
    name: ClassVar[str] = "gripper"

    def __init__(self) -> None:
        self.state = "open"
        self.actuate_s = 1.0
        self._since_s: float | None = None  # world time the current motion started
        self._now_s = 0.0

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        self._now_s = inp.t_s
        if self.state not in _MOVING:
            return NO_REQUEST
        if self._since_s is None:
            self._since_s = inp.t_s
        if inp.t_s - self._since_s >= self.actuate_s:
            self._change(_MOVING[self.state], ctx)
            return NO_REQUEST
        return MotionRequest(hold=True, reason=f"gripper {self.state}")

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        if verb == "configure":
            only_args(args, ("actuate_s",))
            if "actuate_s" in args:
                self.actuate_s = require_number(args, "actuate_s", 0.0, 30.0)
            return {"actuate_s": self.actuate_s}
        if verb not in ("open", "close"):
            raise LayerCommandError(f"gripper: unknown verb {verb!r} (open, close, configure)")
        only_args(args, ())
        target = "closed" if verb == "close" else "open"
        moving = "closing" if verb == "close" else "opening"
        if self.state not in (target, moving):
            self._change(moving, ctx)
            self._since_s = None  # starts at the next step, in world time
        return {"gripper": self.state}

    def on_world_reset(self, ctx: LayerContext) -> None:
        self._since_s = None  # world time went back: a motion under way starts over

    def _change(self, to: str, ctx: LayerContext) -> None:
        ctx.log("change", {"from": self.state, "to": to})
        self.state = to

    def status(self) -> dict[str, Any]:
        return {"state": self.state}

    def snapshot(self) -> dict[str, Any]:
        # A carrier that restarts must know whether it still holds its load.
        return {"state": self.state, "actuate_s": self.actuate_s}

    def restore(self, data: Mapping[str, Any]) -> None:
        state = data.get("state")
        if state not in ("open", "closed", *_MOVING):
            raise LayerCommandError(f"gripper: unknown state {state!r:.40}")
        self.actuate_s = require_number(data, "actuate_s", 0.0, 30.0)
        self.state = str(state)
        self._since_s = None  # an interrupted motion starts over
