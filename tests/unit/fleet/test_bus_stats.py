"""``zenfleet hz``'s statistics over a sliding window of arrivals."""

from __future__ import annotations

import pytest

from zenfleet.bus_stats import RateMeter


def test_a_steady_stream_has_its_rate_and_no_jitter() -> None:
    meter = RateMeter(window=100)
    for k in range(21):
        meter.add(10.0 + 0.05 * k, 100)
    rate = meter.rate()
    assert rate.rate_hz == pytest.approx(20.0)
    assert rate.std_s == pytest.approx(0.0, abs=1e-12)
    assert rate.min_s == pytest.approx(0.05) and rate.max_s == pytest.approx(0.05)
    assert rate.bytes_per_s == pytest.approx(2000.0)
    assert "rate 20.00 Hz" in rate.line() and "2.00 kB/s" in rate.line()


def test_jitter_and_the_window_follow_the_newest_samples() -> None:
    meter = RateMeter(window=3)
    for t in (0.0, 1.0, 1.1, 1.3):
        meter.add(t, 10)
    rate = meter.rate()
    assert rate.samples == 3 and rate.total == 4
    assert rate.rate_hz == pytest.approx(2 / 0.3)
    assert rate.min_s == pytest.approx(0.1) and rate.max_s == pytest.approx(0.2)
    assert rate.std_s == pytest.approx(0.05)


def test_too_few_samples_have_no_rate() -> None:
    meter = RateMeter()
    assert meter.rate().rate_hz is None
    meter.add(1.0, 5)
    assert meter.rate().rate_hz is None and "too few" in meter.rate().line()
    with pytest.raises(ValueError, match="window"):
        RateMeter(window=1)
