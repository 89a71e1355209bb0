"""``zenfleet agent --id ID``: one robot as its own OS process."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

from zenfleet_agent.controllers import DEFAULT_CONTROLLER, controller_names, make_controller
from zenfleet_agent.runtime import DEFAULT_GOAL_TOLERANCE_M, AgentRuntime
from zenfleet_agent.service import run_agent
from zenfleet_protocol import keys
from zenfleet_protocol.bus import (
    BusConfigError,
    BusError,
    BusOptions,
    add_bus_arguments,
    open_session,
)
from zenfleet_protocol.process import (
    EXIT_OK,
    OneLineParser,
    RuntimeFailure,
    StopFlag,
    UsageError,
    run_cli,
    stop_on_signals,
)

PROG = "zenfleet agent"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description="Run one agent (robot) of the fleet.")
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
        type=_positive,
        default=0.5,
        metavar="S",
        help="stop the wheels when no sensor packet arrived for S seconds (default 0.5)",
    )
    parser.add_argument(
        "--goal-tolerance",
        type=_positive,
        default=DEFAULT_GOAL_TOLERANCE_M,
        metavar="M",
        help=f"distance at which the goal counts as reached (default {DEFAULT_GOAL_TOLERANCE_M})",
    )
    parser.add_argument(
        "--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    add_bus_arguments(parser)
    return parser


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
        runtime = AgentRuntime(
            agent_id=agent_id,
            controller_name=args.controller,
            make_controller=lambda platform: make_controller(args.controller, platform),
            sensor_timeout_s=args.sensor_timeout,
            goal_tolerance_m=args.goal_tolerance,
        )
        options = BusOptions.from_args(args)
        try:
            with stop_on_signals(StopFlag()) as stop, open_session(options) as session:
                run_agent(session, runtime, stop)
        except BusConfigError as exc:
            raise UsageError(str(exc)) from None
        except BusError as exc:
            raise RuntimeFailure(str(exc)) from None
        return EXIT_OK

    return run_cli(PROG, body)
