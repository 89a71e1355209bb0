"""Pure bookkeeping of a fleet run for ``zenfleet up``: who arrived, when, and who touched what.

What the summary says is a function of the run's ticks, not of the order in which the world's
and the agents' streams happen to arrive. A world state is held until it can be *folded*:
once every agent that has sent a state has sent its state of that tick, or a later world
state has come (in lockstep the world makes tick k + 1 only from every agent's wheels of k,
and each agent sends its state before its wheels), or it has waited ``hold_s``. The run ends
at the first folded tick at which every goal is reached, or whose time reaches ``end_t_s``;
poses, paths and contacts are those of that tick, each agent's status its newest as of it.
So two lockstep runs of one scenario give the same summary. States an agent sends before its
first sensor packet (``no-world``, tick 0) do not count as its state of a tick. A world whose
ticks go back (restarted or reset) starts the bookkeeping over: the summary is of the run
since then, and says how many times that happened (``world_restarts``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from zenfleet_protocol.messages import AgentState, WorldState

#: At most this many of an agent's states are kept to read its status as of the folded tick
#: (those after it, and the newest one up to it: a bound only if folding stalls).
RECENT_STATES = 65_536


@dataclass(slots=True)
class AgentProgress:
    """One agent's progress. ``state`` is its newest state (the live display); ``pose``,
    ``path_m`` and ``contact_ticks`` are as of the last folded world tick; ``arrived_tick``
    and ``arrived_t_s`` are of its first ``arrived`` state for its current goal."""

    agent_id: str
    goal: tuple[float, float] | None
    state: AgentState | None = None
    arrived_tick: int | None = None
    arrived_t_s: float | None = None
    contact_ticks: int = 0
    path_m: float = 0.0
    pose: tuple[float, float, float] | None = None
    _recent: deque[AgentState] = field(default_factory=lambda: deque(maxlen=RECENT_STATES))

    @property
    def status(self) -> str:
        return self.state.status if self.state is not None else "waiting"

    def status_at(self, tick: int) -> str:
        """The status of its newest state of ``tick`` or before ("waiting" if none)."""
        for state in reversed(self._recent):
            if state.tick <= tick:
                return state.status
        return "waiting"

    @property
    def distance_to_goal_m(self) -> float | None:
        """From its newest state's pose (the live display)."""
        if self.state is None or self.goal is None:
            return None
        x, y, _ = self.state.pose
        return math.hypot(self.goal[0] - x, self.goal[1] - y)

    def arrived_by(self, tick: int) -> bool:
        return self.arrived_tick is not None and self.arrived_tick <= tick

    def succeeded_by(self, tick: int) -> bool:
        """No contact, and its goal (if it has one) reached by ``tick``."""
        return self.contact_ticks == 0 and (self.goal is None or self.arrived_by(tick))

    def to_dict(self, tick: int) -> dict[str, Any]:
        """The summary's object for this agent as of the folded ``tick``."""
        distance = None
        if self.pose is not None and self.goal is not None:
            distance = round(
                math.hypot(self.goal[0] - self.pose[0], self.goal[1] - self.pose[1]), 4
            )
        return {
            "id": self.agent_id,
            "status": self.status_at(tick),
            "success": self.succeeded_by(tick),
            "pose": list(self.pose) if self.pose is not None else None,
            "goal": list(self.goal) if self.goal is not None else None,
            "distance_to_goal_m": distance,
            "time_s": (
                round(self.arrived_t_s, 6)
                if self.arrived_t_s is not None and self.arrived_by(tick)
                else None
            ),
            "contacts": self.contact_ticks,
            "path_m": round(self.path_m, 4),
        }


