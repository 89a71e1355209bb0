"""Layer 4: the agent's durable long-term memory, one SQLite database (WAL) per agent.

``<log_dir>/<agent_id>.sqlite`` holds ``records(seq PRIMARY KEY, tick, t, kind, data)`` (data
is msgpack) and ``meta(key, value)``: the agent id, the next seq, the control snapshot
(goal, running, enables, settings) and the user layers' snapshots that a restarted agent
resumes from.

Durability contract: :meth:`Memory.write` appends a batch of records and the snapshot in ONE
transaction (the agent calls it once per loop iteration, before publishing anything of that
iteration). With ``journal_mode=WAL`` and ``synchronous=NORMAL`` a committed transaction
survives a crash of the process (``kill -9``); an OS crash or power loss may lose the last
transactions (``sync="full"`` closes that gap at one fsync per commit). A crash loses only
records that were never committed — and those were never published, so their seqs were
never seen and are reused: the seqs of committed records stay contiguous and strictly
increasing across restarts, with no duplicates.

Retention: at most ``retain`` records are kept; older ones are deleted every
``PRUNE_EVERY`` writes (a reader sees the oldest retained seq in every ``@log`` chunk).

A second connection (:class:`LogReader`) serves ``@log`` queries from another thread; WAL
lets it read committed data while the writer goes on.
"""

from __future__ import annotations

import fcntl
import os
import sqlite3
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Literal

import msgpack

from zenfleet_protocol.messages import LogRecord

SCHEMA = 1
PRUNE_EVERY = 200
DEFAULT_RETAIN = 200_000

_SCHEMA_SQL = """
CREATE TABLE IF NOT EXISTS records(
    seq INTEGER PRIMARY KEY,
    tick INTEGER NOT NULL,
    t REAL NOT NULL,
    kind TEXT NOT NULL,
    data BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value BLOB NOT NULL);
"""


class LogStoreError(Exception):
    """The log database cannot be opened or is not this agent's; one readable line."""


def db_path(log_dir: Path, agent_id: str) -> Path:
    return log_dir / f"{agent_id}.sqlite"


def _connect(path: Path) -> sqlite3.Connection:
    # isolation_level=None: transactions are explicit (BEGIN ... COMMIT) below.
    conn = sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=5.0)
    conn.execute("PRAGMA journal_mode=WAL")
    return conn


def _pack(data: dict[str, Any]) -> bytes:
    packed: bytes = msgpack.packb(data, use_bin_type=True)
    return packed


def _unpack(blob: bytes) -> dict[str, Any]:
    data = msgpack.unpackb(blob, raw=False)
    return data if isinstance(data, dict) else {}


