"""Log collection into SQLite against real agents: twice without duplicates, and resumed after
an agent was killed in the middle of a collection."""

from __future__ import annotations

import csv
import json
import sqlite3
import time
from pathlib import Path

import pytest
import zenoh

from fleet_harness import Fleet, wait_until
from operator_harness import client_of, operator, start_agent, start_fleet, wait_alive
from zenfleet_operator.client import FleetClient
from zenfleet_operator.collect import collect
from zenfleet_operator.store import LogStore
from zenfleet_protocol import keys

pytestmark = pytest.mark.integration


def _seqs(db: Path, agent: str) -> list[int]:
    con = sqlite3.connect(db)
    try:
        return [
            r[0]
            for r in con.execute("SELECT seq FROM records WHERE agent=? ORDER BY seq", (agent,))
        ]
    finally:
        con.close()


def _wait_records(client: FleetClient, agent_id: str, count: int, timeout_s: float = 60) -> None:
    """Wait until the agent's log holds at least ``count`` records."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        page = client.fetch_log(agent_id, since=0, limit=count)
        if len(page.records) >= count:
            return
        client.wait(0.2)
    raise AssertionError(f"{agent_id} did not log {count} records within {timeout_s:.0f} s")


def test_collect_twice_adds_only_new_records_and_exports(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1", "a2"))
    db = fleet.tmp / "fleet.sqlite"
    first = operator(fleet, "collect", "--out", str(db), "--json")
    assert first.returncode == 0, first.stdout + first.stderr
    summary = {a["agent"]: a for a in json.loads(first.stdout)["agents"]}
    assert set(summary) == {"a1", "a2"}
    assert all(a["fetched"] > 0 and a["gaps"] == 0 and a["ok"] for a in summary.values())
    a1_first = _seqs(db, "a1")
    assert a1_first == list(range(a1_first[0], a1_first[-1] + 1))
    assert summary["a1"]["last"] == a1_first[-1]

    second = operator(fleet, "collect", "--out", str(db), "--export", "jsonl")
    assert second.returncode == 0, second.stdout + second.stderr
    lines = second.stdout.splitlines()
    assert lines[0].startswith("a1: ") and "records fetched" in lines[0] and "0 gaps" in lines[0]
    a1_second = _seqs(db, "a1")
    assert a1_second[: len(a1_first)] == a1_first  # nothing rewritten, nothing duplicated
    assert a1_second == list(range(a1_second[0], a1_second[-1] + 1))
    exported = (db.with_suffix(".jsonl")).read_text().splitlines()
    con = sqlite3.connect(db)
    (count,) = con.execute("SELECT COUNT(*) FROM records").fetchone()
    (distinct,) = con.execute(
        "SELECT COUNT(*) FROM (SELECT DISTINCT agent, seq FROM records)"
    ).fetchone()
    con.close()
    assert len(exported) == count == distinct

    only = operator(fleet, "collect", "a2", "--out", str(db), "--export", "csv")
    assert only.returncode == 0, only.stderr
    assert [line.split(":")[0] for line in only.stdout.splitlines()[:-1]] == ["a2"]
    assert only.stdout.splitlines()[-1].startswith("exported ")
    # Flat columns per record kind: a sensor record's pose is x, y, phi, its ranges one list.
    with db.with_name("fleet.sensors.csv").open() as f:
        header = next(csv.reader(f))
    assert header[:4] == ["agent", "seq", "tick", "t"] and {"x", "y", "phi", "ranges"} <= set(
        header
    )
    parquet = operator(fleet, "collect", "--out", str(db), "--export", "parquet", "--json")
    files = json.loads(parquet.stdout)["export"]["files"]
    import pyarrow.parquet as pq

    states = pq.read_table(files["state"])
    assert {"goal_x", "goal_y", "arb_A", "enables_oa", "wheels_ref_right"} <= set(
        states.column_names
    )
    ranges = pq.read_table(files["sensors"]).column("ranges").to_pylist()
    assert ranges and all(len(r) == 16 for r in ranges)


def test_an_agent_killed_mid_collect_is_resumed_without_holes(fleet: Fleet) -> None:
    start_fleet(fleet, ())
    a1 = start_agent(fleet, "a1")
    wait_alive(fleet, ("a1",))
    db = fleet.tmp / "fleet.sqlite"
    assert fleet.probe is not None
    # Watched from before the kill: the restarted agent must not be taken for the dead one
    # (the router may still hold the old token, and route the next query to the dead one).
    a1_liveliness = fleet.probe.watch_liveliness(keys.alive_agent("a1"))
    with client_of(fleet) as client, LogStore(db) as store:
        _wait_records(client, "a1", 60)
        pages = 0

        def kill_after_two_pages(agent_id: str, fetched: int) -> None:
            nonlocal pages
            pages += 1
            if pages == 2:
                a1.process.kill()  # SIGKILL between two pages of the same collection
                a1.process.wait()

        (interrupted,) = collect(
            client, store, ["a1"], chunk=20, timeout_s=2.0, on_page=kill_after_two_pages
        )
        assert not interrupted.ok and interrupted.error is not None
        assert interrupted.fetched == 40 and interrupted.gaps == 0
        assert store.next_seq("a1") == interrupted.last + 1  # type: ignore[operator]

        wait_until(
            a1_liveliness,
            lambda samples: any(s.kind == zenoh.SampleKind.DELETE for s in samples),
            timeout_s=30.0,
            what="the killed a1's liveliness token to go",
        )
        start_agent(fleet, "a1")  # same --log-dir: its memory survived the kill
        wait_alive(fleet, ("a1",))
        (resumed,) = collect(client, store, ["a1"], chunk=20, timeout_s=5.0)
        assert resumed.ok, resumed.error
        assert resumed.first == interrupted.last + 1  # type: ignore[operator]
        assert resumed.gaps == 0

    seqs = _seqs(db, "a1")
    assert seqs == list(range(seqs[0], seqs[-1] + 1))
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    con.close()
