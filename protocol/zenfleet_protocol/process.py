"""What every zenfleet program shares: one-line CLI errors, exit codes and stop signals.

Exit codes (contract, docs/design.md §6): 0 ok, 1 runtime failure, 2 usage or input error.
Errors are printed as a single line ``zenfleet <verb>: error: <reason>`` on stderr, never a
traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import math
import os
import re
import select
import signal
import sys
import time
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from types import FrameType
from typing import Any, NoReturn, TextIO

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


class UsageError(Exception):
    """Bad command-line arguments or input files: exit code 2."""


class RuntimeFailure(Exception):
    """The program could not do its job (router unreachable, world gone …): exit code 1."""


EXAMPLES_HEADING = "examples:"


def examples(*lines: str) -> str:
    """An ``examples:`` paragraph for a parser's epilog, one command (and comment) a line;
    :class:`HelpFormatter` prints it as written."""
    return "\n".join([EXAMPLES_HEADING, *(f"  {line}" for line in lines)])


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, except that an ``examples:`` paragraph keeps its lines."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        filled = []
        for paragraph in text.split("\n\n"):
            if paragraph.startswith(EXAMPLES_HEADING):
                filled.append("\n".join(indent + line for line in paragraph.splitlines()))
            else:
                filled.append(super()._fill_text(paragraph, width, indent))
        return "\n\n".join(filled)


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage dump) and exit with 2, and
    whose epilog may hold :func:`examples`."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {did_you_mean(message)} (see --help)\n")


_INVALID_CHOICE = re.compile(r"invalid choice: '(?P<typed>[^']*)' \(choose from (?P<choices>.*)\)")


def did_you_mean(message: str) -> str:
    """argparse's ``invalid choice`` message with the nearest choices named, if any."""
    found = _INVALID_CHOICE.search(message)
    if found is None:
        return message
    choices = [c.strip().strip("'") for c in found["choices"].split(",")]
    near = difflib.get_close_matches(found["typed"], choices, n=2, cutoff=0.6)
    return f"{message}; did you mean {' or '.join(near)}?" if near else message


#: The largest value :func:`positive` takes by default: every such flag is a count, a rate or a
#: time in seconds, and waits longer than ``threading.TIMEOUT_MAX`` (~9.2e9 s) overflow.
POSITIVE_MAX = 1e9


def positive(
    kind: type[float] | type[int] = float,
    *,
    at_least: float | None = None,
    at_most: float = POSITIVE_MAX,
) -> Callable[[str], float]:
    """An argparse ``type=`` accepting a finite number > 0 of ``kind`` (and at least
    ``at_least``, at most ``at_most``), with a one-line error."""

    name = kind.__name__
    article = "an" if name[0] in "aeiou" else "a"

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {article} {name}, got {text!r}") from None
        if not (value > 0 and math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"expected a positive {name}, got {text!r}")
        low = 0.0 if at_least is None else at_least
        if not low <= value <= at_most:
            bounds = f"<= {at_most:g}" if at_least is None else f"in [{at_least:g}, {at_most:g}]"
            raise argparse.ArgumentTypeError(f"expected {article} {name} {bounds}, got {text!r}")
        return value

    return parse


def fail(prog: str, message: str, *, stream: TextIO | None = None) -> None:
    """Print the one-line error of ``prog``."""
    print(f"{prog}: error: {message}", file=stream or sys.stderr, flush=True)


def warn(prog: str, message: str, *, stream: TextIO | None = None) -> None:
    """Print a one-line warning of ``prog`` (something accepted that the user should hear of)."""
    print(f"{prog}: warning: {message}", file=stream or sys.stderr, flush=True)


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
    except BrokenPipeError:
        reader_gone()
        return EXIT_OK


def reader_gone() -> None:
    """After a BrokenPipeError on stdout: whoever read the output went away (``| head``),
    which is not this program's failure. Stdout goes to /dev/null so that the interpreter's
    last flush does not raise again."""
    with contextlib.suppress(OSError, ValueError):  # no file (captured): nothing to flush
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


class StopFlag:
    """Set by SIGINT/SIGTERM (or by hand, from any thread); the main loop polls it or waits on it.

    Signal-safe by construction: :meth:`set` takes no lock. A ``threading.Event`` is not: its
    ``set()`` takes the lock that ``wait()`` briefly holds while waking, so a signal handler that
    lands in that window blocks on its own thread forever (seen in CI as a hung
    ``operator logs --tail`` after Ctrl-C). Wake-ups go through a self-pipe instead.
    """

    def __init__(self) -> None:
        self._set = False
        self.reason = ""
        read_fd, write_fd = os.pipe()
        os.set_blocking(read_fd, False)
        os.set_blocking(write_fd, False)
        self._read_fd, self._write_fd = read_fd, write_fd
        # Not at interpreter exit: a late signal or a daemon thread may still touch the flag,
        # and the OS closes the pipe anyway.
        weakref.finalize(self, _close_fds, read_fd, write_fd).atexit = False

    def set(self, reason: str = "stopped") -> None:
        if self._set:
            return
        self.reason = reason
        self._set = True
        with suppress(OSError):  # pipe full (already woken) or closed
            os.write(self._write_fd, b"\0")

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until set or ``timeout_s`` passes (None: forever; <= 0: do not block);
        return whether it is set."""
        deadline = None if timeout_s is None else time.monotonic() + max(0.0, timeout_s)
        while not self._set:
            left_ms = None if deadline is None else max(0.0, deadline - time.monotonic()) * 1e3
            # poll(), unlike select(), takes any fd number; it resumes after a signal handler
            # ran (PEP 475), and the handler's write wakes it. A poll object per call: two
            # threads may wait on one flag.
            waiter = select.poll()
            waiter.register(self._read_fd, select.POLLIN)
            if waiter.poll(left_ms) and not self._set:
                # Woken but not set: a byte from another process sharing the pipe after a
                # fork. Drain it, or every later wait would return at once.
                with suppress(OSError):
                    os.read(self._read_fd, 64)
            if left_ms == 0.0:
                break
        return self._set


def _close_fds(*fds: int) -> None:
    for fd in fds:
        with suppress(OSError):
            os.close(fd)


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
