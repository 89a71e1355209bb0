"""``zenfleet operator``: the interactive console, or one-shot verbs for scripts.

``zenfleet operator [--connect EP …] [VERB …]``: without a VERB the full-screen console starts;
with one, the verb runs once and the exit code says how it went: 0 only when every addressed
agent acknowledged (and, with ``goto --wait``, arrived), 1 on a runtime failure (no router, no
agents reachable, an agent refused or did not answer), 2 on bad input. ``--json`` prints
machine-readable results on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

from zenfleet_operator.client import DEFAULT_TIMEOUT_S, ClientError, CommandResult, FleetClient
from zenfleet_operator.collect import DEFAULT_CHUNK, collect
from zenfleet_operator.completion import WORLD_VERBS
from zenfleet_operator.fleetview import SILENT_AFTER_S, AgentView
from zenfleet_operator.goals import goto_warnings
from zenfleet_operator.grammar import AGENT_VERBS, GrammarError, parse_agent_command
from zenfleet_operator.render import ack_line, console, fleet_table, log_line, no_records_line
from zenfleet_operator.store import EXPORT_FORMATS, LogStore, StoreError
from zenfleet_operator.targets import Target, TargetError, parse_target
from zenfleet_protocol.bus import BusConfigError, BusError, BusOptions, add_bus_arguments
from zenfleet_protocol.keys import InvalidIdError, validate_agent_id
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

PROG: Final = "zenfleet operator"
DEFAULT_STORE: Final = Path("fleet-logs.sqlite")
DEFAULT_WAIT_S: Final = 300.0
#: The most records an agent sends for one @log query (docs/protocol.md).
MAX_CHUNK: Final = 100_000
#: The agent verbs registered as one-shot verbs (each really answered by the agents).
ONE_SHOT_AGENT_VERBS: Final = ("stop", "start", "enable", "disable", "set", "gripper", "layer")

_COMMON_DEFAULTS: Final[dict[str, Any]] = {
    "connect": None,
    "listen": None,
    "zenoh_config": None,
    "namespace": None,
    "json": False,
    "ack_timeout": DEFAULT_TIMEOUT_S,
    "name": None,
}


def _common() -> OneLineParser:
    # Accepted before and after the verb; SUPPRESS keeps a sub-parser from resetting them.
    common = OneLineParser(add_help=False, argument_default=argparse.SUPPRESS)
    add_bus_arguments(common)
    common.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    common.add_argument(
        "--ack-timeout",
        type=positive(),
        metavar="S",
        help=f"how long to wait for each agent's ack (default {DEFAULT_TIMEOUT_S:g} s)",
    )
    common.add_argument("--name", help="operator name for the liveliness token")
    return common


#: Each one-shot verb's examples (its --help ends with them).
VERB_EXAMPLES: Final = {
    "fleet": ("fleet", "fleet --json | jq '.[].status'"),
    "goto": ("goto a1 3 4", "goto 'a*' 3 4 0.2 --wait --timeout 60"),
    "stop": ("stop all",),
    "start": ("start a1",),
    "enable": ("enable all oa",),
    "disable": ("disable a2 dtg",),
    "set": ("set a1 sensor_timeout 1.5",),
    "gripper": ("gripper a1 close",),
    "layer": ("layer a1 patrol start '{\"speed\": 0.3}'",),
    "world": ("world status", "world pause"),
    "logs": ("logs a1 --kind state", "logs a1 --since 100 --tail"),
    "collect": ("collect --out run.sqlite", "collect 'a*' --out run.sqlite --export parquet"),
}


def _examples(*lines: str) -> str:
    return examples(*(f"zenfleet operator {line}" for line in lines))


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = OneLineParser(
        prog=PROG,
        parents=[common],
        description="Command the fleet: the interactive console without VERB, else one verb.",
        epilog=_examples(
            "                                    the console (a terminal)",
            "fleet",
            "goto a1 3 4 --wait",
            "collect --out run.sqlite --export csv",
        ),
    )
    subs = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=OneLineParser)

    def sub(verb: str, text: str) -> argparse.ArgumentParser:
        return subs.add_parser(
            verb,
            parents=[common],
            help=text,
            description=text,
            epilog=_examples(*VERB_EXAMPLES[verb]),
        )

    sub("fleet", "list the live agents (--json: a list of {id, status, pose, goal, …})")
    goto = sub("goto", "send agents to a goal: goto ID|GLOB|all X Y [TOLERANCE]")
    goto.add_argument("words", nargs="+", metavar="TARGET X Y [TOLERANCE]")
    goto.add_argument("--wait", action="store_true", help="wait until every agent arrived")
    goto.add_argument(
        "--timeout",
        type=positive(),
        default=DEFAULT_WAIT_S,
        metavar="S",
        help=f"with --wait: give up after S seconds (default {DEFAULT_WAIT_S:g})",
    )
    for verb in ONE_SHOT_AGENT_VERBS:
        spec = AGENT_VERBS[verb]
        p = sub(verb, spec.usage)
        p.add_argument("words", nargs="+", metavar=spec.usage.partition(" ")[2])
    world = sub("world", "command the world simulator: pause, resume, reset, status")
    world.add_argument("world_verb", choices=WORLD_VERBS, metavar="pause|resume|reset|status")
    logs = sub("logs", "print an agent's Layer-4 log records")
    logs.add_argument("agent", metavar="ID")
    logs.add_argument("--since", type=_seq, default=0, metavar="SEQ", help="first seq (default 0)")
    logs.add_argument("--tail", action="store_true", help="keep printing new records (Ctrl-C)")
    logs.add_argument(
        "--kind",
        action="append",
        metavar="KIND",
        help="only records of this kind (sensors, state, command, status, …); repeatable",
    )
    coll = sub("collect", "pull new log records of every (or the named) agent into SQLite")
    coll.add_argument("targets", nargs="*", metavar="ID|GLOB", help="default: every live agent")
    coll.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_STORE,
        metavar="FILE",
        help=f"SQLite store (default {DEFAULT_STORE})",
    )
    coll.add_argument("--export", choices=EXPORT_FORMATS, help="also export every record")
    coll.add_argument(
        "--export-file", type=Path, metavar="PATH", help="export path (default FILE.<format>)"
    )
    coll.add_argument(
        "--chunk",
        type=positive(int),
        default=DEFAULT_CHUNK,
        metavar="N",
        help=f"records per @log query (default {DEFAULT_CHUNK})",
    )
    return parser


def _seq(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a sequence number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a sequence number >= 0, got {text!r}")
    return value


def _print_json(value: object) -> None:
    print(json.dumps(value, indent=None, separators=(",", ":")), flush=True)


# -- the verbs ----------------------------------------------------------------------------------


def _fleet(client: FleetClient, args: argparse.Namespace, _stop: StopFlag) -> int:
    agents = client.discover(timeout_s=args.ack_timeout)
    now = client.now_s()
    # A one-shot look listens for --ack-timeout only: silent is unheard for half of it (a
    # healthy agent is heard every 0.1 s), or for SILENT_AFTER_S if that is shorter.
    after_s = min(SILENT_AFTER_S, args.ack_timeout / 2)
    if args.json:
        _print_json([a.to_json(now, after_s) for a in agents])
    elif agents:
        console().print(fleet_table(agents, now, after_s))
    if not agents:
        raise RuntimeFailure("no agents reachable (no agent liveliness token seen)")
    return EXIT_OK


def _report(result: CommandResult, args: argparse.Namespace, extra: dict[str, Any]) -> None:
    if args.json:
        _print_json(
            {
                "verb": result.verb,
                "target": str(result.target),
                "ok": result.ok,
                "acks": [a.to_json() for a in result.acks],
                **extra,
            }
        )
    else:
        for ack in result.acks:
            print(ack_line(ack), flush=True)


def _agent_verb(client: FleetClient, args: argparse.Namespace, stop: StopFlag) -> int:
    request = args.request
    result = client.command(
        request.target, request.command.verb, request.command.args, timeout_s=args.ack_timeout
    )
    warnings = goto_warnings(
        result.verb, result.acked_ids(), request.command.args, client.world_info
    )
    extra: dict[str, Any] = {"warnings": warnings} if warnings else {}
    waiting = args.verb == "goto" and args.wait and bool(result.acked_ids())
    if not args.json:
        _report(result, args, {})  # the acks first, so they show while waiting
        for warning in warnings:
            warn(PROG, warning)
    if not waiting:
        if args.json:
            _report(result, args, extra)
        return EXIT_OK if result.ok else EXIT_FAILURE
    goal = (request.command.args["x"], request.command.args["y"])
    progress = _WaitProgress()
    try:
        arrival = client.wait_arrival(
            result.acked_ids(),
            goal=goal,
            timeout_s=args.timeout,
            on_progress=progress.show,
            stop=stop.is_set,
        )
    finally:
        progress.close()
    if args.json:
        arrivals = {"arrived": list(arrival.arrived), "pending": list(arrival.pending)}
        _report(result, args, {**extra, **arrivals})
    else:
        for agent_id in arrival.pending:
            why = stop.reason if stop.is_set() else f"within {args.timeout:g} s"
            print(f"{agent_id}: not arrived ({why})", flush=True)
        if arrival.arrived:
            print(f"arrived: {', '.join(arrival.arrived)}", flush=True)
    return EXIT_OK if result.ok and arrival.ok else EXIT_FAILURE


class _WaitProgress:
    """A live table on stderr while ``goto --wait`` waits (plain lines when not a terminal)."""

    def __init__(self) -> None:
        from rich.live import Live

        self._console = console(stderr=True)
        self._live: Live | None = None
        self._last: dict[str, str] = {}
        if self._console.is_terminal:
            self._live = Live(console=self._console, auto_refresh=False, transient=True)
            self._live.start()

    def show(self, views: list[AgentView]) -> None:
        from zenfleet_operator.render import progress_table, progress_text

        if self._live is not None:
            self._live.update(progress_table(views), refresh=True)
            return
        for view in views:  # one line per status change
            if self._last.get(view.id) != view.status:
                self._last[view.id] = view.status
                print(progress_text(view), file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()


def _world(client: FleetClient, args: argparse.Namespace, _stop: StopFlag) -> int:
    ack = client.world(args.world_verb, timeout_s=args.ack_timeout)
    if args.json:
        _print_json(ack.to_json())
    else:
        print(ack_line(ack), flush=True)
    return EXIT_OK if ack.ok else EXIT_FAILURE


def _logs(client: FleetClient, args: argparse.Namespace, stop: StopFlag) -> int:
    agent_id = args.agent
    since = args.since
    kinds = set(args.kind or ())
    shown, oldest = 0, None
    while True:
        for page in client.iter_log(agent_id, since=since, timeout_s=max(args.ack_timeout, 5.0)):
            for record in page.records:
                if kinds and record.kind not in kinds:
                    continue
                shown += 1
                if args.json:
                    _print_json({"agent": agent_id, **record._to_wire()})
                else:
                    print(log_line(record), flush=True)
            since, oldest = page.next, page.oldest
            if stop.is_set():  # Ctrl-C while the log grows as fast as we page through it
                return EXIT_OK
        if not args.tail and not shown:
            kind_names = sorted(kinds)
            print(no_records_line(agent_id, args.since, oldest, since, kind_names), file=sys.stderr)
        if not args.tail or stop.wait(0.5):
            return EXIT_OK


def _agent_id(text: str) -> str:
    try:
        return validate_agent_id(text)
    except InvalidIdError as exc:
        raise UsageError(str(exc)) from None


def _collect(client: FleetClient, args: argparse.Namespace, stop: StopFlag) -> int:
    targets: list[Target] = args.targets
    try:
        store = LogStore(args.out)  # a bad --out is bad input, found before any query
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    with store:
        ids = _collect_ids(client, targets, timeout_s=args.ack_timeout)
        results = collect(client, store, ids, chunk=args.chunk, stop=stop.is_set)
        exported = None
        if args.export:
            path = args.export_file or args.out.with_suffix(f".{args.export}")
            try:
                exported = (str(path), store.export(path, args.export))
            except StoreError as exc:
                raise RuntimeFailure(str(exc)) from None
    if args.json:
        out: dict[str, Any] = {"store": str(args.out), "agents": [r.to_json() for r in results]}
        if exported is not None:
            files = {kind: str(p) for kind, p in exported[1].files.items()}
            out["export"] = {"path": exported[0], "records": exported[1].records, "files": files}
        _print_json(out)
    else:
        for result in results:
            print(result.line(), flush=True)
        if exported is not None:
            names = ", ".join(str(p) for p in exported[1].files.values())
            print(f"exported {exported[1].records} records to {names or 'no file'}", flush=True)
    return EXIT_OK if all(r.ok for r in results) else EXIT_FAILURE


def _collect_ids(client: FleetClient, targets: list[Target], *, timeout_s: float) -> set[str]:
    """Every live agent when no target is given; else each id, and the live ids each glob
    matches (an id that is not live is still asked: its summary says why it failed)."""
    live = client.alive_ids(timeout_s=timeout_s)
    if not targets:
        if not live:
            raise RuntimeFailure("no agents reachable (no agent liveliness token seen)")
        return set(live)
    ids: set[str] = set()
    for target in targets:
        matched = target.select(live) if target.kind != "id" else (target.text,)
        if not matched:
            raise RuntimeFailure(f"no live agent matches {target}")
        ids.update(matched)
    return ids


def _console(client: FleetClient, args: argparse.Namespace, stop: StopFlag) -> int:
    from zenfleet_operator.console import OperatorConsole

    OperatorConsole(client, ack_timeout_s=args.ack_timeout, stop=stop).run()
    return EXIT_OK


def _check(args: argparse.Namespace) -> None:
    """Parse what a verb's words mean into ``args`` (UsageError naming what is wrong), so that
    bad input is found before the router is reached: exit 2 with or without a router."""
    if args.verb == "goto" or args.verb in ONE_SHOT_AGENT_VERBS:
        try:
            args.request = parse_agent_command(args.verb, args.words)
        except GrammarError as exc:
            raise UsageError(str(exc)) from None
    elif args.verb == "logs":
        args.agent = _agent_id(args.agent)
    elif args.verb == "collect":
        if args.chunk > MAX_CHUNK:
            raise UsageError(
                f"--chunk {args.chunk:g}: an agent answers at most {MAX_CHUNK} per query"
            )
        try:
            args.targets = [parse_target(t) for t in args.targets]
        except TargetError as exc:
            raise UsageError(str(exc)) from None


Verb = Callable[[FleetClient, argparse.Namespace, StopFlag], int]
_VERBS: Final[dict[str, Verb]] = {
    "fleet": _fleet,
    "goto": _agent_verb,
    **dict.fromkeys(ONE_SHOT_AGENT_VERBS, _agent_verb),
    "world": _world,
    "logs": _logs,
    "collect": _collect,
}

#: Verbs that only query: their client declares no fleet subscribers.
_QUERY_ONLY_VERBS: Final = frozenset({"world", "logs"})


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for key, value in _COMMON_DEFAULTS.items():
        if not hasattr(args, key):
            setattr(args, key, value)

    def body() -> int:
        try:
            name = validate_agent_id(args.name) if args.name is not None else None
            options = BusOptions.from_args(args)
            _check(args)
            with stop_on_signals(StopFlag()) as stop:
                if args.verb is None and not (sys.stdin.isatty() and sys.stdout.isatty()):
                    raise UsageError(
                        "the console needs a terminal; for scripts give a VERB (see --help)"
                    )
                follow = args.verb not in _QUERY_ONLY_VERBS
                with FleetClient.connect(options=options, name=name, follow=follow) as client:
                    verb = _console if args.verb is None else _VERBS[args.verb]
                    return verb(client, args, stop)
        except InvalidIdError as exc:
            raise UsageError(str(exc)) from None
        except BusConfigError as exc:
            raise UsageError(str(exc)) from None
        except (BusError, ClientError) as exc:
            raise RuntimeFailure(str(exc)) from None

    return run_cli(PROG, body)
