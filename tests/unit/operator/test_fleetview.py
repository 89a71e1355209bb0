from __future__ import annotations

from zenfleet_operator.fleetview import FleetView, distance_to_goal_m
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
    view.on_alive("a2", True)
    assert view.agents["a2"].status == "joining"
    view.on_state(state("a1"), now_s=10.0)
    assert view.live_ids() == ("a1", "a2")
    a1 = view.agents["a1"]
    assert a1.since_heard_s(12.5) == 2.5
    assert distance_to_goal_m(a1.state) == 5.0  # type: ignore[arg-type]
    view.on_alive("a1", False)
    assert view.live_ids() == ("a2",)
    assert view.agents["a1"].state is not None  # kept, shown as gone
    view.on_state(state("a1"), now_s=11.0)  # a late state does not revive it
    assert view.live_ids() == ("a2",)
    view.on_alive("a1", True)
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
