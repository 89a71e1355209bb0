"""Thread-safe hand-over points between Zenoh callbacks and a process's main loop.

Zenoh runs subscriber callbacks on its own threads; a slow callback stalls the whole session
once its queue fills. So callbacks here only *store* what arrived, and the main loop does the
work. Two shapes are needed:

* :class:`Latest` — a ring of one with a timed wait: the newest periodic sample, older ones
  dropped (what ``zenoh.handlers.RingChannel(1)`` gives, plus ``wait(timeout)`` which Zenoh's
  handlers lack and which the agent needs to notice that its sensors stopped).
* :class:`Inbox` — a bounded queue that drops the *oldest* item when full, never blocking the
  producer; the main loop drains it each tick.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")


class Latest(Generic[T]):
    """Holds the newest item put; ``wait`` takes it (or times out with ``None``)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: T | None = None
        self._dropped = 0

    def put(self, item: T) -> None:
        with self._cond:
            if self._item is not None:
                self._dropped += 1
            self._item = item
            self._cond.notify()

    def wait(self, timeout_s: float) -> T | None:
        """Take the newest item, waiting at most ``timeout_s`` seconds for one."""
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout=max(timeout_s, 0.0))
            item, self._item = self._item, None
            return item

    def take(self) -> T | None:
        """Take the newest item without waiting."""
        return self.wait(0.0)

    @property
    def dropped(self) -> int:
        """How many items were overwritten before being taken."""
        return self._dropped


class Inbox(Generic[T]):
    """A bounded FIFO that drops its oldest item when full; ``drain`` empties it."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self._items: deque[T] = deque(maxlen=capacity)
        self._lock = threading.Lock()
        self._dropped = 0
        self._ready = threading.Event()

    def put(self, item: T) -> None:
        with self._lock:
            if len(self._items) == self._items.maxlen:
                self._dropped += 1
            self._items.append(item)
            self._ready.set()

    def drain(self) -> list[T]:
        with self._lock:
            items = list(self._items)
            self._items.clear()
            self._ready.clear()
            return items

    def wait(self, timeout_s: float) -> bool:
        """Wait until something is queued; True if so."""
        return self._ready.wait(timeout=max(timeout_s, 0.0))

    @property
    def dropped(self) -> int:
        return self._dropped
