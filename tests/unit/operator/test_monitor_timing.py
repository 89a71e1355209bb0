"""The monitor's account of the world's timing: the figures it plots and the lines it writes."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from zenfleet_operator.monitor_timing import BEHIND_RTF, RealTimeWatch, TimingRow, timing_row
from zenfleet_protocol.messages import TickTiming


def test_no_row_before_the_world_has_a_factor() -> None:
    assert timing_row(None) is None
    assert timing_row(TickTiming(ticks=1)) is None


def test_shares_of_late_ticks_and_fresh_commands() -> None:
    row = timing_row(
        TickTiming(
            rtf=0.8,
            ticks=200,
            late_ticks=50,
            fresh_commands=300,
            stale_commands=60,
            missing_commands=40,
        )
    )
    assert row == TimingRow(rtf=0.8, late_share=0.25, fresh_share=0.75)
    # nothing stepped yet: nothing late, nothing stale
    assert timing_row(TickTiming(rtf=1.0)) == TimingRow(rtf=1.0, late_share=0.0, fresh_share=1.0)


def _row(rtf: float) -> TimingRow:
    return TimingRow(rtf=rtf, late_share=0.1, fresh_share=0.9)


def test_one_line_when_falling_behind_and_one_when_caught_up() -> None:
    watch = RealTimeWatch()
    lines = [watch.update(_row(rtf)) for rtf in (1.0, 0.99, 0.9, 0.5, 0.96, 0.9, 0.99, 1.0)]
    said = [line for line in lines if line is not None]
    assert [level for _, level in said] == ["WARN", "INFO"]
    assert said[0][0].startswith("the world runs at 0.90× real time")
    assert "10% of ticks late, 90% of commands fresh" in said[0][0]
    assert lines[2] is not None and lines[6] is not None  # at the crossings themselves


@given(st.lists(st.floats(min_value=0.0, max_value=5.0), max_size=200))
def test_warnings_and_recoveries_alternate(rtfs: list[float]) -> None:
    watch = RealTimeWatch()
    levels = [line[1] for rtf in rtfs if (line := watch.update(_row(rtf))) is not None]
    assert levels == ["WARN", "INFO"] * (len(levels) // 2) + ["WARN"] * (len(levels) % 2)
    assert watch.behind == (levels[-1:] == ["WARN"])
    if any(rtf < BEHIND_RTF for rtf in rtfs):
        assert levels and levels[0] == "WARN"


def test_a_new_world_starts_in_time() -> None:
    watch = RealTimeWatch()
    assert watch.update(_row(0.5)) is not None
    watch.reset()
    assert watch.update(_row(0.5)) is not None  # the new world's fall is news again
