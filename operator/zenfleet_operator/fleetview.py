"""The operator's picture of the fleet, folded from liveliness and state messages (pure).

Times are the operator's own monotonic clock in seconds (``now_s``), so "seconds since last
heard" never depends on the agents' clocks.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Final

from zenfleet_protocol.messages import AgentState

#: An agent publishes its state at least every 0.1 s (its heartbeat, even without a world):
#: one alive but unheard for 3 s is stuck (a frozen or wedged loop keeps its liveliness token
#: until its session's lease runs out, or for good). Not less: a healthy agent's loop may
#: block up to ~1.1 s asking for the world info, and a loaded host delays states.
SILENT_AFTER_S: Final = 3.0


@dataclass(frozen=True, slots=True)
class AgentView:
    """One agent as the operator sees it: ``alive`` (its liveliness token exists), its newest
    ``state`` (None until one arrived), when that was heard (``heard_s``) and when the agent
    was first seen (``seen_s``; both operator clock)."""

    id: str
    alive: bool
    state: AgentState | None = None
    heard_s: float | None = None
    seen_s: float | None = None

    def since_heard_s(self, now_s: float) -> float | None:
        return None if self.heard_s is None else max(0.0, now_s - self.heard_s)

    def silent_s(self, now_s: float, after_s: float = SILENT_AFTER_S) -> float | None:
        """How long an alive agent has not been heard (counted from when its token came, if
        that is later), once that exceeds ``after_s``; else None."""
        times = [t for t in (self.heard_s, self.seen_s) if t is not None]
        last = max(times, default=None)
        if not self.alive or last is None or now_s - last <= after_s:
            return None
        return now_s - last

    @property
    def status(self) -> str:
        if self.state is not None:
            return self.state.status
        return "joining" if self.alive else "gone"

    def to_json(self, now_s: float, silent_after_s: float = SILENT_AFTER_S) -> dict[str, Any]:
        """The object of ``operator fleet --json`` (contract: id, status, pose, goal, …);
        ``silent``: see :meth:`silent_s`."""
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
            "layers": dict(s.layers) if s else None,
            "last_heard_s": round(since, 3) if since is not None else None,
            "silent": self.silent_s(now_s, silent_after_s) is not None,
        }


def natural_key(agent_id: str) -> tuple[tuple[int, int | str], ...]:
    """Sort key putting ``j2`` before ``j10``: runs of digits compare as numbers."""
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part)
        for part in re.split(r"(\d+)", agent_id)
        if part
    )


def distance_to_goal_m(state: AgentState) -> float | None:
    if state.goal is None:
        return None
    return math.hypot(state.goal[0] - state.pose[0], state.goal[1] - state.pose[1])


@dataclass(slots=True)
class FleetView:
    """Every agent seen so far; an agent whose token went away stays listed as not alive."""

    agents: dict[str, AgentView] = field(default_factory=dict)

    def on_alive(self, agent_id: str, alive: bool, now_s: float) -> None:
        old = self.agents.get(agent_id)
        if old is None:
            self.agents[agent_id] = AgentView(agent_id, alive, seen_s=now_s)
        else:
            seen = now_s if alive and not old.alive else old.seen_s  # a restart: seen anew
            self.agents[agent_id] = AgentView(agent_id, alive, old.state, old.heard_s, seen)

    def on_state(self, state: AgentState, now_s: float) -> None:
        old = self.agents.get(state.id)
        # A state is a heartbeat: its sender counts as alive until its token is seen going
        # (a late state after the token went must not revive it; a restart re-declares it).
        alive = True if old is None else old.alive
        seen = now_s if old is None else old.seen_s
        self.agents[state.id] = AgentView(state.id, alive, state, now_s, seen)

    def live_ids(self) -> tuple[str, ...]:
        return tuple(sorted((a.id for a in self.agents.values() if a.alive), key=natural_key))

    def live(self) -> list[AgentView]:
        return [self.agents[a] for a in self.live_ids()]

    def all(self) -> list[AgentView]:
        return [self.agents[a] for a in sorted(self.agents, key=natural_key)]


@dataclass(slots=True)
class SilenceWatch:
    """Which live agents of ``view`` went silent (:meth:`AgentView.silent_s`), or were heard
    again, since the last :meth:`changes`; an agent whose token went is dropped unreported."""

    view: FleetView
    _silent: set[str] = field(default_factory=set)

    def changes(self, now_s: float) -> list[tuple[str, float | None]]:
        """``(id, seconds silent)`` for each agent gone silent, ``(id, None)`` for each heard
        again, in id order."""
        out: list[tuple[str, float | None]] = []
        for agent in self.view.all():
            silent = agent.silent_s(now_s)
            was = agent.id in self._silent
            if not agent.alive:
                self._silent.discard(agent.id)
            elif silent is not None and not was:
                self._silent.add(agent.id)
                out.append((agent.id, silent))
            elif silent is None and was:
                self._silent.discard(agent.id)
                out.append((agent.id, None))
        return out
