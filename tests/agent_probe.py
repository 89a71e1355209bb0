"""Helpers for the agent's integration tests: commands, log retrieval and state waits."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import msgpack
import zenoh

from fleet_harness import Fleet, Probe, wait_until
from zenfleet_protocol import keys
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import AgentState, CommandReply, LogChunk, LogRecord


@dataclass(frozen=True)
class Reply:
    """One decoded reply; ``err`` when it came as ``reply_err``."""

    reply: CommandReply
    err: bool = False


def get_replies(
    probe: Probe, selector: str, payload: bytes = b"", timeout_s: float = 10.0
) -> list[Reply]:
    out = []
    for r in probe.session.get(
        selector,
        payload=payload,
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
        timeout=timeout_s,
    ):
        if r.ok is not None:
            out.append(Reply(CommandReply.decode(r.ok.payload.to_bytes())))
        else:
            out.append(Reply(CommandReply.decode(r.err.payload.to_bytes()), err=True))
    return out


def ctl(
    probe: Probe,
    agent_id: str,
    verb: str,
    args: dict[str, object] | bytes | None = None,
    *,
    as_json: bool = False,
) -> CommandReply:
    """Send one command to one agent and return its single reply."""
    if isinstance(args, bytes):
        payload = args
    elif args is None:
        payload = b""
    else:
        payload = json.dumps(args).encode() if as_json else msgpack.packb(args, use_bin_type=True)
    replies = get_replies(probe, keys.agent_ctl(agent_id, verb), payload)
    assert len(replies) == 1, replies
    return replies[0].reply


def fetch_log(probe: Probe, agent_id: str, *, since: int = 0, limit: int = 1000) -> list[LogRecord]:
    """Every committed record from ``since`` on, paging until the agent says ``more: false``."""
    records: list[LogRecord] = []
    while True:
        chunks = []
        for r in probe.session.get(
            f"{keys.agent_log(agent_id)}?since={since};limit={limit}",
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=20.0,
        ):
            assert r.ok is not None, CommandReply.decode(r.err.payload.to_bytes())
            chunks.append(LogChunk.decode(r.ok.payload.to_bytes()))
        assert chunks, "no @log reply"
        for chunk in chunks:
            records.extend(chunk.records)
        last = chunks[-1]
        if not last.more:
            return records
        since = last.next


class States:
    """The newest states of one agent, folded from its state key."""

    def __init__(self, probe: Probe, agent_id: str) -> None:
        self.inbox: Inbox[zenoh.Sample] = probe.watch(keys.agent_state(agent_id))
        self.agent_id = agent_id
        self.last: AgentState | None = None

    def wait(
        self, pred: Callable[[AgentState], bool], what: str, timeout_s: float = 30.0
    ) -> AgentState:
        if self.last is not None and pred(self.last):
            return self.last
        found: list[AgentState] = []

        def fold(samples: list[zenoh.Sample]) -> bool:
            for sample in samples:
                self.last = AgentState.decode(sample.payload.to_bytes())
                if pred(self.last):
                    found.append(self.last)
                    return True
            return False

        wait_until(self.inbox, fold, timeout_s=timeout_s, what=f"{self.agent_id}: {what}")
        return found[0]

    def fresh(
        self, pred: Callable[[AgentState], bool], what: str, timeout_s: float = 30.0
    ) -> AgentState:
        """Like :meth:`wait`, but only states published from now on count."""
        self.inbox.drain()
        self.last = None
        return self.wait(pred, what, timeout_s)


def start_fleet(fleet: Fleet, agents: dict[str, list[str]], *, rate: str = "40") -> Probe:
    """Router, probe, world (default scenario) and the given agents; wait until each drives."""
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    agents_alive = probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    fleet.start_world("default", "--rate", rate)
    wait_until(
        world_alive,
        lambda s: any(x.kind == zenoh.SampleKind.PUT for x in s),
        timeout_s=30,
        what="the world",
    )
    for agent_id, extra in agents.items():
        fleet.start_agent(agent_id, *extra)
    live: set[str] = set()

    def fold(samples: list[zenoh.Sample]) -> bool:
        for s in samples:
            live.add(keys.parse_alive_agent(str(s.key_expr)))
        return live >= set(agents)

    wait_until(agents_alive, fold, timeout_s=30, what="every agent's liveliness")
    return probe
