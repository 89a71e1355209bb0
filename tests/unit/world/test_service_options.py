"""The world's tick period (the rest of service.py runs over real processes)."""

from __future__ import annotations

import pytest

from zenfleet_world.service import WorldOptions


@pytest.mark.parametrize(
    ("options", "period_s"),
    [
        (WorldOptions(), 0.05),
        (WorldOptions(rate_hz=1.25), 0.8),  # dt = 0.8 s at its own rate
        (WorldOptions(mode="realtime", rate_hz=None), 0.05),
        (WorldOptions(mode="lockstep", rate_hz=None), None),
        (WorldOptions(mode="lockstep", rate_hz=2.0), 0.5),
    ],
)
def test_the_period(options: WorldOptions, period_s: float | None) -> None:
    assert options.period_s == period_s
