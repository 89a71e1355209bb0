from __future__ import annotations

import dataclasses

from zenfleet_operator.fleetview import (
    SILENT_AFTER_S,
    FleetView,
    SilenceWatch,
    distance_to_goal_m,
    natural_key,
)
from zenfleet_operator.render import fleet_row
from zenfleet_protocol.messages import AgentState, Arbitration, Enables


def state(agent_id: str, status: str = "driving") -> AgentState:
    return AgentState(
        tick=3,
        t=0.15,
        id=agent_id,
        pose=(1.0, 2.0, 0.5),
        status=status,
        goal=(4.0, 6.0),
        enables=Enables(oa=False),
        arb=Arbitration(),
        wheels_ref=(0.1, 0.2),
        controller="paper",
    )


def test_liveliness_and_states_fold_into_views() -> None:
    view = FleetView()
    view.on_alive("a2", True, 9.0)
    assert view.agents["a2"].status == "joining"
    view.on_state(state("a1"), now_s=10.0)
    assert view.live_ids() == ("a1", "a2")
    a1 = view.agents["a1"]
    assert a1.since_heard_s(12.5) == 2.5
    assert distance_to_goal_m(a1.state) == 5.0  # type: ignore[arg-type]
    view.on_alive("a1", False, 12.0)
    assert view.live_ids() == ("a2",)
    assert view.agents["a1"].state is not None  # kept, shown as gone
    view.on_state(state("a1"), now_s=11.0)  # a late state does not revive it
    assert view.live_ids() == ("a2",)
    view.on_alive("a1", True, 13.0)
    assert view.live_ids() == ("a1", "a2")


def test_json_object_of_fleet_contract() -> None:
    view = FleetView()
    view.on_state(state("a1", "arrived"), now_s=1.0)
    obj = view.agents["a1"].to_json(now_s=1.25)
    assert obj["id"] == "a1"
    assert obj["status"] == "arrived"
    assert obj["pose"] == [1.0, 2.0, 0.5]
    assert obj["goal"] == [4.0, 6.0]
    assert obj["enables"] == {"drive": True, "dtg": True, "oa": False}
    assert obj["controller"] == "paper"
    assert obj["last_heard_s"] == 0.25
    assert obj["silent"] is False
    assert obj["layers"] == {}  # an agent without user layers
    patrolling = dataclasses.replace(state("a2"), layers={"patrol": {"active": True, "index": 1}})
    view.on_state(patrolling, now_s=1.0)
    assert view.agents["a2"].to_json(now_s=1.0)["layers"] == {
        "patrol": {"active": True, "index": 1}
    }
    view.on_alive("a3", True, 1.0)  # no state yet
    assert view.agents["a3"].to_json(now_s=1.0)["layers"] is None


def test_an_alive_agent_unheard_for_a_while_is_silent() -> None:
    quiet = SILENT_AFTER_S
    view = FleetView()
    view.on_state(state("a1"), now_s=1.0)
    view.on_alive("a2", True, 1.0)  # a token, never a state
    for agent_id in ("a1", "a2"):
        agent = view.agents[agent_id]
        assert agent.silent_s(1.0 + quiet) is None
        assert agent.silent_s(2.0 + quiet) == quiet + 1.0
        assert agent.to_json(2.0 + quiet)["silent"] is True
        assert agent.silent_s(1.5, after_s=0.4) == 0.5  # a one-shot look's shorter threshold
    assert fleet_row(view.agents["a1"], 2.0 + quiet)[1] == f"driving (silent {quiet + 1:.0f} s)"
    now = 2.0 + quiet
    view.on_state(state("a1"), now_s=now)  # heard again
    assert view.agents["a1"].silent_s(now + 0.5) is None
    view.on_alive("a1", False, now + 1)  # gone is gone, not silent
    assert view.agents["a1"].silent_s(now + 2 * quiet) is None
    assert fleet_row(view.agents["a1"], now + 2 * quiet)[1] == "driving (gone)"
    view.on_alive("a1", True, now + 2 * quiet)  # a restart: silent counts from its new token
    assert view.agents["a1"].silent_s(now + 2 * quiet + 0.5) is None


def test_the_silence_watch_reports_each_change_once() -> None:
    quiet = SILENT_AFTER_S
    view = FleetView()
    watch = SilenceWatch(view)
    view.on_state(state("a1"), now_s=0.0)
    view.on_state(state("a2"), now_s=0.0)
    assert watch.changes(quiet / 2) == []
    view.on_state(state("a2"), now_s=quiet)
    assert watch.changes(quiet + 1) == [("a1", quiet + 1)]
    assert watch.changes(quiet + 1.5) == []  # once
    view.on_state(state("a1"), now_s=quiet + 2)
    view.on_state(state("a2"), now_s=quiet + 2)
    assert watch.changes(quiet + 2) == [("a1", None)]
    assert watch.changes(2 * quiet + 3) == [("a1", quiet + 1), ("a2", quiet + 1)]
    view.on_alive("a2", False, 2 * quiet + 4)  # gone: dropped, not "heard again"
    assert watch.changes(2 * quiet + 5) == []
    view.on_alive("a2", True, 2 * quiet + 5)
    assert watch.changes(2 * quiet + 5.5) == []


def test_a_heading_just_below_zero_shows_as_0_degrees() -> None:
    view = FleetView()
    view.on_state(dataclasses.replace(state("a1"), pose=(1.0, 2.0, -1e-4)), now_s=0.0)
    assert fleet_row(view.agents["a1"], 0.0)[2] == "1.00 2.00 0°"  # not "-0°"


def test_ids_sort_by_their_numbers_j2_before_j10() -> None:
    view = FleetView()
    for agent_id in ("j10", "j2", "a1", "j1", "b"):
        view.on_alive(agent_id, True, 0.0)
    assert view.live_ids() == ("a1", "b", "j1", "j2", "j10")
    assert [a.id for a in view.all()] == ["a1", "b", "j1", "j2", "j10"]
    assert sorted(["r100", "r9", "r10-2", "r10-10"], key=natural_key) == [
        "r9",
        "r10-2",
        "r10-10",
        "r100",
    ]
