"""Fixtures for integration tests (see tests/fleet_harness.py)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from fleet_harness import Fleet, free_port
from zenfleet.children import ChildGroup


@pytest.fixture
def fleet(tmp_path: Path) -> Iterator[Fleet]:
    f = Fleet(
        tmp=tmp_path,
        port=free_port(),
        namespace=f"test-{uuid.uuid4().hex[:12]}",
        group=ChildGroup(log_dir=tmp_path / "logs"),
    )
    try:
        yield f
    finally:
        f.close()
