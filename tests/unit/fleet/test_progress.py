"""The launcher's bookkeeping from world states and agent events: arrivals, the end of a run,
goals given, contacts, restarts, and a summary that does not depend on arrival order."""

from __future__ import annotations

from typing import Any

import pytest

from zenfleet.progress import WAITING, FleetProgress, shown_status
from zenfleet_protocol.messages import AgentEvent, TickTiming, WorldState


def _event(kind: str, tick: int, **data: Any) -> AgentEvent:
    return AgentEvent(seq=0, tick=tick, t=tick * 0.05, kind=kind, data=data)


def _status(progress: FleetProgress, agent_id: str, tick: int, to: str) -> None:
    progress.on_agent_event(agent_id, _event("status", tick, to=to))


def _arrive(progress: FleetProgress, agent_id: str, tick: int, goal: tuple[float, float]) -> None:
    _status(progress, agent_id, tick, "arrived")
    progress.on_agent_event(agent_id, _event("goal_reached", tick, goal=list(goal)))


def _world(tick: int, contacts: tuple[tuple[str, str], ...] = (), **xs: float) -> WorldState:
    agents = {agent_id: (x, 0.0, 0.0) for agent_id, x in xs.items()}
    return WorldState(tick=tick, t=tick * 0.05, agents=agents, contacts=contacts)


def test_the_run_ends_at_the_tick_the_last_goal_is_reached() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "b": (1.0, 0.0)})
    for tick in range(1, 4):
        progress.on_world_state(_world(tick, a=0.5 * tick, b=0.1 * tick), now_s=0.0)
        if tick == 1:
            _status(progress, "a", 1, "driving")
            _status(progress, "b", 1, "driving")
        if tick == 2:
            _arrive(progress, "a", 2, (1.0, 0.0))
        if tick == 3:
            _arrive(progress, "b", 3, (1.0, 0.0))
    progress.on_world_state(_world(4, a=9.0, b=9.0), now_s=0.0)  # folds tick 3
    _status(progress, "b", 4, "blocked")
    progress.on_world_state(_world(5, a=9.0, b=9.0), now_s=0.0)  # after the end: not folded
    progress.advance(now_s=0.0)
    assert progress.ended == "goals" and progress.tick == 3
    summary = progress.summary()
    assert summary["success"] is True and summary["t_s"] == 0.15
    a, b = summary["agents"]
    assert a["time_s"] == 0.1 and b["time_s"] == 0.15
    assert b["status"] == "arrived"  # as of tick 3, not its newer status
    assert b["pose"] == [pytest.approx(0.3), 0.0, 0.0]
    assert a["path_m"] == pytest.approx(1.0) and b["path_m"] == pytest.approx(0.2)


def test_a_world_tick_is_folded_only_once_the_next_one_came() -> None:
    # The events of tick 2 go out before the agent's wheels of tick 2, and the world makes
    # tick 3 from those wheels: once world state 3 is in, so is every event of tick 2.
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    _status(progress, "a", 1, "driving")
    progress.on_world_state(_world(1, a=0.0), now_s=0.0)
    progress.on_world_state(_world(2, a=1.0), now_s=0.0)
    progress.advance(now_s=0.1)
    assert progress.tick == 1 and progress.ended is None  # tick 2 held
    _arrive(progress, "a", 2, (1.0, 0.0))
    progress.on_world_state(_world(3, a=1.0), now_s=0.2)
    progress.advance(now_s=0.2)
    assert progress.ended == "goals" and progress.tick == 2
    assert progress.summary()["agents"][0]["path_m"] == 1.0


def test_the_last_tick_is_folded_after_hold_s() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)}, end_t_s=0.1)
    progress.on_world_state(_world(2, a=0.0), now_s=10.0)
    progress.advance(now_s=10.0 + progress.hold_s / 2)
    assert progress.tick == -1
    progress.advance(now_s=10.0 + progress.hold_s)
    assert progress.tick == 2 and progress.ended == "duration"
    assert progress.summary()["success"] is False


