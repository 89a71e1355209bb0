"""``zenfleet router``: a Zenoh session in router mode (routing runs in Zenoh's Rust core).

zenohd is not always installable; this is the same router, configured by the same
zenohd-compatible json5 (``--zenoh-config``), listening on ``tcp/127.0.0.1:7447`` by default.
``--connect`` links it to the routers of other hosts.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import zenoh

from zenfleet_protocol.bus import BusConfigError, BusOptions, add_bus_arguments, make_config, serve
from zenfleet_protocol.process import (
    EXIT_OK,
    OneLineParser,
    StopFlag,
    UsageError,
    examples,
    run_cli,
)

PROG = "zenfleet router"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run a Zenoh router for the fleet.",
        epilog=examples(
            "zenfleet router                            listens on tcp/127.0.0.1:7447",
            "zenfleet router --listen tcp/0.0.0.0:7447  reachable from other machines",
        ),
    )
    add_bus_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        options = BusOptions.from_args(args)
        try:
            listen = make_config(options, mode="router").get_json("listen/endpoints")
        except BusConfigError as exc:
            raise UsageError(str(exc)) from None

        def route(_session: zenoh.Session, stop: StopFlag) -> None:
            print(f"{PROG}: listening on {listen}", flush=True)
            stop.wait()
            print(f"{PROG}: {stop.reason}, shutting down", flush=True)

        serve(options, route, mode="router")
        return EXIT_OK

    return run_cli(PROG, body)
