"""Pure bookkeeping of a fleet run for ``zenfleet up``: who arrived, when, and who touched what.

It reads the world's states (poses, contacts, its timing) and the agents' events (status
changes, arrivals, goals given), never the agents' per-tick states: the events say everything
the summary needs at a small fraction of the traffic, so the launcher stays cheap at a
hundred agents.

What the summary says is a function of the run's ticks, not of the order in which the streams
happen to arrive. A world state is held until it can be *folded*: once a later world state has
come (an agent publishes a tick's events before its wheels, and a lockstep world makes tick
k + 1 only from every agent's wheels of k, so every event of tick k is in by then), or it has
waited ``hold_s``. The run ends at the first folded tick at which every goal is reached, or
whose time reaches ``end_t_s``; poses, paths and contacts are those of that tick, each agent's
status its newest as of it. So two lockstep runs of one scenario give the same summary. A
world whose ticks go back (restarted or reset) starts the bookkeeping over: the summary is of
the run since then, and says how many times that happened (``world_restarts``).

An agent's goal is its scenario's until a ``goto`` (a ``command`` event) or a resume from its
memory (``resumed``) changes it, which needs a new arrival; an arrival reported for another
goal (a user layer's) counts for that goal.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from zenfleet_protocol.messages import AgentEvent, TickTiming, WorldState

#: At most this many of an agent's status changes are kept to read its status as of the
#: folded tick (those after it, and the newest one up to it: a bound only if folding stalls).
RECENT_STATUSES = 65_536
#: The status of an agent whose first status change has not come yet.
WAITING = "waiting"

Point = tuple[float, float]


def shown_status(status: str, tick: int) -> str:
    """What the launcher shows of a status an agent took at ``tick``: ``no-world`` at tick 0
    is its state before its first sensor packet (a lockstep start waits for every slot), so
    :data:`WAITING`, not a failure; any other status as it is."""
    return WAITING if status == "no-world" and tick == 0 else status


@dataclass(slots=True)
class AgentProgress:
    """One agent's progress. ``status`` is its newest (the live display); ``pose``, ``path_m``
    and ``contact_ticks`` are as of the last folded world tick, ``live_pose`` as of the newest
    world state; ``arrived_tick`` and ``arrived_t_s`` are of its first arrival at its current
    goal."""

    agent_id: str
    goal: Point | None
    status: str = WAITING
    arrived_tick: int | None = None
    arrived_t_s: float | None = None
    contact_ticks: int = 0
    path_m: float = 0.0
    pose: tuple[float, float, float] | None = None
    live_pose: tuple[float, float, float] | None = None
    _statuses: deque[tuple[int, str]] = field(default_factory=lambda: deque(maxlen=RECENT_STATUSES))

    def status_at(self, tick: int) -> str:
        """Its status as of ``tick`` ("waiting" before its first status change)."""
        for at, status in reversed(self._statuses):
            if at <= tick:
                return status
        return WAITING

    @property
    def distance_to_goal_m(self) -> float | None:
        """From its pose in the newest world state (the live display)."""
        if self.live_pose is None or self.goal is None:
            return None
        x, y, _ = self.live_pose
        return math.hypot(self.goal[0] - x, self.goal[1] - y)

    def arrived_by(self, tick: int) -> bool:
        return self.arrived_tick is not None and self.arrived_tick <= tick

    def succeeded_by(self, tick: int) -> bool:
        """No contact, and its goal (if it has one) reached by ``tick``."""
        return self.contact_ticks == 0 and (self.goal is None or self.arrived_by(tick))

    def on_event(self, event: AgentEvent) -> None:
        data = event.data
        if event.kind == "status" and isinstance(data.get("to"), str):
            self.status = shown_status(data["to"], event.tick)
            self._statuses.append((event.tick, self.status))
        elif event.kind == "goal_reached":
            goal = _point(data.get("goal"))
            if goal is not None and goal != self.goal:
                self._new_goal(goal)
            if self.arrived_tick is None:
                self.arrived_tick, self.arrived_t_s = event.tick, event.t
        elif event.kind == "command" and data.get("verb") == "goto" and data.get("ok") is True:
            args = data.get("args")
            goal = _point([args.get("x"), args.get("y")]) if isinstance(args, dict) else None
            if goal is not None and goal != self.goal:
                self._new_goal(goal)
        elif event.kind == "resumed":
            goal = _point(data.get("goal"))
            if goal is not None and goal != self.goal:
                self._new_goal(goal)

    def _new_goal(self, goal: Point) -> None:
        self.goal = goal
        self.arrived_tick = self.arrived_t_s = None

    def fold(self, tick: int) -> None:
        """Keep the newest status up to ``tick``, and the later ones."""
        statuses = self._statuses
        while len(statuses) > 1 and statuses[1][0] <= tick:
            statuses.popleft()

    def restart(self) -> None:
        self.arrived_tick = self.arrived_t_s = self.pose = None
        self.contact_ticks, self.path_m = 0, 0.0
        self._statuses.clear()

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


def _point(value: object) -> Point | None:
    """``[x, y]`` of finite numbers as a point, else None (an event's data is free-form)."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        return None
    x, y = value
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (x, y)):
        return None
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    return (float(x), float(y))


