from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_agent.memory.server import (
    CHUNK_BYTES,
    DEFAULT_LIMIT,
    MAX_LIMIT,
    BadLogQuery,
    chunked,
    parse_params,
)
from zenfleet_protocol.messages import LogChunk, LogRecord


def test_parameters_and_defaults() -> None:
    assert parse_params("") == (0, DEFAULT_LIMIT)
    assert parse_params("since=17;limit=5") == (17, 5)
    assert parse_params(f"limit={MAX_LIMIT}") == (0, MAX_LIMIT)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("since=-1", "since='-1': expected a non-negative integer"),
        ("since=", "expected a non-negative integer"),
        ("limit=0", "limit=0: expected 1..100000"),
        (f"limit={MAX_LIMIT + 1}", "expected 1..100000"),
        ("until=3", "unknown parameter 'until'"),
        ("since=1e3", "expected a non-negative integer"),
        # str.isdigit() holds for these, int() refuses them: they must not end the query.
        ("since=\u00b2", "since='\u00b2': expected a non-negative integer"),
        ("limit=\u0661", "limit='\u0661': expected a non-negative integer"),
    ],
)
def test_bad_parameters(text: str, message: str) -> None:
    with pytest.raises(BadLogQuery) as info:
        parse_params(text)
    assert message in str(info.value)


def record(seq: int, payload: str = "") -> LogRecord:
    return LogRecord(seq=seq, tick=seq, t=0.05 * seq, kind="note", data={"text": payload})


def test_chunks_keep_every_record_in_order_within_the_budget() -> None:
    records = [record(i, "x" * (i % 7) * 10) for i in range(50)]
    budget = 5 * records[0].packed_size()
    chunks = chunked(records, budget)
    assert len(chunks) > 1
    assert [r for chunk in chunks for r in chunk] == records
    assert all(sum(r.packed_size() for r in chunk) <= budget for chunk in chunks)


def test_an_empty_page_is_one_empty_chunk_and_a_large_record_goes_alone() -> None:
    assert chunked([], 1000) == [()]
    big = record(1, "y" * 5000)
    assert chunked([record(0), big, record(2)], 1000) == [(record(0),), (big,), (record(2),)]


def test_the_default_limit_of_typical_records_is_one_reply() -> None:
    # A plain get (Zenoh's default consolidation keeps one reply per key) then loses nothing.
    sensors = LogRecord(
        seq=10**6,
        tick=10**6,
        t=5e4,
        kind="sensors",
        data={
            "pose": [1.0, 2.0, 0.5],
            "wheels": [0.4, 0.4],
            "ranges": [1.9] * 16,
            "contact": False,
        },
    )
    assert len(chunked([sensors] * DEFAULT_LIMIT, CHUNK_BYTES)) == 1


def test_many_small_records_make_chunks_the_decoder_takes() -> None:
    # 10 000 records of ~40 bytes fit one 4 MiB budget, but LogChunk's decoder takes at most
    # 4096 records (the wire's item limit): every chunk must be readable.
    records = [LogRecord(seq=i, tick=i, t=0.0, kind="k") for i in range(10_000)]
    chunks = chunked(records, CHUNK_BYTES)
    assert [len(c) for c in chunks] == [4096, 4096, 1808]
    for c in chunks:
        chunk = LogChunk(id="a1", records=c, next=c[-1].seq + 1, more=True, oldest=0)
        assert LogChunk.decode(chunk.encode()) == chunk


@given(
    sizes=st.lists(st.integers(min_value=0, max_value=300), max_size=60),
    budget=st.integers(min_value=1, max_value=2000),
    most=st.integers(min_value=1, max_value=10),
)
def test_chunking_is_lossless_and_bounded(sizes: list[int], budget: int, most: int) -> None:
    records = [record(i, "z" * n) for i, n in enumerate(sizes)]
    chunks = chunked(records, budget, most)
    assert [r for chunk in chunks for r in chunk] == records
    for chunk in chunks:
        total = sum(r.packed_size() for r in chunk)
        assert (total <= budget or len(chunk) == 1) and len(chunk) <= most
    # Greedy: no chunk could have taken the next chunk's first record.
    for a, b in itertools.pairwise(chunks):
        fuller = sum(r.packed_size() for r in a) + b[0].packed_size() > budget
        assert fuller or len(a) == most
