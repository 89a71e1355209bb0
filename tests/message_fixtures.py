"""Valid protocol messages for tests, built in one place."""

from __future__ import annotations

import math

from zenfleet_protocol.messages import (
    AgentState,
    Arbitration,
    BodyInfo,
    Enables,
    NearState,
    SensorLayout,
    SlotInfo,
    WorldInfo,
)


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


def near_state(
    agent_id: str,
    tick: int,
    pose: tuple[float, float, float],
    *,
    oa: bool = False,
    radius_m: float = 0.2,
    dt_s: float = 0.05,
) -> NearState:
    """An agent's near state at ``tick`` (t = tick · dt_s), body ``radius_m``, avoidance ``oa``."""
    return NearState(tick=tick, t=tick * dt_s, id=agent_id, pose=pose, radius=radius_m, oa=oa)


def world_info_message(*, mode: str = "realtime", sensors: int = 8) -> WorldInfo:
    """A small world (6 x 2 m, dt 0.05 s) with one slot ``a1`` at (1, 1) heading to (5, 1)."""
    slot = SlotInfo(
        start=(1.0, 1.0, 0.0),
        goal=(5.0, 1.0),
        enable=Enables(),
        body=BodyInfo(radius=0.2, wheel_base=0.3, max_wheel_speed=0.5),
        sensors=SensorLayout(
            angles=tuple(2 * math.pi * i / sensors for i in range(sensors)), range=2.0, fov=0.3
        ),
    )
    return WorldInfo(name="unit", size=(6.0, 2.0), dt=0.05, mode=mode, agents={"a1": slot})
