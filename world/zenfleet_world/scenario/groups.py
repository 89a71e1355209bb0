"""Generated agents: the ``circle`` and ``random`` patterns of ``[[groups]]``, and the extra
agents ``zenfleet up --agents N`` adds beyond a scenario's slots (placed the random way).

Pure: every random draw comes from the generator passed in.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass

import numpy as np

from zenfleet_world.scenario.placement import Placement
from zenfleet_world.scenario.schema import AgentSpec, BodySpec, EnableFlags, Scenario, SensorSpec

__all__ = [
    "EXTRA_PREFIX",
    "Members",
    "PlacementError",
    "circle_group",
    "goal_placement",
    "random_group",
    "with_extra_agents",
]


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


def goal_placement(placed: Placement) -> Placement:
    """Where goals may go: clear of ``placed``'s obstacles and mover paths (not of its bodies:
    a goal may lie where another agent starts)."""
    return Placement(placed.size, list(placed.obstacles), [], list(placed.movers))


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
    goals: Placement | None = None,
) -> list[AgentSpec]:
    """Starts drawn uniformly in ``region`` clear of ``placed`` (each start is added to it),
    goals (unless ``goals`` is None: none) clear of what ``goals`` holds (each goal is added
    to it), and headings uniform in [−π, π); PlacementError names the first agent without
    room."""
    radius = members.body.radius_m
    agents = []
    for agent_id in members.ids:
        start = placed.find(rng, region, radius)
        if start is None:
            raise PlacementError(agent_id, "start")
        placed.discs.append((start[0], start[1], radius))
        goal = None
        if goals is not None:
            goal = goals.find(rng, region, radius)
            if goal is None:
                raise PlacementError(agent_id, "goal")
            goals.discs.append((goal[0], goal[1], radius))
        heading = float(rng.uniform(-math.pi, math.pi))
        agents.append(members.agent(agent_id, (start[0], start[1], heading), goal))
    return agents


#: The ids :func:`with_extra_agents` gives, before their number.
EXTRA_PREFIX = "x"


def with_extra_agents(scenario: Scenario, count: int) -> Scenario:
    """``scenario`` with ``count`` more agents, ``x1``… (numbers already taken are skipped),
    each with the scenario's default body, sensors and communication radius: starts clear of
    every body, obstacle and mover path, goals clear of the obstacles, the mover paths and
    every other goal, both drawn as a random group's from a generator seeded by the
    scenario's seed. PlacementError names the first agent without room."""
    taken = {agent.id for agent in scenario.agents}
    ids: list[str] = []
    number = 1
    while len(ids) < count:
        agent_id = f"{EXTRA_PREFIX}{number}"
        if agent_id not in taken:
            ids.append(agent_id)
        number += 1
    members = Members(
        tuple(ids), scenario.body, scenario.sensors, EnableFlags(), scenario.comm.radius_m
    )
    w, h = scenario.world.size_m
    placed = Placement(
        (w, h),
        list(scenario.obstacles),
        [(a.start[0], a.start[1], a.body.radius_m) for a in scenario.agents],
        list(scenario.movers),
    )
    goals = goal_placement(placed)
    goals.discs = [(a.goal[0], a.goal[1], a.body.radius_m) for a in scenario.agents if a.goal]
    rng = np.random.default_rng([scenario.seed, zlib.crc32(b"extra agents")])
    extra = random_group(members, rng=rng, region=(0.0, 0.0, w, h), placed=placed, goals=goals)
    return dataclasses.replace(scenario, agents=(*scenario.agents, *extra))
