"""The operator's picture of the fleet, folded from liveliness and state messages (pure).

Times are the operator's own monotonic clock in seconds (``now_s``), so "seconds since last
heard" never depends on the agents' clocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from zenfleet_protocol.messages import AgentState


@dataclass(frozen=True, slots=True)
class AgentView:
    """One agent as the operator sees it: ``alive`` (its liveliness token exists), its newest
    ``state`` (None until one arrived) and when that was heard (``heard_s``, operator clock)."""

    id: str
    alive: bool
    state: AgentState | None = None
    heard_s: float | None = None

    def since_heard_s(self, now_s: float) -> float | None:
        return None if self.heard_s is None else max(0.0, now_s - self.heard_s)

    @property
    def status(self) -> str:
        if self.state is not None:
            return self.state.status
        return "joining" if self.alive else "gone"

    def to_json(self, now_s: float) -> dict[str, Any]:
        """The object of ``operator fleet --json`` (contract: id, status, pose, goal, …)."""
        s = self.state
        since = self.since_heard_s(now_s)
        return {
            "id": self.id,
            "status": self.status,
            "alive": self.alive,
            "pose": list(s.pose) if s else None,
            "goal": list(s.goal) if s and s.goal is not None else None,
            "enables": s.enables.to_dict() if s else None,
            "controller": s.controller if s else None,
            "tick": s.tick if s else None,
            "t": s.t if s else None,
            "wheels_ref": list(s.wheels_ref) if s else None,
            "last_heard_s": round(since, 3) if since is not None else None,
        }


def distance_to_goal_m(state: AgentState) -> float | None:
    if state.goal is None:
        return None
    return math.hypot(state.goal[0] - state.pose[0], state.goal[1] - state.pose[1])


@dataclass(slots=True)
class FleetView:
    """Every agent seen so far; an agent whose token went away stays listed as not alive."""

    agents: dict[str, AgentView] = field(default_factory=dict)

    def on_alive(self, agent_id: str, alive: bool) -> None:
        old = self.agents.get(agent_id)
        if old is None:
            self.agents[agent_id] = AgentView(agent_id, alive)
        else:
            self.agents[agent_id] = AgentView(agent_id, alive, old.state, old.heard_s)

    def on_state(self, state: AgentState, now_s: float) -> None:
        old = self.agents.get(state.id)
        # A state is a heartbeat: its sender counts as alive until its token is seen going
        # (a late state after the token went must not revive it; a restart re-declares it).
        alive = True if old is None else old.alive
        self.agents[state.id] = AgentView(state.id, alive, state, now_s)

    def live_ids(self) -> tuple[str, ...]:
        return tuple(sorted(a.id for a in self.agents.values() if a.alive))

    def live(self) -> list[AgentView]:
        return [self.agents[a] for a in self.live_ids()]

    def all(self) -> list[AgentView]:
        return [self.agents[a] for a in sorted(self.agents)]
