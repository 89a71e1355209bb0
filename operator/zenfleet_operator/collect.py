"""``collect``: bring every agent's Layer-4 log home into one :class:`LogStore`.

Each agent is paged from the store's :meth:`~LogStore.next_seq` on, and every page is stored in
its own transaction before the next is asked for. So collecting twice adds nothing the second
time, and an agent that dies mid-collection leaves the store consistent: the next collect
resumes right after the last stored record.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from zenfleet_operator.client import ClientError, FleetClient
from zenfleet_operator.store import LogStore

DEFAULT_CHUNK = 1000


@dataclass(frozen=True, slots=True)
class AgentCollection:
    """What one collect did for one agent: ``fetched`` new records (``first``..``last`` seq of
    them, None when none), ``gaps`` holes in the agent's stored seq after this run, ``dropped``
    records the agent no longer retained when first collected (its retention bound), ``error``
    when the collection stopped early."""

    agent: str
    fetched: int
    first: int | None
    last: int | None
    gaps: int
    stored: int
    dropped: int = 0
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def line(self) -> str:
        seqs = f"seq {self.first}..{self.last}" if self.first is not None else "nothing new"
        text = (
            f"{self.agent}: {self.fetched} records fetched ({seqs}), {self.gaps} gaps, "
            f"{self.stored} stored"
        )
        if self.dropped:
            text += f", {self.dropped} dropped by the agent's retention before collection"
        if self.error is not None:
            text += f"; stopped early: {self.error}"
        return text

    def to_json(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "fetched": self.fetched,
            "first": self.first,
            "last": self.last,
            "gaps": self.gaps,
            "stored": self.stored,
            "dropped": self.dropped,
            "ok": self.ok,
            "error": self.error,
        }


def collect_agent(
    client: FleetClient,
    store: LogStore,
    agent_id: str,
    *,
    chunk: int = DEFAULT_CHUNK,
    timeout_s: float = 5.0,
    on_page: Callable[[str, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> AgentCollection:
    """Collect one agent's new records into ``store`` (see the module docstring); ``stop()``
    true ends the collection between two pages (reported as stopped early)."""
    since = store.next_seq(agent_id)
    fresh_store = store.last_seq(agent_id) is None
    fetched = 0
    first: int | None = None
    last: int | None = None
    dropped = 0
    error: str | None = None
    try:
        for page in client.iter_log(agent_id, since=since, chunk=chunk, timeout_s=timeout_s):
            if page.records:
                if first is None:
                    first = page.records[0].seq
                    if fresh_store:
                        dropped = first - since
                last = page.records[-1].seq
                fetched += store.add(agent_id, page.records)
            if on_page is not None:
                on_page(agent_id, fetched)
            if stop is not None and stop():
                error = "interrupted"
                break
    except ClientError as exc:
        error = str(exc)
    return AgentCollection(
        agent=agent_id,
        fetched=fetched,
        first=first,
        last=last,
        gaps=len(store.gaps(agent_id)),
        stored=store.count(agent_id),
        dropped=dropped,
        error=error,
    )


def collect(
    client: FleetClient,
    store: LogStore,
    agent_ids: Iterable[str],
    *,
    chunk: int = DEFAULT_CHUNK,
    timeout_s: float = 5.0,
    on_page: Callable[[str, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> list[AgentCollection]:
    """Collect each of ``agent_ids`` in turn (sorted); one summary per agent."""
    return [
        collect_agent(
            client, store, a, chunk=chunk, timeout_s=timeout_s, on_page=on_page, stop=stop
        )
        for a in sorted(set(agent_ids))
    ]
