"""What ``zenfleet hz`` reports: message rate, inter-arrival jitter and bandwidth (pure).

Arrival times are the receiver's monotonic clock (s); the statistics are over a sliding window
of the newest samples, as ``ros2 topic hz`` does, so a rate change shows within a window.
"""

from __future__ import annotations

import itertools
import statistics
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Final

DEFAULT_WINDOW: Final = 1000


@dataclass(frozen=True, slots=True)
class Rate:
    """Over the ``samples`` of the window (and ``total`` since the start): ``rate_hz`` (samples
    per second between the first and the last arrival), the inter-arrival ``mean_s``,
    ``min_s``, ``max_s`` and standard deviation ``std_s`` (the jitter), and ``bytes_per_s``."""

    samples: int
    total: int
    rate_hz: float | None
    mean_s: float | None
    min_s: float | None
    max_s: float | None
    std_s: float | None
    bytes_per_s: float | None

    def to_json(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "total": self.total,
            "rate_hz": self.rate_hz,
            "mean_s": self.mean_s,
            "min_s": self.min_s,
            "max_s": self.max_s,
            "std_s": self.std_s,
            "bytes_per_s": self.bytes_per_s,
        }

    def line(self) -> str:
        if self.rate_hz is None:
            return f"{self.total} messages: too few for a rate"
        assert self.min_s is not None and self.max_s is not None and self.std_s is not None
        return (
            f"rate {self.rate_hz:.2f} Hz  min {self.min_s * 1e3:.1f} ms  "
            f"max {self.max_s * 1e3:.1f} ms  jitter (std) {self.std_s * 1e3:.1f} ms  "
            f"{_bandwidth(self.bytes_per_s or 0.0)}  window {self.samples} of {self.total}"
        )


def _bandwidth(bytes_per_s: float) -> str:
    for unit, scale in (("MB/s", 1e6), ("kB/s", 1e3)):
        if bytes_per_s >= scale:
            return f"{bytes_per_s / scale:.2f} {unit}"
    return f"{bytes_per_s:.0f} B/s"


@dataclass
class RateMeter:
    """Arrivals folded into a :class:`Rate` of the newest ``window`` of them."""

    window: int = DEFAULT_WINDOW
    total: int = 0
    _arrivals: deque[tuple[float, int]] = field(default_factory=deque)

    def __post_init__(self) -> None:
        if self.window < 2:
            raise ValueError("the window needs at least 2 samples")

    def add(self, arrived_s: float, size: int) -> None:
        self.total += 1
        self._arrivals.append((arrived_s, size))
        while len(self._arrivals) > self.window:
            self._arrivals.popleft()

    def rate(self) -> Rate:
        times = [t for t, _ in self._arrivals]
        if len(times) < 2 or times[-1] <= times[0]:
            return Rate(len(times), self.total, None, None, None, None, None, None)
        gaps = [b - a for a, b in itertools.pairwise(times)]
        span = times[-1] - times[0]
        # The first sample's bytes arrived before the span began: bandwidth counts the rest.
        sent = sum(size for _, size in list(self._arrivals)[1:])
        mean = span / len(gaps)
        return Rate(
            samples=len(times),
            total=self.total,
            rate_hz=len(gaps) / span,
            mean_s=mean,
            min_s=min(gaps),
            max_s=max(gaps),
            std_s=statistics.pstdev(gaps) if len(gaps) > 1 else 0.0,
            bytes_per_s=sent / span,
        )
