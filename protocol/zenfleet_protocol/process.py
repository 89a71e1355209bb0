"""What every zenfleet program shares: one-line CLI errors, exit codes and stop signals.

Exit codes (DESIGN §6, contract): 0 ok, 1 runtime failure, 2 usage or input error. Errors are
printed as a single line ``zenfleet <verb>: error: <reason>`` on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import NoReturn, TextIO

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


class UsageError(Exception):
    """Bad command-line arguments or input files: exit code 2."""


class RuntimeFailure(Exception):
    """The program could not do its job (router unreachable, world gone …): exit code 1."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage dump) and exit with 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def positive(kind: type[float] | type[int] = float) -> Callable[[str], float]:
    """An argparse ``type=`` accepting a finite number > 0 of ``kind``, with a one-line error."""

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {kind.__name__}, got {text!r}") from None
        if not (value > 0 and math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return value

    return parse


def fail(prog: str, message: str, *, stream: TextIO | None = None) -> None:
    """Print the one-line error of ``prog``."""
    print(f"{prog}: error: {message}", file=stream or sys.stderr, flush=True)


def run_cli(prog: str, body: Callable[[], int]) -> int:
    """Run ``body`` and map zenfleet's error types to one line and an exit code."""
    try:
        return body()
    except UsageError as exc:
        fail(prog, str(exc))
        return EXIT_USAGE
    except RuntimeFailure as exc:
        fail(prog, str(exc))
        return EXIT_FAILURE
    except KeyboardInterrupt:
        fail(prog, "interrupted")
        return EXIT_FAILURE


class StopFlag:
    """Set by SIGINT/SIGTERM (or by hand); the main loop polls it or waits on it."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""

    def set(self, reason: str = "stopped") -> None:
        if not self._event.is_set():
            self.reason = reason
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout_s: float | None = None) -> bool:
        return self._event.wait(timeout_s)


@contextmanager
def stop_on_signals(flag: StopFlag) -> Iterator[StopFlag]:
    """Route SIGINT and SIGTERM to ``flag`` for the duration of the block (main thread only)."""

    def handler(signum: int, _frame: FrameType | None) -> None:
        flag.set(f"received {signal.Signals(signum).name}")

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield flag
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
