"""How the chunks of one @log query become a page (the paging logic, without a network)."""

from __future__ import annotations

from zenfleet_operator.client import page_from_chunks
from zenfleet_protocol.messages import LogChunk, LogRecord


def rec(seq: int) -> LogRecord:
    return LogRecord(seq=seq, tick=seq, t=float(seq), kind="state", data={})


def chunk(seqs: list[int], next_: int, more: bool, oldest: int | None = 0) -> LogChunk:
    return LogChunk(
        id="a1", records=tuple(rec(s) for s in seqs), next=next_, more=more, oldest=oldest
    )


def test_chunks_merge_in_order() -> None:
    page = page_from_chunks("a1", 0, [chunk([3, 4], 5, False), chunk([0, 1, 2], 3, True)])
    assert [r.seq for r in page.records] == [0, 1, 2, 3, 4]
    assert (page.next, page.more) == (5, False)


def test_a_hole_stops_the_page_before_it() -> None:
    # chunk 2 of 3 lost (agent died, timeout): keep 0..2, ask again from 3
    page = page_from_chunks("a1", 0, [chunk([0, 1, 2], 3, True), chunk([6, 7], 8, False)])
    assert [r.seq for r in page.records] == [0, 1, 2]
    assert (page.next, page.more) == (3, True)


def test_duplicates_and_records_before_since_are_dropped() -> None:
    page = page_from_chunks("a1", 2, [chunk([1, 2, 3], 4, True), chunk([3], 4, True)])
    assert [r.seq for r in page.records] == [2, 3]
    assert (page.next, page.more) == (4, True)


def test_retention_moves_the_start_forward() -> None:
    page = page_from_chunks("a1", 0, [chunk([50, 51], 52, False, oldest=50)])
    assert [r.seq for r in page.records] == [50, 51]
    assert page.oldest == 50


def test_an_empty_log_continues_where_asked() -> None:
    page = page_from_chunks("a1", 7, [chunk([], 7, False, oldest=None)])
    assert (page.records, page.next, page.more) == ((), 7, False)
