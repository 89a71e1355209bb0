"""``zenfleet bench --distributed``: the in-process run, over real processes in lockstep.

One run = a Zenoh router on a free loopback port, ``zenfleet world --lockstep`` on the
scenario (written as TOML by :func:`~zenfleet_world.scenario.dump.dump_scenario`, so a
generated scenario or a seed override reaches the world exactly), and one ``zenfleet agent``
process per agent, all in a fresh namespace. This process watches as a plain Zenoh client and
records what the in-process runner records, from the bus:

- poses and movers of ticks 0..T from ``zenfleet/world/state``; the contacts of step k -> k+1
  from the state of tick k+1;
- the wheels each agent sent for tick k (the first ``WheelCommand`` with that tick, decoded
  as the world decodes it — the lockstep world steps with that one too), and its
  arbitration and status from its first ``AgentState`` of tick k that is not a ``no-world``
  heartbeat.

The run ends, as in :func:`~zenfleet.bench.runner.run_in_process`, after ``max_ticks`` steps or
after the first tick at which every agent with a goal is ``arrived`` or ``blocked``; then
every process is stopped. Because the world steps exactly like the in-process loop, with the
same commands through the same codecs, the :class:`RunResult` is equal to the in-process one
bit for bit (``mode`` aside).
"""

from __future__ import annotations

import dataclasses
import socket
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from zenfleet.bench.runner import TERMINAL, AgentTrace, RunResult
from zenfleet.children import ChildGroup, wait_for_port
from zenfleet_agent.runtime import DEFAULT_GOAL_TOLERANCE_M
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusConfigError, BusError, BusOptions, make_config, open_session
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import AgentState, ProtocolError, WheelCommand, WorldState
from zenfleet_protocol.process import RuntimeFailure, UsageError
from zenfleet_world.scenario import Scenario
from zenfleet_world.scenario.dump import dump_scenario

__all__ = ["run_distributed"]


@dataclass
class _Record:
    """What the bus showed, per tick."""

    states: dict[int, WorldState] = field(default_factory=dict)
    wheels: dict[str, dict[int, tuple[float, float]]] = field(default_factory=dict)
    agents: dict[str, dict[int, AgentState]] = field(default_factory=dict)

    def fold(self, key: str, payload: bytes) -> None:
        try:
            if key == keys.WORLD_STATE:
                state = WorldState.decode(payload)
                self.states.setdefault(state.tick, state)
                return
            parsed = keys.parse_agent_key(key)
            if parsed.topic == "wheels":
                command = WheelCommand.decode(payload)
                self.wheels.setdefault(parsed.agent_id, {}).setdefault(command.tick, command.wheels)
            elif parsed.topic == "state":
                agent = AgentState.decode(payload)
                # A heartbeat before the first packet (or after a lost world) says no-world
                # with an empty arbitration: the state of tick k is the first other one.
                if agent.status != "no-world":
                    self.agents.setdefault(parsed.agent_id, {}).setdefault(agent.tick, agent)
        except (ProtocolError, keys.InvalidIdError):
            return  # nothing else publishes on a fresh namespace; never fatal anyway

    def ticks_run(self, ids: list[str], with_goal: list[str], limit: int) -> int | None:
        """T once the run is complete on the bus (see the module docstring), else None."""
        k = 0
        while k < limit:
            have = all(k in self.agents.get(i, {}) and k in self.wheels.get(i, {}) for i in ids)
            if not have or k + 1 not in self.states:
                return None
            if with_goal and all(self.agents[i][k].status in TERMINAL for i in with_goal):
                return k + 1
            k += 1
        return limit if limit in self.states else None


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _check(group: ChildGroup) -> None:
    child = group.first_exited()
    if child is not None:
        raise RuntimeFailure(f"{child.name} exited: {child.last_line() or 'no output'}")


