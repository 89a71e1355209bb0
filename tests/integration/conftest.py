"""Fixtures for integration tests (see tests/fleet_harness.py)."""

from __future__ import annotations

import uuid
from collections.abc import Generator, Iterator
from pathlib import Path

import pytest

from fleet_harness import Fleet, free_port
from zenfleet.children import ChildGroup

#: How much of each child's log a failed test prints (its end: where a child says why).
LOG_TAIL_BYTES = 4000

_FAILED = pytest.StashKey[bool]()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item,
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    if report.failed:
        item.stash[_FAILED] = True
    return report


@pytest.fixture
def fleet(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Fleet]:
    logs = tmp_path / "logs"
    f = Fleet(
        tmp=tmp_path,
        port=free_port(),
        namespace=f"test-{uuid.uuid4().hex[:12]}",
        group=ChildGroup(log_dir=logs),
    )
    try:
        yield f
    finally:
        f.close()
        # pytest keeps only the last few runs' folders: a failure's child logs go in its report.
        if request.node.stash.get(_FAILED, False):
            for log in sorted(logs.glob("*.log")):
                tail = log.read_bytes()[-LOG_TAIL_BYTES:].decode(errors="replace")
                print(f"----- {log.name} (last {LOG_TAIL_BYTES} bytes) -----\n{tail}")
