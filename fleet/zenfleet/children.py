"""Child processes of the launcher: start, watch, and always tear down.

Every child is ``python -m zenfleet <verb> …`` with its output in a log file. Children are
started in their own process group (so a terminal's Ctrl-C reaches only the launcher, which
then stops them in order) and with ``ZENFLEET_PARENT_PID`` set, which makes them ask the
kernel to SIGTERM them if the launcher dies without cleaning up (see ``die_with_parent``).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from zenfleet_protocol.process import RuntimeFailure, UsageError

PARENT_PID_ENV = "ZENFLEET_PARENT_PID"
_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In a child started by :class:`ChildGroup`: get SIGTERM when the launcher dies (Linux)."""
    expected = os.environ.get(PARENT_PID_ENV)
    if not expected or not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if str(os.getppid()) != expected:
        # The launcher died before prctl took effect.
        os.kill(os.getpid(), signal.SIGTERM)


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen[bytes]

    def exited(self) -> int | None:
        return self.process.poll()

    def last_line(self) -> str:
        """The last non-empty line of the child's log (usually its error message)."""
        try:
            lines = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return lines[-1] if lines else ""


@dataclass
class ChildGroup:
    """Starts ``python -m zenfleet`` children and stops them all, in reverse order."""

    log_dir: Path
    env: dict[str, str] | None = None
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, args: Sequence[str], *, prefix: Sequence[str] = ()) -> Child:
        """Start ``python -m zenfleet ARGS``; ``prefix`` is a command that execs it (e.g.
        ``ip netns exec NS``), so the child's pid is still the zenfleet process."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        argv = [*prefix, sys.executable, "-m", "zenfleet", *args]
        env = dict(os.environ if self.env is None else self.env)
        env[PARENT_PID_ENV] = str(os.getpid())
        env.setdefault("PYTHONUNBUFFERED", "1")
        with log_path.open("ab") as log:
            process = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )
        child = Child(name, argv, log_path, process)
        self.children.append(child)
        return child

    def first_exited(self) -> Child | None:
        """A child that has exited, if any."""
        return next((c for c in self.children if c.exited() is not None), None)

    def stop_all(self, *, grace_s: float = 5.0) -> None:
        """SIGTERM every child (newest first), then SIGKILL what is left after ``grace_s``."""
        for child in reversed(self.children):
            if child.exited() is None:
                with contextlib.suppress(ProcessLookupError):
                    child.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for child in reversed(self.children):
            remaining = max(0.0, deadline - time.monotonic())
            try:
                child.process.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(child.process.pid, signal.SIGKILL)
                child.process.wait()

    @contextlib.contextmanager
    def running(self) -> Iterator[ChildGroup]:
        """Always stop every child on the way out, whatever happened."""
        try:
            yield self
        finally:
            self.stop_all()


def wait_for_port(endpoint: str, *, alive: Callable[[], bool], timeout_s: float) -> None:
    """Wait until ``tcp/HOST:PORT`` accepts connections, while ``alive()`` holds."""
    proto, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if proto != "tcp" or not (port.isascii() and port.isdigit()):
        raise UsageError(f"{endpoint!r}: only tcp/HOST:PORT router endpoints can be waited on")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not alive():
            raise RuntimeFailure("the router exited during startup")
        try:
            with socket.create_connection((host.strip("[]"), int(port)), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)  # polling a socket: the router has no other readiness signal
    raise RuntimeFailure(f"the router did not open {endpoint} within {timeout_s:.0f} s")
