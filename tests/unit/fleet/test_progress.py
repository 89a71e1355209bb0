from __future__ import annotations

import pytest

from zenfleet.progress import FleetProgress
from zenfleet_protocol.messages import AgentState, Arbitration, Enables, WorldState

Goal = tuple[float, float] | None


def _state(
    agent_id: str, status: str, tick: int, x: float = 0.0, goal: Goal = (1.0, 0.0)
) -> AgentState:
    return AgentState(
        tick=tick,
        t=tick * 0.05,
        id=agent_id,
        pose=(x, 0.0, 0.0),
        status=status,
        goal=goal,
        enables=Enables(),
        arb=Arbitration(),
        wheels_ref=(0.0, 0.0),
        controller="gotogoal",
    )


def _world(tick: int, contacts: tuple[tuple[str, str], ...] = (), **xs: float) -> WorldState:
    agents = {agent_id: (x, 0.0, 0.0) for agent_id, x in xs.items()}
    return WorldState(tick=tick, t=tick * 0.05, agents=agents, contacts=contacts)


def test_the_run_ends_at_the_tick_the_last_goal_is_reached() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "b": (1.0, 0.0)})
    for tick in range(1, 4):
        progress.on_world_state(_world(tick, a=0.5 * tick, b=0.1 * tick), now_s=0.0)
        progress.on_agent_state(_state("a", "arrived" if tick >= 2 else "driving", tick))
        progress.on_agent_state(_state("b", "arrived" if tick >= 3 else "driving", tick))
    progress.on_world_state(_world(4, a=9.0, b=9.0), now_s=0.0)  # after the end: not folded
    progress.on_agent_state(_state("b", "blocked", 4))
    progress.advance(now_s=0.0)
    assert progress.ended == "goals" and progress.tick == 3
    summary = progress.summary()
    assert summary["success"] is True and summary["t_s"] == 0.15
    a, b = summary["agents"]
    assert a["time_s"] == 0.1 and b["time_s"] == 0.15
    assert b["status"] == "arrived"  # as of tick 3, not its newer state
    assert b["pose"] == [pytest.approx(0.3), 0.0, 0.0]
    assert a["path_m"] == pytest.approx(1.0) and b["path_m"] == pytest.approx(0.2)


def test_a_world_tick_waits_for_the_states_of_it() -> None:
    # The race the summary must not depend on: world tick 2 drained before the state of tick 2
    # that says the last goal was reached there.
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    progress.on_agent_state(_state("a", "driving", 1))
    progress.on_world_state(_world(1, a=0.0), now_s=0.0)
    progress.on_world_state(_world(2, a=1.0), now_s=0.0)
    progress.advance(now_s=0.1)
    assert progress.tick == 1 and progress.ended is None  # tick 2 held: a's state of it is due
    progress.on_agent_state(_state("a", "arrived", 2))
    progress.advance(now_s=0.2)
    assert progress.ended == "goals" and progress.tick == 2
    assert progress.summary()["agents"][0]["path_m"] == 1.0


def test_a_held_tick_is_folded_after_hold_s_without_the_states() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)}, end_t_s=0.1)
    progress.on_agent_state(_state("a", "driving", 0))
    progress.on_world_state(_world(2, a=0.0), now_s=10.0)
    progress.advance(now_s=10.0 + progress.hold_s / 2)
    assert progress.tick == -1
    progress.advance(now_s=10.0 + progress.hold_s)
    assert progress.tick == 2 and progress.ended == "duration"
    assert progress.summary()["success"] is False


