"""The ``zenfleet`` command: one ``main(argv) -> int`` per verb, dispatched by name.

Only verbs that work are registered.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from zenfleet.children import die_with_parent
from zenfleet_protocol.process import EXIT_OK, EXIT_USAGE

Main = Callable[[Sequence[str]], int]


def _router(argv: Sequence[str]) -> int:
    from zenfleet.router import main

    return main(argv)


def _world(argv: Sequence[str]) -> int:
    from zenfleet_world.cli import main

    return main(argv)


def _agent(argv: Sequence[str]) -> int:
    from zenfleet_agent.cli import main

    return main(argv)


def _up(argv: Sequence[str]) -> int:
    from zenfleet.up import main

    return main(argv)


def _spawn(argv: Sequence[str]) -> int:
    from zenfleet.spawn import main

    return main(argv)


def _operator(argv: Sequence[str]) -> int:
    from zenfleet_operator.operator_cli import main

    return main(argv)


def _monitor(argv: Sequence[str]) -> int:
    from zenfleet_operator.monitor_cli import main

    return main(argv)


def _scenarios(argv: Sequence[str]) -> int:
    from zenfleet.scenarios_cmd import main

    return main(argv)


def _bench(argv: Sequence[str]) -> int:
    from zenfleet.bench.cli import main

    return main(argv)


#: verb -> (entry point, one-line help). Imports are lazy so each process loads only its part.
VERBS: dict[str, tuple[Main, str]] = {
    "up": (_up, "start router, world and one process per agent; watch them reach their goals"),
    "router": (_router, "run a Zenoh router (listens on tcp/127.0.0.1:7447 by default)"),
    "world": (_world, "run the world simulator of a scenario"),
    "agent": (_agent, "run one agent (robot) process"),
    "spawn": (_spawn, "run N supervised agent processes on this machine (ids P1..PN)"),
    "operator": (_operator, "the operator console, or one-shot verbs: fleet, goto, collect, …"),
    "monitor": (_monitor, "stream the fleet into Rerun: --save FILE.rrd, --serve, --spawn"),
    "scenarios": (_scenarios, "list the built-in scenarios"),
    "bench": (_bench, "run scenario suites in-process and measure the controllers (JSON, plots)"),
}


def usage() -> str:
    width = max(len(verb) for verb in VERBS)
    lines = ["usage: zenfleet VERB [options]   (zenfleet VERB --help for a verb's options)", ""]
    lines += [f"  {verb:<{width}}  {text}" for verb, (_, text) in VERBS.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage())
        return EXIT_OK if args else EXIT_USAGE
    verb, rest = args[0], args[1:]
    entry = VERBS.get(verb)
    if entry is None:
        print(
            f"zenfleet: error: unknown verb {verb!r} (choose from {', '.join(VERBS)})",
            file=sys.stderr,
        )
        return EXIT_USAGE
    die_with_parent()
    try:
        return entry[0](rest)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
