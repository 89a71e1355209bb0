"""The in-process bench runner: world engine and agent runtimes wired without Zenoh.

Per tick k, exactly the code path of a distributed lockstep run (docs/design.md §2):

1. ``engine.sense()``;
2. each agent's ``SensorPacket(tick, t, pose, wheels, ranges, contact, fields)``, built by
   ``zenfleet_world.info.sensor_packet`` as the world service builds it, goes through
   ``encode()`` / ``decode()``;
3. ``AgentRuntime.on_sensors(packet, now_s=t)`` — one runtime per agent, set up from
   ``world_info(scenario, mode="lockstep")`` round-tripped through its codec;
4. the answer's ``WheelCommand`` goes through ``encode()`` / ``decode()``;
5. ``engine.step(wheels)`` integrates k -> k+1.

So ``zenfleet bench --distributed`` can reproduce a :class:`RunResult` bit for bit.
The run ends at ``max_ticks`` or as soon as every agent with a goal is ``arrived`` or
``blocked`` (both latch in the controllers that report them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from zenfleet_agent.controllers.contract import Controller, Platform
from zenfleet_agent.controllers.registry import make_controller, uses_neighbours
from zenfleet_agent.runtime import DEFAULT_GOAL_TOLERANCE_M, AgentRuntime
from zenfleet_protocol.cells import Cell
from zenfleet_protocol.messages import NearState, SensorPacket, WheelCommand, WorldInfo
from zenfleet_world.engine import WorldEngine
from zenfleet_world.info import sensor_packet, world_info
from zenfleet_world.scenario import Scenario

FloatArray = npt.NDArray[np.float64]

__all__ = ["AgentTrace", "NearExchange", "RunResult", "make_runtime", "run_in_process"]

#: Statuses after which an agent with a goal is done for the purpose of ending a run early.
TERMINAL = frozenset({"arrived", "blocked"})


@dataclass(frozen=True, eq=False)
class AgentTrace:
    """What one agent did, tick by tick (T = ticks run).

    ``poses`` (T + 1, 3) ``[x, y, φ]`` at ticks 0..T; ``wheels`` (T, 2) the commanded
    ``[vR, vL]`` for ticks 0..T-1 (as decoded by the world); ``arb`` (T, 6) the arbitration
    ``[A, B, dphi_oa, dphi_dtg, phi_ref, v_ref]`` the agent reported; ``status`` (T,) its
    status; ``contacts`` the (tick, other) of every contact of a step k -> k+1.
    """

    id: str
    start: tuple[float, float, float]
    goal: tuple[float, float] | None
    radius_m: float
    wheel_base_m: float
    oa_enabled: bool
    poses: FloatArray
    wheels: FloatArray
    arb: FloatArray
    status: tuple[str, ...]
    contacts: tuple[tuple[int, str], ...]


@dataclass(frozen=True, eq=False)
class RunResult:
    """One run of one scenario, seed and controller; ``mode`` is ``"in-process"`` here
    (``"lockstep"`` for a distributed run that reproduces it)."""

    scenario: Scenario
    seed: int
    controller: str
    mode: str
    ticks: int
    dt_s: float
    goal_tolerance_m: float
    agents: dict[str, AgentTrace] = field(default_factory=dict)
    #: (T + 1, M, 3) ``[x, y, r]`` of the scenario's scripted movers at ticks 0..T.
    movers: FloatArray = field(default_factory=lambda: np.zeros((1, 0, 3)))

    def same_trajectories(self, other: RunResult) -> bool:
        """Whether both runs have bit-identical poses and wheel commands for every agent."""
        if self.ticks != other.ticks or set(self.agents) != set(other.agents):
            return False
        return all(
            np.array_equal(a.poses, other.agents[k].poses)
            and np.array_equal(a.wheels, other.agents[k].wheels)
            for k, a in self.agents.items()
        )


def make_runtime(
    agent_id: str,
    controller: str,
    info: WorldInfo,
    *,
    factory: Callable[[Platform], Controller[Any]] | None = None,
) -> AgentRuntime:
    """An agent runtime for ``agent_id`` running ``controller``, joined to world ``info``."""
    runtime = AgentRuntime(
        agent_id=agent_id,
        controller_name=controller,
        make_controller=factory or (lambda platform: make_controller(controller, platform)),
        listens=uses_neighbours(controller),
    )
    runtime.on_world_info(info)
    return runtime


@dataclass
class NearExchange:
    """Layer 6 between agents in one process, as over Zenoh: the near states one tick
    publishes, each through its wire form, handed to every listening runtime from the cells
    its coverage would hold (those within its radius and the entry margin of where it stood),
    a superset of whom its radius then admits, as a subscriber's cells are."""

    _cells: dict[Cell, list[NearState]] = field(default_factory=dict)
    _all: list[NearState] = field(default_factory=list)

    def publish(self, runtime: AgentRuntime, near: NearState | None) -> None:
        listening = runtime.listening
        if near is None or listening is None:
            return
        near = NearState.decode(near.encode())
        self._all.append(near)
        cell = listening.grid.cell_of(near.pose[0], near.pose[1])
        self._cells.setdefault(cell, []).append(near)

    def deliver(
        self, listeners: dict[str, AgentRuntime], at: dict[str, tuple[float, float]]
    ) -> None:
        """Hand the tick's states to ``listeners`` (by id), each standing at ``at[id]``, and
        start the next tick."""
        for agent_id, runtime in listeners.items():
            listening = runtime.listening
            if listening is None:
                continue
            if listening.everything:
                heard = self._all
            else:
                x, y = at[agent_id]
                reach = listening.radius_m + listening.enter_m
                cells = listening.grid.cells_within(x, y, reach)
                heard = [s for cell in cells for s in self._cells.get(cell, ())]
            for state in heard:
                runtime.on_neighbour_state(state)
        self._cells = {}
        self._all = []