def test_agents_without_a_goal_neither_hold_the_end_nor_fail_the_run() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "idle": None, "late": (2.0, 0.0)})
    _status(progress, "idle", 1, "idle")
    progress.on_world_state(_world(1, a=1.0, idle=0.0, late=0.0), now_s=0.0)
    _arrive(progress, "a", 1, (1.0, 0.0))
    progress.advance(now_s=progress.hold_s)
    assert progress.ended is None  # "late" has a goal still to reach
    _arrive(progress, "late", 2, (2.0, 0.0))
    progress.on_world_state(_world(2, a=1.0, idle=0.0, late=2.0), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    assert progress.ended == "goals" and progress.tick == 2
    summary = progress.summary()
    assert summary["success"] is True
    assert [a["success"] for a in summary["agents"]] == [True, True, True]


def test_no_goal_at_all_runs_to_the_duration() -> None:
    progress = FleetProgress.for_goals({"idle": None}, end_t_s=0.1)
    _status(progress, "idle", 2, "idle")
    progress.on_world_state(_world(1, idle=0.0), now_s=0.0)
    progress.advance(now_s=0.0)
    assert progress.ended is None
    progress.on_world_state(_world(2, idle=0.0), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    assert progress.ended == "duration" and progress.summary()["success"] is True


def test_a_goto_needs_a_new_arrival_and_contacts_fail_the_run() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "b": None})
    _arrive(progress, "a", 1, (1.0, 0.0))
    goto = _event("command", 2, verb="goto", ok=True, args={"x": 5.0, "y": 0.0})
    progress.on_agent_event("a", goto)
    refused = _event("command", 2, verb="goto", ok=False, error="goal outside the arena")
    progress.on_agent_event("a", refused)  # refused: no new goal
    _status(progress, "b", 2, "idle")
    progress.on_world_state(_world(1, a=1.0, b=3.0), now_s=0.0)
    progress.on_world_state(_world(2, (("b", "wall"),), a=1.5, b=3.0), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    assert progress.ended is None and progress.tick == 2
    summary = progress.summary()
    assert summary["success"] is False
    assert summary["agents"][0]["goal"] == [5.0, 0.0]
    assert [(a["success"], a["time_s"]) for a in summary["agents"]] == [
        (False, None),
        (False, None),
    ]
    assert summary["contacts"] == [["b", "wall"]]


def test_a_resumed_agent_keeps_the_goal_of_its_memory() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    progress.on_agent_event("a", _event("resumed", 0, goal=[3.0, 4.0], running=True))
    assert progress.agents["a"].goal == (3.0, 4.0)
    progress.on_agent_event("a", _event("resumed", 0, goal=None))  # no goal in memory: kept
    assert progress.agents["a"].goal == (3.0, 4.0)


@pytest.mark.parametrize(
    "data",
    [{"goal": "north"}, {"goal": [1.0]}, {"goal": [True, 2.0]}, {"goal": [float("nan"), 1.0]}],
)
def test_malformed_event_data_changes_no_goal(data: dict[str, Any]) -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    progress.on_agent_event("a", _event("resumed", 0, **data))
    progress.on_agent_event("a", _event("command", 1, verb="goto", ok=True, args=data))
    assert progress.agents["a"].goal == (1.0, 0.0)


def test_stale_world_states_and_unknown_agents_are_ignored() -> None:
    progress = FleetProgress.for_goals({"a": None})
    progress.on_world_state(_world(1, a=0.0), now_s=0.0)
    progress.on_world_state(WorldState(tick=2, t=0.1, agents={"a": (3.0, 4.0, 0.0)}), now_s=0.0)
    progress.on_world_state(WorldState(tick=2, t=0.1, agents={"a": (9.0, 9.0, 0.0)}), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    assert progress.agents["a"].path_m == pytest.approx(5.0)
    assert progress.tick == 2 and progress.world_states == 2
    _arrive(progress, "unknown", 1, (1.0, 0.0))
    assert set(progress.agents) == {"a"}


def test_the_status_as_of_the_end_holds_when_the_launcher_lags_far_behind() -> None:
    # A lockstep world runs hundreds of ticks a second: the launcher may drain 120 ticks of
    # both streams at once, the agent's events far past the tick the run ends at.
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    for tick in range(120):
        progress.on_world_state(_world(tick, a=0.0), now_s=0.0)
    _status(progress, "a", 0, "driving")
    _arrive(progress, "a", 10, (1.0, 0.0))
    _status(progress, "a", 50, "stopped")
    progress.advance(now_s=0.0)
    assert progress.ended == "goals" and progress.tick == 10
    assert progress.summary()["agents"][0]["status"] == "arrived"


def test_before_its_first_status_change_an_agent_is_waiting() -> None:
    progress = FleetProgress.for_goals({"a": (5.0, 0.0)})
    assert progress.agents["a"].status == "waiting"
    progress.on_world_state(_world(0, a=0.0), now_s=0.0)
    progress.on_world_state(_world(1, a=0.0), now_s=0.0)
    progress.advance(now_s=0.0)
    assert progress.summary()["agents"][0]["status"] == "waiting"
    assert progress.counts() == {"waiting": 1}
    assert progress.agents["a"].distance_to_goal_m == 5.0  # from the newest world state


def test_a_world_whose_ticks_go_back_starts_the_bookkeeping_over() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    _status(progress, "a", 0, "driving")
    for tick in range(3):
        progress.on_world_state(_world(tick, (("a", "wall"),), a=0.5 * tick), now_s=0.0)
    progress.advance(now_s=progress.hold_s)
    progress.on_world_state(_world(2, a=9.0), now_s=0.0)  # repeated (paused): ignored
    assert progress.agents["a"].path_m == pytest.approx(1.0)
    progress.on_world_state(_world(0, a=0.0), now_s=0.0)  # reset
    _status(progress, "a", 0, "driving")
    progress.advance(now_s=progress.hold_s)
    summary = progress.summary()
    assert summary["world_restarts"] == 1 and summary["tick"] == 0
    assert summary["contacts"] == [] and summary["agents"][0]["path_m"] == 0.0


def test_the_world_timing_of_the_newest_state_is_kept() -> None:
    progress = FleetProgress.for_goals({"a": None})
    timing = TickTiming(rtf=0.98, ticks=10, late_ticks=1)
    progress.on_world_state(WorldState(tick=1, t=0.05, agents={}, timing=timing), now_s=0.0)
    assert progress.timing == timing


def test_an_agent_is_waiting_until_its_first_sensor_packet_not_no_world() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0)})
    assert progress.agents["a"].status == WAITING
    _status(progress, "a", 0, "no-world")  # before its first sensor packet (a lockstep start)
    assert progress.agents["a"].status == WAITING and shown_status("no-world", 0) == WAITING
    _status(progress, "a", 1, "driving")
    _status(progress, "a", 40, "no-world")  # the world went away: that is no-world
    assert progress.agents["a"].status == "no-world"
