"""``zenfleet world --scenario NAME|FILE``: the world simulator process."""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Sequence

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
from zenfleet_world.engine import WorldEngine
from zenfleet_world.scenario import ScenarioError, load_scenario
from zenfleet_world.service import RealtimeOptions, run_realtime

PROG = "zenfleet world"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description="Run the world simulator of a scenario.")
    parser.add_argument(
        "--scenario", default="default", metavar="NAME|FILE", help="built-in name or TOML file"
    )
    parser.add_argument(
        "--rate",
        type=_positive,
        metavar="HZ",
        help="ticks per wall-clock second (default 1/dt: real time)",
    )
    parser.add_argument(
        "--command-timeout",
        type=_positive,
        default=0.5,
        metavar="S",
        help="a wheel command older than S seconds counts as wheels 0 (default 0.5)",
    )
    parser.add_argument(
        "--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    add_bus_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as exc:
            raise UsageError(str(exc)) from None
        logging.basicConfig(level=args.log_level, format=f"%(asctime)s {PROG}: %(message)s")
        engine = WorldEngine(scenario)
        options = RealtimeOptions(
            rate_hz=args.rate or 1.0 / scenario.world.dt_s,
            command_timeout_s=args.command_timeout,
        )
        bus = BusOptions.from_args(args)
        try:
            with stop_on_signals(StopFlag()) as stop, open_session(bus) as session:
                logging.getLogger("zenfleet.world").info(
                    "scenario %r: %d slots, %.0f Hz",
                    scenario.name,
                    len(engine.agent_ids),
                    options.rate_hz,
                )
                run_realtime(session, engine, stop, options)
        except BusConfigError as exc:
            raise UsageError(str(exc)) from None
        except BusError as exc:
            raise RuntimeFailure(str(exc)) from None
        return EXIT_OK

    return run_cli(PROG, body)
