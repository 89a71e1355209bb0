from __future__ import annotations

import csv
import json
import sqlite3
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_operator.store import LogStore, StoreError
from zenfleet_protocol.messages import LogRecord


def rec(seq: int, kind: str = "state", **data: object) -> LogRecord:
    return LogRecord(seq=seq, tick=seq * 2, t=seq * 0.1, kind=kind, data=dict(data))


def test_adding_twice_is_idempotent_and_resumes_after_the_last(tmp_path: Path) -> None:
    with LogStore(tmp_path / "s.sqlite") as store:
        assert store.next_seq("a1") == 0
        assert store.add("a1", [rec(0), rec(1), rec(2)]) == 3
        assert store.add("a1", [rec(1), rec(2)]) == 0
        assert store.add("a2", [rec(0)]) == 1
        assert store.next_seq("a1") == 3
        assert store.count() == 4
    # reopened: the same content, and the contract table
    db = sqlite3.connect(tmp_path / "s.sqlite")
    rows = db.execute(
        "SELECT agent, seq, tick, t, kind, data FROM records ORDER BY 1, 2"
    ).fetchall()
    pk = [r[1] for r in db.execute("PRAGMA table_info(records)") if r[5]]
    db.close()
    assert [(a, s) for a, s, *_ in rows] == [("a1", 0), ("a1", 1), ("a1", 2), ("a2", 0)]
    assert pk == ["agent", "seq"]
    assert json.loads(rows[0][5]) == {}


def test_gaps_are_reported(tmp_path: Path) -> None:
    with LogStore(tmp_path / "s.sqlite") as store:
        store.add("a1", [rec(s) for s in (3, 4, 7, 8, 12)])
        assert [(g.first, g.last) for g in store.gaps("a1")] == [(5, 6), (9, 11)]
        assert store.gaps("nobody") == []


def test_data_keeps_structure_and_binary(tmp_path: Path) -> None:
    with LogStore(tmp_path / "s.sqlite") as store:
        store.add("a1", [rec(0, "sensors", ranges=[1.0, 2.0], raw=b"\x00\x01")])
        (row,) = list(store.records("a1"))
        assert row.to_json()["data"] == {"ranges": [1.0, 2.0], "raw": {"base64": "AAE="}}


def test_exports(tmp_path: Path) -> None:
    with LogStore(tmp_path / "s.sqlite") as store:
        store.add("a1", [rec(0, "event", goal=[1, 2]), rec(1)])
        assert store.export(tmp_path / "r.csv", "csv") == 2
        assert store.export(tmp_path / "r.jsonl", "jsonl") == 2
        assert store.export(tmp_path / "r.parquet", "parquet") == 2
    with (tmp_path / "r.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["seq"] for r in rows] == ["0", "1"]
    assert json.loads(rows[0]["data"]) == {"goal": [1, 2]}
    lines = [json.loads(line) for line in (tmp_path / "r.jsonl").read_text().splitlines()]
    assert lines[0] == {
        "agent": "a1",
        "seq": 0,
        "tick": 0,
        "t": 0.0,
        "kind": "event",
        "data": {"goal": [1, 2]},
    }
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "r.parquet")
    assert table.column("seq").to_pylist() == [0, 1]
    assert table.column_names == ["agent", "seq", "tick", "t", "kind", "data"]


def test_a_file_that_is_not_a_store_is_refused(tmp_path: Path) -> None:
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not sqlite at all" * 100)
    with pytest.raises(StoreError, match="not a usable SQLite store"):
        LogStore(junk)
    other = tmp_path / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE records (x INTEGER)")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match="expected agent, seq"):
        LogStore(other)
    with pytest.raises(StoreError, match="no such folder"):
        LogStore(tmp_path / "missing" / "s.sqlite")


@given(st.lists(st.lists(st.integers(0, 60), max_size=15), max_size=6))
def test_any_order_of_batches_stores_each_seq_once(batches: list[list[int]]) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp, LogStore(Path(tmp) / "s.sqlite") as store:
        for batch in batches:
            store.add("a1", [rec(s) for s in batch])
        expected = sorted({s for batch in batches for s in batch})
        assert [r.seq for r in store.records("a1")] == expected
        assert store.next_seq("a1") == (expected[-1] + 1 if expected else 0)


def test_parquet_without_pyarrow_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with LogStore(tmp_path / "s.sqlite") as store:
        store.add("a1", [rec(0)])
        with pytest.raises(StoreError, match=r"needs pyarrow.*--export csv\|jsonl"):
            store.export(tmp_path / "r.parquet", "parquet")
        assert store.export(tmp_path / "r.csv", "csv") == 1
