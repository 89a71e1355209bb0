"""Neighbourhoods as key expressions: the arena cut into square cells that name Zenoh keys.

An agent publishes its :class:`~zenfleet_protocol.messages.NearState` each tick on
``zenfleet/near/<i>/<j>/<id>``, where ``(i, j)`` is the cell under its pose, and subscribes to
``zenfleet/near/<i>/<j>/*`` for the cells near it. Zenoh routes a state only to the agents
subscribed to its cell, so an agent's traffic follows the crowd around it, not the fleet's
size.

Which cells an agent listens to (:class:`Coverage`): every cell within its communication
radius plus a margin (``enter_m``), kept until the cell is more than ``exit_m`` beyond the
radius. A cell is therefore subscribed long before any agent in it comes within the radius:
at the agent's own speed the margin is many ticks, far more than a subscription takes to
reach the router, so crossing a cell border never loses a neighbour; the hysteresis keeps an
agent that drives along a border from declaring and undeclaring the same cell tick after tick.
The exact radius is applied on receipt (``zenfleet_agent.comms.neighbours``), the same in the
in-process bench, so what an agent hears never depends on the cell size.

Pure: no Zenoh here, only geometry.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

__all__ = [
    "DEFAULT_RADIUS_M",
    "MAX_CELLS",
    "MIN_CELL_M",
    "Cell",
    "CellGrid",
    "Coverage",
    "cell_size_for",
    "margins_for",
]

Cell = tuple[int, int]

#: An agent's communication radius when its scenario sets none (m, centre to centre): what the
#: default controller reads of its neighbours reaches 4 m (giving way), and a state is up to
#: half a second old when it is extrapolated to the tick (0.25 m at 0.5 m/s).
DEFAULT_RADIUS_M = 4.5
#: The smallest cell side the default sizing picks (m): finer cells trim only a little of
#: the states an agent hears beyond its radius, and cost subscriptions.
MIN_CELL_M = 2.5
#: The most cells one agent may listen to: beyond, cells too small for the radius would
#: flood the router with subscriptions (the scenario loader refuses such settings).
MAX_CELLS = 1024


def cell_size_for(radius_m: float) -> float:
    """The cell side for agents of communication radius up to ``radius_m``: half the radius,
    never under :data:`MIN_CELL_M` (an agent then listens to at most ~7 × 7 cells)."""
    return max(MIN_CELL_M, 0.5 * radius_m)


def margins_for(max_speed_mps: float, dt_s: float) -> tuple[float, float]:
    """``(enter_m, exit_m)`` of :class:`Coverage` for bodies as fast as ``max_speed_mps`` at a
    tick of ``dt_s``: 0.5 m, and at least five ticks of the fastest body, in; half as far
    again out.

    Why enough: the coverage is redone each time the agent moved a tenth of ``enter_m``, so it
    holds every cell within its radius plus nine tenths of ``enter_m``; an agent that could
    count at the next tick is within the radius plus a tick's travel (the lockstep wait also
    looks two ticks back: four ticks' travel of the two); and a newly added cell is needed
    only after the agent moved nine tenths of ``enter_m`` more — at 0.5 m/s, a second,
    while a subscription takes milliseconds to reach the router."""
    enter = max(0.5, 5.0 * max_speed_mps * dt_s)
    return enter, 1.5 * enter


@dataclass(frozen=True, slots=True)
class CellGrid:
    """Square cells of side ``cell_m`` (m), cell (0, 0) spanning [0, cell_m)² of the world."""

    cell_m: float

    def __post_init__(self) -> None:
        if not (self.cell_m > 0.0 and math.isfinite(self.cell_m)):
            raise ValueError(f"cell size must be a positive number of metres, got {self.cell_m}")

    def cell_of(self, x_m: float, y_m: float) -> Cell:
        """The cell under the point ``(x_m, y_m)``."""
        return (math.floor(x_m / self.cell_m), math.floor(y_m / self.cell_m))

    def distance_m(self, cell: Cell, x_m: float, y_m: float) -> float:
        """How far ``(x_m, y_m)`` is from the nearest point of ``cell`` (0 inside it)."""
        side = self.cell_m
        x0, y0 = cell[0] * side, cell[1] * side
        dx = max(x0 - x_m, 0.0, x_m - (x0 + side))
        dy = max(y0 - y_m, 0.0, y_m - (y0 + side))
        return math.hypot(dx, dy)

    def span(self, reach_m: float) -> int:
        """The most cells :meth:`cells_within` gives for ``reach_m`` (its bounding box's)."""
        across = math.floor(2.0 * (reach_m * (1.0 + 1e-9) + 1e-9) / self.cell_m) + 2
        return across * across

    def cells_within(self, x_m: float, y_m: float, reach_m: float) -> Iterator[Cell]:
        """Every cell with a point within ``reach_m`` of ``(x_m, y_m)`` (a hair more: a point
        on a border, rounded, may fall in the cell beside, and more cells is always safe)."""
        side = self.cell_m
        reach = reach_m * (1.0 + 1e-9) + 1e-9
        i0, i1 = math.floor((x_m - reach) / side) - 1, math.floor((x_m + reach) / side) + 1
        j0, j1 = math.floor((y_m - reach) / side) - 1, math.floor((y_m + reach) / side) + 1
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                if self.distance_m((i, j), x_m, y_m) <= reach:
                    yield (i, j)


@dataclass(slots=True)
class Coverage:
    """The cells one agent listens to, with hysteresis (see the module docstring).

    ``home`` are cells that stay whatever the agent's pose (those around its start: after a
    world reset every agent is back there before any state could re-declare them).
    """

    grid: CellGrid
    radius_m: float
    enter_m: float
    exit_m: float
    home: frozenset[Cell] = frozenset()
    cells: set[Cell] = field(default_factory=set)
    _at: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.enter_m <= self.exit_m:
            raise ValueError("the margins must satisfy 0 <= enter_m <= exit_m")
        self.cells |= self.home

    def update(self, x_m: float, y_m: float) -> tuple[set[Cell], set[Cell]]:
        """Move the coverage to an agent at ``(x_m, y_m)``: the cells to add and to drop.

        An agent that moved less than a tenth of ``enter_m`` since the last change keeps its
        cells (nothing to add or drop yet, and the geometry is not redone every tick): the
        margin left is still nine tenths."""
        if (
            self._at is not None
            and math.hypot(x_m - self._at[0], y_m - self._at[1]) < 0.1 * self.enter_m
        ):
            return set(), set()
        self._at = (x_m, y_m)
        wanted = set(self.grid.cells_within(x_m, y_m, self.radius_m + self.enter_m))
        added = wanted - self.cells
        reach = self.radius_m + self.exit_m
        dropped = {
            c for c in self.cells - wanted - self.home if self.grid.distance_m(c, x_m, y_m) > reach
        }
        self.cells |= added
        self.cells -= dropped
        return added, dropped
