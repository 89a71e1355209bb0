"""StopFlag and stop_on_signals: a signal always wakes the waiting loop, never deadlocks it."""

from __future__ import annotations

import os
import random
import signal
import threading
import time

import pytest

from zenfleet_protocol.process import StopFlag, stop_on_signals


def test_wait_times_out_unset_and_returns_at_once_when_set() -> None:
    flag = StopFlag()
    started = time.monotonic()
    assert flag.wait(0.05) is False
    assert time.monotonic() - started >= 0.04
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
            deadline = time.monotonic() + 10.0
            while not stop.wait(0.0005):
                assert time.monotonic() < deadline, "the signal never stopped the loop"
            assert stop.reason == f"received {signum.name}"


def test_previous_handlers_come_back() -> None:
    before = signal.getsignal(signal.SIGINT)
    with stop_on_signals(StopFlag()):
        assert signal.getsignal(signal.SIGINT) is not before
    assert signal.getsignal(signal.SIGINT) is before
