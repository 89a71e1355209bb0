"""Serving Layer 4 on ``zenfleet/agent/<id>/@log?since=SEQ;limit=N`` (Zenoh adapter).

The queryable's callback only queues the query; a dedicated thread with its own read-only
SQLite connection answers, so a large retrieval never delays the control loop and never
touches the Zenoh callback threads. A query is answered with one or more
:class:`~zenfleet_protocol.messages.LogChunk` replies of at most ``CHUNK_BYTES`` of records
each (read them with ``ConsolidationMode.NONE``), then finalised. Every reply goes on the one
key queried, so Zenoh's default consolidation keeps only the last of them: the budget is large
enough that a query up to the default limit of records up to ~4 KiB each (a 16-sensor
``sensors`` record is ~280 bytes) is one reply, so a plain ``get`` loses nothing there, and a
larger one still pages correctly on ``next``. A reply holds at most ``CHUNK_RECORDS`` records,
what the chunk's decoder takes. Only committed records are ever served. ``since`` defaults
to 0, ``limit`` to ``DEFAULT_LIMIT`` (at most ``MAX_LIMIT``); a bad parameter gets a
``reply_err`` carrying a ``CommandReply`` with ``ok: false``, ``verb: "log"`` and the reason.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from pathlib import Path

import zenoh

from zenfleet_agent.memory.store import LogReader
from zenfleet_protocol import keys, limits
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import CommandReply, LogChunk, LogRecord

log = logging.getLogger("zenfleet.agent")

CHUNK_BYTES = 4 << 20  # of encoded records per reply (the decoders take 16 MiB)
#: Records per reply at most: what LogChunk's decoder takes (the wire's item limit).
CHUNK_RECORDS = limits.MAX_ITEMS
DEFAULT_LIMIT = 1000
MAX_LIMIT = 100_000


class BadLogQuery(ValueError):
    """A ``@log`` selector parameter that is not a valid number; one readable line."""


def parse_params(parameters: str) -> tuple[int, int]:
    """``since`` and ``limit`` of a selector's parameter string (``since=5;limit=100``)."""
    values: dict[str, str] = {}
    for part in filter(None, parameters.split(";")):
        name, _, value = part.partition("=")
        values[name] = value
    unknown = sorted(set(values) - {"since", "limit"})
    if unknown:
        raise BadLogQuery(f"unknown parameter {unknown[0][:40]!r} (use since, limit)")

    def number(name: str, default: int, lo: int, hi: int) -> int:
        text = values.get(name)
        if text is None:
            return default
        if not (text.isascii() and text.isdigit()) or len(text) > 16:
            raise BadLogQuery(f"{name}={text[:40]!r}: expected a non-negative integer")
        value = int(text)
        if not lo <= value <= hi:
            raise BadLogQuery(f"{name}={value}: expected {lo}..{hi}")
        return value

    return number("since", 0, 0, 2**53), number("limit", DEFAULT_LIMIT, 1, MAX_LIMIT)


def chunked(
    records: Sequence[LogRecord], budget_bytes: int, max_records: int = CHUNK_RECORDS
) -> list[tuple[LogRecord, ...]]:
    """``records`` cut into consecutive runs of at most ``max_records`` whose encoded sizes add
    up to at most ``budget_bytes`` (a record larger than that alone); ``[()]`` when there are
    none, so that an empty page is still answered."""
    chunks: list[tuple[LogRecord, ...]] = []
    current: list[LogRecord] = []
    size = 0
    for record in records:
        n = record.packed_size()
        if current and (size + n > budget_bytes or len(current) == max_records):
            chunks.append(tuple(current))
            current, size = [], 0
        current.append(record)
        size += n
    if current or not chunks:
        chunks.append(tuple(current))
    return chunks


class LogServer:
    """Declares the ``@log`` queryable and answers it on its own thread until closed."""

    def __init__(self, session: zenoh.Session, agent_id: str, db: Path) -> None:
        self._agent_id = agent_id
        self._reply_key = keys.agent_log(agent_id)
        self._reader = LogReader(db)
        self._queries: Inbox[zenoh.Query] = Inbox(256)
        self._closing = threading.Event()
        self._queryable = session.declare_queryable(self._reply_key, self._queries.put)
        self._thread = threading.Thread(target=self._run, name=f"log-{agent_id}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._closing.is_set():
            self._queries.wait(0.2)
            for query in self._queries.drain():
                try:
                    self._serve(query)
                except Exception as exc:  # one bad query must not end the service
                    log.warning("@log query failed: %s", exc)
                finally:
                    query.drop()

    def _serve(self, query: zenoh.Query) -> None:
        try:
            since, limit = parse_params(str(query.parameters))
        except BadLogQuery as exc:
            error = CommandReply(ok=False, id=self._agent_id, verb="log", error=str(exc))
            query.reply_err(error.encode())
            return
        page = self._reader.page(since, limit)
        chunks = chunked(page.records, CHUNK_BYTES)
        for i, records in enumerate(chunks):
            last = i == len(chunks) - 1
            chunk = LogChunk(
                id=self._agent_id,
                records=records,
                next=page.next if last else records[-1].seq + 1,
                more=page.more if last else True,
                oldest=page.oldest,
            )
            query.reply(self._reply_key, chunk.encode())

    def close(self) -> None:
        self._closing.set()
        self._queryable.undeclare()
        self._thread.join(timeout=5.0)
        self._reader.close()
