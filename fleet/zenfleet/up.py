"""``zenfleet up``: router, world and one OS process per agent on this machine, watched live.

The launcher is itself a Zenoh client: it waits on liveliness (world, then every agent) rather
than on sleeps, follows ``world/state`` and every agent's ``events`` (never the agents'
per-tick states: zenfleet.progress), and ends when every started agent reached its goal, at
``--duration`` (simulated seconds), when a child dies, or on Ctrl-C/SIGTERM. It always stops
every child and says why. In realtime the world's clock holds at tick 0 until every agent is
live (at most ``AGENTS_GRACE_S``), so arrival times measure driving, not booting.

``--agents N`` beyond the scenario's slots adds agents ``x1``… placed and given goals the way
a random group is (``zenfleet_world.scenario.groups.with_extra_agents``); the scenario run is
then written to ``OUT/scenario.toml``.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import zenoh
from rich.console import Console
from rich.live import Live
from rich.table import Table

from zenfleet.children import ChildGroup, wait_for_port
from zenfleet.progress import FleetProgress
from zenfleet_agent.controllers.registry import DEFAULT_CONTROLLER, controller_names
from zenfleet_operator.render import console
from zenfleet_operator.viewer import DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT, port_number
from zenfleet_protocol import keys, limits
from zenfleet_protocol.bus import DEFAULT_ENDPOINT, BusError, BusOptions, open_session
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import (
    AgentEvent,
    CommandReply,
    ProtocolError,
    TickTiming,
    WorldState,
)
from zenfleet_protocol.process import (
    EXIT_FAILURE,
    EXIT_OK,
    OneLineParser,
    RuntimeFailure,
    StopFlag,
    UsageError,
    examples,
    positive,
    run_cli,
    stop_on_signals,
    warn,
)
from zenfleet_world.cli import MAX_RATE_HZ, MIN_RATE_HZ
from zenfleet_world.info import wire_checked
from zenfleet_world.scenario import Scenario, ScenarioError, load_scenario
from zenfleet_world.scenario.dump import dump_scenario
from zenfleet_world.scenario.groups import PlacementError, with_extra_agents

PROG = "zenfleet up"
#: The summary's ``outcome`` of a run that ended at its goals (see also :func:`_timed_out`).
GOALS_REACHED = "every goal reached"
RERUN_MODES = ("save", "serve", "spawn", "off")
MONITOR_NAME = "up"
# The Rerun viewer installed next to this Python (the rerun-sdk wheel ships it).
_RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent)) or "rerun"
_ZENFLEET = shutil.which("zenfleet", path=str(Path(sys.executable).parent)) or "zenfleet"
STARTUP_TIMEOUT_S = 30.0
WORLD_SILENCE_TIMEOUT_S = 5.0
#: Realtime: the world's clock starts at the latest this long after the world came up.
AGENTS_GRACE_S = 120.0
#: The live table shows every agent up to this many, else the counts and the furthest.
TABLE_ROWS = 20
#: The live display is redrawn at most this often (s): a rich table costs milliseconds.
REDRAW_S = 0.5


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Start router, world and one process per agent; watch them reach their goals.",
        epilog=examples(
            "zenfleet up                                    the default scenario, watched live",
            "zenfleet up --scenario circle8 --lockstep      reproducible to the bit",
            "zenfleet up --scenario my.toml --duration 30 --out out/try",
            "zenfleet up --rerun serve --web-port 9190 --grpc-port 9976",
        ),
    )
    parser.add_argument(
        "--scenario",
        default="default",
        metavar="NAME|FILE",
        help="a built-in scenario (zenfleet scenarios lists them) or a TOML file "
        "(default: default)",
    )
    parser.add_argument(
        "--agents",
        type=positive(int),
        metavar="N",
        help="start the first N scenario slots; beyond the slots, add agents x1… at free spots "
        "with random goals (seeded by the scenario)",
    )
    parser.add_argument(
        "--duration",
        type=positive(float),
        metavar="S",
        help="end after S simulated seconds (default: the scenario's duration)",
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="output folder (default out/up-<scenario>-<time>)"
    )
    parser.add_argument(
        "--controller",
        default=None,
        choices=controller_names(),
        metavar="NAME",
        help=f"controller of every agent: {', '.join(controller_names())} "
        f"(default {DEFAULT_CONTROLLER})",
    )
    parser.add_argument(
        "--rate",
        type=positive(at_least=MIN_RATE_HZ, at_most=MAX_RATE_HZ),
        metavar="HZ",
        help="world tick rate (default 1/dt)",
    )
    parser.add_argument(
        "--listen",
        metavar="EP",
        default=DEFAULT_ENDPOINT,
        help=f"router endpoint (default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument(
        "--connect", action="append", metavar="EP", help="link the router to another router"
    )
    parser.add_argument("--namespace", metavar="NS", help="Zenoh namespace of this run")
    parser.add_argument("--zenoh-config", metavar="FILE", help="json5 config for the router")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="the world waits for every agent each tick (reproducible runs; needs every slot)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no live table, plain lines")
    parser.add_argument(
        "--require-success",
        action="store_true",
        help="exit 1 unless every agent with a goal reached it and no agent touched anything "
        "(by default a run that ends at its goals or at --duration exits 0)",
    )
    parser.add_argument(
        "--rerun",
        choices=RERUN_MODES,
        default="save",
        help="Rerun monitor: save OUT/fleet.rrd (default), serve a web viewer on 127.0.0.1, "
        "spawn the native viewer, or off",
    )
    parser.add_argument(
        "--web-port",
        type=port_number,
        metavar="PORT",
        help=f"with --rerun serve: the web viewer's port (default {DEFAULT_WEB_PORT})",
    )
    parser.add_argument(
        "--grpc-port",
        type=port_number,
        metavar="PORT",
        help=f"with --rerun serve: the gRPC server's port (default {DEFAULT_GRPC_PORT})",
    )
    return parser


@dataclass(frozen=True, slots=True)
class Plan:
    scenario: Scenario
    #: What the world loads: the scenario as given, or the file written with the extra agents.
    scenario_ref: str
    agent_ids: tuple[str, ...]
    duration_s: float
    out: Path
    endpoint: str


def _check_ports(args: argparse.Namespace) -> None:
    given = [f"--{n}-port" for n in ("web", "grpc") if getattr(args, f"{n}_port") is not None]
    if given and args.rerun != "serve":
        verb = "needs" if len(given) == 1 else "need"
        raise UsageError(f"{' and '.join(given)} {verb} --rerun serve (got --rerun {args.rerun})")
    web = args.web_port or DEFAULT_WEB_PORT
    if web == (args.grpc_port or DEFAULT_GRPC_PORT):
        raise UsageError(f"--web-port and --grpc-port must differ (both {web})")


def _plan(args: argparse.Namespace) -> Plan:
    _check_ports(args)
    try:
        scenario = wire_checked(load_scenario(args.scenario))
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    for warning in scenario.warnings:
        warn(PROG, warning)
    given = len(scenario.agents)
    count = args.agents if args.agents is not None else given
    if count > given:
        scenario = _with_extra_agents(scenario, count - given, f"--agents {count}")
    slots = tuple(agent.id for agent in scenario.agents)
    if count == 0:
        raise UsageError(f"scenario {scenario.name!r} has no agents")
    if args.lockstep and count < len(slots):
        raise UsageError(
            f"--lockstep starts only when every slot joined: drop --agents {count} "
            f"(scenario {scenario.name!r} has {len(slots)} slots)"
        )
    proto, _, address = args.listen.partition("/")
    port = address.rpartition(":")[2]
    if proto != "tcp" or not (port.isascii() and port.isdigit()):
        # Checked before anything starts: up waits for its router's TCP port.
        raise UsageError(f"--listen {args.listen!r}: up supports tcp/HOST:PORT endpoints")
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    out = args.out or Path("out") / f"up-{scenario.name}-{stamp}"
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: not a directory")
    try:  # before anything starts: the logs, the memory and the summary all go there
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: {exc.strerror or exc}") from None
    ref = str(Path(args.scenario).resolve()) if Path(args.scenario).is_file() else args.scenario
    if count > given:
        written = out / "scenario.toml"
        written.write_text(dump_scenario(scenario))
        ref = str(written.resolve())
    return Plan(
        scenario=scenario,
        scenario_ref=ref,
        agent_ids=slots[:count],
        duration_s=args.duration or scenario.world.duration_s,
        out=out,
        endpoint=args.listen,
    )


#: Random placement jams near half the arena covered by discs: beyond, refuse at once.
MAX_COVER = 0.5


def _with_extra_agents(scenario: Scenario, count: int, flag: str) -> Scenario:
    total = len(scenario.agents) + count
    if total > limits.MAX_ITEMS:
        raise UsageError(f"{flag}: at most {limits.MAX_ITEMS} agents")
    w, h = scenario.world.size_m
    cover = sum(math.pi * a.body.radius_m**2 for a in scenario.agents)
    cover += count * math.pi * scenario.body.radius_m**2
    if cover > MAX_COVER * w * h:
        raise UsageError(
            f"{flag}: {total} bodies would cover {100 * cover / (w * h):.0f} % of the "
            f"{w:g} x {h:g} m arena of scenario {scenario.name!r}; random placement stops "
            f"near {100 * MAX_COVER:.0f} % (fewer agents, or a larger arena)"
        )
    try:
        return wire_checked(with_extra_agents(scenario, count))
    except PlacementError as exc:
        w, h = scenario.world.size_m
        raise UsageError(
            f"{flag}: no free {exc.what} for agent {exc.agent_id!r} in the {w:g} x {h:g} m "
            f"arena of scenario {scenario.name!r} (fewer agents, or a larger arena)"
        ) from None
    except ScenarioError as exc:
        raise UsageError(f"{flag}: {exc}") from None


def _table(
    rows: list[dict[str, Any]], plan: Plan, t_s: float, *, caption: str | None = None
) -> Table:
    """The fleet table of ``rows`` (the summary's per-agent objects, or :func:`_live_rows`)."""
    table = Table(
        title=f"{plan.scenario.name}  t = {t_s:6.2f} s / {plan.duration_s:g} s", caption=caption
    )
    for column in ("agent", "status", "x", "y", "heading", "to goal", "contacts", "arrived at"):
        table.add_column(column, justify="left" if column in ("agent", "status") else "right")
    for row in rows:
        pose, dist, arrived = row["pose"], row["distance_to_goal_m"], row["time_s"]
        table.add_row(
            row["id"],
            row["status"],
            f"{pose[0]:.2f}" if pose else "-",
            f"{pose[1]:.2f}" if pose else "-",
            f"{round(math.degrees(pose[2]))}°" if pose else "-",  # round: never "-0°"
            f"{dist:.2f} m" if dist is not None else "-",
            str(row["contacts"]),
            f"{arrived:.2f} s" if arrived is not None else "-",
        )
    return table


def _live_rows(progress: FleetProgress) -> list[dict[str, Any]]:
    """What the live table shows: each agent's newest status and pose, the contacts folded so
    far; beyond :data:`TABLE_ROWS` agents, only the furthest from their goals of those not
    arrived."""
    agents = list(progress.agents.values())
    if len(agents) > TABLE_ROWS:
        agents = [p for p in agents if p.status != "arrived"]
        agents.sort(key=lambda p: -(p.distance_to_goal_m or 0.0))
        agents = agents[:TABLE_ROWS]
    return [
        {
            "id": p.agent_id,
            "status": p.status,
            "pose": p.live_pose,
            "distance_to_goal_m": p.distance_to_goal_m,
            "contacts": p.contact_ticks,
            "time_s": p.arrived_t_s,
        }
        for p in agents
    ]


def _live_caption(progress: FleetProgress) -> str:
    """Below the live table: how many agents are in each status, and how well the world keeps
    time."""
    counts = ", ".join(f"{n} {status}" for status, n in progress.counts().items())
    return f"{counts}\n{timing_line(progress.timing)}"


def timing_line(timing: TickTiming | None) -> str:
    """``real-time factor 0.99 · late ticks 0 of 240 · commands not fresh 0.1 %``."""
    if timing is None:
        return "world timing: not reported yet"
    rtf = "-" if timing.rtf is None else f"{timing.rtf:.2f}"
    driven = timing.fresh_commands + timing.stale_commands + timing.missing_commands
    not_fresh = timing.stale_commands + timing.missing_commands
    share = f"{100.0 * not_fresh / driven:.1f} %" if driven else "-"
    return (
        f"real-time factor {rtf} · late ticks {timing.late_ticks} of {timing.ticks} · "
        f"commands not fresh {share}"
    )


class _Watch:
    """The launcher's own subscriptions, handed over to its loop through inboxes."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.alive: Inbox[tuple[str, zenoh.SampleKind]] = Inbox(4096)
        self.events: Inbox[tuple[str, bytes]] = Inbox(65536)
        # Deep: every world state folds into the summary's paths and contacts (a lockstep
        # world ticks as fast as its agents answer).
        self.world: Inbox[bytes] = Inbox(8192)
        self._subs = [
            session.liveliness().declare_subscriber(
                f"{keys.ROOT}/alive/**",
                lambda s: self.alive.put((str(s.key_expr), s.kind)),
                history=True,
            ),
            session.declare_subscriber(
                keys.ALL_AGENT_EVENTS,
                lambda s: self.events.put((str(s.key_expr), s.payload.to_bytes())),
            ),
            session.declare_subscriber(
                keys.WORLD_STATE, lambda s: self.world.put(s.payload.to_bytes())
            ),
        ]
        self.live: set[str] = set()

    def update_live(self) -> None:
        for key, kind in self.alive.drain():
            if kind == zenoh.SampleKind.PUT:
                self.live.add(key)
            else:
                self.live.discard(key)

    def world_status(self, timeout_s: float = 2.0) -> dict[str, Any] | None:
        """The world's status (``world/@ctl/status``), None if it does not answer."""
        for reply in self.session.get(keys.world_ctl("status"), timeout=timeout_s):
            if reply.ok is None:
                continue
            try:
                ack = CommandReply.decode(reply.ok.payload.to_bytes())
            except ProtocolError:
                continue
            return ack.data if ack.ok else None
        return None

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def _wait_live(
    watch: _Watch, wanted: set[str], group: ChildGroup, stop: StopFlag, what: str
) -> None:
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while not wanted <= watch.live:
        if stop.is_set():
            raise RuntimeFailure(f"{stop.reason} during startup")
        _check_children(group)
        if time.monotonic() > deadline:
            missing = ", ".join(sorted(k.rsplit("/", 1)[-1] for k in wanted - watch.live))
            raise RuntimeFailure(
                f"{what} did not come up within {STARTUP_TIMEOUT_S:.0f} s: {missing}"
            )
        watch.alive.wait(0.1)
        watch.update_live()


def _check_children(group: ChildGroup) -> None:
    child = group.first_exited()
    if child is not None:
        detail = child.last_line()
        raise RuntimeFailure(
            f"{child.name} exited with code {child.exited()}"
            + (f": {detail}" if detail else "")
            + f" (log: {child.log_path})"
        )


def _start_monitor(
    plan: Plan,
    mode: str,
    bus: list[str],
    *,
    ports: list[str],
    group: ChildGroup,
    watch: _Watch,
    stop: StopFlag,
    console: Console,
) -> Path | None:
    """Start ``zenfleet monitor`` before the world, so the recording has the run from tick 0.

    Returns the recording file (``save``), else None; ``serve`` prints the viewer's URL.
    """
    if mode == "off":
        return None
    args = ["monitor", *bus, "--name", MONITOR_NAME, *ports]
    recording = plan.out / "fleet.rrd"
    if mode == "save":
        args += ["--save", str(recording)]
    else:
        args += [f"--{mode}"]
    monitor = group.start("monitor", args)
    _wait_live(watch, {keys.alive_monitor(MONITOR_NAME)}, group, stop, "the Rerun monitor")
    if mode == "save":
        console.print(f"{PROG}: recording the run to {recording}", soft_wrap=True)
        return recording
    for line in monitor.log_path.read_text(errors="replace").splitlines():
        if "web viewer at" in line or "native viewer" in line:
            console.print(line, soft_wrap=True)
    return None


def _stop_fleet_before_monitor(group: ChildGroup) -> None:
    """Stop the world and the agents first, so the monitor still records their last states and
    events; ``group.running`` then stops the monitor (closing the recording) and the router."""
    fleet = [c for c in group.children if c.name not in ("monitor", "router")]
    ChildGroup(log_dir=group.log_dir, children=fleet).stop_all()


def _run(plan: Plan, args: argparse.Namespace, console: Console) -> int:
    group = ChildGroup(log_dir=plan.out / "logs")
    bus = ["--connect", plan.endpoint]
    if args.namespace:
        bus += ["--namespace", args.namespace]
    router_args = ["router", "--listen", plan.endpoint]
    for endpoint in args.connect or ():
        router_args += ["--connect", endpoint]
    if args.zenoh_config:
        router_args += ["--zenoh-config", args.zenoh_config]
    progress = FleetProgress.for_goals(
        {a.id: a.goal for a in plan.scenario.agents if a.id in plan.agent_ids},
        end_t_s=plan.duration_s,
    )
    outcome = "interrupted"
    failure: str | None = None
    recording: Path | None = None
    with stop_on_signals(StopFlag()) as stop, group.running(), ExitStack() as stack:
        router = group.start("router", router_args)
        wait_for_port(
            plan.endpoint, alive=lambda: router.exited() is None, timeout_s=STARTUP_TIMEOUT_S
        )
        try:
            session = stack.enter_context(
                open_session(BusOptions(connect=(plan.endpoint,), namespace=args.namespace))
            )
        except BusError as exc:
            raise RuntimeFailure(str(exc)) from None
        watch = _Watch(session)
        stack.callback(watch.close)
        ports = [
            arg
            for flag, value in (("--web-port", args.web_port), ("--grpc-port", args.grpc_port))
            if value is not None
            for arg in (flag, str(value))
        ]
        recording = _start_monitor(
            plan,
            args.rerun,
            bus,
            ports=ports,
            group=group,
            watch=watch,
            stop=stop,
            console=console,
        )
        world_args = ["world", "--scenario", plan.scenario_ref, *bus]
        if args.rate:
            world_args += ["--rate", str(args.rate)]
        if args.lockstep:
            world_args.append("--lockstep")
        else:
            world_args += ["--wait-for-agents", str(AGENTS_GRACE_S)]
        group.start("world", world_args)
        _wait_live(watch, {keys.ALIVE_WORLD}, group, stop, "the world")
        for agent_id in plan.agent_ids:
            # Each run keeps its agents' Layer-4 memory in its own folder, so a new run never
            # resumes the goals of an old one.
            agent_args = ["agent", "--id", agent_id, "--log-dir", str(plan.out / "memory"), *bus]
            if args.controller:
                agent_args += ["--controller", args.controller]
            group.start(f"agent-{agent_id}", agent_args)
        _wait_live(watch, {keys.alive_agent(a) for a in plan.agent_ids}, group, stop, "agents")
        console.print(
            f"{PROG}: {len(plan.agent_ids)} agents live on {plan.endpoint}; logs in {plan.out}"
        )
        try:
            outcome = _follow(
                plan,
                watch,
                group=group,
                stop=stop,
                progress=progress,
                console=console,
                plain=args.no_progress,
            )
        except RuntimeFailure as exc:
            failure = str(exc)
            outcome = f"failed: {failure}"
        world_status = watch.world_status()
        if args.rerun != "off":
            _stop_fleet_before_monitor(group)
    end = progress.summary()
    summary = end | {
        "outcome": outcome,
        "scenario": plan.scenario.name,
        "world": _world_summary(world_status, progress.timing),
    }
    (plan.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    rows = end["agents"] if len(end["agents"]) <= TABLE_ROWS else _not_arrived(end["agents"])
    console.print(_table(rows, plan, end["t_s"], caption=timing_line(progress.timing)))
    console.print(
        f"{PROG}: {outcome} ({_verdict(summary)}); summary in {plan.out / 'summary.json'}"
    )
    if recording is not None:
        for line in replay_hints(recording):
            console.print(f"{PROG}: {line}", soft_wrap=True)  # commands to copy: never wrapped
    if failure is not None:
        raise RuntimeFailure(failure)
    # docs/design.md §6: up ends when every goal is reached or at --duration, prints a summary and
    # exits 0; stopped early (a signal) it exits 1. --require-success makes a run whose
    # summary is not a success (a goal missed, a contact) exit 1 too.
    ended = outcome in {GOALS_REACHED, _timed_out(plan.duration_s)}
    if not ended or (args.require_success and not summary["success"]):
        return EXIT_FAILURE
    return EXIT_OK


def replay_hints(recording: Path) -> list[str]:
    """How to look at ``recording``: in a browser (works without a display), and natively."""
    return [
        f"recording in {recording}",
        f"view it in a browser (no display needed): {_ZENFLEET} monitor --view {recording}",
        f"or with a display: {_RERUN} {recording}",
    ]


def _not_arrived(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The summary rows of the agents with a goal they did not reach, furthest first."""
    missed = [r for r in rows if r["goal"] is not None and r["time_s"] is None]
    return sorted(missed, key=lambda r: -(r["distance_to_goal_m"] or 0.0))[:TABLE_ROWS]


#: The world status's time keeping figures the summary keeps (zenfleet_world.timing).
_WORLD_FIGURES = (
    *("rtf", "rtf_total", "ticks", "late_ticks"),
    *("fresh_commands", "stale_commands", "missing_commands"),
    *("latency_p50_s", "latency_p99_s", "not_fresh"),
)


def _world_summary(
    status: dict[str, Any] | None, timing: TickTiming | None
) -> dict[str, Any] | None:
    """What the summary says of the world's time keeping: its final status's figures (with the
    loop latency and the per-agent counts), else those of its last state."""
    if status is not None and "ticks" in status:
        return {k: status[k] for k in _WORLD_FIGURES if k in status}
    return timing.to_dict() if timing is not None else None


def _verdict(summary: dict[str, Any]) -> str:
    """``success``, or what kept the run from being one (goals missed, agents touching)."""
    if summary["success"]:
        return "success"
    missed = [a["id"] for a in summary["agents"] if a["goal"] is not None and a["time_s"] is None]
    touched = [a["id"] for a in summary["agents"] if a["contacts"]]
    why = []
    if missed:
        why.append(f"goal not reached: {_ids(missed)}")
    if touched:
        why.append(f"contacts: {_ids(touched)}")
    return "not a success: " + "; ".join(why)


def _ids(ids: list[str], most: int = 8) -> str:
    more = f" and {len(ids) - most} more" if len(ids) > most else ""
    return ", ".join(ids[:most]) + more


def _timed_out(duration_s: float) -> str:
    """The summary's ``outcome`` of a run that ended at its duration."""
    return f"duration of {duration_s:g} s reached"


def _follow(
    plan: Plan,
    watch: _Watch,
    *,
    group: ChildGroup,
    stop: StopFlag,
    progress: FleetProgress,
    console: Console,
    plain: bool,
) -> str:
    live_display = (
        None if plain or not console.is_terminal else Live(console=console, auto_refresh=False)
    )
    last_world_s = time.monotonic()
    last_status: dict[str, str] = {}
    drawn_s = -math.inf
    try:
        if live_display is not None:
            live_display.start()
        while True:
            if stop.is_set():
                return f"stopped: {stop.reason}"
            _check_children(group)
            watch.world.wait(0.1)
            # The world's stream first: every event sent before a world state drained here is
            # then drained too (progress.py folds a world tick once the next one is in).
            for payload in watch.world.drain():
                try:
                    progress.on_world_state(WorldState.decode(payload), time.monotonic())
                except ProtocolError:
                    continue
                last_world_s = time.monotonic()
            for key, payload in watch.events.drain():
                try:
                    agent_id = keys.parse_agent_key(key).agent_id
                    progress.on_agent_event(agent_id, AgentEvent.decode(payload))
                except (keys.InvalidIdError, ProtocolError):
                    continue
            progress.advance(time.monotonic())
            if live_display is not None:
                if time.monotonic() - drawn_s >= REDRAW_S:
                    drawn_s = time.monotonic()
                    table = _table(
                        _live_rows(progress), plan, progress.t_s, caption=_live_caption(progress)
                    )
                    live_display.update(table, refresh=True)
            else:
                for p in progress.agents.values():
                    if last_status.get(p.agent_id) != p.status:
                        last_status[p.agent_id] = p.status
                        console.print(f"t={progress.t_s:7.2f} s  {p.agent_id}: {p.status}")
            if progress.ended == "goals":
                return GOALS_REACHED
            if progress.ended == "duration":
                return _timed_out(plan.duration_s)
            if time.monotonic() - last_world_s > WORLD_SILENCE_TIMEOUT_S:
                raise RuntimeFailure(f"no world state for {WORLD_SILENCE_TIMEOUT_S:.0f} s")
    finally:
        if live_display is not None:
            live_display.stop()


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_cli(PROG, lambda: _run(_plan(args), args, console()))
