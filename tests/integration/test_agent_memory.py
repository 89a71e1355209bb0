"""Layer 4 over real processes: kill -9, restart, nothing committed lost or duplicated, the
goal (and the gripper's load) resumed from memory; retention; @log paging and parameters."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from agent_probe import States, ctl, fetch_log, get_replies, start_fleet
from fleet_harness import Fleet
from zenfleet_protocol import keys
from zenfleet_protocol.messages import LogChunk

pytestmark = pytest.mark.integration


def _contiguous(seqs: list[int]) -> bool:
    return seqs == list(range(seqs[0], seqs[0] + len(seqs)))


def test_kill_9_loses_no_committed_record_and_the_goal_is_resumed(
    fleet: Fleet, tmp_path: Path
) -> None:
    log_dir = tmp_path / "memory"
    agent_args = ["--log-dir", str(log_dir), "--log-every", "1", "--layer", "gripper"]
    probe = start_fleet(fleet, {"a1": agent_args})
    states = States(probe, "a1")
    states.wait(lambda s: s.status == "driving", "driving")
    assert ctl(probe, "a1", "goto", {"x": 6.0, "y": 2.0}).ok
    assert ctl(probe, "a1", "disable", {"layer": "oa"}).ok
    states.wait(lambda s: s.goal == (6.0, 2.0) and not s.enables.oa, "new goal, oa off")
    assert ctl(probe, "a1", "gripper", {"action": "close"}).ok  # it picks up its load
    states.wait(lambda s: s.layers["gripper"] == {"state": "closed"}, "gripper closed")
    for crash in range(2):
        # Let it write for a while (a record or three per tick), then kill it mid-run.
        start_tick = fetch_log(probe, "a1")[-1].tick
        states.fresh(lambda s, t0=start_tick: s.tick > t0 + 20, "more ticks")
        before = fetch_log(probe, "a1")
        agent = next(c for c in reversed(fleet.group.children) if c.name == "agent-a1")
        agent.process.send_signal(signal.SIGKILL)
        agent.process.wait()
        fleet.start_agent("a1", *agent_args)
        resumed = states.fresh(lambda s: s.status == "driving", f"driving after crash {crash}")
        # Resumed from memory: no goto was sent to the new process.
        assert resumed.goal == (6.0, 2.0) and not resumed.enables.oa
        assert resumed.layers["gripper"] == {"state": "closed"}  # it still holds its load
        after = fetch_log(probe, "a1")
        seqs = [r.seq for r in after]
        assert seqs[0] == 0 and _contiguous(seqs), "seq has gaps or duplicates"
        assert after[: len(before)] == before, "a committed record changed or vanished"
        kinds = [r.kind for r in after[len(before) :]]
        assert "resumed" in kinds
        resumed_record = next(r for r in after[len(before) :] if r.kind == "resumed")
        assert resumed_record.data["goal"] == [6.0, 2.0]
    assert {"sensors", "state", "command", "status", "world"} <= {r.kind for r in after}


def test_log_queries_page_and_bad_parameters_are_refused(fleet: Fleet, tmp_path: Path) -> None:
    probe = start_fleet(fleet, {"a1": ["--log-every", "1", "--log-retain", "100"]}, rate="60")
    states = States(probe, "a1")
    # ~3 records a tick, pruned every 200 commits: 250 ticks later the oldest are gone.
    first = states.wait(lambda s: s.status == "driving", "driving").tick
    states.wait(lambda s: s.tick > first + 250, "250 ticks")
    records = fetch_log(probe, "a1", limit=70)
    seqs = [r.seq for r in records]
    assert _contiguous(seqs) and seqs[0] > 0, "retention keeps the newest, contiguous"
    assert len(records) <= 100 + 200 * 3  # the bound, plus what arrives between two prunes
    for selector, expected in [
        ("since=x", "since='x'"),
        ("limit=0", "limit=0"),
        ("since=1;bogus=2", "unknown parameter 'bogus'"),
    ]:
        replies = get_replies(probe, f"{keys.agent_log('a1')}?{selector}")
        assert len(replies) == 1 and replies[0].err, selector
        assert replies[0].reply.error is not None and expected in replies[0].reply.error


def test_a_plain_get_of_the_default_limit_loses_no_record(fleet: Fleet) -> None:
    # Zenoh's default consolidation keeps one reply per key, and every chunk of a @log answer
    # goes on the one key queried: up to the default limit the answer is one chunk.
    probe = start_fleet(fleet, {"a1": ["--log-every", "1"]}, rate="60")
    states = States(probe, "a1")
    tick = states.wait(lambda s: s.status == "driving", "driving").tick
    # Up to 3 records a tick (fewer when a loaded agent skips to the newest packet): wait
    # until more than the 256-record chunks this replaced are committed.
    while len(committed := fetch_log(probe, "a1")) <= 300:
        tick = states.wait(lambda s, after=tick: s.tick > after + 20, "20 more ticks").tick
    replies = list(probe.session.get(keys.agent_log("a1"), timeout=20.0))
    assert len(replies) == 1 and replies[0].ok is not None
    chunk = LogChunk.decode(replies[0].ok.payload.to_bytes())
    seqs = [r.seq for r in chunk.records]
    assert len(committed) <= len(seqs) <= 1000  # the default limit, in one reply
    assert _contiguous(seqs) and seqs[0] == chunk.oldest == 0
    assert chunk.next == seqs[-1] + 1
