"""How well the world keeps time, as the monitor shows it: the pure half.

The world measures its own real-time factor, late ticks and stale or missing wheel commands
(``WorldState.timing``, see :mod:`zenfleet_world.timing`). The monitor plots them against
simulated time and writes an event line when the world falls behind real time and when it
catches up again — at a crossing, never once per tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from zenfleet_protocol.messages import TickTiming

#: Under this windowed real-time factor the world is behind (the world warns at the same one).
BEHIND_RTF: Final = 0.95
#: It has caught up again once its factor is back above this (hysteresis: one line per episode).
CAUGHT_UP_RTF: Final = 0.98


@dataclass(frozen=True, kw_only=True)
class TimingRow:
    """One world tick's timing figures, each a share in [0, 1] but ``rtf``: the windowed
    real-time factor; ``late_share`` of the ticks stepped so far that started late;
    ``fresh_share`` of the agent-ticks stepped so far on a fresh wheel command."""

    rtf: float
    late_share: float
    fresh_share: float


def timing_row(timing: TickTiming | None) -> TimingRow | None:
    """The figures to plot for one world state (None before the world has a factor)."""
    if timing is None or timing.rtf is None:
        return None
    commands = timing.fresh_commands + timing.stale_commands + timing.missing_commands
    return TimingRow(
        rtf=timing.rtf,
        late_share=timing.late_ticks / timing.ticks if timing.ticks else 0.0,
        fresh_share=timing.fresh_commands / commands if commands else 1.0,
    )


class RealTimeWatch:
    """Says when the world falls behind real time and when it catches up (one line each)."""

    def __init__(self) -> None:
        self.behind = False

    def update(self, row: TimingRow) -> tuple[str, str] | None:
        """``(text, level)`` at a crossing, else None."""
        if not self.behind and row.rtf < BEHIND_RTF:
            self.behind = True
            return (
                f"the world runs at {row.rtf:.2f}× real time "
                f"({row.late_share:.0%} of ticks late, {row.fresh_share:.0%} of commands fresh)",
                "WARN",
            )
        if self.behind and row.rtf >= CAUGHT_UP_RTF:
            self.behind = False
            return f"the world is back in real time ({row.rtf:.2f}×)", "INFO"
        return None

    def reset(self) -> None:
        """A new world: whatever the old one did is over."""
        self.behind = False
