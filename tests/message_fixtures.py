"""Valid protocol messages for tests, built in one place."""

from __future__ import annotations

from zenfleet_protocol.messages import AgentState, Arbitration, Enables


def agent_state(
    agent_id: str,
    tick: int,
    pose: tuple[float, float, float],
    *,
    oa: bool = False,
    dt_s: float = 0.05,
) -> AgentState:
    """A driving agent's broadcast state at ``tick`` (t = tick · dt_s), avoidance ``oa``."""
    return AgentState(
        tick=tick,
        t=tick * dt_s,
        id=agent_id,
        pose=pose,
        status="driving",
        goal=None,
        enables=Enables(oa=oa),
        arb=Arbitration(),
        wheels_ref=(0.0, 0.0),
        controller="paper",
    )
