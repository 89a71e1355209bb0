"""The operator's log store: every agent's Layer-4 records in one SQLite file.

Table ``records(agent, seq, tick, t, kind, data)`` with primary key ``(agent, seq)``
(contract, docs/design.md §6); ``data`` is the record's free-form map as JSON text, so any SQLite
tool can read it. Inserts ignore rows already present, so adding the same records twice is a
no-op (idempotent); each :meth:`LogStore.add` is one transaction, so an interrupted collection
leaves every earlier chunk complete and nothing half-written (resumable from
:meth:`LogStore.next_seq`). The file is in WAL mode, so readers can look while a collect runs.
"""

from __future__ import annotations

import base64
import json
import sqlite3
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

from zenfleet_operator.export import kind_tables, write_csv, write_parquet
from zenfleet_protocol.messages import LogRecord

EXPORT_FORMATS: Final = ("parquet", "csv", "jsonl")
ExportFormat = Literal["parquet", "csv", "jsonl"]

_SCHEMA: Final = """
CREATE TABLE IF NOT EXISTS records (
    agent TEXT NOT NULL,
    seq INTEGER NOT NULL,
    tick INTEGER NOT NULL,
    t REAL NOT NULL,
    kind TEXT NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (agent, seq)
) WITHOUT ROWID
"""
_COLUMNS: Final = ("agent", "seq", "tick", "t", "kind", "data")


class StoreError(Exception):
    """The store file cannot be opened, is not a zenfleet store, or an export failed."""


def _json_default(value: object) -> object:
    # msgpack may carry binary inside free-form data; JSON has no bytes, so keep it readable.
    if isinstance(value, bytes | bytearray | memoryview):
        return {"base64": base64.b64encode(bytes(value)).decode("ascii")}
    raise TypeError(f"cannot store a {type(value).__name__} in record data")


def data_json(data: dict[str, Any]) -> str:
    return json.dumps(data, separators=(",", ":"), sort_keys=True, default=_json_default)


@dataclass(frozen=True, slots=True)
class StoredRecord:
    """One row of ``records``; ``data`` is the JSON text as stored."""

    agent: str
    seq: int
    tick: int
    t: float
    kind: str
    data: str

    def to_json(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "seq": self.seq,
            "tick": self.tick,
            "t": self.t,
            "kind": self.kind,
            "data": json.loads(self.data),
        }


@dataclass(frozen=True, slots=True)
class Gap:
    """Sequence numbers ``first``..``last`` (inclusive) missing between two stored records."""

    first: int
    last: int

    @property
    def size(self) -> int:
        return self.last - self.first + 1


class LogStore:
    """One SQLite store file; use as a context manager (or call :meth:`close`)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        if path.exists() and not path.is_file():
            raise StoreError(f"{path}: not a file")
        if not path.parent.is_dir():
            raise StoreError(f"{path.parent}: no such folder for the store")
        try:
            self._db = sqlite3.connect(path, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute(_SCHEMA)
            columns = tuple(row[1] for row in self._db.execute("PRAGMA table_info(records)"))
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{path}: not a usable SQLite store ({exc})") from None
        if columns != _COLUMNS:
            self._db.close()
            raise StoreError(
                f"{path}: table records has columns {', '.join(columns)}, "
                f"expected {', '.join(_COLUMNS)}"
            )

    def __enter__(self) -> LogStore:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def add(self, agent: str, records: Sequence[LogRecord]) -> int:
        """Insert ``records`` of ``agent`` in one transaction; return how many were new."""
        rows = [(agent, r.seq, r.tick, r.t, r.kind, data_json(r.data)) for r in records]
        try:
            self._db.execute("BEGIN IMMEDIATE")
            before = self._db.total_changes
            self._db.executemany("INSERT OR IGNORE INTO records VALUES (?, ?, ?, ?, ?, ?)", rows)
            added = self._db.total_changes - before
            self._db.execute("COMMIT")
        except sqlite3.Error as exc:
            if self._db.in_transaction:
                self._db.execute("ROLLBACK")
            raise StoreError(f"{self.path}: cannot store records of {agent}: {exc}") from None
        return added

    def last_seq(self, agent: str) -> int | None:
        row = self._db.execute("SELECT MAX(seq) FROM records WHERE agent = ?", (agent,)).fetchone()
        return None if row[0] is None else int(row[0])

    def next_seq(self, agent: str) -> int:
        """The first sequence number the store does not have after its newest one (0 if none)."""
        last = self.last_seq(agent)
        return 0 if last is None else last + 1

    def agents(self) -> list[str]:
        return [row[0] for row in self._db.execute("SELECT DISTINCT agent FROM records")]

    def count(self, agent: str | None = None) -> int:
        if agent is None:
            row = self._db.execute("SELECT COUNT(*) FROM records").fetchone()
        else:
            row = self._db.execute(
                "SELECT COUNT(*) FROM records WHERE agent = ?", (agent,)
            ).fetchone()
        return int(row[0])

    def gaps(self, agent: str) -> list[Gap]:
        """Holes between the stored records of ``agent`` (not before its first one)."""
        rows = self._db.execute(
            "SELECT prev + 1, seq - 1 FROM ("
            " SELECT seq, LAG(seq) OVER (ORDER BY seq) AS prev FROM records WHERE agent = ?"
            ") WHERE prev IS NOT NULL AND seq > prev + 1",
            (agent,),
        )
        return [Gap(int(first), int(last)) for first, last in rows]

    def records(self, agent: str | None = None) -> Iterator[StoredRecord]:
        """Every stored record (of ``agent``), ordered by agent then seq."""
        if agent is None:
            cursor = self._db.execute("SELECT * FROM records ORDER BY agent, seq")
        else:
            cursor = self._db.execute(
                "SELECT * FROM records WHERE agent = ? ORDER BY seq", (agent,)
            )
        for row in cursor:
            yield StoredRecord(*row)

    def export(self, path: Path, fmt: ExportFormat) -> Exported:
        """Write every record: ``jsonl`` to ``path`` (one record a line, ``data`` nested),
        ``csv`` and ``parquet`` to one file per record kind beside it with flat columns
        (:mod:`zenfleet_operator.export`)."""
        try:
            if fmt == "jsonl":
                return Exported(self._export_jsonl(path), {"*": path})
            tables = kind_tables(self.records())
            write = write_csv if fmt == "csv" else write_parquet
            return Exported(sum(len(t.rows) for t in tables.values()), write(tables, path))
        except ImportError:
            raise StoreError(
                "--export parquet needs pyarrow (a dependency of zenfleet: reinstall it), "
                "or use --export csv|jsonl"
            ) from None
        except OSError as exc:
            raise StoreError(f"cannot write {path}: {exc.strerror or exc}") from None

    def _export_jsonl(self, path: Path) -> int:
        count = 0
        with path.open("w", encoding="utf-8") as out:
            for r in self.records():
                out.write(json.dumps(r.to_json(), separators=(",", ":")) + "\n")
                count += 1
        return count


@dataclass(frozen=True, slots=True)
class Exported:
    """What an export wrote: how many ``records``, into which ``files`` (by record kind;
    ``*`` for the one file of all kinds)."""

    records: int
    files: dict[str, Path]
