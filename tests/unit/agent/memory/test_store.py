from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from zenfleet_agent.memory import store as memory_mod
from zenfleet_agent.memory.store import LogReader, LogStoreError, Memory
from zenfleet_protocol.messages import LogRecord


def _records(start: int, n: int, kind: str = "k") -> list[LogRecord]:
    return [
        LogRecord(seq=s, tick=s, t=s * 0.05, kind=kind, data={"i": s})
        for s in range(start, start + n)
    ]


def test_seq_continues_across_reopen_and_control_is_kept(tmp_path: Path) -> None:
    mem = Memory(tmp_path, "a1")
    assert mem.next_seq == 0 and mem.control() is None
    mem.write(_records(0, 5), {"goal": [1.0, 2.0]})
    mem.write(_records(5, 3))
    mem.close()
    mem = Memory(tmp_path, "a1")
    assert mem.next_seq == 8 and mem.control() == {"goal": [1.0, 2.0]}
    with pytest.raises(ValueError, match="does not continue 8"):
        mem.write(_records(9, 1))
    mem.write(_records(8, 1))
    reader = LogReader(mem.path)
    page = reader.page(0, 100)
    assert [r.seq for r in page.records] == list(range(9))
    assert page.records[3] == _records(3, 1)[0]
    assert (page.next, page.more, page.oldest) == (9, False, 0)
    page = reader.page(2, 3)
    assert [r.seq for r in page.records] == [2, 3, 4] and page.next == 5 and page.more
    assert reader.page(50, 10).records == () and not reader.page(50, 10).more
    reader.close()
    mem.close()


def test_one_writer_per_agent_and_the_database_belongs_to_its_agent(tmp_path: Path) -> None:
    mem = Memory(tmp_path, "a1")
    with pytest.raises(LogStoreError, match="in use by another agent 'a1'"):
        Memory(tmp_path, "a1")
    mem.close()
    os.replace(tmp_path / "a1.sqlite", tmp_path / "a2.sqlite")
    with pytest.raises(LogStoreError, match="belongs to agent 'a1'"):
        Memory(tmp_path, "a2")
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(LogStoreError, match="cannot use log dir"):
        Memory(blocker / "sub", "a1")


def test_retention_keeps_the_newest_records(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(memory_mod, "PRUNE_EVERY", 4)
    mem = Memory(tmp_path, "a1", retain=10)
    for i in range(8):
        mem.write(_records(i * 5, 5))
    reader = LogReader(mem.path)
    page = reader.page(0, 1000)
    reader.close()
    assert page.oldest == 30 and [r.seq for r in page.records] == list(range(30, 40))
    mem.close()
    mem = Memory(tmp_path, "a1")
    assert mem.next_seq == 40
    mem.close()


def test_kill_9_keeps_every_committed_batch_and_nothing_else(tmp_path: Path) -> None:
    # A child writes batches and reports each commit; it is SIGKILLed mid-stream.
    script = textwrap.dedent(
        f"""
        import sys
        from pathlib import Path
        from zenfleet_agent.memory.store import Memory
        from zenfleet_protocol.messages import LogRecord
        mem = Memory(Path({str(tmp_path)!r}), "a1")
        seq = mem.next_seq
        while True:
            batch = [LogRecord(seq=s, tick=s, t=0.0, kind="k", data={{"s": s}})
                     for s in range(seq, seq + 7)]
            mem.write(batch, {{"last": seq + 6}})
            seq += 7
            print(seq, flush=True)
        """
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout is not None
    committed = 0
    while committed < 700:
        committed = int(child.stdout.readline())
    child.send_signal(signal.SIGKILL)
    child.wait()
    child.stdout.close()
    mem = Memory(tmp_path, "a1")
    reader = LogReader(mem.path)
    seqs = [r.seq for r in reader.page(0, 10**6).records]
    reader.close()
    assert seqs == list(range(len(seqs))) and len(seqs) >= committed and len(seqs) % 7 == 0
    assert mem.next_seq == len(seqs)
    assert mem.control() == {"last": len(seqs) - 1}
    mem.close()


def test_layer_snapshots_are_kept(tmp_path: Path) -> None:
    mem = Memory(tmp_path, "a1")
    assert mem.layers() is None
    mem.write([], layers={"gripper": {"state": "closed"}})
    mem.close()
    mem = Memory(tmp_path, "a1")
    assert mem.layers() == {"gripper": {"state": "closed"}} and mem.next_seq == 0
    mem.close()
