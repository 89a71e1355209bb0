"""Exports of the log store for pandas and spreadsheets: one table per record kind, with flat
columns (pure, but for pyarrow and the files it writes).

A record's free-form ``data`` becomes columns: a pose ``[x, y, phi]`` is ``x``, ``y``,
``phi``; a ``goal`` is ``goal_x``, ``goal_y``; wheel pairs are ``<key>_right``, ``<key>_left``;
nested maps are joined with ``_`` (``arb_A``, ``enables_oa``); any other list (the sensor
``ranges``) is one list column (in CSV, its JSON text). A column whose values have no single
type (a setting's value can be a number or a text) is kept as JSON text.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Protocol

#: Keys whose list value is split into named columns, by its length.
_NAMED_PARTS: Final[dict[str, dict[int, tuple[str, ...]]]] = {
    "pose": {3: ("x", "y", "phi")},
    "start": {3: ("start_x", "start_y", "start_phi")},
    "goal": {2: ("goal_x", "goal_y")},
    "wheels": {2: ("wheels_right", "wheels_left")},
    "wheels_ref": {2: ("wheels_ref_right", "wheels_ref_left")},
}
BASE_COLUMNS: Final = ("agent", "seq", "tick", "t")
_UNSAFE: Final = re.compile(r"[^A-Za-z0-9_-]")


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """One record's ``data`` as flat columns (see the module's rules)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        parts = _NAMED_PARTS.get(name, {}).get(len(value)) if isinstance(value, list) else None
        if parts is not None:
            out.update(zip(parts, value, strict=True))
        elif isinstance(value, dict) and value:
            out.update(flatten(value, f"{name}_"))
        else:
            out[name] = value
    return out


@dataclass
class KindTable:
    """The rows of one record kind: ``columns`` in first-seen order, rows as dicts."""

    kind: str
    columns: list[str] = field(default_factory=lambda: list(BASE_COLUMNS))
    rows: list[dict[str, Any]] = field(default_factory=list)

    def add(self, row: dict[str, Any]) -> None:
        for name in row:
            if name not in self.columns:
                self.columns.append(name)
        self.rows.append(row)

    def column(self, name: str) -> list[Any]:
        return [row.get(name) for row in self.rows]


class RecordRow(Protocol):
    """What the exports read of a stored record (a :class:`~zenfleet_operator.store.
    StoredRecord` fits): ``data`` is the record's map as JSON text."""

    @property
    def agent(self) -> str: ...
    @property
    def seq(self) -> int: ...
    @property
    def tick(self) -> int: ...
    @property
    def t(self) -> float: ...
    @property
    def kind(self) -> str: ...
    @property
    def data(self) -> str: ...


def kind_tables(records: Iterable[RecordRow]) -> dict[str, KindTable]:
    """Every record, flattened, in a table of its kind (in the order the kinds first come)."""
    tables: dict[str, KindTable] = {}
    for r in records:
        table = tables.setdefault(r.kind, KindTable(r.kind))
        base = {"agent": r.agent, "seq": r.seq, "tick": r.tick, "t": r.t}
        flat = flatten(json.loads(r.data))
        table.add(base | {k: v for k, v in flat.items() if k not in base})
    return tables


def kind_path(base: Path, kind: str, extension: str) -> Path:
    """``base``'s folder, ``<base stem>.<kind>.<extension>`` (a kind made safe for a name)."""
    return base.with_name(f"{base.stem}.{_UNSAFE.sub('_', kind)[:64]}.{extension}")


def _json_text(value: Any) -> str | None:
    return None if value is None else json.dumps(value, separators=(",", ":"))


def _single_type(values: Sequence[Any]) -> bool:
    kinds = {type(v) for v in values if v is not None}
    return kinds <= {int, float} or (len(kinds) <= 1 and not kinds & {dict})


def write_csv(tables: dict[str, KindTable], base: Path) -> dict[str, Path]:
    """One CSV file per kind; lists and maps as JSON text, floats exact (repr)."""
    files: dict[str, Path] = {}
    for kind, table in tables.items():
        path = files[kind] = kind_path(base, kind, "csv")
        with path.open("w", newline="", encoding="utf-8") as out:
            writer = csv.writer(out)
            writer.writerow(table.columns)
            for row in table.rows:
                writer.writerow(_csv_cell(row.get(c)) for c in table.columns)
    return files


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | dict | bool):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def write_parquet(tables: dict[str, KindTable], base: Path) -> dict[str, Path]:
    """One Parquet file per kind; a list of numbers is a list column."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files: dict[str, Path] = {}
    for kind, table in tables.items():
        columns = {}
        for name in table.columns:
            values = table.column(name)
            if not _single_type(values):
                values = [_json_text(v) for v in values]
            try:
                columns[name] = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError):
                columns[name] = pa.array([_json_text(v) for v in values], pa.string())
        path = files[kind] = kind_path(base, kind, "parquet")
        pq.write_table(pa.table(columns), path)
    return files