def run_in_process(
    scenario: Scenario,
    *,
    controller: str,
    seed: int | None = None,
    max_ticks: int | None = None,
    controllers: dict[str, str] | None = None,
) -> RunResult:
    """Run ``scenario`` with every agent on ``controller`` (``controllers`` may override it
    per agent id); ``seed`` replaces ``scenario.seed``; ``max_ticks`` defaults to the
    scenario's duration / dt. Raises ValueError for an unknown controller name."""
    import dataclasses

    if seed is not None:
        scenario = dataclasses.replace(scenario, seed=seed)
    dt = scenario.world.dt_s
    limit = max_ticks if max_ticks is not None else round(scenario.world.duration_s / dt)
    engine = WorldEngine(scenario)
    info = WorldInfo.decode(world_info(scenario, mode="lockstep").encode())
    names = {a.id: (controllers or {}).get(a.id, controller) for a in scenario.agents}
    runtimes = {
        agent_id: make_runtime(agent_id, names[agent_id], info) for agent_id in engine.agent_ids
    }
    ids = engine.agent_ids
    poses: dict[str, list[tuple[float, float, float]]] = {i: [] for i in ids}
    wheels_log: dict[str, list[tuple[float, float]]] = {i: [] for i in ids}
    arb_log: dict[str, list[tuple[float, ...]]] = {i: [] for i in ids}
    status_log: dict[str, list[str]] = {i: [] for i in ids}
    contacts: dict[str, list[tuple[int, str]]] = {i: [] for i in ids}
    with_goal = [a.id for a in scenario.agents if a.goal is not None]
    mover_log: list[tuple[tuple[float, float, float], ...]] = []
    tick = 0
    # Layer 6 as over Zenoh: at tick k every agent has heard the near states of tick k-1 of
    # the cells around it (zenfleet_agent.comms.neighbours).
    exchange = NearExchange()
    listeners = {i: runtimes[i] for i in ids if runtimes[i].listening is not None}
    while tick < limit:
        mover_log.append(engine.movers())
        readings = engine.sense()
        exchange.deliver(listeners, {i: readings[i].pose[:2] for i in listeners})
        commands: dict[str, tuple[float, float]] = {}
        for agent_id in ids:
            reading = readings[agent_id]
            packet = sensor_packet(reading, tick=engine.tick, t_s=engine.t_s)
            packet = SensorPacket.decode(packet.encode())
            out = runtimes[agent_id].on_sensors(packet, packet.t)
            command = out.wheels or WheelCommand(tick=packet.tick, wheels=(0.0, 0.0))
            commands[agent_id] = WheelCommand.decode(command.encode()).wheels
            poses[agent_id].append(reading.pose)
            wheels_log[agent_id].append(commands[agent_id])
            a = out.state.arb
            arb_log[agent_id].append((a.A, a.B, a.dphi_oa, a.dphi_dtg, a.phi_ref, a.v_ref))
            status_log[agent_id].append(out.state.status)
            exchange.publish(runtimes[agent_id], out.near)
        for agent_id, other in engine.step(commands):
            contacts[agent_id].append((tick, other))
        tick += 1
        if with_goal and all(status_log[i][-1] in TERMINAL for i in with_goal):
            break
    final = engine.poses()
    mover_log.append(engine.movers())
    agents: dict[str, AgentTrace] = {}
    for spec in scenario.agents:
        i = spec.id
        agents[i] = AgentTrace(
            id=i,
            start=spec.start,
            goal=spec.goal,
            radius_m=spec.body.radius_m,
            wheel_base_m=spec.body.wheel_base_m,
            oa_enabled=spec.enable.oa,
            poses=np.array([*poses[i], final[i]], dtype=np.float64).reshape(-1, 3),
            wheels=np.array(wheels_log[i], dtype=np.float64).reshape(-1, 2),
            arb=np.array(arb_log[i], dtype=np.float64).reshape(-1, 6),
            status=tuple(status_log[i]),
            contacts=tuple(contacts[i]),
        )
    return RunResult(
        scenario=scenario,
        seed=scenario.seed,
        controller=controller,
        mode="in-process",
        ticks=tick,
        dt_s=dt,
        goal_tolerance_m=DEFAULT_GOAL_TOLERANCE_M,
        agents=agents,
        movers=np.array(mover_log, dtype=np.float64).reshape(len(mover_log), -1, 3),
    )
