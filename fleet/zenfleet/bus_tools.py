"""``zenfleet echo`` and ``zenfleet hz``: look at the bus as ``ros2 topic echo|hz`` do.

The Zenoh adapter of :mod:`zenfleet.bus_decode` (what a sample means) and
:mod:`zenfleet.bus_stats` (how often samples come): subscriptions only queue what arrives;
the loop decodes, prints and counts. Keys under ``zenfleet/alive/`` are liveliness tokens
(their appearing and going are shown), and ``zenfleet/world/info`` is asked for (it is a
queryable, never published). ``@ctl`` keys are never queried: that would send a command.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from typing import Final

import zenoh

from zenfleet.bus_decode import Decoded, decode_sample, dumps
from zenfleet.bus_stats import DEFAULT_WINDOW, RateMeter
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, add_bus_arguments, serve
from zenfleet_protocol.channels import Inbox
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

#: (monotonic time, key, payload, token): ``token`` is None for a published sample, else
#: whether the liveliness token appeared (True) or went (False).
Arrival = tuple[float, str, bytes, bool | None]
INBOX_SIZE: Final = 100_000
ALIVE_PREFIX: Final = f"{keys.ROOT}/alive/"

ECHO_EXAMPLES: Final = examples(
    "zenfleet echo zenfleet/world/state --count 1",
    "zenfleet echo 'zenfleet/agent/*/events'            every agent's events as they happen",
    "zenfleet echo 'zenfleet/agent/a1/state' --json     one JSON object per line, for jq",
    "zenfleet echo 'zenfleet/alive/**'                  who joins and leaves",
    "zenfleet echo zenfleet/world/info                  the world's arena, obstacles and slots",
)

HZ_EXAMPLES: Final = examples(
    "zenfleet hz zenfleet/world/state                   the world's tick rate and its jitter",
    "zenfleet hz 'zenfleet/agent/*/state' --duration 5  every agent's states together",
    "zenfleet hz 'zenfleet/agent/a1/sensors' --json     one JSON report per line",
)


def _key_expr(text: str) -> str:
    try:
        return str(zenoh.KeyExpr(text))
    except zenoh.ZError:
        raise argparse.ArgumentTypeError(
            f"invalid key expression {text[:80]!r}: chunks separated by /, "
            "wildcards * and ** only as whole chunks (e.g. 'zenfleet/agent/*/state')"
        ) from None


def _parser(verb: str, description: str, epilog: str) -> OneLineParser:
    """The options ``echo`` and ``hz`` share: KEYEXPR, --duration, --json and the bus."""
    parser = OneLineParser(prog=f"zenfleet {verb}", description=description, epilog=epilog)
    parser.add_argument("key", type=_key_expr, metavar="KEYEXPR", help="a Zenoh key expression")
    parser.add_argument(
        "--duration", type=positive(), metavar="S", help="stop after S seconds (default: never)"
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per line")
    add_bus_arguments(parser)
    return parser


def build_echo_parser() -> OneLineParser:
    parser = _parser(
        "echo",
        "Print every message on KEYEXPR, decoded as the protocol defines it, one line each "
        "(an undecodable payload: one line saying why, with its first bytes).",
        ECHO_EXAMPLES,
    )
    parser.add_argument(
        "--count", type=positive(int), metavar="N", help="stop after N messages (exit 0)"
    )
    return parser


def build_hz_parser() -> OneLineParser:
    parser = _parser(
        "hz",
        "Measure the messages on KEYEXPR: rate, inter-arrival jitter and bytes per second "
        "over a sliding window, reported every --every seconds and at the end.",
        HZ_EXAMPLES,
    )
    parser.add_argument(
        "--window",
        type=positive(int, at_least=2, at_most=1_000_000),
        default=DEFAULT_WINDOW,
        metavar="N",
        help=f"statistics over the newest N messages (default {DEFAULT_WINDOW})",
    )
    parser.add_argument(
        "--every", type=positive(), default=1.0, metavar="S", help="report every S seconds (1)"
    )
    return parser


class _Feed:
    """The subscription (or liveliness subscription) on ``key``; callbacks only queue."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.inbox: Inbox[Arrival] = Inbox(INBOX_SIZE)
        put = self.inbox.put
        self._liveliness = None
        if key.startswith(ALIVE_PREFIX) or key == f"{keys.ROOT}/**":
            self._liveliness = session.liveliness().declare_subscriber(
                key,
                lambda s: put(
                    (time.monotonic(), str(s.key_expr), b"", s.kind == zenoh.SampleKind.PUT)
                ),
                history=True,
            )
        self._sub = session.declare_subscriber(
            key, lambda s: put((time.monotonic(), str(s.key_expr), s.payload.to_bytes(), None))
        )
        if key == keys.WORLD_INFO:

            def on_reply(reply: zenoh.Reply) -> None:
                if reply.ok is not None:
                    put((time.monotonic(), key, reply.ok.payload.to_bytes(), None))

            session.get(key, on_reply)

    def close(self) -> None:
        self._sub.undeclare()
        if self._liveliness is not None:
            self._liveliness.undeclare()


