"""Other agents as heard over Layer 6: their near states turned into moving discs.

Every agent publishes a :class:`~zenfleet_protocol.messages.NearState` each tick (the pose it
sensed, its body radius, whether it avoids obstacles) on the key of the cell under it
(:mod:`zenfleet_protocol.cells`), and hears the cells around it. A controller that wants to
know where the others are going gets them as :class:`Neighbour` values — position
extrapolated to the observing tick, velocity from two successive states, disc radius, and
whether the other agent avoids obstacles itself.

Who counts is this agent's communication radius, applied here to what was heard: a state
counts if its pose lies within the radius of this agent's pose at the observing tick (centre
to centre). The cells only decide what reaches the agent, always a superset, so the result is
the same in the in-process bench, which hands every runtime the states of the cells near it.

Which states count is fixed by the tick, so runs are reproducible: at tick k a neighbour is
the state it broadcast for tick k − 1 (and k − 2 for the velocity). In lockstep only exactly
that state counts — a faster agent's state for tick k may already have arrived, and ignoring
it keeps the in-process and the distributed run identical; in realtime the newest state for
a tick before k counts if it is at most ``max_age_s`` old (world time). A state of tick 0
gives a position but never a velocity (``FIRST_VELOCITY_TICK``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field

from zenfleet_protocol.cells import (
    DEFAULT_RADIUS_M,
    MAX_CELLS,
    Cell,
    CellGrid,
    Coverage,
    cell_size_for,
    margins_for,
)
from zenfleet_protocol.messages import NearState, WorldInfo

__all__ = ["Listening", "Near", "Neighbour", "NeighbourTable", "non_yielding_movers"]

#: States kept per agent: the two a tick needs, plus early arrivals of the next ticks.
_KEPT_PER_AGENT = 4
#: An agent whose newest state is this many ticks from the observing tick (before or after:
#: a run before a world reset) is dropped from the table: it can count for no tick near this.
_STALE_TICKS = 16

#: The oldest tick whose state gives a velocity. The states of tick 0 are published while the
#: other agents' subscriptions may still be on their way to the publisher (a sample for which
#: a Zenoh session knows no subscriber yet is not sent), so some agents hear them and some do
#: not; a velocity from them would make a lockstep run differ from the in-process one.
FIRST_VELOCITY_TICK = 1


@dataclass(frozen=True, slots=True)
class Neighbour:
    """Another agent at the observing tick: centre ``(x_m, y_m)``, velocity ``(vx_mps,
    vy_mps)`` (zero when only one state is known), disc ``radius_m``, and ``yields``: whether
    it avoids obstacles itself (``oa`` enabled in its last state)."""

    id: str
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    radius_m: float
    yields: bool


def non_yielding_movers(
    neighbours: Collection[Neighbour],
    *,
    x_m: float,
    y_m: float,
    range_m: float,
    min_speed_mps: float,
    max_speed_mps: float = math.inf,
) -> list[Neighbour]:
    """The neighbours that do not avoid (``yields`` False) within ``range_m`` of ``(x_m, y_m)``
    (centre to centre), moving at ``min_speed_mps`` up to ``max_speed_mps``, in order."""
    return [
        n
        for n in neighbours
        if not n.yields
        and min_speed_mps <= math.hypot(n.vx_mps, n.vy_mps) <= max_speed_mps
        and math.hypot(n.x_m - x_m, n.y_m - y_m) <= range_m
    ]


@dataclass
class NeighbourTable:
    """The recent near states of the other agents, by id (bounded in size).

    Each agent's states are kept by tick, for one run of the world (``NearState.run``): a
    state of a later run replaces them (the world was reset, or restarted), one of an earlier
    run is ignored. So the order in which states arrive never matters: two cells'
    subscriptions may hand one agent's states over out of order. ``max_agents`` bounds how
    many ids are remembered (a flood of made-up ids cannot grow it without limit: the id heard
    longest ago is forgotten first).
    """

    max_age_s: float = 0.5
    max_agents: int = 4096
    _states: dict[str, list[NearState]] = field(default_factory=dict)

    def hear(self, state: NearState) -> None:
        """Remember ``state`` (a duplicate of a tick already kept is ignored)."""
        kept = self._states.pop(state.id, None)
        if kept is None:
            kept = []
            if len(self._states) >= self.max_agents:
                del self._states[next(iter(self._states))]
        if kept and state.run != kept[0].run:
            if state.run < kept[0].run:
                self._states[state.id] = kept  # of a run that is gone
                return
            kept = []
        if all(s.tick != state.tick for s in kept):
            kept.append(state)
            kept.sort(key=lambda s: s.tick)
            del kept[:-_KEPT_PER_AGENT]
        self._states[state.id] = kept  # re-inserted: the dict is ordered by last heard

    def __len__(self) -> int:
        """How many agents the table remembers."""
        return len(self._states)

    def forget(self, agent_id: str) -> None:
        self._states.pop(agent_id, None)

    def _of_run(self, run: int) -> list[tuple[str, list[NearState]]]:
        """The agents heard in ``run``; those heard only in an earlier run are forgotten."""
        gone = [i for i, kept in self._states.items() if kept[0].run < run]
        for agent_id in gone:
            del self._states[agent_id]
        return [(i, kept) for i, kept in self._states.items() if kept[0].run == run]

    def missing(
        self,
        tick: int,
        *,
        run: int,
        near: Near,
        expected: Mapping[str, tuple[float, float]] | None = None,
    ) -> frozenset[str]:
        """Who should have sent tick ``tick − 1`` of ``run`` by now but has not been heard
        for it: every agent heard for tick ``tick − 2`` within ``near``'s reach, and those of
        ``expected`` (ids and where they stand: the world's slots, before the first states)
        within it. Lockstep waits for these a moment (the agent service), so a late state
        cannot change the run; one further away could not count at ``tick``."""
        heard = self._of_run(run)
        heard_before = {
            i
            for i, kept in heard
            for s in kept
            if s.tick == tick - 2 and near.reaches(s.pose[0], s.pose[1])
        }
        for agent_id, (x, y) in (expected or {}).items():
            if near.reaches(x, y):
                heard_before.add(agent_id)
        heard_now = {i for i, kept in heard if any(s.tick == tick - 1 for s in kept)}
        return frozenset(heard_before - heard_now)

    def at(
        self,
        tick: int,
        t_s: float,
        *,
        run: int,
        lockstep: bool,
        x_m: float,
        y_m: float,
        radius_m: float,
    ) -> tuple[Neighbour, ...]:
        """The neighbours at ``tick`` of ``run`` (world time ``t_s``) of an agent at
        ``(x_m, y_m)`` with communication radius ``radius_m``, sorted by id: the order (and so
        every sum a controller makes over them) does not depend on the order the states
        arrived in, which differs between the in-process and the distributed run."""
        out = []
        stale = []
        for agent_id, kept in self._of_run(run):
            if abs(kept[-1].tick - tick) > _STALE_TICKS:
                stale.append(agent_id)
                continue
            neighbour = self._neighbour(kept, tick, t_s, lockstep=lockstep)
            if (
                neighbour is not None
                and math.hypot(neighbour[1].pose[0] - x_m, neighbour[1].pose[1] - y_m) <= radius_m
            ):
                out.append(neighbour[0])
        for agent_id in stale:
            del self._states[agent_id]
        return tuple(sorted(out, key=lambda n: n.id))

    def _neighbour(
        self, kept: list[NearState], tick: int, t_s: float, *, lockstep: bool
    ) -> tuple[Neighbour, NearState] | None:
        """The neighbour one agent's kept states make at ``tick``, and the state it is from."""
        newest = None
        for s in reversed(kept):
            if s.tick < tick:
                newest = s
                break
        if newest is None:
            return None
        age = t_s - newest.t
        if (lockstep and newest.tick != tick - 1) or not 0.0 <= age <= self.max_age_s:
            return None
        vx = vy = 0.0
        for s in kept:
            if s.tick == newest.tick - 1 and s.tick >= FIRST_VELOCITY_TICK:
                span = newest.t - s.t
                if 0.0 < span <= self.max_age_s:
                    vx = (newest.pose[0] - s.pose[0]) / span
                    vy = (newest.pose[1] - s.pose[1]) / span
                break
        x = newest.pose[0] + vx * age
        y = newest.pose[1] + vy * age
        if not all(math.isfinite(v) for v in (x, y, vx, vy)):
            return None
        return Neighbour(newest.id, x, y, vx, vy, newest.radius, newest.oa), newest


@dataclass(frozen=True, slots=True)
class Near:
    """Who could count at a tick: within ``reach_m`` of ``(x_m, y_m)``."""

    x_m: float
    y_m: float
    reach_m: float

    def reaches(self, x_m: float, y_m: float) -> bool:
        return math.hypot(x_m - self.x_m, y_m - self.y_m) <= self.reach_m


@dataclass(frozen=True, slots=True)
class Listening:
    """Whom one agent hears, from its world's info: its communication ``radius_m``, the cell
    ``grid``, the coverage margins, its ``home`` cells (those around its start) and
    ``step_m``, the most any body moves in a tick; or ``everything`` when the world's cells
    are too small for the radius to listen cell by cell (every near state is then heard, and
    the radius still applied)."""

    grid: CellGrid
    radius_m: float
    enter_m: float
    exit_m: float
    home: frozenset[Cell]
    step_m: float
    everything: bool = False

    @classmethod
    def from_info(cls, info: WorldInfo, agent_id: str) -> Listening:
        """The listening of ``agent_id``'s slot in ``info`` (KeyError if it has none)."""
        slot = info.agents[agent_id]
        radius = slot.comm_radius if slot.comm_radius is not None else DEFAULT_RADIUS_M
        grid = CellGrid(info.comm_cell if info.comm_cell is not None else cell_size_for(radius))
        speed = max(s.body.max_wheel_speed for s in info.agents.values())
        enter, exit_m = margins_for(speed, info.dt)
        step = speed * info.dt
        if grid.span(radius + exit_m) > MAX_CELLS:
            return cls(grid, radius, enter, exit_m, frozenset(), step, everything=True)
        x, y, _ = slot.start
        home = frozenset(grid.cells_within(x, y, radius + enter))
        return cls(grid, radius, enter, exit_m, home, step)

    def coverage(self) -> Coverage:
        """A new coverage: the home cells, moved with the agent by :meth:`Coverage.update`."""
        return Coverage(self.grid, self.radius_m, self.enter_m, self.exit_m, home=self.home)

    def near(self, x_m: float, y_m: float) -> Near:
        """Who could count at a tick for an agent then at ``(x_m, y_m)``, judged by the states
        of two ticks before (see :meth:`NeighbourTable.missing`): its radius, and the distance
        two bodies can close in the tick between."""
        return Near(x_m, y_m, self.radius_m + 2.0 * self.step_m)
