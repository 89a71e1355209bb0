"""Other agents as heard over Layer 6: their broadcast states turned into moving discs.

Every agent publishes its state each tick (``zenfleet/agent/<id>/state``: the pose it sensed,
its enables). A controller that wants to know where the others are going gets them as
:class:`Neighbour` values — position extrapolated to the observing tick, velocity from two
successive states, disc radius from the world's slots, and whether the other agent avoids
obstacles itself (its broadcast ``enables.oa``).

Which states count is fixed by the tick, so runs are reproducible: at tick k a neighbour is
the state it broadcast for tick k − 1 (and k − 2 for the velocity). In lockstep only exactly
that state counts — a faster agent's state for tick k may already have arrived, and ignoring
it keeps the in-process and the distributed run identical; in realtime the newest state for
a tick before k counts if it is at most ``max_age_s`` old (world time). A state of tick 0
gives a position but never a velocity (``FIRST_VELOCITY_TICK``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

from zenfleet_protocol.messages import AgentState

__all__ = ["Neighbour", "NeighbourTable", "non_yielding_movers"]

#: States kept per agent: the two a tick needs, plus early arrivals of the next ticks.
_KEPT_PER_AGENT = 4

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
    """The recent broadcast states of the other agents, by id (bounded in size).

    ``max_agents`` bounds how many ids are remembered (a flood of made-up ids cannot grow it
    without limit: the id heard longest ago is forgotten first).
    """

    max_age_s: float = 0.5
    max_agents: int = 4096
    _states: dict[str, list[AgentState]] = field(default_factory=dict)

    def hear(self, state: AgentState) -> None:
        """Remember ``state`` (a duplicate is ignored). A tick before the newest kept one
        means the world was reset (an agent's states arrive in the order it sent them): that
        agent's kept states are of a run that is gone, even those of the same ticks."""
        kept = self._states.pop(state.id, None)
        if kept is None:
            kept = []
            if len(self._states) >= self.max_agents:
                del self._states[next(iter(self._states))]
        if kept and state.tick < kept[-1].tick:
            kept = []
        if all(s.tick != state.tick for s in kept):
            kept.append(state)
            kept.sort(key=lambda s: s.tick)
            del kept[:-_KEPT_PER_AGENT]
        self._states[state.id] = kept  # re-inserted: the dict is ordered by last heard

    def forget(self, agent_id: str) -> None:
        self._states.pop(agent_id, None)

    def missing(self, tick: int, *, expected: Collection[str] = ()) -> frozenset[str]:
        """Who should have broadcast tick ``tick − 1`` by now but has not been heard for it:
        every agent heard for tick ``tick − 2``, and ``expected`` (the world's slots before
        the first states). Lockstep waits for these a moment (the agent service), so a late
        state cannot change the run."""
        heard_before = {
            i for i, kept in self._states.items() if any(s.tick == tick - 2 for s in kept)
        }
        heard_now = {i for i, kept in self._states.items() if any(s.tick == tick - 1 for s in kept)}
        return frozenset((heard_before | set(expected)) - heard_now)

    def at(
        self, tick: int, t_s: float, *, lockstep: bool, radius_of: Callable[[str], float]
    ) -> tuple[Neighbour, ...]:
        """The neighbours at ``tick`` (world time ``t_s``), sorted by id: the order (and so
        every sum a controller makes over them) does not depend on the order the states
        arrived in, which differs between the in-process and the distributed run.

        ``radius_of(id)`` gives each agent's disc radius (m).
        """
        out = []
        for agent_id, kept in self._states.items():
            newest = None
            for s in reversed(kept):
                if s.tick < tick:
                    newest = s
                    break
            if newest is None:
                continue
            age = t_s - newest.t
            if (lockstep and newest.tick != tick - 1) or not 0.0 <= age <= self.max_age_s:
                continue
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
                continue
            out.append(Neighbour(agent_id, x, y, vx, vy, radius_of(agent_id), newest.enables.oa))
        return tuple(sorted(out, key=lambda n: n.id))
