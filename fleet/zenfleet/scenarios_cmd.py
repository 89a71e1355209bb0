"""``zenfleet scenarios``: list the built-in scenarios, one line each."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from zenfleet_protocol.bus import add_bus_arguments
from zenfleet_protocol.process import EXIT_OK, OneLineParser, examples
from zenfleet_world.scenario import builtin_scenarios


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="zenfleet scenarios",
        description="List the built-in scenarios.",
        epilog="Listing opens no Zenoh session: the bus flags are accepted and unused.\n\n"
        + examples(
            "zenfleet scenarios",
            "zenfleet scenarios | grep paper        then: zenfleet up --scenario paper-moving",
        ),
    )
    # Every process takes the bus flags (docs/protocol.md); listing opens no session, so they
    # are accepted but have nothing to act on.
    add_bus_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    build_parser().parse_args(argv)
    rows = builtin_scenarios()
    width = max((len(name) for name, _ in rows), default=0)
    for name, description in rows:
        print(f"{name:<{width}}  {description}")
    return EXIT_OK
