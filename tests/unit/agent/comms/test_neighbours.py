"""Layer-6 neighbours: which broadcast state counts at a tick, velocities, bounds."""

from __future__ import annotations

import pytest

from message_fixtures import agent_state
from zenfleet_agent.comms.neighbours import Neighbour, NeighbourTable, non_yielding_movers
from zenfleet_protocol.messages import AgentState

DT = 0.05


def state(agent_id: str, tick: int, x: float, *, oa: bool = False, y: float = 1.0) -> AgentState:
    return agent_state(agent_id, tick, (x, y, 0.0), oa=oa, dt_s=DT)


def radius(agent_id: str) -> float:
    return {"m1": 0.2, "m2": 0.3}.get(agent_id, 0.1)


def test_lockstep_uses_exactly_the_state_of_the_tick_before_and_its_predecessor() -> None:
    table = NeighbourTable()
    for tick, x in [(3, 1.00), (4, 1.02), (5, 1.04), (6, 1.10)]:  # tick 6 arrived early
        table.hear(state("m1", tick, x))
    (n,) = table.at(6, 6 * DT, lockstep=True, radius_of=radius)
    # State 5 at x = 1.04, velocity from 4 -> 5 (0.4 m/s), extrapolated one tick to t(6).
    assert n.vx_mps == pytest.approx(0.4) and n.vy_mps == pytest.approx(0.0)
    assert n.x_m == pytest.approx(1.04 + 0.4 * DT) and n.y_m == 1.0
    assert (n.id, n.radius_m, n.yields) == ("m1", 0.2, False)


def test_lockstep_without_the_state_of_the_tick_before_hears_nobody() -> None:
    table = NeighbourTable()
    table.hear(state("m1", 3, 1.0))
    assert table.at(5, 5 * DT, lockstep=True, radius_of=radius) == ()
    # Realtime takes the newest earlier state while it is young enough.
    (n,) = table.at(5, 5 * DT, lockstep=False, radius_of=radius)
    assert n.x_m == 1.0 and n.vx_mps == 0.0  # one state: no velocity
    assert table.at(20, 20 * DT, lockstep=False, radius_of=radius) == ()  # 0.85 s old


def test_one_state_gives_no_velocity_and_yielding_comes_from_the_broadcast_oa() -> None:
    table = NeighbourTable()
    table.hear(state("m2", 9, 2.0, oa=True))
    (n,) = table.at(10, 10 * DT, lockstep=True, radius_of=radius)
    assert (n.x_m, n.vx_mps, n.yields, n.radius_m) == (2.0, 0.0, True, 0.3)


def test_duplicates_are_ignored_and_only_a_few_states_per_agent_are_kept() -> None:
    table = NeighbourTable()
    table.hear(state("m1", 4, 1.0))
    table.hear(state("m1", 4, 9.0))  # a heartbeat repeating tick 4: the first one stays
    (n,) = table.at(5, 5 * DT, lockstep=True, radius_of=radius)
    assert n.x_m == 1.0
    for tick in range(5, 30):
        table.hear(state("m1", tick, 1.0 + tick))
    assert table.at(5, 5 * DT, lockstep=True, radius_of=radius) == ()  # tick 4 forgotten
    assert len(table.at(30, 30 * DT, lockstep=True, radius_of=radius)) == 1


@pytest.mark.parametrize("before", [range(500, 504), range(3)], ids=["late", "early"])
def test_after_a_world_reset_the_states_from_tick_0_on_count_again(before: range) -> None:
    # Reset early, the old run's ticks are the new run's: its states there were not the
    # same (here the old run's mover was at x = 5), and the new ones must replace them.
    table = NeighbourTable()
    for tick in before:
        table.hear(state("m1", tick, 5.0))
    for tick, x in [(0, 1.0), (1, 1.0), (2, 1.02)]:  # the world went back to its start
        table.hear(state("m1", tick, x))
    (n,) = table.at(3, 3 * DT, lockstep=True, radius_of=radius)
    assert n.x_m == pytest.approx(1.02 + 0.4 * DT) and n.vx_mps == pytest.approx(0.4)
    assert table.missing(3) == frozenset()  # heard for tick 2, as it should have been


def test_the_table_is_bounded_forgetting_the_agent_heard_longest_ago() -> None:
    table = NeighbourTable(max_agents=3)
    for i in range(5):
        table.hear(state(f"a{i}", 1, float(i)))
    table.hear(state("a2", 1, 2.0))
    heard = {n.id for n in table.at(2, 2 * DT, lockstep=True, radius_of=radius)}
    assert heard == {"a2", "a3", "a4"}
    table.forget("a3")
    assert {n.id for n in table.at(2, 2 * DT, lockstep=True, radius_of=radius)} == {"a2", "a4"}


def test_missing_names_who_was_heard_the_tick_before_but_not_for_the_last_tick() -> None:
    table = NeighbourTable()
    table.hear(state("m1", 3, 1.0))
    table.hear(state("m2", 3, 2.0))
    table.hear(state("m1", 4, 1.1))
    assert table.missing(5) == {"m2"}  # m1 sent tick 4, m2 only tick 3
    assert table.missing(5, expected={"s9"}) == {"m2", "s9"}
    table.hear(state("m2", 4, 2.0))
    assert table.missing(5) == frozenset()
    assert table.missing(7) == frozenset()  # nobody heard for tick 5: nobody to wait for


def test_the_neighbours_come_sorted_by_id_whatever_order_their_states_arrived_in() -> None:
    # The controller sums over them (L1's foresight points): the in-process and the
    # distributed run hear the same states in different orders and must give the same bits.
    heard = [state("m2", 4, 2.0), state("a1", 4, 1.0), state("m1", 4, 3.0)]
    seen = []
    for order in (heard, heard[::-1], heard[1:] + heard[:1]):
        table = NeighbourTable()
        for s in order:
            table.hear(s)
        seen.append(table.at(5, 5 * DT, lockstep=True, radius_of=radius))
    assert [n.id for n in seen[0]] == ["a1", "m1", "m2"]
    assert seen[0] == seen[1] == seen[2]


def test_the_state_of_tick_0_gives_a_position_but_never_a_velocity() -> None:
    # Tick 0's states may reach some agents and not others (published while subscriptions
    # are still propagating), so no velocity comes from them, in-process or distributed.
    table = NeighbourTable()
    for tick, x in [(0, 1.0), (1, 1.02), (2, 1.04)]:
        table.hear(state("m1", tick, x))
    (at_2,) = table.at(2, 2 * DT, lockstep=True, radius_of=radius)
    assert at_2.x_m == 1.02 and at_2.vx_mps == 0.0
    (at_3,) = table.at(3, 3 * DT, lockstep=True, radius_of=radius)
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
