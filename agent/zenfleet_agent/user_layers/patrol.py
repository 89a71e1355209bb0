"""``patrol``: a waypoint loop that feeds the goal (a user layer).

Commands (``layer {name: patrol, verb, args}``): ``configure`` / ``set {waypoints: [[x, y],
…], loop?: bool}`` starts a patrol over 1–256 waypoints (``loop`` true by default: after the
last one it starts again; false: it stops at the last one and lets go of the goal; a
waypoint the agent's ``goto`` would refuse, outside the arena, is refused by its index);
``cancel {}`` ends it. While patrolling the layer requests the current waypoint as the goal;
it moves on when the agent is within the goal tolerance of it, logging ``patrol.waypoint``.
A restarted agent resumes the patrol at the waypoint it was heading for.
"""

from __future__ import annotations

import math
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
    require_points,
)

MAX_WAYPOINTS = 256


class Patrol(UserLayer):
    name: ClassVar[str] = "patrol"

    def __init__(self) -> None:
        self.waypoints: list[tuple[float, float]] = []
        self.loop = True
        self.index = 0
        self.laps = 0

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        if not self.waypoints:
            return NO_REQUEST
        target = self.waypoints[self.index]
        if math.dist(inp.pose[:2], target) <= inp.goal_tolerance_m:
            ctx.log("waypoint", {"index": self.index, "point": list(target), "lap": self.laps})
            self.index += 1
            if self.index == len(self.waypoints):
                self.index = 0
                self.laps += 1
                if not self.loop:
                    self.waypoints = []
                    return NO_REQUEST
            target = self.waypoints[self.index]
        return MotionRequest(goal=target, reason=f"patrol waypoint {self.index}")

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        if verb in ("configure", "set"):
            only_args(args, ("waypoints", "loop"))
            self._start(args, ctx)
        elif verb == "cancel":
            only_args(args, ())
            self.waypoints = []
        else:
            raise LayerCommandError(f"patrol: unknown verb {verb!r} (set, configure, cancel)")
        return self.status()

    def _start(self, args: Mapping[str, Any], ctx: LayerContext | None) -> None:
        """Patrol ``args``; with ``ctx`` (a command), every waypoint must be a goal the
        agent's ``goto`` would take."""
        points = require_points(args, "waypoints", MAX_WAYPOINTS)
        for i, (x_m, y_m) in enumerate(points):
            if ctx is not None:
                ctx.check_goal(x_m, y_m, what=f"argument 'waypoints'[{i}]")
        loop = args.get("loop", True)
        if not isinstance(loop, bool):
            raise LayerCommandError(f"argument 'loop': expected true or false, got {loop!r:.40}")
        self.waypoints, self.loop, self.index, self.laps = points, loop, 0, 0

    def snapshot(self) -> dict[str, Any]:
        return {**self.status(), "loop": self.loop}

    def restore(self, data: Mapping[str, Any]) -> None:
        if not data.get("waypoints"):
            return
        self._start(data, None)  # checked when it was set
        index, laps = data.get("index", 0), data.get("laps", 0)
        if isinstance(index, int) and 0 <= index < len(self.waypoints):
            self.index = index
        if isinstance(laps, int) and laps >= 0:
            self.laps = laps

    def status(self) -> dict[str, Any]:
        return {
            "active": bool(self.waypoints),
            "index": self.index,
            "laps": self.laps,
            "waypoints": [list(p) for p in self.waypoints],
        }
