"""The world's tick period and watchdog (the rest of service.py runs over real processes)."""

from __future__ import annotations

import pytest

from zenfleet_world.service import WorldOptions


@pytest.mark.parametrize(
    ("options", "period_s", "watchdog_s"),
    [
        (WorldOptions(), 0.05, 0.5),
        # dt = 0.8 s at its own rate: a timely command is up to 0.8 s old at its step.
        (WorldOptions(rate_hz=1.25), 0.8, 1.2),
        (WorldOptions(rate_hz=1.25, command_timeout_s=3.0), 0.8, 3.0),
        (WorldOptions(rate_hz=5.0, command_timeout_s=0.1), 0.2, 0.3),
        (WorldOptions(mode="realtime", rate_hz=None), 0.05, 0.5),
        (WorldOptions(mode="lockstep", rate_hz=None), None, 0.5),
    ],
)
def test_the_period_and_the_watchdog(
    options: WorldOptions, period_s: float | None, watchdog_s: float
) -> None:
    assert options.period_s == period_s
    assert options.watchdog_s == pytest.approx(watchdog_s)