def run_distributed(
    scenario: Scenario,
    *,
    controller: str,
    seed: int | None = None,
    max_ticks: int | None = None,
    workdir: Path | None = None,
    timeout_s: float = 600.0,
    bus: BusOptions | None = None,
) -> RunResult:
    """Run ``scenario`` over real processes in lockstep; see the module docstring.

    ``seed`` replaces ``scenario.seed``; ``max_ticks`` defaults to duration / dt; process logs
    go to ``workdir/logs`` (a temporary folder by default). ``bus`` (the bench's bus flags):
    with ``connect`` endpoints the processes join that router, with its Zenoh config file,
    instead of one started for the run (on a free loopback port, or on ``listen``'s first
    endpoint; the config file is then the router's, as for ``zenfleet up``). Every run has a
    fresh namespace of its own, under ``bus``'s namespace if it has one, so that nothing else
    on a shared router mixes into it. Raises UsageError for bad bus settings and RuntimeFailure
    if the bus cannot be reached, a process dies or the run does not finish within
    ``timeout_s``.
    """
    bus = bus or BusOptions()
    if seed is not None:
        scenario = dataclasses.replace(scenario, seed=seed)
    dt = scenario.world.dt_s
    limit = max_ticks if max_ticks is not None else round(scenario.world.duration_s / dt)
    ids = [a.id for a in scenario.agents]
    with_goal = [a.id for a in scenario.agents if a.goal is not None]
    with tempfile.TemporaryDirectory(prefix="zenfleet-bench-") as tmp:
        folder = workdir or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        scenario_file = folder / "scenario.toml"
        scenario_file.write_text(dump_scenario(scenario), encoding="utf-8")
        own_router = not bus.connect
        endpoints = (
            bus.connect if not own_router else bus.listen[:1] or (f"tcp/127.0.0.1:{_free_port()}",)
        )
        run_space = f"bench-{uuid.uuid4().hex[:12]}"
        namespace = f"{bus.namespace}/{run_space}" if bus.namespace else run_space
        config = ("--zenoh-config", str(bus.zenoh_config)) if bus.zenoh_config else ()
        client_config = () if own_router else config
        options = BusOptions(
            connect=endpoints,
            namespace=namespace,
            zenoh_config=None if own_router else bus.zenoh_config,
        )
        try:  # bad settings fail here, in one line (naming them as given), before any start
            make_config(dataclasses.replace(options, namespace=bus.namespace))
        except BusConfigError as exc:
            raise UsageError(str(exc)) from None
        flags = [*(f for ep in endpoints for f in ("--connect", ep)), "--namespace", namespace]
        flags += client_config
        group = ChildGroup(log_dir=folder / "logs")
        inbox: Inbox[tuple[str, bytes]] = Inbox(1_000_000)
        record = _Record()
        with group.running():
            if own_router:
                group.start("router", ["router", "--listen", endpoints[0], *config])
                wait_for_port(
                    endpoints[0], alive=lambda: group.first_exited() is None, timeout_s=30.0
                )
            try:
                with open_session(options) as session:
                    subs = [
                        session.declare_subscriber(
                            key, lambda s: inbox.put((str(s.key_expr), s.payload.to_bytes()))
                        )
                        for key in (keys.WORLD_STATE, keys.ALL_AGENT_WHEELS, keys.ALL_AGENT_STATES)
                    ]
                    try:
                        group.start(
                            "world",
                            [
                                "world",
                                "--scenario",
                                str(scenario_file),
                                "--lockstep",
                                "--ticks",
                                str(limit),
                                "--log-level",
                                "WARNING",
                                *flags,
                            ],
                        )
                        for agent_id in ids:
                            group.start(
                                f"agent-{agent_id}",
                                [
                                    "agent",
                                    "--id",
                                    agent_id,
                                    "--controller",
                                    controller,
                                    # Lockstep may legitimately wait on the slowest agent.
                                    "--sensor-timeout",
                                    "60",
                                    *flags,
                                ],
                            )
                        ticks = _collect(inbox, record, group, ids, with_goal, limit, timeout_s)
                    finally:
                        for sub in subs:
                            sub.undeclare()
            except BusError as exc:  # the router cannot be reached: one line
                raise RuntimeFailure(str(exc)) from None
    return _result(scenario, controller, record, ticks)


def _collect(  # noqa: PLR0917 - internal
    inbox: Inbox[tuple[str, bytes]],
    record: _Record,
    group: ChildGroup,
    ids: list[str],
    with_goal: list[str],
    limit: int,
    timeout_s: float,
) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        inbox.wait(0.2)
        for key, payload in inbox.drain():
            record.fold(key, payload)
        ticks = record.ticks_run(ids, with_goal, limit)
        if ticks is not None:
            return ticks
        world = next(c for c in group.children if c.name == "world")
        if world.exited() not in (None, 0):
            raise RuntimeFailure(f"world exited: {world.last_line() or 'no output'}")
        for child in group.children:
            if child.name.startswith("agent-") and child.exited() is not None:
                raise RuntimeFailure(f"{child.name} exited: {child.last_line() or 'no output'}")
    raise RuntimeFailure(f"the distributed run did not finish within {timeout_s:.0f} s")


def _result(scenario: Scenario, controller: str, record: _Record, ticks: int) -> RunResult:
    agents: dict[str, AgentTrace] = {}
    for spec in scenario.agents:
        i = spec.id
        states = [record.agents[i][k] for k in range(ticks)]
        agents[i] = AgentTrace(
            id=i,
            start=spec.start,
            goal=spec.goal,
            radius_m=spec.body.radius_m,
            wheel_base_m=spec.body.wheel_base_m,
            oa_enabled=spec.enable.oa,
            poses=np.array(
                [record.states[k].agents[i] for k in range(ticks + 1)], dtype=np.float64
            ).reshape(-1, 3),
            wheels=np.array([record.wheels[i][k] for k in range(ticks)], dtype=np.float64).reshape(
                -1, 2
            ),
            arb=np.array(
                [
                    (s.arb.A, s.arb.B, s.arb.dphi_oa, s.arb.dphi_dtg, s.arb.phi_ref, s.arb.v_ref)
                    for s in states
                ],
                dtype=np.float64,
            ).reshape(-1, 6),
            status=tuple(s.status for s in states),
            contacts=tuple(
                (k, other)
                for k in range(ticks)
                for agent_id, other in record.states[k + 1].contacts
                if agent_id == i
            ),
        )
    movers = [record.states[k].movers for k in range(ticks + 1)]
    return RunResult(
        scenario=scenario,
        seed=scenario.seed,
        controller=controller,
        mode="lockstep",
        ticks=ticks,
        dt_s=scenario.world.dt_s,
        goal_tolerance_m=DEFAULT_GOAL_TOLERANCE_M,
        agents=agents,
        movers=np.array(movers, dtype=np.float64).reshape(len(movers), -1, 3),
    )
