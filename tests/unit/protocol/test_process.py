"""StopFlag and stop_on_signals: a signal always wakes the waiting loop, never deadlocks it;
run_cli: a closed output pipe ends a program quietly."""

from __future__ import annotations

import os
import random
import resource
import select
import signal
import subprocess
import sys
import threading

import pytest

from zenfleet_protocol.process import EXIT_OK, StopFlag, run_cli, stop_on_signals


def test_wait_times_out_unset_and_returns_at_once_when_set() -> None:
    flag = StopFlag()
    assert flag.wait(0.05) is False
    assert flag.wait(0.0) is False
    assert flag.wait(-1.0) is False  # a negative timeout is "do not wait", as for Event
    flag.set("by hand")
    flag.set("second reason is ignored")
    assert flag.is_set() and flag.wait(None) and flag.reason == "by hand"


def test_set_from_another_thread_wakes_a_waiter() -> None:
    flag = StopFlag()
    threading.Timer(0.05, flag.set, args=("from thread",)).start()
    assert flag.wait(10.0) is True
    assert flag.reason == "from thread"


@pytest.mark.timeout(60)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_at_any_moment_of_a_polling_loop_stops_it(signum: signal.Signals) -> None:
    """The loop of ``operator logs --tail``: short waits, the signal lands anywhere in them.

    With a ``threading.Event`` behind the flag a signal landing while ``wait`` held the
    event's lock deadlocked the handler; here each of many runs must end promptly."""
    rng = random.Random(7)
    for _ in range(200):
        with stop_on_signals(StopFlag()) as stop:
            delay_s = rng.uniform(0.0, 0.004)
            threading.Timer(delay_s, os.kill, args=(os.getpid(), signum)).start()
            while not stop.wait(0.0005):  # a hang here is caught by the test's timeout
                pass
            assert stop.reason == f"received {signum.name}"


@pytest.mark.timeout(60)
def test_a_signal_landing_inside_wait_wakes_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """Deterministically the moment the old Event-based flag could deadlock in: the handler
    runs while ``wait`` is in progress (here: just as it starts to block)."""
    real_poll = select.poll

    class SignalOnPoll:
        def __init__(self) -> None:
            self._poll = real_poll()

        def register(self, fd: int, mask: int) -> None:
            self._poll.register(fd, mask)

        def poll(self, timeout_ms: float | None = None) -> list[tuple[int, int]]:
            signal.raise_signal(signal.SIGINT)  # the handler runs here, inside wait()
            return self._poll.poll(timeout_ms)

    with stop_on_signals(StopFlag()) as stop:
        monkeypatch.setattr(select, "poll", SignalOnPoll)
        assert stop.wait(None) is True
        monkeypatch.undo()
    assert stop.reason == "received SIGINT"


def test_a_stray_wake_up_is_drained_not_taken_for_a_stop() -> None:
    """After a fork both processes hold the pipe: a byte the other one wrote must not make
    this flag look set, nor make every later wait return at once (the pipe is drained)."""
    flag = StopFlag()
    os.write(flag._write_fd, b"\0")  # what a forked child's set() does to the shared pipe
    assert flag.wait(0.05) is False
    with pytest.raises(BlockingIOError):
        os.read(flag._read_fd, 1)
    assert not flag.is_set()


def test_a_flag_on_a_high_fd_number_still_waits() -> None:
    """poll() takes any fd number (select() refuses fds >= 1024)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard != resource.RLIM_INFINITY and hard < 1200:
        pytest.skip(f"this machine allows only {hard} open files")
    resource.setrlimit(
        resource.RLIMIT_NOFILE, (max(soft, 1200) if soft != resource.RLIM_INFINITY else soft, hard)
    )
    keep = [os.open(os.devnull, os.O_RDONLY) for _ in range(1100)]
    try:
        flag = StopFlag()
        assert flag._read_fd >= 1024
        assert flag.wait(0.0) is False
        flag.set()
        assert flag.wait(None) is True
    finally:
        for fd in keep:
            os.close(fd)
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def test_previous_handlers_come_back() -> None:
    before = signal.getsignal(signal.SIGINT)
    with stop_on_signals(StopFlag()):
        assert signal.getsignal(signal.SIGINT) is not before
    assert signal.getsignal(signal.SIGINT) is before


def test_a_reader_gone_away_is_no_traceback_and_no_failure() -> None:
    # `zenfleet operator logs a1 | head -5`: head exits, the next write raises BrokenPipeError.
    def body() -> int:
        raise BrokenPipeError(32, "Broken pipe")

    assert run_cli("zenfleet test", body) == EXIT_OK


def test_a_closed_pipe_ends_a_real_cli_quietly() -> None:
    code = (
        "import sys\n"
        "from zenfleet_protocol.process import run_cli\n"
        "def body():\n"
        "    for i in range(100000):\n"
        "        print('line', i)\n"
        "    return 0\n"
        "sys.exit(run_cli('zenfleet test', body))\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert child.stdout is not None
    child.stdout.readline()
    child.stdout.close()  # as `head -1` does
    _, err = child.communicate(timeout=60)
    assert child.returncode == 0 and b"Traceback" not in err and err == b""
