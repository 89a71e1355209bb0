"""``zenfleet agent --id ID``: one robot as its own OS process."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import zenoh

from zenfleet_agent.comms.commands import SETTINGS, CommandError, Control
from zenfleet_agent.controllers.registry import (
    DEFAULT_CONTROLLER,
    controller_names,
    make_controller,
    uses_neighbours,
)
from zenfleet_agent.memory.store import DEFAULT_RETAIN, LogStoreError, Memory
from zenfleet_agent.runtime import DEFAULT_GOAL_TOLERANCE_M, AgentRuntime
from zenfleet_agent.service import run_agent
from zenfleet_agent.user_layers.contract import LayerCommandError, UserLayer
from zenfleet_agent.user_layers.registry import LayerLoadError, discover, resolve
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, add_bus_arguments, serve
from zenfleet_protocol.messages import LOCKSTEP_RESEND_S
from zenfleet_protocol.process import (
    EXIT_OK,
    OneLineParser,
    RuntimeFailure,
    StopFlag,
    UsageError,
    examples,
    positive,
    run_cli,
)

PROG = "zenfleet agent"
log = logging.getLogger("zenfleet.agent")


def within_setting(name: str) -> Callable[[str], float]:
    """The argparse type of a flag that starts what ``set NAME`` changes later: the same
    range, so that a value given at start is one the resumed memory accepts too."""
    setting = SETTINGS[name]
    return positive(setting.kind, at_least=setting.lo, at_most=setting.hi)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run one agent (robot) of the fleet.",
        epilog=examples(
            "zenfleet agent --id a1",
            "zenfleet agent --id a2 --controller apf --log-dir out/memory",
        ),
    )
    parser.add_argument(
        # Checked after parsing, so that an unknown option is reported before a missing --id.
        "--id",
        dest="agent_id",
        help="agent id ([A-Za-z0-9_-]{1,64}), required",
    )
    parser.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        choices=controller_names(),
        help=f"controller (default {DEFAULT_CONTROLLER})",
    )
    parser.add_argument(
        "--sensor-timeout",
        type=within_setting("sensor_timeout"),
        default=0.5,
        metavar="S",
        help="stop the wheels when no sensor packet arrived for S seconds, and for three of "
        f"the world's tick periods (in lockstep, at least of its {LOCKSTEP_RESEND_S:g} s "
        "resend) (default 0.5)",
    )
    parser.add_argument(
        "--goal-tolerance",
        type=within_setting("goal_tolerance"),
        default=DEFAULT_GOAL_TOLERANCE_M,
        metavar="M",
        help=f"distance at which the goal counts as reached (default {DEFAULT_GOAL_TOLERANCE_M})",
    )
    parser.add_argument(
        "--layer",
        action="append",
        default=[],
        metavar="SPEC",
        help="load a user layer: a registered name (gripper, patrol, follow, or any entry point "
        "of group zenfleet.layers) or module:Class, optionally =JSON configure arguments; "
        "repeatable, stacked in order (first lowest)",
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        metavar="DIR",
        help="durable Layer-4 memory in DIR/<id>.sqlite: survives restarts, the agent resumes "
        "its goal from it (default: a throw-away log in a temporary directory)",
    )
    parser.add_argument(
        "--log-every",
        type=within_setting("log_every"),
        default=10,
        metavar="N",
        help="record sensor, state and field samples every N packets (default 10)",
    )
    parser.add_argument(
        "--log-retain",
        type=positive(int),
        default=DEFAULT_RETAIN,
        metavar="N",
        help=f"keep at most N records, dropping the oldest (default {DEFAULT_RETAIN})",
    )
    parser.add_argument(
        "--log-sync",
        default="normal",
        choices=("normal", "full"),
        help="SQLite synchronous mode: normal survives a crash of the process (kill -9), full "
        "also an OS crash or power loss, at one fsync per commit (default normal)",
    )
    parser.add_argument(
        "--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    add_bus_arguments(parser)
    return parser


def _layers(specs: Sequence[str]) -> tuple[list[UserLayer], list[tuple[str, dict[str, object]]]]:
    try:
        resolved = resolve(specs, discover())
        layers = [spec.cls() for spec in resolved]
    except LayerLoadError as exc:
        raise UsageError(str(exc)) from None
    except Exception as exc:  # a layer class whose constructor fails
        raise UsageError(f"cannot build a layer: {type(exc).__name__}: {exc}") from None
    configs = [(s.cls.name, s.config) for s in resolved if s.config is not None]
    return layers, configs


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        if args.agent_id is None:
            raise UsageError("the option --id is required")
        try:
            agent_id = keys.validate_agent_id(args.agent_id)
        except keys.InvalidIdError as exc:
            raise UsageError(str(exc)) from None
        logging.basicConfig(
            level=args.log_level, format=f"%(asctime)s {PROG} {agent_id}: %(message)s"
        )
        layers, configs = _layers(args.layer)
        control = Control(
            goal_tolerance_m=args.goal_tolerance,
            sensor_timeout_s=args.sensor_timeout,
            log_every=args.log_every,
        )
        with tempfile.TemporaryDirectory(prefix=f"zenfleet-{agent_id}-") as scratch:
            log_dir = args.log_dir if args.log_dir is not None else Path(scratch)
            try:
                memory = Memory(log_dir, agent_id, retain=args.log_retain, sync=args.log_sync)
            except LogStoreError as exc:
                raise RuntimeFailure(str(exc)) from None
            try:
                runtime = AgentRuntime(
                    agent_id=agent_id,
                    controller_name=args.controller,
                    make_controller=lambda platform: make_controller(args.controller, platform),
                    control=control,
                    layers=layers,
                    next_seq=memory.next_seq,
                    listens=uses_neighbours(args.controller),
                )
                for name, config in configs:
                    try:
                        runtime.configure_layer(name, dict(config))
                    except (CommandError, LayerCommandError) as exc:
                        raise UsageError(f"--layer {name}: {exc}") from None
                _resume(runtime, memory)

                def serve_agent(session: zenoh.Session, stop: StopFlag) -> None:
                    run_agent(session, runtime, stop, memory=memory)

                serve(BusOptions.from_args(args), serve_agent)
            finally:
                memory.close()
        return EXIT_OK

    return run_cli(PROG, body)


def _resume(runtime: AgentRuntime, memory: Memory) -> None:
    layers = memory.layers()
    if layers:
        runtime.restore_layers(layers)
    snapshot = memory.control()
    if snapshot is None:
        return
    try:
        control = Control.from_dict(snapshot)
    except CommandError as exc:
        log.warning("not resuming from %s: %s", memory.path, exc)
        return
    # Goal, running, enables and speed come back from memory; the process settings given
    # on this command line (sensor timeout, log decimation) stay as given.
    runtime.restore(
        dataclasses.replace(
            control,
            sensor_timeout_s=runtime.control.sensor_timeout_s,
            log_every=runtime.control.log_every,
        )
    )
    log.info("resumed from %s: goal %s", memory.path, control.goal)