def test_agents_without_a_goal_neither_hold_the_end_nor_fail_the_run() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "idle": None, "late": (2.0, 0.0)})
    progress.on_agent_state(_state("late", "no-world", 0, goal=None))  # keeps its goal
    progress.on_agent_state(_state("idle", "idle", 1, goal=None))
    progress.on_world_state(_world(1, a=1.0, idle=0.0, late=0.0), now_s=0.0)
    progress.on_agent_state(_state("a", "arrived", 1))
    progress.advance(now_s=progress.hold_s)
    assert progress.ended is None  # "late" has a goal still to reach
    progress.on_agent_state(_state("late", "arrived", 2, goal=(2.0, 0.0)))
    progress.on_agent_state(_state("idle", "idle", 2, goal=None))
    progress.on_world_state(_world(2, a=1.0, idle=0.0, late=2.0), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    assert progress.ended == "goals" and progress.tick == 2
    summary = progress.summary()
    assert summary["success"] is True
    assert [a["success"] for a in summary["agents"]] == [True, True, True]


def test_no_goal_at_all_runs_to_the_duration() -> None:
    progress = FleetProgress.for_goals({"idle": None}, end_t_s=0.1)
    progress.on_agent_state(_state("idle", "idle", 2, goal=None))
    progress.on_world_state(_world(1, idle=0.0), now_s=0.0)
    progress.advance(now_s=0.0)
    assert progress.ended is None
    progress.on_world_state(_world(2, idle=0.0), now_s=0.0)
    progress.advance(now_s=0.0)
    assert progress.ended == "duration" and progress.summary()["success"] is True


def test_a_new_goal_needs_a_new_arrival_and_contacts_fail_the_run() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "b": None})
    progress.on_agent_state(_state("a", "arrived", 1))
    progress.on_agent_state(_state("a", "driving", 2, goal=(5.0, 0.0)))  # an operator's goto
    progress.on_agent_state(_state("b", "idle", 2, goal=None))
    progress.on_world_state(_world(1, a=1.0, b=3.0), now_s=0.0)
    progress.on_world_state(_world(2, (("b", "wall"),), a=1.5, b=3.0), now_s=0.0)
    progress.advance(now_s=0.0)
    assert progress.ended is None and progress.tick == 2
    summary = progress.summary()
    assert summary["success"] is False
    assert [(a["success"], a["time_s"]) for a in summary["agents"]] == [
        (False, None),
        (False, None),
    ]
    assert summary["contacts"] == [["b", "wall"]]


def test_stale_world_states_and_unknown_agents_are_ignored() -> None:
    progress = FleetProgress.for_goals({"a": None})
    progress.on_world_state(_world(1, a=0.0), now_s=0.0)
    progress.on_world_state(WorldState(tick=2, t=0.1, agents={"a": (3.0, 4.0, 0.0)}), now_s=0.0)
    progress.on_world_state(WorldState(tick=2, t=0.1, agents={"a": (9.0, 9.0, 0.0)}), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    assert progress.agents["a"].path_m == pytest.approx(5.0)
    assert progress.tick == 2 and progress.world_states == 2
    progress.on_agent_state(_state("unknown", "arrived", 1))
    assert set(progress.agents) == {"a"}


def test_the_status_as_of_the_end_holds_when_the_launcher_lags_far_behind() -> None:
    # A lockstep world runs hundreds of ticks a second: the launcher may drain 120 ticks of
    # both streams at once, the agent's states far past the tick the run ends at.
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    for tick in range(120):
        progress.on_world_state(_world(tick, a=0.0), now_s=0.0)
    for tick in range(120):
        progress.on_agent_state(_state("a", "arrived" if tick >= 10 else "driving", tick))
    progress.advance(now_s=0.0)
    assert progress.ended == "goals" and progress.tick == 10
    assert progress.summary()["agents"][0]["status"] == "arrived"


def test_states_before_the_first_packet_are_not_states_of_tick_0() -> None:
    # An agent heartbeats `no-world` at tick 0 until its first packet; tick 0 must wait for
    # its real state of tick 0 (here: it starts on its goal).
    progress = FleetProgress.for_goals({"a": (0.0, 0.0)})
    progress.on_agent_state(_state("a", "no-world", 0))
    progress.on_world_state(_world(0, a=0.0), now_s=0.0)
    progress.advance(now_s=0.1)
    assert progress.tick == -1
    progress.on_agent_state(_state("a", "arrived", 0))
    progress.advance(now_s=0.2)
    assert progress.ended == "goals" and progress.tick == 0


def test_a_world_whose_ticks_go_back_starts_the_bookkeeping_over() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    for tick in range(3):
        progress.on_agent_state(_state("a", "driving", tick))
        progress.on_world_state(_world(tick, (("a", "wall"),), a=0.5 * tick), now_s=0.0)
    progress.advance(now_s=0.0)
    progress.on_world_state(_world(2, a=9.0), now_s=0.0)  # repeated (paused): ignored
    assert progress.agents["a"].path_m == pytest.approx(1.0)
    progress.on_world_state(_world(0, a=0.0), now_s=0.0)  # reset
    progress.on_agent_state(_state("a", "driving", 0))
    progress.advance(now_s=0.0)
    summary = progress.summary()
    assert summary["world_restarts"] == 1 and summary["tick"] == 0
    assert summary["contacts"] == [] and summary["agents"][0]["path_m"] == 0.0
