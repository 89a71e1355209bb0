"""Cells as key expressions: the grid, the cells near a point, and a coverage that follows an
agent with hysteresis."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_protocol.cells import (
    DEFAULT_RADIUS_M,
    CellGrid,
    Coverage,
    cell_size_for,
    margins_for,
)

coords = st.floats(-1e3, 1e3, allow_nan=False)


def test_cell_of_floors_the_point_by_the_side() -> None:
    grid = CellGrid(2.5)
    assert grid.cell_of(0.0, 0.0) == (0, 0)
    assert grid.cell_of(2.49, 2.5) == (0, 1)
    assert grid.cell_of(-0.01, 7.6) == (-1, 3)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_a_cell_side_must_be_a_positive_number(bad: float) -> None:
    with pytest.raises(ValueError, match="cell size"):
        CellGrid(bad)


@given(coords, coords, st.floats(0.0, 30.0), coords, coords)
def test_cells_within_holds_every_point_within_the_reach_and_no_cell_beyond(
    x: float, y: float, reach: float, px: float, py: float
) -> None:
    grid = CellGrid(2.5)
    cells = set(grid.cells_within(x, y, reach))
    assert len(cells) <= grid.span(reach)
    if math.hypot(px - x, py - y) <= reach:
        assert grid.cell_of(px, py) in cells
    for cell in cells:
        assert grid.distance_m(cell, x, y) <= reach * (1 + 1e-9) + 1e-9


def test_a_coverage_adds_ahead_keeps_within_the_exit_margin_and_drops_beyond() -> None:
    grid = CellGrid(1.0)
    coverage = Coverage(grid, radius_m=2.0, enter_m=1.0, exit_m=2.0)
    added, dropped = coverage.update(0.5, 0.5)
    assert dropped == set() and added == set(grid.cells_within(0.5, 0.5, 3.0))
    # 1.5 m to the right: the cells now within 3 m come, those within 4 m stay.
    before = set(coverage.cells)
    added, dropped = coverage.update(2.0, 0.5)
    assert added == set(grid.cells_within(2.0, 0.5, 3.0)) - before
    assert dropped == {c for c in before if grid.distance_m(c, 2.0, 0.5) > 4.0}
    kept = before - dropped
    assert any(grid.distance_m(c, 2.0, 0.5) > 3.0 for c in kept)  # the hysteresis
    assert all(grid.distance_m(c, 2.0, 0.5) <= 4.0 for c in coverage.cells)
    # Far away: everything of before is dropped.
    added, dropped = coverage.update(50.0, 0.5)
    assert coverage.cells == set(grid.cells_within(50.0, 0.5, 3.0))
    assert all(grid.distance_m(c, 50.0, 0.5) > 4.0 for c in dropped)


def test_home_cells_stay_wherever_the_agent_goes() -> None:
    grid = CellGrid(1.0)
    home = frozenset(grid.cells_within(0.5, 0.5, 3.0))
    coverage = Coverage(grid, radius_m=2.0, enter_m=1.0, exit_m=2.0, home=home)
    assert coverage.cells == set(home)
    coverage.update(40.0, 40.0)
    assert home <= coverage.cells


def test_small_moves_change_nothing() -> None:
    coverage = Coverage(CellGrid(1.0), radius_m=2.0, enter_m=1.0, exit_m=2.0)
    coverage.update(0.0, 0.0)
    before = set(coverage.cells)
    assert coverage.update(0.05, 0.05) == (set(), set())
    assert coverage.cells == before


@given(
    st.lists(st.tuples(st.floats(-0.025, 0.025), st.floats(-0.025, 0.025)), max_size=200),
    st.lists(st.tuples(coords, coords), max_size=20),
)
def test_an_agent_moving_a_tick_at_a_time_always_holds_the_cells_within_its_reach(
    steps: list[tuple[float, float]], others: list[tuple[float, float]]
) -> None:
    # 0.025 m a tick: 0.5 m/s at 20 Hz. What a neighbour within the radius plus the margin
    # publishes on is subscribed at every tick (the cells that matter come long before).
    enter, exit_m = margins_for(0.5, 0.05)
    grid = CellGrid(cell_size_for(DEFAULT_RADIUS_M))
    coverage = Coverage(grid, radius_m=DEFAULT_RADIUS_M, enter_m=enter, exit_m=exit_m)
    x = y = 0.0
    coverage.update(x, y)
    for dx, dy in steps:
        x, y = x + dx, y + dy
        coverage.update(x, y)
        for ox, oy in others:
            if math.hypot(ox - x, oy - y) <= DEFAULT_RADIUS_M + 0.9 * enter:
                assert grid.cell_of(ox, oy) in coverage.cells


def test_the_default_sizes() -> None:
    assert cell_size_for(DEFAULT_RADIUS_M) == 2.5
    assert cell_size_for(20.0) == 10.0
    assert margins_for(0.5, 0.05) == (0.5, 0.75)
    assert margins_for(10.0, 0.05) == (2.5, 3.75)
