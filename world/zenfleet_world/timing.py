"""How well the world keeps time: its real-time factor, its late ticks and, per agent, the
ticks it stepped without a fresh wheel command (pure: times are passed in).

- **Real-time factor**: simulated time advanced over wall time elapsed, over the last
  ``window_s`` (``rtf``) and since the clock started (``rtf_total``). 1.0 is real time; a
  lockstep world runs at whatever its agents allow, so its factor may exceed 1.
- **Late tick** (realtime): a tick whose packets went out more than ``late_margin`` of a
  period after the tick was due (due times advance by one period from the clock's start, and
  start again after a stall the world skips).
- **Fresh command**: for each live agent at each step, its newest wheel command answers the
  packet of the tick being stepped. Otherwise the tick is *stale* (a command for an older
  tick, still within the watchdog, drives it) or *missing* (none: wheels 0).
- **Loop latency**: from the moment a tick's packets went out to the arrival of a wheel
  command answering that tick.

A one-line warning is due at most every ``warn_every_s`` while the world falls behind (its
windowed factor under ``behind_rtf``, or late ticks, or stale or missing commands in the
window).
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

from zenfleet_protocol.messages import TickTiming

__all__ = ["TimingParams", "TimingReport", "WorldTiming"]


@dataclass(frozen=True, slots=True)
class TimingParams:
    """Thresholds of :class:`WorldTiming` (fractions of a period, seconds)."""

    late_margin: float = 0.25
    window_s: float = 5.0
    behind_rtf: float = 0.95
    warn_every_s: float = 10.0
    #: Latencies kept for the percentiles (the newest).
    latencies_kept: int = 4096


@dataclass(frozen=True, slots=True)
class TimingReport:
    """A full snapshot of :class:`WorldTiming`: the figures every world state carries, the
    loop latency's percentiles and, per agent, the ticks it drove without a fresh command."""

    summary: TickTiming
    latency_p50_s: float | None
    latency_p99_s: float | None
    not_fresh: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.summary.to_dict(),
            "latency_p50_s": self.latency_p50_s,
            "latency_p99_s": self.latency_p99_s,
            "not_fresh": dict(sorted(self.not_fresh.items())),
        }


@dataclass(slots=True)
class WorldTiming:
    """The tracker one world keeps (see the module docstring)."""

    period_s: float | None
    params: TimingParams = field(default_factory=TimingParams)
    _start: tuple[float, float] | None = None  # (wall s, sim s) when the clock started
    _recent: deque[tuple[float, float]] = field(default_factory=deque)
    _ticks: int = 0
    _late: int = 0
    _fresh: int = 0
    _stale: int = 0
    _missing: int = 0
    _not_fresh: Counter[str] = field(default_factory=Counter)
    _latencies: deque[float] = field(default_factory=deque)
    _sent_s: float | None = None
    _window_late: deque[float] = field(default_factory=deque)
    _window_not_fresh: deque[tuple[float, str]] = field(default_factory=deque)
    _warned_s: float | None = None

    def sent(self, *, now_s: float, due_s: float | None) -> None:
        """A tick's packets went out at ``now_s``; it was due at ``due_s`` (None: no due time,
        as in lockstep without a rate)."""
        self._sent_s = now_s
        if (
            due_s is not None
            and self.period_s
            and now_s - due_s > self.params.late_margin * (self.period_s)
        ):
            self._late += 1
            self._window_late.append(now_s)

    def answered(self, *, arrived_s: float) -> None:
        """A command answering the tick last sent arrived at ``arrived_s``."""
        if self._sent_s is None:
            return
        self._latencies.append(max(0.0, arrived_s - self._sent_s))
        if len(self._latencies) > self.params.latencies_kept:
            self._latencies.popleft()

    def stepped(
        self, *, now_s: float, sim_t_s: float, fresh: int, stale: set[str], missing: set[str]
    ) -> None:
        """A step at wall time ``now_s`` reached simulated time ``sim_t_s``: ``fresh`` live
        agents had a fresh command, ``stale`` and ``missing`` (ids) had not."""
        if self._start is None:
            self._start = (now_s, sim_t_s)
        self._ticks += 1
        self._fresh += fresh
        self._stale += len(stale)
        self._missing += len(missing)
        for agent_id in sorted(stale | missing):
            self._not_fresh[agent_id] += 1
            self._window_not_fresh.append((now_s, agent_id))
        recent = self._recent
        recent.append((now_s, sim_t_s))
        while len(recent) > 2 and now_s - recent[1][0] >= self.params.window_s:
            recent.popleft()
        horizon = now_s - self.params.window_s
        while self._window_late and self._window_late[0] < horizon:
            self._window_late.popleft()
        while self._window_not_fresh and self._window_not_fresh[0][0] < horizon:
            self._window_not_fresh.popleft()

    def restart(self) -> None:
        """The clock starts again (a reset, or a stall skipped): the factor's window empties."""
        self._recent.clear()
        self._start = None
        self._sent_s = None

    def summary(self) -> TickTiming:
        """The figures every world state carries (cheap: no percentiles)."""
        recent = self._recent
        rtf = None
        if len(recent) >= 2 and recent[-1][0] > recent[0][0]:
            rtf = (recent[-1][1] - recent[0][1]) / (recent[-1][0] - recent[0][0])
        total = None
        if self._start is not None and recent and recent[-1][0] > self._start[0]:
            total = (recent[-1][1] - self._start[1]) / (recent[-1][0] - self._start[0])
        return TickTiming(
            rtf=rtf,
            rtf_total=total,
            ticks=self._ticks,
            late_ticks=self._late,
            fresh_commands=self._fresh,
            stale_commands=self._stale,
            missing_commands=self._missing,
        )

    def report(self) -> TimingReport:
        ordered = sorted(self._latencies)
        return TimingReport(
            summary=self.summary(),
            latency_p50_s=_quantile(ordered, 0.5),
            latency_p99_s=_quantile(ordered, 0.99),
            not_fresh=dict(self._not_fresh),
        )

    def warning(self, *, now_s: float, realtime: bool) -> str | None:
        """The one-line warning due now, if the world falls behind (at most one every
        ``warn_every_s``)."""
        if self._warned_s is not None and now_s - self._warned_s < self.params.warn_every_s:
            return None
        report = self.summary()
        behind = realtime and report.rtf is not None and report.rtf < self.params.behind_rtf
        if not (behind or self._window_late or self._window_not_fresh):
            return None
        self._warned_s = now_s
        window = f"over the last {self.params.window_s:g} s"
        parts = []
        if report.rtf is not None:
            parts.append(f"real-time factor {report.rtf:.2f}")
        if self._window_late:
            parts.append(f"{len(self._window_late)} late ticks")
        if self._window_not_fresh:
            agents = sorted({agent_id for _, agent_id in self._window_not_fresh})
            shown = ", ".join(agents[:5])
            if len(agents) > 5:
                shown += f" and {len(agents) - 5} more"
            count = len(self._window_not_fresh)
            parts.append(f"{count} agent-ticks without a fresh command ({shown})")
        return f"falling behind {window}: " + "; ".join(parts)


def _quantile(ordered: list[float], q: float) -> float | None:
    """The ``q`` quantile of sorted values (the nearest rank below), None for none."""
    if not ordered:
        return None
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]
