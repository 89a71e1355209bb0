"""``zenfleet world --scenario NAME|FILE [--lockstep]``: the world simulator process."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

import zenoh

from zenfleet_protocol.bus import BusOptions, add_bus_arguments, serve
from zenfleet_protocol.process import (
    EXIT_OK,
    OneLineParser,
    StopFlag,
    UsageError,
    examples,
    positive,
    run_cli,
    warn,
)
from zenfleet_world.allocator import tune_malloc
from zenfleet_world.engine import WorldEngine
from zenfleet_world.info import wire_checked
from zenfleet_world.scenario import ScenarioError, load_scenario
from zenfleet_world.service import WorldOptions, run_world

PROG = "zenfleet world"
#: --rate's bounds: a tick at least every 1000 s, at most 10 000 a second.
MIN_RATE_HZ = 1e-3
MAX_RATE_HZ = 1e4


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run the world simulator of a scenario.",
        epilog=examples(
            "zenfleet world --scenario default",
            "zenfleet world --scenario circle8 --lockstep --ticks 400",
        ),
    )
    parser.add_argument(
        "--scenario", default="default", metavar="NAME|FILE", help="built-in name or TOML file"
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="start when every slot joined; step each tick once every live agent answered",
    )
    parser.add_argument(
        "--rate",
        type=positive(at_least=MIN_RATE_HZ, at_most=MAX_RATE_HZ),
        metavar="HZ",
        help="ticks per wall-clock second (realtime default 1/dt; lockstep: an upper bound, "
        "default none)",
    )
    parser.add_argument(
        "--command-timeout",
        type=positive(),
        default=0.5,
        metavar="S",
        help="realtime: a wheel command that arrived more than S seconds (and 1.5 tick "
        "periods) ago counts as wheels 0 (default 0.5)",
    )
    parser.add_argument(
        "--step-timeout",
        type=positive(),
        default=5.0,
        metavar="S",
        help="lockstep: wait at most S seconds for a tick's wheels (default 5)",
    )
    parser.add_argument(
        "--join-timeout",
        type=positive(),
        default=60.0,
        metavar="S",
        help="lockstep: fail if some slot has not joined after S seconds (default 60)",
    )
    parser.add_argument(
        "--join-grace",
        type=positive(),
        default=10.0,
        metavar="S",
        help="withdraw the body of a joiner placed by its world/info?id= query when its "
        "liveliness token has not come within S seconds (default 10)",
    )
    parser.add_argument(
        "--wait-for-agents",
        type=positive(),
        metavar="S",
        help="realtime: hold the clock at tick 0 until every scenario slot's agent is live, at "
        "most S seconds (default: start at once)",
    )
    parser.add_argument(
        "--ticks", type=positive(int), metavar="N", help="stop after N ticks (default: never)"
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
            scenario = wire_checked(load_scenario(args.scenario))
        except ScenarioError as exc:
            raise UsageError(str(exc)) from None
        for warning in scenario.warnings:
            warn(PROG, warning)
        logging.basicConfig(level=args.log_level, format=f"%(asctime)s {PROG}: %(message)s")
        # Process-wide, so here at the entry point: the tick's numpy temporaries stay in the
        # heap instead of being page-faulted in afresh every tick (zenfleet_world.allocator).
        malloc_tuned = tune_malloc()
        engine = WorldEngine(scenario)
        mode = "lockstep" if args.lockstep else "realtime"
        rate = args.rate if args.rate or args.lockstep else 1.0 / scenario.world.dt_s
        options = WorldOptions(
            mode=mode,
            rate_hz=rate,
            command_timeout_s=args.command_timeout,
            step_timeout_s=args.step_timeout,
            join_timeout_s=args.join_timeout,
            join_grace_s=args.join_grace,
            max_ticks=int(args.ticks) if args.ticks else None,
            wait_for_agents_s=args.wait_for_agents,
        )

        def run(session: zenoh.Session, stop: StopFlag) -> None:
            logging.getLogger("zenfleet.world").info(
                "scenario %r: %d slots, %s, %s, malloc %s",
                scenario.name,
                len(engine.agent_ids),
                mode,
                f"{rate:g} Hz" if rate else "as fast as the agents answer",
                "tuned" if malloc_tuned else "default (not glibc)",
            )
            run_world(session, engine, stop, options)

        serve(BusOptions.from_args(args), run)
        return EXIT_OK

    return run_cli(PROG, body)
