"""The world's timing options (the rest of service.py runs over real processes)."""

from __future__ import annotations

import pytest

from zenfleet_world.service import WorldOptions


@pytest.mark.parametrize(
    ("options", "period_s", "watchdog_s"),
    [
        (WorldOptions(), 0.05, 0.5),
        (WorldOptions(rate_hz=1.25), 0.8, 1.6),  # dt = 0.8 s: two periods, not 0.5 s
        (WorldOptions(rate_hz=1.25, command_timeout_s=3.0), 0.8, 3.0),
        (WorldOptions(mode="realtime", rate_hz=None), 0.05, 0.5),
        (WorldOptions(mode="lockstep", rate_hz=None), None, 0.5),
        (WorldOptions(mode="lockstep", rate_hz=2.0), 0.5, 1.0),
    ],
)
def test_the_period_and_the_watchdog(
    options: WorldOptions, period_s: float | None, watchdog_s: float
) -> None:
    assert options.period_s == period_s
    assert options.watchdog_s == watchdog_s
