"""Layer-6 neighbours: which near state counts at a tick, velocities, the radius, bounds."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from message_fixtures import near_state
from zenfleet_agent.comms.neighbours import (
    Listening,
    Near,
    Neighbour,
    NeighbourTable,
    non_yielding_movers,
)
from zenfleet_protocol.cells import DEFAULT_RADIUS_M, MAX_CELLS
from zenfleet_protocol.messages import NearState, WorldInfo

DT = 0.05
#: Where the observing agent stands, and how far it hears: every test neighbour is in reach
#: unless a test says otherwise.
HERE = {"run": 0, "x_m": 0.0, "y_m": 1.0, "radius_m": 100.0}


def state(
    agent_id: str, tick: int, x: float, *, oa: bool = False, y: float = 1.0, run: int = 0
) -> NearState:
    radius = {"m1": 0.2, "m2": 0.3}.get(agent_id, 0.1)
    near = near_state(agent_id, tick, (x, y, 0.0), oa=oa, radius_m=radius, dt_s=DT)
    return dataclasses.replace(near, run=run)


def test_lockstep_uses_exactly_the_state_of_the_tick_before_and_its_predecessor() -> None:
    table = NeighbourTable()
    for tick, x in [(3, 1.00), (4, 1.02), (5, 1.04), (6, 1.10)]:  # tick 6 arrived early
        table.hear(state("m1", tick, x))
    (n,) = table.at(6, 6 * DT, lockstep=True, **HERE)
    # State 5 at x = 1.04, velocity from 4 -> 5 (0.4 m/s), extrapolated one tick to t(6).
    assert n.vx_mps == pytest.approx(0.4) and n.vy_mps == pytest.approx(0.0)
    assert n.x_m == pytest.approx(1.04 + 0.4 * DT) and n.y_m == 1.0
    assert (n.id, n.radius_m, n.yields) == ("m1", 0.2, False)


def test_lockstep_without_the_state_of_the_tick_before_hears_nobody() -> None:
    table = NeighbourTable()
    table.hear(state("m1", 3, 1.0))
    assert table.at(5, 5 * DT, lockstep=True, **HERE) == ()
    # Realtime takes the newest earlier state while it is young enough.
    (n,) = table.at(5, 5 * DT, lockstep=False, **HERE)
    assert n.x_m == 1.0 and n.vx_mps == 0.0  # one state: no velocity
    assert table.at(20, 20 * DT, lockstep=False, **HERE) == ()  # 0.85 s old


def test_one_state_gives_no_velocity_and_yielding_comes_from_the_broadcast_oa() -> None:
    table = NeighbourTable()
    table.hear(state("m2", 9, 2.0, oa=True))
    (n,) = table.at(10, 10 * DT, lockstep=True, **HERE)
    assert (n.x_m, n.vx_mps, n.yields, n.radius_m) == (2.0, 0.0, True, 0.3)


def test_duplicates_are_ignored_and_only_a_few_states_per_agent_are_kept() -> None:
    table = NeighbourTable()
    table.hear(state("m1", 4, 1.0))
    table.hear(state("m1", 4, 9.0))  # a heartbeat repeating tick 4: the first one stays
    (n,) = table.at(5, 5 * DT, lockstep=True, **HERE)
    assert n.x_m == 1.0
    for tick in range(5, 30):
        table.hear(state("m1", tick, 1.0 + tick))
    assert len(table.at(30, 30 * DT, lockstep=True, **HERE)) == 1
    assert table.at(5, 5 * DT, lockstep=True, **HERE) == ()  # tick 4 forgotten


@pytest.mark.parametrize("before", [range(500, 504), range(3)], ids=["late", "early"])
def test_after_a_world_reset_the_states_of_the_new_run_count(before: range) -> None:
    # Reset early, the old run's ticks are the new run's: its states there were not the
    # same (here the old run's mover was at x = 5), and the new ones must replace them.
    table = NeighbourTable()
    for tick in before:
        table.hear(state("m1", tick, 5.0, run=7))
    for tick, x in [(0, 1.0), (1, 1.0), (2, 1.02)]:  # the world went back to its start
        table.hear(state("m1", tick, x, run=8))
    table.hear(state("m1", before[-1], 5.0, run=7))  # late, of the run that is gone: ignored
    (n,) = table.at(3, 3 * DT, lockstep=True, **{**HERE, "run": 8})
    assert n.x_m == pytest.approx(1.02 + 0.4 * DT) and n.vx_mps == pytest.approx(0.4)
    assert table.missing(3, run=8, near=Near(0.0, 1.0, 100.0)) == frozenset()
    assert table.at(3, 3 * DT, lockstep=True, **{**HERE, "run": 7}) == ()  # the run before


def test_the_order_states_arrive_in_does_not_matter() -> None:
    # Two cells' subscriptions may hand one agent's states over out of order.
    states = [state("m1", tick, 1.0 + 0.02 * tick) for tick in range(3, 7)]
    heard = []
    for order in (states, states[::-1], [states[2], states[0], states[3], states[1]]):
        table = NeighbourTable()
        for s in order:
            table.hear(s)
        heard.append(table.at(6, 6 * DT, lockstep=True, **HERE))
    assert heard[0] == heard[1] == heard[2] and len(heard[0]) == 1
    assert heard[0][0].vx_mps == pytest.approx(0.4)


def test_the_table_is_bounded_forgetting_the_agent_heard_longest_ago() -> None:
    table = NeighbourTable(max_agents=3)
    for i in range(5):
        table.hear(state(f"a{i}", 1, float(i)))
    table.hear(state("a2", 1, 2.0))
    heard = {n.id for n in table.at(2, 2 * DT, lockstep=True, **HERE)}
    assert heard == {"a2", "a3", "a4"}
    table.forget("a3")
    assert {n.id for n in table.at(2, 2 * DT, lockstep=True, **HERE)} == {"a2", "a4"}


def test_missing_names_who_was_heard_the_tick_before_but_not_for_the_last_tick() -> None:
    table = NeighbourTable()
    near = Near(0.0, 1.0, 100.0)
    table.hear(state("m1", 3, 1.0))
    table.hear(state("m2", 3, 2.0))
    table.hear(state("m1", 4, 1.1))
    assert table.missing(5, run=0, near=near) == {"m2"}  # m1 sent tick 4, m2 only tick 3
    assert table.missing(5, run=0, near=near, expected={"s9": (3.0, 1.0)}) == {"m2", "s9"}
    table.hear(state("m2", 4, 2.0))
    assert table.missing(5, run=0, near=near) == frozenset()
    assert (
        table.missing(7, run=0, near=near) == frozenset()
    )  # nobody heard for tick 5: nobody to wait


def test_missing_waits_only_for_those_that_could_count() -> None:
    # m2 stood 6 m away: out of reach, its silence changes nothing (it may have left the
    # cells this agent hears), so the agent does not wait for it.
    table = NeighbourTable()
    table.hear(state("m1", 3, 1.0))
    table.hear(state("m2", 3, 6.0))
    near = Near(0.0, 1.0, 5.05)
    assert table.missing(5, run=0, near=near) == {"m1"}
    far_slot = {"s1": (0.5, 1.0), "s2": (9.0, 1.0)}
    assert table.missing(5, run=0, near=near, expected=far_slot) == {"m1", "s1"}


def test_the_neighbours_come_sorted_by_id_whatever_order_their_states_arrived_in() -> None:
    # The controller sums over them (L1's foresight points): the in-process and the
    # distributed run hear the same states in different orders and must give the same bits.
    heard = [state("m2", 4, 2.0), state("a1", 4, 1.0), state("m1", 4, 3.0)]
    seen = []
    for order in (heard, heard[::-1], heard[1:] + heard[:1]):
        table = NeighbourTable()
        for s in order:
            table.hear(s)
        seen.append(table.at(5, 5 * DT, lockstep=True, **HERE))
    assert [n.id for n in seen[0]] == ["a1", "m1", "m2"]
    assert seen[0] == seen[1] == seen[2]


def test_the_state_of_tick_0_gives_a_position_but_never_a_velocity() -> None:
    # Tick 0's states may reach some agents and not others (published while subscriptions
    # are still propagating), so no velocity comes from them, in-process or distributed.
    table = NeighbourTable()
    for tick, x in [(0, 1.0), (1, 1.02), (2, 1.04)]:
        table.hear(state("m1", tick, x))
    (at_2,) = table.at(2, 2 * DT, lockstep=True, **HERE)
    assert at_2.x_m == 1.02 and at_2.vx_mps == 0.0
    (at_3,) = table.at(3, 3 * DT, lockstep=True, **HERE)
    assert at_3.vx_mps == pytest.approx(0.4)


def test_non_yielding_movers_are_those_that_do_not_avoid_near_enough_and_in_the_speed_band() -> (
    None
):
    def n(agent_id: str, x: float, vy: float, *, yields: bool = False) -> Neighbour:
        return Neighbour(agent_id, x, 0.0, 0.0, vy, 0.2, yields)

    heard = [
        n("kept", 1.0, 0.3),
        n("reactive", 1.0, 0.3, yields=True),
        n("far", 5.0, 0.3),
        n("parked", 1.0, 0.01),
        n("too-fast", 1.0, 20.0),
        n("at-the-edge", 3.0, 10.0),
    ]
    chosen = non_yielding_movers(
        heard, x_m=0.0, y_m=0.0, range_m=3.0, min_speed_mps=0.05, max_speed_mps=10.0
    )
    assert [m.id for m in chosen] == ["kept", "at-the-edge"]
    unbounded = non_yielding_movers(heard, x_m=0.0, y_m=0.0, range_m=3.0, min_speed_mps=0.05)
    assert [m.id for m in unbounded] == ["kept", "too-fast", "at-the-edge"]


def test_only_states_within_the_radius_of_the_observer_count() -> None:
    table = NeighbourTable()
    for agent_id, x in [("in", 4.0), ("edge", 5.0), ("out", 5.001)]:
        table.hear(state(agent_id, 4, x, y=0.0))
    heard = table.at(5, 5 * DT, run=0, lockstep=True, x_m=0.0, y_m=0.0, radius_m=5.0)
    assert [n.id for n in heard] == ["edge", "in"]  # centre to centre, the edge included
    moved = table.at(5, 5 * DT, run=0, lockstep=True, x_m=1.0, y_m=0.0, radius_m=5.0)
    assert [n.id for n in moved] == ["edge", "in", "out"]


def test_an_agent_silent_for_many_ticks_leaves_the_table() -> None:
    table = NeighbourTable()
    table.hear(state("gone", 1, 1.0))
    table.hear(state("m1", 30, 1.0))
    assert len(table) == 2
    assert [n.id for n in table.at(31, 31 * DT, lockstep=True, **HERE)] == ["m1"]
    assert len(table) == 1
    # Heard again (it came back within reach), it counts again.
    table.hear(state("gone", 31, 1.0))
    table.hear(state("m1", 31, 1.0))
    assert [n.id for n in table.at(32, 32 * DT, lockstep=True, **HERE)] == ["gone", "m1"]


def _info(**slot_changes: object) -> WorldInfo:
    from message_fixtures import world_info_message

    info = world_info_message()
    slot = dataclasses.replace(info.agents["a1"], **slot_changes)  # type: ignore[arg-type]
    return dataclasses.replace(info, agents={**info.agents, "a1": slot})


def test_listening_comes_from_the_slot_and_the_world_cells() -> None:
    info = dataclasses.replace(_info(comm_radius=3.0, start=(5.0, 5.0, 0.0)), comm_cell=2.0)
    listening = Listening.from_info(info, "a1")
    assert (listening.radius_m, listening.grid.cell_m, listening.everything) == (3.0, 2.0, False)
    # Home: every cell within the radius and the entry margin of the start.
    reach = listening.radius_m + listening.enter_m
    assert listening.home == frozenset(listening.grid.cells_within(5.0, 5.0, reach))
    assert (2, 2) in listening.home and (0, 0) not in listening.home
    default = Listening.from_info(dataclasses.replace(_info(), comm_cell=None), "a1")
    assert default.radius_m == DEFAULT_RADIUS_M


def test_cells_too_small_for_the_radius_mean_listening_to_everything() -> None:
    info = dataclasses.replace(_info(comm_radius=500.0), comm_cell=1.0)
    listening = Listening.from_info(info, "a1")
    assert listening.everything and listening.home == frozenset()
    assert listening.grid.span(listening.radius_m + listening.exit_m) > MAX_CELLS


@given(
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
    st.lists(st.tuples(st.floats(-60.0, 60.0), st.floats(-60.0, 60.0)), max_size=30),
)
def test_the_cells_of_a_coverage_hold_every_state_within_the_radius(
    x: float, y: float, others: list[tuple[float, float]]
) -> None:
    listening = Listening.from_info(
        dataclasses.replace(_info(start=(x, y, 0.0)), comm_cell=2.5), "a1"
    )
    coverage = listening.coverage()
    coverage.update(x, y)
    for ox, oy in others:
        if math.hypot(ox - x, oy - y) <= listening.radius_m + listening.enter_m:
            assert listening.grid.cell_of(ox, oy) in coverage.cells
