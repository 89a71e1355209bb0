from __future__ import annotations

import pytest

from zenfleet.progress import FleetProgress
from zenfleet_protocol.messages import AgentState, Arbitration, Enables, WorldState


def _state(agent_id: str, status: str, t: float, x: float = 0.0) -> AgentState:
    return AgentState(
        tick=int(t * 20),
        t=t,
        id=agent_id,
        pose=(x, 0.0, 0.0),
        status=status,
        goal=(1.0, 0.0),
        enables=Enables(),
        arb=Arbitration(),
        wheels_ref=(0.0, 0.0),
        controller="gotogoal",
    )


def test_success_needs_every_agent_arrived_without_contact() -> None:
    progress = FleetProgress.for_goals({"a": (1.0, 0.0), "b": (1.0, 0.0)})
    progress.on_agent_state(_state("a", "arrived", 2.0, x=1.0))
    assert not progress.all_arrived
    progress.on_agent_state(_state("b", "arrived", 3.0, x=1.0))
    assert progress.all_arrived and progress.summary()["success"] is True
    assert progress.agents["a"].arrived_t_s == 2.0
    progress.on_world_state(
        WorldState(tick=5, t=0.25, agents={"a": (1.0, 0.0, 0.0)}, contacts=(("a", "wall"),))
    )
    summary = progress.summary()
    assert summary["success"] is False
    assert summary["contacts"] == [["a", "wall"]]


def test_path_length_and_stale_world_states() -> None:
    progress = FleetProgress.for_goals({"a": None})
    progress.on_world_state(WorldState(tick=1, t=0.05, agents={"a": (0.0, 0.0, 0.0)}))
    progress.on_world_state(WorldState(tick=2, t=0.10, agents={"a": (3.0, 4.0, 0.0)}))
    progress.on_world_state(WorldState(tick=2, t=0.10, agents={"a": (9.0, 9.0, 0.0)}))
    assert progress.agents["a"].path_m == pytest.approx(5.0)
    assert progress.tick == 2 and progress.world_states == 2
    progress.on_agent_state(_state("unknown", "arrived", 1.0))
    assert set(progress.agents) == {"a"}