@dataclass(slots=True)
class FleetProgress:
    """Folds world states and agent events into per-agent progress (see the module docstring).

    ``tick`` / ``t_s`` are those of the last folded world state (-1 / 0 before the first);
    ``ended`` says why folding stopped: ``"goals"`` (every agent with a goal reached it, and at
    least one has one) or ``"duration"`` (``t_s`` reached ``end_t_s``); None while running.
    ``timing`` is the newest world state's (how well the world keeps time).
    """

    agents: dict[str, AgentProgress]
    end_t_s: float = math.inf
    hold_s: float = 5.0
    t_s: float = 0.0
    tick: int = -1
    world_states: int = 0
    world_restarts: int = 0
    ended: str | None = None
    timing: TickTiming | None = None
    _pending: deque[tuple[float, WorldState]] = field(default_factory=deque)
    _contact_pairs: set[tuple[str, str]] = field(default_factory=set)
    _last_xy: dict[str, tuple[float, float]] = field(default_factory=dict)

    @classmethod
    def for_goals(
        cls, goals: dict[str, Point | None], *, end_t_s: float = math.inf
    ) -> FleetProgress:
        agents = {agent_id: AgentProgress(agent_id, goal) for agent_id, goal in goals.items()}
        return cls(agents, end_t_s=end_t_s)

    def on_agent_event(self, agent_id: str, event: AgentEvent) -> None:
        progress = self.agents.get(agent_id)
        if progress is not None:
            progress.on_event(event)

    def on_world_state(self, world: WorldState, now_s: float) -> None:
        """Hold ``world`` (received at ``now_s``, any monotonic clock) until it can be folded;
        a tick before the newest one is a restarted world (one repeated is a paused one)."""
        newest = self._pending[-1][1].tick if self._pending else self.tick
        if world.tick < newest and self.ended is None:
            self._restart()
        elif world.tick == newest:
            return
        self._pending.append((now_s, world))
        if world.timing is not None:
            self.timing = world.timing
        for agent_id, pose in world.agents.items():
            progress = self.agents.get(agent_id)
            if progress is not None:
                progress.live_pose = pose

    def _restart(self) -> None:
        self.world_restarts += 1
        self.tick, self.t_s = -1, 0.0
        self._pending.clear()
        self._contact_pairs.clear()
        self._last_xy.clear()
        for p in self.agents.values():
            p.restart()

    def advance(self, now_s: float) -> None:
        """Fold every held world state that can be folded, in tick order, until the run ends."""
        while self._pending and self.ended is None:
            received_s, world = self._pending[0]
            if len(self._pending) == 1 and now_s - received_s < self.hold_s:
                return
            self._pending.popleft()
            self._fold(world)
            if self._goals_reached(world.tick):
                self.ended = "goals"
            elif world.t >= self.end_t_s:
                self.ended = "duration"

    def _goals_reached(self, tick: int) -> bool:
        with_goal = [p for p in self.agents.values() if p.goal is not None]
        return bool(with_goal) and all(p.arrived_by(tick) for p in with_goal)

    def _fold(self, world: WorldState) -> None:
        self.tick, self.t_s = world.tick, world.t
        self.world_states += 1
        for p in self.agents.values():
            p.fold(world.tick)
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

    def counts(self) -> dict[str, int]:
        """How many agents are in each status now (the live display of a large fleet)."""
        counts: dict[str, int] = {}
        for p in self.agents.values():
            counts[p.status] = counts.get(p.status, 0) + 1
        return dict(sorted(counts.items()))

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
