from __future__ import annotations

import threading

import pytest

from zenfleet_protocol.channels import Inbox, Latest


def test_latest_keeps_only_the_newest_and_counts_drops() -> None:
    slot: Latest[int] = Latest()
    for i in range(5):
        slot.put(i)
    assert slot.take() == 4
    assert slot.take() is None
    assert slot.dropped == 4


def test_latest_wait_times_out_with_none_and_wakes_on_put() -> None:
    slot: Latest[str] = Latest()
    assert slot.wait(0.01) is None
    timer = threading.Timer(0.05, slot.put, args=("hello",))
    timer.start()
    assert slot.wait(5.0) == "hello"
    timer.join()


def test_inbox_drops_the_oldest_when_full() -> None:
    inbox: Inbox[int] = Inbox(3)
    for i in range(5):
        inbox.put(i)
    assert inbox.drain() == [2, 3, 4]
    assert inbox.dropped == 2
    assert inbox.drain() == []
    assert not inbox.wait(0.0)
    inbox.put(9)
    assert inbox.wait(0.0)


def test_inbox_capacity_must_be_positive() -> None:
    with pytest.raises(ValueError, match="capacity"):
        Inbox(0)
