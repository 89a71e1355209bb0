"""Pure bookkeeping of a fleet run for ``zenfleet up``: who arrived, when, and who touched what."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from zenfleet_protocol.messages import AgentState, WorldState


@dataclass(slots=True)
class AgentProgress:
    agent_id: str
    goal: tuple[float, float] | None
    state: AgentState | None = None
    arrived_t_s: float | None = None
    contact_ticks: int = 0
    path_m: float = 0.0
    _last_xy: tuple[float, float] | None = None

    @property
    def status(self) -> str:
        return self.state.status if self.state is not None else "waiting"

    @property
    def distance_to_goal_m(self) -> float | None:
        if self.state is None or self.goal is None:
            return None
        x, y, _ = self.state.pose
        return math.hypot(self.goal[0] - x, self.goal[1] - y)

    def to_dict(self) -> dict[str, Any]:
        pose = list(self.state.pose) if self.state is not None else None
        return {
            "id": self.agent_id,
            "status": self.status,
            "success": self.succeeded,
            "pose": pose,
            "goal": list(self.goal) if self.goal is not None else None,
            "distance_to_goal_m": self.distance_to_goal_m,
            "time_s": self.arrived_t_s,
            "contacts": self.contact_ticks,
            "path_m": round(self.path_m, 4),
        }

    @property
    def succeeded(self) -> bool:
        return self.status == "arrived" and self.contact_ticks == 0


@dataclass(slots=True)
class FleetProgress:
    """Folds agent states and world states into per-agent progress."""

    agents: dict[str, AgentProgress]
    t_s: float = 0.0
    tick: int = -1
    world_states: int = 0
    _contact_pairs: set[tuple[str, str]] = field(default_factory=set)

    @classmethod
    def for_goals(cls, goals: dict[str, tuple[float, float] | None]) -> FleetProgress:
        return cls({agent_id: AgentProgress(agent_id, goal) for agent_id, goal in goals.items()})

    def on_agent_state(self, state: AgentState) -> None:
        progress = self.agents.get(state.id)
        if progress is None:
            return
        progress.state = state
        if state.goal is not None:
            progress.goal = state.goal
        if state.status == "arrived" and progress.arrived_t_s is None:
            progress.arrived_t_s = state.t

    def on_world_state(self, world: WorldState) -> None:
        if world.tick <= self.tick:
            return
        self.tick, self.t_s = world.tick, world.t
        self.world_states += 1
        for agent_id, (x, y, _) in world.agents.items():
            progress = self.agents.get(agent_id)
            if progress is None:
                continue
            if progress._last_xy is not None:
                progress.path_m += math.hypot(x - progress._last_xy[0], y - progress._last_xy[1])
            progress._last_xy = (x, y)
        for agent_id, other in world.contacts:
            if agent_id in self.agents:
                self.agents[agent_id].contact_ticks += 1
            self._contact_pairs.add((agent_id, other))

    @property
    def all_arrived(self) -> bool:
        return all(p.status == "arrived" for p in self.agents.values())

    @property
    def contact_pairs(self) -> list[tuple[str, str]]:
        return sorted(self._contact_pairs)

    def summary(self) -> dict[str, Any]:
        return {
            "tick": self.tick,
            "t_s": self.t_s,
            "success": all(p.succeeded for p in self.agents.values()),
            "agents": [p.to_dict() for p in self.agents.values()],
            "contacts": [list(pair) for pair in self.contact_pairs],
        }