class Memory:
    """The writer: one per agent process (an exclusive lock file guards it)."""

    def __init__(
        self,
        log_dir: Path,
        agent_id: str,
        *,
        retain: int = DEFAULT_RETAIN,
        sync: Literal["normal", "full"] = "normal",
    ) -> None:
        if retain < 1:
            raise ValueError("retain must be >= 1")
        self.path = db_path(log_dir, agent_id)
        self.retain = retain
        self._writes = 0
        try:
            log_dir.mkdir(parents=True, exist_ok=True)
            self._lock: BinaryIO = (log_dir / f"{agent_id}.lock").open("wb")
        except OSError as exc:
            raise LogStoreError(f"cannot use log dir {log_dir}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise LogStoreError(
                f"{self.path} is in use by another agent {agent_id!r} process"
            ) from None
        conn: sqlite3.Connection | None = None
        try:
            conn = self._conn = _connect(self.path)
            conn.execute(f"PRAGMA synchronous={sync.upper()}")
            conn.executescript(_SCHEMA_SQL)
            self._check_owner(agent_id)
            self.next_seq = self._load_next_seq()
        except (sqlite3.Error, LogStoreError) as exc:
            if conn is not None:
                conn.close()
            self._lock.close()
            if isinstance(exc, LogStoreError):
                raise
            raise LogStoreError(f"cannot open {self.path}: {exc}") from None

    def _meta(self, key: str) -> bytes | None:
        row = self._conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else bytes(row[0])

    def _check_owner(self, agent_id: str) -> None:
        owner = self._meta("agent")
        if owner is None:
            self._conn.execute(
                "INSERT INTO meta(key, value) VALUES ('agent', ?), ('schema', ?)",
                (agent_id.encode(), str(SCHEMA).encode()),
            )
        elif owner.decode(errors="replace") != agent_id:
            raise LogStoreError(f"{self.path} belongs to agent {owner.decode(errors='replace')!r}")

    def _load_next_seq(self) -> int:
        stored = self._meta("next_seq")
        (top,) = self._conn.execute("SELECT max(seq) FROM records").fetchone()
        after_top = 0 if top is None else int(top) + 1
        # next_seq is written in the same transaction as the records, so both agree; the max
        # is the fallback for a database written without it.
        return max(after_top, int(stored) if stored is not None else 0)

    def control(self) -> dict[str, Any] | None:
        """The last committed control snapshot, or None for a new agent."""
        blob = self._meta("control")
        return None if blob is None else _unpack(blob)

    def layers(self) -> dict[str, Any] | None:
        """The last committed user-layer snapshots by layer name, or None."""
        blob = self._meta("layers")
        return None if blob is None else _unpack(blob)

    def write(
        self,
        records: Iterable[LogRecord],
        control: dict[str, Any] | None = None,
        layers: dict[str, Any] | None = None,
    ) -> None:
        """Commit ``records`` (seqs must continue ``next_seq`` exactly) and the snapshots."""
        rows = []
        seq = self.next_seq
        for record in records:
            if record.seq != seq:
                raise ValueError(f"record seq {record.seq} does not continue {seq}")
            rows.append((record.seq, record.tick, record.t, record.kind, _pack(record.data)))
            seq += 1
        if not rows and control is None and layers is None:
            return
        conn = self._conn
        conn.execute("BEGIN")
        try:
            conn.executemany("INSERT INTO records VALUES (?, ?, ?, ?, ?)", rows)
            conn.execute(
                "INSERT OR REPLACE INTO meta(key, value) VALUES ('next_seq', ?)",
                (str(seq).encode(),),
            )
            for key, snapshot in (("control", control), ("layers", layers)):
                if snapshot is not None:
                    conn.execute(
                        "INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)",
                        (key, _pack(snapshot)),
                    )
            self._writes += 1
            if self._writes % PRUNE_EVERY == 0:
                conn.execute("DELETE FROM records WHERE seq < ?", (seq - self.retain,))
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        self.next_seq = seq

    def close(self) -> None:
        try:
            self._conn.close()
        finally:
            self._lock.close()


@dataclass(frozen=True, slots=True)
class Page:
    """Records from ``since`` on (at most ``limit``), whether more follow, the oldest seq."""

    records: tuple[LogRecord, ...]
    next: int
    more: bool
    oldest: int | None


class LogReader:
    """A read-only view of an agent's log for the ``@log`` server thread."""

    def __init__(self, path: Path) -> None:
        self._conn = _connect(path)
        self._conn.execute("PRAGMA query_only=ON")

    def page(self, since: int, limit: int) -> Page:
        """Committed records with ``seq >= since`` in seq order, at most ``limit`` of them."""
        conn = self._conn
        conn.execute("BEGIN")  # one snapshot for the three reads
        try:
            rows = conn.execute(
                "SELECT seq, tick, t, kind, data FROM records WHERE seq >= ? ORDER BY seq LIMIT ?",
                (since, limit),
            ).fetchall()
            (oldest,) = conn.execute("SELECT min(seq) FROM records").fetchone()
            next_seq = rows[-1][0] + 1 if rows else max(since, 0)
            more = (
                conn.execute("SELECT 1 FROM records WHERE seq >= ? LIMIT 1", (next_seq,)).fetchone()
                is not None
            )
        finally:
            conn.execute("COMMIT")
        records = tuple(
            LogRecord(seq=seq, tick=tick, t=t, kind=kind, data=_unpack(data))
            for seq, tick, t, kind, data in rows
        )
        return Page(records, next_seq, more, oldest)

    def close(self) -> None:
        self._conn.close()


def remove_log(log_dir: Path, agent_id: str) -> None:
    """Delete an agent's database files (used for the throw-away log without --log-dir)."""
    for suffix in ("", "-wal", "-shm"):
        path = Path(f"{db_path(log_dir, agent_id)}{suffix}")
        if path.exists():
            os.unlink(path)
