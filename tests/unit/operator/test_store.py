from __future__ import annotations

import csv
import json
import sqlite3
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_operator.export import flatten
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
    ranges = [2.0, 1.5, 0.25]
    with LogStore(tmp_path / "s.sqlite") as store:
        store.add("a1", [rec(0, "event", goal=[1, 2]), rec(1)])
        store.add("a2", [rec(0, "sensors", pose=[1.0, 2.0, 0.5], ranges=ranges, contact=False)])
        csv_out = store.export(tmp_path / "r.csv", "csv")
        assert store.export(tmp_path / "r.jsonl", "jsonl").records == 3
        parquet_out = store.export(tmp_path / "r.parquet", "parquet")
    assert csv_out.records == parquet_out.records == 3
    assert sorted(csv_out.files) == ["event", "sensors", "state"]
    assert csv_out.files["sensors"] == tmp_path / "r.sensors.csv"
    with (tmp_path / "r.sensors.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["agent"] == "a2" and (row["x"], row["y"], row["phi"]) == ("1.0", "2.0", "0.5")
    assert json.loads(row["ranges"]) == ranges and row["contact"] == "false"
    with (tmp_path / "r.event.csv").open() as f:
        assert next(csv.DictReader(f))["goal_x"] == "1"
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

    table = pq.read_table(tmp_path / "r.sensors.parquet")
    assert table.column_names[:4] == ["agent", "seq", "tick", "t"]
    assert set(table.column_names[4:]) == {"x", "y", "phi", "ranges", "contact"}
    assert table.column("ranges").to_pylist() == [ranges]  # a list column
    assert table.schema.field("x").type == "double"


def test_flatten_names_poses_pairs_and_nested_maps() -> None:
    flat = flatten(
        {
            "pose": [1.0, 2.0, 0.5],
            "goal": [3.0, 4.0],
            "wheels_ref": [0.3, 0.2],
            "arb": {"A": 0.5, "B": 1.0},
            "ranges": [1.0] * 16,
            "status": "driving",
        }
    )
    assert flat == {
        "x": 1.0,
        "y": 2.0,
        "phi": 0.5,
        "goal_x": 3.0,
        "goal_y": 4.0,
        "wheels_ref_right": 0.3,
        "wheels_ref_left": 0.2,
        "arb_A": 0.5,
        "arb_B": 1.0,
        "ranges": [1.0] * 16,
        "status": "driving",
    }
    assert flatten({"goal": None, "pose": [1.0, 2.0]}) == {"goal": None, "pose": [1.0, 2.0]}


def test_a_column_of_mixed_types_is_kept_as_json_text(tmp_path: Path) -> None:
    with LogStore(tmp_path / "s.sqlite") as store:
        store.add("a1", [rec(0, "command", value=1.5), rec(1, "command", value="fast")])
        store.export(tmp_path / "r.parquet", "parquet")
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "r.command.parquet").column("value").to_pylist() == [
        "1.5",
        '"fast"',
    ]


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
        assert store.export(tmp_path / "r.csv", "csv").records == 1