def _follow(
    options: BusOptions,
    key: str,
    on_arrival: Callable[[Arrival], bool],
    *,
    duration_s: float | None,
    every: tuple[float, Callable[[], None]] | None = None,
) -> float:
    """Subscribe to ``key`` and hand each arrival to ``on_arrival`` until it returns True,
    ``duration_s`` passed or a signal came; return the seconds followed."""
    started = time.monotonic()

    def body(session: zenoh.Session, stop: StopFlag) -> None:
        feed = _Feed(session, key)
        next_report = started + every[0] if every else None
        try:
            while not stop.is_set():
                now = time.monotonic()
                if duration_s is not None and now - started >= duration_s:
                    return
                if every is not None and next_report is not None and now >= next_report:
                    every[1]()
                    next_report = now + every[0]
                feed.inbox.wait(0.05)
                for arrival in feed.inbox.drain():
                    if on_arrival(arrival):
                        return
        finally:
            feed.close()

    serve(options, body)
    return time.monotonic() - started


def _print(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def echo_main(argv: Sequence[str] | None = None) -> int:
    args = build_echo_parser().parse_args(argv)

    def body() -> int:
        options = BusOptions.from_args(args)
        shown = [0]

        def on_arrival(arrival: Arrival) -> bool:
            _arrived, key, payload, token = arrival
            if token is None:
                decoded = decode_sample(key, payload)
            else:
                decoded = Decoded(key, "liveliness", {"alive": token}, 0)
            _print(decoded.json_line() if args.json else decoded.text_line())
            shown[0] += 1
            return args.count is not None and shown[0] >= args.count

        followed_s = _follow(options, args.key, on_arrival, duration_s=args.duration)
        if args.count is not None and shown[0] < args.count:
            raise RuntimeFailure(
                f"{shown[0]} of {args.count} messages on {args.key} in {followed_s:.1f} s"
            )
        return EXIT_OK

    return run_cli("zenfleet echo", body)


def hz_main(argv: Sequence[str] | None = None) -> int:
    args = build_hz_parser().parse_args(argv)

    def body() -> int:
        if args.every > 1e6:
            raise UsageError(f"--every {args.every:g}: at most 1e6 s")
        options = BusOptions.from_args(args)
        meter = RateMeter(window=args.window)

        def report() -> None:
            rate = meter.rate()
            _print(dumps({"key": args.key, **rate.to_json()}) if args.json else rate.line())

        def on_arrival(arrival: Arrival) -> bool:
            meter.add(arrival[0], len(arrival[2]))
            return False

        followed_s = _follow(
            options, args.key, on_arrival, duration_s=args.duration, every=(args.every, report)
        )
        if meter.total == 0:
            raise RuntimeFailure(f"no message on {args.key} in {followed_s:.1f} s")
        report()
        return EXIT_OK

    return run_cli("zenfleet hz", body)
