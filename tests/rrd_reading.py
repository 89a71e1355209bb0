"""Read a Rerun .rrd back in tests, with Rerun's own chunk API (``rerun.chunk.RrdReader``)."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rerun.chunk import Chunk, RrdReader


@dataclass
class Recording:
    """The chunks of one recording store, by entity path."""

    application_id: str
    recording_id: str
    chunks: dict[str, list[Chunk]]

    def entities(self) -> set[str]:
        return set(self.chunks)

    def is_static(self, entity: str) -> bool:
        """True if the entity has data and all of it is static (timeless)."""
        chunks = self.chunks.get(entity, [])
        return bool(chunks) and all(c.is_static for c in chunks)

    def column(self, entity: str, name: str, *, static: bool | None = None) -> list[Any]:
        """Every row's value of ``name`` (a timeline or a component), in file order."""
        values: list[Any] = []
        for chunk in self.chunks.get(entity, []):
            if static is not None and chunk.is_static != static:
                continue
            batch = chunk.to_record_batch()
            if name in batch.schema.names:
                values.extend(batch.column(name).to_pylist())
        return values

    def ticks(self, entity: str) -> list[int]:
        """The ``tick`` of every temporal row of ``entity``, sorted."""
        return sorted(t for t in self.column(entity, "tick", static=False) if t is not None)

    def flat(self, entity: str, component: str) -> list[Any]:
        """Every instance of ``component`` over all rows (rows are lists)."""
        return [v for row in self.column(entity, component) if row for v in row]


def assert_complete(path: Path) -> None:
    """The file was closed properly: ``rerun rrd verify`` passes and it has its footer (the
    manifest that ``RrdReader.store()`` needs; a file cut off mid-run has none)."""
    rerun = Path(sys.executable).with_name("rerun")
    result = subprocess.run(
        [str(rerun), "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert len(RrdReader(path).store()) > 0


def read_rrd(path: Path) -> Recording:
    """The first recording of the file at ``path``."""
    reader = RrdReader(path)
    recordings = reader.recordings()
    assert recordings, f"{path}: no recording in the file"
    chunks: dict[str, list[Chunk]] = defaultdict(list)
    for chunk in reader.stream().to_chunks():
        chunks[chunk.entity_path].append(chunk)
    entry = recordings[0]
    return Recording(entry.application_id, entry.recording_id, dict(chunks))
