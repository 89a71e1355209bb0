"""Generated agents: the ``circle`` and ``random`` patterns of ``[[groups]]``, and the extra
agents ``zenfleet up --agents N`` adds beyond a scenario's slots (placed the random way).

Pure: every random draw comes from the generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenfleet_world.scenario.placement import Placement
from zenfleet_world.scenario.schema import AgentSpec, BodySpec, EnableFlags, SensorSpec

__all__ = ["Members", "PlacementError", "circle_group", "random_group"]


class PlacementError(Exception):
    """No free spot for ``agent_id``'s ``what`` ("start" or "goal") in the tries allowed."""

    def __init__(self, agent_id: str, what: str) -> None:
        super().__init__(f"no free {what} for agent {agent_id!r}")
        self.agent_id = agent_id
        self.what = what


@dataclass(frozen=True)
class Members:
    """The agents of one group: their ids, and the body, sensors, enables and communication
    radius (m) they share."""

    ids: tuple[str, ...]
    body: BodySpec
    sensors: SensorSpec
    enable: EnableFlags
    comm_radius_m: float

    def agent(
        self, agent_id: str, start: tuple[float, float, float], goal: tuple[float, float] | None
    ) -> AgentSpec:
        return AgentSpec(
            id=agent_id,
            start=start,
            goal=goal,
            enable=self.enable,
            body=self.body,
            sensors=self.sensors,
            comm_radius_m=self.comm_radius_m,
        )


def circle_group(
    members: Members, *, center: tuple[float, float], radius_m: float
) -> list[AgentSpec]:
    """Agent i at angle 2πi/count on the circle, facing and sent to the antipodal point."""
    cx, cy = center
    count = len(members.ids)
    agents = []
    for i, agent_id in enumerate(members.ids):
        angle = 2.0 * math.pi * i / count
        ux, uy = math.cos(angle), math.sin(angle)
        start = (cx + radius_m * ux, cy + radius_m * uy, math.atan2(-uy, -ux))
        agents.append(members.agent(agent_id, start, (cx - radius_m * ux, cy - radius_m * uy)))
    return agents


def random_group(
    members: Members,
    *,
    rng: np.random.Generator,
    region: tuple[float, float, float, float],
    placed: Placement,
    with_goals: bool,
) -> list[AgentSpec]:
    """Starts drawn uniformly in ``region`` clear of ``placed`` (each start is added to it),
    goals (if ``with_goals``) clear of the obstacles, the mover paths and each other, and
    headings uniform in [−π, π); PlacementError names the first agent without room."""
    goals = Placement(placed.size, list(placed.obstacles), [], list(placed.movers))
    radius = members.body.radius_m
    agents = []
    for agent_id in members.ids:
        start = placed.find(rng, region, radius)
        if start is None:
            raise PlacementError(agent_id, "start")
        placed.discs.append((start[0], start[1], radius))
        goal = None
        if with_goals:
            goal = goals.find(rng, region, radius)
            if goal is None:
                raise PlacementError(agent_id, "goal")
            goals.discs.append((goal[0], goal[1], radius))
        heading = float(rng.uniform(-math.pi, math.pi))
        agents.append(members.agent(agent_id, (start[0], start[1], heading), goal))
    return agents
