"""The ``zenfleet`` command: one ``main(argv) -> int`` per verb, dispatched by name.

Only verbs that work are registered.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Callable, Sequence
from importlib.metadata import PackageNotFoundError, version

from zenfleet.children import die_with_parent
from zenfleet_protocol.process import EXIT_OK, EXIT_USAGE, reader_gone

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


def _echo(argv: Sequence[str]) -> int:
    from zenfleet.bus_tools import echo_main

    return echo_main(argv)


def _hz(argv: Sequence[str]) -> int:
    from zenfleet.bus_tools import hz_main

    return hz_main(argv)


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
    "echo": (_echo, "print the messages on a key expression, one decoded JSON line each"),
    "hz": (_hz, "measure the rate, jitter and bandwidth of the messages on a key expression"),
}


def package_version() -> str:
    """The installed distribution's version (the source tree's when run uninstalled)."""
    try:
        return version("zenfleet")
    except PackageNotFoundError:
        return "unknown (not installed)"


def unknown_verb(verb: str) -> str:
    """The one-line error for a verb that does not exist, with the nearest ones if any."""
    near = difflib.get_close_matches(verb, list(VERBS), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    return f"unknown verb {verb[:40]!r}{hint} (choose from {', '.join(VERBS)})"


EXAMPLES = """examples:
  zenfleet up                              the default scenario, watched live
  zenfleet up --scenario circle8 --lockstep
  zenfleet operator goto a1 3 4 --wait     (in another terminal, while up runs)
  zenfleet echo 'zenfleet/agent/a1/state' --count 1
  zenfleet scenarios"""


def usage() -> str:
    width = max(len(verb) for verb in VERBS)
    lines = [
        "usage: zenfleet VERB [options]   (zenfleet VERB --help for a verb's options)",
        "       zenfleet --version",
        "",
    ]
    lines += [f"  {verb:<{width}}  {text}" for verb, (_, text) in VERBS.items()]
    return "\n".join([*lines, "", EXAMPLES])


def _dispatch(args: list[str]) -> int:
    if not args or args[0] in ("-h", "--help"):
        print(usage())
        return EXIT_OK if args else EXIT_USAGE
    if args[0] == "--version":
        print(f"zenfleet {package_version()}")
        return EXIT_OK
    verb, rest = args[0], args[1:]
    entry = VERBS.get(verb)
    if entry is None:
        print(f"zenfleet: error: {unknown_verb(verb)}", file=sys.stderr)
        return EXIT_USAGE
    die_with_parent()
    try:
        return entry[0](rest)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    if argv is None:
        from zenfleet.completion import complete

        complete({verb: text for verb, (_, text) in VERBS.items()})  # exits when asked
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        code = _dispatch(args)
        sys.stdout.flush()  # here, not at exit: a reader gone away is caught below
    except BrokenPipeError:
        reader_gone()
        return EXIT_OK
    return code