@dataclass(slots=True)
class FleetProgress:
    """Folds agent states and world states into per-agent progress (see the module docstring).

    ``tick`` / ``t_s`` are those of the last folded world state (-1 / 0 before the first);
    ``ended`` says why folding stopped: ``"goals"`` (every agent with a goal reached it, and at
    least one has one) or ``"duration"`` (``t_s`` reached ``end_t_s``); None while running.
    """

    agents: dict[str, AgentProgress]
    end_t_s: float = math.inf
    hold_s: float = 5.0
    t_s: float = 0.0
    tick: int = -1
    world_states: int = 0
    world_restarts: int = 0
    ended: str | None = None
    _pending: deque[tuple[float, WorldState]] = field(default_factory=deque)
    _contact_pairs: set[tuple[str, str]] = field(default_factory=set)
    _last_xy: dict[str, tuple[float, float]] = field(default_factory=dict)

    @classmethod
    def for_goals(
        cls, goals: dict[str, tuple[float, float] | None], *, end_t_s: float = math.inf
    ) -> FleetProgress:
        agents = {agent_id: AgentProgress(agent_id, goal) for agent_id, goal in goals.items()}
        return cls(agents, end_t_s=end_t_s)

    def on_agent_state(self, state: AgentState) -> None:
        progress = self.agents.get(state.id)
        if progress is None:
            return
        progress.state = state
        progress._recent.append(state)
        if state.goal is not None and state.goal != progress.goal:
            # A new goal (an operator's goto) needs a new arrival. A state without one (an
            # agent before its world info, a layer letting go) keeps the goal it had.
            progress.goal = state.goal
            progress.arrived_tick = progress.arrived_t_s = None
        if (
            state.status == "arrived"
            and progress.goal is not None
            and progress.arrived_tick is None
        ):
            progress.arrived_tick, progress.arrived_t_s = state.tick, state.t

    def on_world_state(self, world: WorldState, now_s: float) -> None:
        """Hold ``world`` (received at ``now_s``, any monotonic clock) until it can be folded;
        a tick before the newest one is a restarted world (one repeated is a paused one)."""
        newest = self._pending[-1][1].tick if self._pending else self.tick
        if world.tick < newest and self.ended is None:
            self._restart()
        elif world.tick == newest:
            return
        self._pending.append((now_s, world))

    def _restart(self) -> None:
        self.world_restarts += 1
        self.tick, self.t_s = -1, 0.0
        self._pending.clear()
        self._contact_pairs.clear()
        self._last_xy.clear()
        for p in self.agents.values():
            p.arrived_tick = p.arrived_t_s = p.pose = None
            p.contact_ticks, p.path_m = 0, 0.0
            p._recent.clear()

    def advance(self, now_s: float) -> None:
        """Fold every held world state that can be folded, in tick order, until the run ends."""
        while self._pending and self.ended is None:
            received_s, world = self._pending[0]
            later = len(self._pending) > 1
            if not (later or self._states_reached(world.tick) or now_s - received_s >= self.hold_s):
                return
            self._pending.popleft()
            self._fold(world)
            if self._goals_reached(world.tick):
                self.ended = "goals"
            elif world.t >= self.end_t_s:
                self.ended = "duration"

    def _states_reached(self, tick: int) -> bool:
        heard = [
            p.state.tick
            for p in self.agents.values()
            if p.state is not None and p.state.status != "no-world"
        ]
        return bool(heard) and min(heard) >= tick

    def _goals_reached(self, tick: int) -> bool:
        with_goal = [p for p in self.agents.values() if p.goal is not None]
        return bool(with_goal) and all(p.arrived_by(tick) for p in with_goal)

    def _fold(self, world: WorldState) -> None:
        self.tick, self.t_s = world.tick, world.t
        self.world_states += 1
        for p in self.agents.values():  # keep the newest state up to this tick, and later ones
            while len(p._recent) > 1 and p._recent[1].tick <= world.tick:
                p._recent.popleft()
        for agent_id, pose in world.agents.items():
            progress = self.agents.get(agent_id)
            if progress is None:
                continue
            x, y, _ = pose
            last = self._last_xy.get(agent_id)
            if last is not None:
                progress.path_m += math.hypot(x - last[0], y - last[1])
            self._last_xy[agent_id] = (x, y)
            progress.pose = pose
        for agent_id, other in world.contacts:
            if agent_id in self.agents:
                self.agents[agent_id].contact_ticks += 1
            self._contact_pairs.add((agent_id, other))

    @property
    def contact_pairs(self) -> list[tuple[str, str]]:
        return sorted(self._contact_pairs)

    def summary(self) -> dict[str, Any]:
        """As of the last folded tick: ``success`` is every agent's (no contact, and its goal,
        if it has one, reached)."""
        return {
            "tick": self.tick,
            "t_s": round(self.t_s, 6),
            "success": all(p.succeeded_by(self.tick) for p in self.agents.values()),
            "agents": [p.to_dict(self.tick) for p in self.agents.values()],
            "contacts": [list(pair) for pair in self.contact_pairs],
            "world_restarts": self.world_restarts,
        }
