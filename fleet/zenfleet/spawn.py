"""``zenfleet spawn --count N``: N agent processes on this machine, supervised.

Agent ids are ``<prefix><i>`` for ``i = first … first+N-1`` (default ``a1 … aN``). Every agent
is ``zenfleet agent --id <id>`` in its own process (see :class:`~zenfleet.children.ChildGroup`),
with the bus flags of spawn and every option spawn does not know itself passed through
(``--controller``, ``--log-dir``, …; they are checked against the agent's parser before
anything starts). ``--zenoh-config`` may contain ``{id}``, so each agent gets its own identity
file (its TLS certificate, for the routers' access control).

An agent that exits is reported and, unless it exited 0 (stopped on purpose) or with a usage
error (which would repeat forever), restarted after an exponential backoff; the backoff starts
again from its first step once an agent has run for ``--stable-after`` seconds. Ctrl-C/SIGTERM
stops every agent (SIGTERM, then SIGKILL after a grace period) and exits 0.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from zenfleet.children import Child, ChildGroup
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, add_bus_arguments
from zenfleet_protocol.process import (
    EXIT_OK,
    EXIT_USAGE,
    OneLineParser,
    StopFlag,
    UsageError,
    examples,
    positive,
    run_cli,
    stop_on_signals,
)

PROG = "zenfleet spawn"
#: --count's bound: one supervisor starting more processes than this is a typo, not a fleet.
MAX_COUNT = 1000
ID_PLACEHOLDER = "{id}"
POLL_S = 0.2
DEFAULT_BACKOFF_S = 0.5
DEFAULT_MAX_BACKOFF_S = 30.0


@dataclass(frozen=True, slots=True)
class Backoff:
    """Exponential restart delay: ``initial_s * factor**(failures-1)``, capped at ``max_s``."""

    initial_s: float = DEFAULT_BACKOFF_S
    factor: float = 2.0
    max_s: float = DEFAULT_MAX_BACKOFF_S

    def delay_s(self, failures: int) -> float:
        """The wait before restart number ``failures`` (1 = first restart after a crash)."""
        if failures < 1:
            return 0.0
        return float(min(self.max_s, self.initial_s * self.factor ** min(failures - 1, 64)))


def agent_ids(prefix: str, count: int, first: int = 1) -> tuple[str, ...]:
    """``(prefix+first, …, prefix+(first+count-1))``; raises UsageError on an invalid id."""
    ids = tuple(f"{prefix}{i}" for i in range(first, first + count))
    for agent_id in ids:
        try:
            keys.validate_agent_id(agent_id)
        except keys.InvalidIdError as exc:
            raise UsageError(f"--prefix {prefix!r}: {exc}") from None
    return ids


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description=(
            "Run N supervised agent processes on this machine, ids PREFIX<FIRST>…; options "
            "not listed here (--controller, --log-dir, …) are passed to every agent; "
            "--zenoh-config may contain {id} (one file, one identity per agent)."
        ),
        allow_abbrev=False,  # an abbreviation must not swallow an agent option
        epilog=examples(
            "zenfleet spawn --count 5                       agents a1 … a5",
            "zenfleet spawn --count 3 --prefix r --first 10 --controller apf   r10 … r12",
        ),
    )
    parser.add_argument(
        "--count",
        type=positive(int, at_most=MAX_COUNT),
        required=True,
        metavar="N",
        help=f"number of agents (at most {MAX_COUNT})",
    )
    parser.add_argument("--prefix", default="a", metavar="P", help="id prefix (default a)")
    parser.add_argument(
        "--first",
        type=_non_negative_int,
        default=1,
        metavar="K",
        help="number of the first agent (default 1: ids P1 … PN)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="folder of the agents' output logs (default out/spawn-<prefix>-<time>)",
    )
    parser.add_argument(
        "--backoff",
        type=positive(float),
        default=DEFAULT_BACKOFF_S,
        metavar="S",
        help=f"first restart delay, doubled per crash (default {DEFAULT_BACKOFF_S:g})",
    )
    parser.add_argument(
        "--max-backoff",
        type=positive(float),
        default=DEFAULT_MAX_BACKOFF_S,
        metavar="S",
        help=f"longest restart delay (default {DEFAULT_MAX_BACKOFF_S:g})",
    )
    parser.add_argument(
        "--stable-after",
        type=positive(float),
        default=10.0,
        metavar="S",
        help="an agent up this long starts its backoff afresh (default 10)",
    )
    add_bus_arguments(parser)
    return parser


@dataclass(frozen=True, slots=True)
class SpawnPlan:
    """What to start: one ``zenfleet agent`` argv per id (without the ``zenfleet`` prefix)."""

    agent_argv: dict[str, tuple[str, ...]]
    out: Path
    backoff: Backoff
    stable_after_s: float


def _check_agent_options(agent_args: Sequence[str]) -> None:
    """Reject pass-through options the agent would refuse, before anything starts."""
    from zenfleet_agent.cli import build_parser as agent_parser

    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            parsed = agent_parser().parse_args(list(agent_args))
    except SystemExit:
        reason = stderr.getvalue().strip().splitlines()
        text = reason[-1] if reason else "invalid agent option"
        text = text.removeprefix("zenfleet agent: error: ").removesuffix(" (see --help)")
        raise UsageError(f"agent option: {text}") from None
    if parsed.agent_id is not None:
        raise UsageError("--id is chosen by spawn: use --prefix and --first")


def _bus_argv(options: BusOptions, agent_id: str) -> list[str]:
    argv: list[str] = []
    for endpoint in options.connect:
        argv += ["--connect", endpoint]
    for endpoint in options.listen:
        argv += ["--listen", endpoint]
    if options.zenoh_config is not None:
        path = Path(str(options.zenoh_config).replace(ID_PLACEHOLDER, agent_id))
        if not path.is_file():
            raise UsageError(f"--zenoh-config: no such Zenoh config file {path}")
        argv += ["--zenoh-config", str(path.resolve())]
    if options.namespace:
        argv += ["--namespace", options.namespace]
    return argv


def make_plan(args: argparse.Namespace, agent_args: Sequence[str]) -> SpawnPlan:
    """Validate everything (ids, agent options, config files) and build the argv per agent."""
    ids = agent_ids(args.prefix, args.count, args.first)
    _check_agent_options(agent_args)
    options = BusOptions.from_args(args)
    if args.max_backoff < args.backoff:
        raise UsageError(f"--max-backoff {args.max_backoff:g} is below --backoff {args.backoff:g}")
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return SpawnPlan(
        agent_argv={
            agent_id: ("agent", "--id", agent_id, *_bus_argv(options, agent_id), *agent_args)
            for agent_id in ids
        },
        # 'spawn-g0-…' for a prefix 'g0-', not 'spawn-g0--…'
        out=args.out or Path("out") / f"spawn-{args.prefix.rstrip('-_') or 'agents'}-{stamp}",
        backoff=Backoff(initial_s=args.backoff, max_s=args.max_backoff),
        stable_after_s=args.stable_after,
    )


@dataclass
class _Slot:
    """One supervised agent: its current process (if any) and its crash history."""

    agent_id: str
    child: Child | None = None
    started_s: float = 0.0
    failures: int = 0
    restart_at_s: float | None = None
    done: bool = False


class Supervisor:
    """Keeps one process per agent id running; all reporting goes through ``say``."""

    def __init__(
        self,
        plan: SpawnPlan,
        *,
        say: Callable[[str], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.plan = plan
        self.group = ChildGroup(log_dir=plan.out)
        self.slots = {agent_id: _Slot(agent_id) for agent_id in plan.agent_argv}
        self._say = say
        self._clock = clock

    def _start(self, slot: _Slot) -> None:
        child = self.group.start(slot.agent_id, self.plan.agent_argv[slot.agent_id])
        slot.child, slot.started_s, slot.restart_at_s = child, self._clock(), None

    def start_all(self, stop: StopFlag | None = None) -> None:
        """Start every agent, unless ``stop`` is set meanwhile (a signal): then the rest are
        not started (each start takes a fork and an interpreter)."""
        for slot in self.slots.values():
            if stop is not None and stop.is_set():
                return
            self._start(slot)
        started = ", ".join(
            f"{slot.agent_id} pid {slot.child.process.pid}"
            for slot in self.slots.values()
            if slot.child is not None
        )
        self._say(f"{len(self.slots)} agents started ({started}); logs in {self.plan.out}")

    def poll(self) -> None:
        """Report exited agents, schedule their restarts, start the ones that are due.

        Raises UsageError when an agent refused its options (exit code 2): restarting
        would only repeat the error.
        """
        now = self._clock()
        for slot in self.slots.values():
            child = slot.child
            if child is not None and (code := child.exited()) is not None:
                self.group.children.remove(child)
                slot.child = None
                detail = child.last_line()
                said = f"agent {slot.agent_id} exited with code {code}" + (
                    f": {detail}" if detail else ""
                )
                if code == EXIT_USAGE:
                    raise UsageError(f"{said} (log: {child.log_path})")
                if code == EXIT_OK:
                    slot.done = True
                    self._say(f"{said}; stopped on purpose, not restarted")
                    continue
                if now - slot.started_s >= self.plan.stable_after_s:
                    slot.failures = 0
                slot.failures += 1
                delay = self.plan.backoff.delay_s(slot.failures)
                slot.restart_at_s = now + delay
                self._say(f"{said}; restart {slot.failures} in {delay:.1f} s")
            if slot.restart_at_s is not None and now >= slot.restart_at_s:
                self._start(slot)
                pid = slot.child.process.pid if slot.child is not None else "?"
                self._say(f"agent {slot.agent_id} restarted (pid {pid})")

    @property
    def all_done(self) -> bool:
        return all(slot.done for slot in self.slots.values())

    def run(self, stop: StopFlag) -> str:
        """Supervise until ``stop`` is set or every agent stopped on purpose; say why."""
        with self.group.running():
            self.start_all(stop)
            while not stop.wait(POLL_S):
                self.poll()
                if self.all_done:
                    return "every agent stopped"
            return stop.reason


def main(argv: Sequence[str] | None = None) -> int:
    args, agent_args = build_parser().parse_known_args(argv)

    def say(text: str) -> None:
        print(f"{PROG}: {text}", flush=True)

    def body() -> int:
        plan = make_plan(args, agent_args)
        with stop_on_signals(StopFlag()) as stop:
            reason = Supervisor(plan, say=say).run(stop)
        say(f"{reason}; every agent stopped")
        return EXIT_OK

    return run_cli(PROG, body)
