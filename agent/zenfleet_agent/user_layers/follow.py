"""``follow``: keep a distance behind another agent, from its broadcast state (a first
cooperative behaviour, user layer).

Commands (``layer {name: follow, verb, args}``): ``configure`` / ``follow {leader, distance?}``
(distance in [0.2, 20] m, default 1.0) and ``cancel {}``. While following, the layer requests
as goal the point ``distance`` short of the leader on the line from the leader to this agent
(pursuit with a stand-off), and holds still when it is already that close. The leader's state
arrives through ``LayerInput.peers`` (the agent subscribes to ``agent/<leader>/state``); when
it is missing or older than ``stale_s`` (1 s) the follower holds still: it does not chase a
leader it cannot see.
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
    require_number,
)
from zenfleet_protocol.keys import InvalidIdError, validate_agent_id


class Follow(UserLayer):
    name: ClassVar[str] = "follow"
    stale_s: ClassVar[float] = 1.0

    def __init__(self) -> None:
        self.leader: str | None = None
        self.distance_m = 1.0
        self.mode = "off"

    def watched_agents(self) -> frozenset[str]:
        return frozenset() if self.leader is None else frozenset({self.leader})

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        if self.leader is None:
            self.mode = "off"
            return NO_REQUEST
        peer = inp.peers.get(self.leader)
        if peer is None or peer.age_s > self.stale_s:
            self._set_mode("leader-lost", ctx)
            return MotionRequest(hold=True, reason=f"leader {self.leader} not seen")
        lx, ly = peer.state.pose[0], peer.state.pose[1]
        x, y = inp.pose[0], inp.pose[1]
        gap = math.hypot(x - lx, y - ly)
        if gap <= self.distance_m + inp.goal_tolerance_m:
            self._set_mode("close", ctx)
            return MotionRequest(hold=True, reason=f"{gap:.2f} m behind {self.leader}")
        self._set_mode("following", ctx)
        k = self.distance_m / gap
        return MotionRequest(goal=(lx + (x - lx) * k, ly + (y - ly) * k), reason="following")

    def _set_mode(self, mode: str, ctx: LayerContext) -> None:
        if mode != self.mode:
            ctx.log("mode", {"from": self.mode, "to": mode, "leader": self.leader})
            self.mode = mode

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        if verb in ("configure", "follow"):
            only_args(args, ("leader", "distance"))
            try:
                leader = validate_agent_id(args.get("leader"))
            except InvalidIdError as exc:
                raise LayerCommandError(f"argument 'leader': {exc}") from None
            if "distance" in args:
                self.distance_m = require_number(args, "distance", 0.2, 20.0)
            self.leader = leader
        elif verb == "cancel":
            only_args(args, ())
            self.leader = None
        else:
            raise LayerCommandError(f"follow: unknown verb {verb!r} (follow, configure, cancel)")
        return self.status()

    def snapshot(self) -> dict[str, Any]:
        return {"leader": self.leader, "distance": self.distance_m}

    def restore(self, data: Mapping[str, Any]) -> None:
        self.distance_m = require_number(data, "distance", 0.2, 20.0)
        leader = data.get("leader")
        self.leader = None if leader is None else validate_agent_id(leader)

    def status(self) -> dict[str, Any]:
        return {"leader": self.leader, "distance": self.distance_m, "mode": self.mode}
