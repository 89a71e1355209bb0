"""The world's time keeping: real-time factor, late ticks, fresh and stale commands, latency,
and the rate-limited warning."""

from __future__ import annotations

import pytest

from zenfleet_world.timing import TimingParams, WorldTiming

PERIOD = 0.05


def run(timing: WorldTiming, ticks: int, *, wall_per_tick: float, start: float = 0.0) -> float:
    """Step ``ticks`` ticks of 0.05 s simulated time, each taking ``wall_per_tick``; every
    agent of a1, a2 fresh. Returns the wall time reached."""
    now = start
    for k in range(ticks):
        timing.sent(now_s=now, due_s=start + k * PERIOD)
        timing.answered(arrived_s=now + 0.002)
        now += wall_per_tick
        timing.stepped(now_s=now, sim_t_s=(k + 1) * PERIOD, fresh=2, stale=set(), missing=set())
    return now


def test_in_real_time_the_factor_is_one_and_nothing_is_late() -> None:
    timing = WorldTiming(PERIOD)
    now = run(timing, 200, wall_per_tick=PERIOD)
    summary = timing.summary()
    assert summary.rtf == pytest.approx(1.0) and summary.rtf_total == pytest.approx(1.0)
    assert (summary.ticks, summary.late_ticks, summary.fresh_commands) == (200, 0, 400)
    assert timing.warning(now_s=now, realtime=True) is None
    report = timing.report()
    assert report.latency_p50_s == pytest.approx(0.002) and report.not_fresh == {}


def test_a_world_at_half_speed_reports_it_and_its_late_ticks_and_warns_once() -> None:
    timing = WorldTiming(PERIOD)
    now = run(timing, 200, wall_per_tick=2 * PERIOD)
    summary = timing.summary()
    assert summary.rtf == pytest.approx(0.5)
    # Tick k went out at 0.1 k s, due at 0.05 k: late beyond a quarter period from tick 1 on.
    assert summary.late_ticks == 199
    warning = timing.warning(now_s=now, realtime=True)
    assert warning is not None and "real-time factor 0.50" in warning and "late ticks" in warning
    assert timing.warning(now_s=now + 1.0, realtime=True) is None  # rate-limited
    assert timing.warning(now_s=now + TimingParams().warn_every_s, realtime=True) is not None


def test_stale_and_missing_commands_are_counted_per_agent_and_named() -> None:
    timing = WorldTiming(PERIOD)
    now = run(timing, 10, wall_per_tick=PERIOD)
    timing.stepped(now_s=now + PERIOD, sim_t_s=0.55, fresh=0, stale={"a1"}, missing={"a2"})
    summary = timing.summary()
    assert (summary.stale_commands, summary.missing_commands) == (1, 1)
    assert timing.report().not_fresh == {"a1": 1, "a2": 1}
    warning = timing.warning(now_s=now + PERIOD, realtime=True)
    assert warning is not None and "2 agent-ticks without a fresh command (a1, a2)" in warning
    assert timing.report().to_dict()["not_fresh"] == {"a1": 1, "a2": 1}


def test_a_reset_starts_the_factor_afresh() -> None:
    timing = WorldTiming(PERIOD)
    now = run(timing, 50, wall_per_tick=2 * PERIOD)
    timing.restart()
    run(timing, 50, wall_per_tick=PERIOD, start=now)
    assert timing.summary().rtf_total == pytest.approx(1.0)
    assert timing.summary().ticks == 100  # counts are of the world's life


def test_without_a_due_time_no_tick_is_late() -> None:
    timing = WorldTiming(None)  # lockstep as fast as the agents answer
    timing.sent(now_s=5.0, due_s=None)
    timing.stepped(now_s=5.01, sim_t_s=0.05, fresh=1, stale=set(), missing=set())
    assert timing.summary().late_ticks == 0
    assert timing.summary().rtf is None  # one step: no factor yet
