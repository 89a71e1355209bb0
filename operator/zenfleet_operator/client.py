"""The operator's Python client: discover the fleet, command it, follow it, fetch its logs.

A script needs a few lines::

    from zenfleet_operator.client import FleetClient

    with FleetClient.connect("tcp/127.0.0.1:7447") as fleet:
        for agent in fleet.discover():
            print(agent.id, agent.status, agent.state.pose if agent.state else None)
        result = fleet.command("all", "goto", {"x": 3.0, "y": 4.0})
        print(result.ok, [(a.id, a.ok, a.error) for a in result.acks])
        fleet.wait_arrival(result.acked_ids(), timeout_s=60)

Zenoh callbacks only hand samples to :mod:`zenfleet_protocol.channels` inboxes; every decode
and every change of :attr:`FleetClient.view` happens in :meth:`FleetClient.poll`, on the
caller's thread. Queries (:meth:`command`, :meth:`world`, :meth:`fetch_log`) may be called
from another thread than :meth:`poll` (the console does), since they do not touch the view.
The client declares the liveliness token ``zenfleet/alive/operator/<name>``.
"""

from __future__ import annotations

import os
import re
import socket
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import zenoh

from zenfleet_operator.fleetview import AgentView, FleetView, natural_key
from zenfleet_operator.targets import Target, parse_target
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, open_session
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import (
    AgentEvent,
    AgentState,
    Command,
    CommandReply,
    LogChunk,
    LogRecord,
    ProtocolError,
    WorldInfo,
)

#: What an addressed agent that sent no ack within the timeout is reported as.
NO_REPLY: Final = "no reply — not authorised or not reachable"
DEFAULT_TIMEOUT_S: Final = 2.0
#: How close a reported goal must be to the commanded one to count as the same goal (m).
GOAL_MATCH_M: Final = 1e-6


class ClientError(Exception):
    """The client could not do what was asked; the text is one readable line."""


class NoAgentsError(ClientError):
    """No agent is reachable, or none matches the target."""


@dataclass(frozen=True, slots=True)
class Ack:
    """One agent's answer to a command: ``ok``, its ``error`` when not, any further ``data``
    of the reply; ``replied`` is False when the agent did not answer within the timeout."""

    id: str
    verb: str
    ok: bool
    error: str | None = None
    data: dict[str, Any] = field(default_factory=dict)
    replied: bool = True

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {**self.data, "id": self.id, "verb": self.verb, "ok": self.ok}
        if self.error is not None:
            out["error"] = self.error
        out["replied"] = self.replied
        return out


@dataclass(frozen=True, slots=True)
class CommandResult:
    """The acks of one command, one per addressed agent, sorted by id."""

    target: Target
    verb: str
    acks: tuple[Ack, ...]

    @property
    def ok(self) -> bool:
        """True when at least one agent was addressed and every one acknowledged."""
        return bool(self.acks) and all(a.ok for a in self.acks)

    def acked_ids(self) -> tuple[str, ...]:
        return tuple(a.id for a in self.acks if a.ok)


@dataclass(frozen=True, slots=True)
class LogPage:
    """Records of one ``@log`` query: consecutive ``records`` in seq order; ``next`` is the
    ``since`` that continues after them; ``more`` says whether the agent holds records from
    ``next`` on; ``oldest`` is the oldest seq it still retains (None: empty log)."""

    agent_id: str
    records: tuple[LogRecord, ...]
    next: int
    more: bool
    oldest: int | None


@dataclass(frozen=True, slots=True)
class AliveUpdate:
    agent_id: str
    alive: bool


@dataclass(frozen=True, slots=True)
class StateUpdate:
    state: AgentState


@dataclass(frozen=True, slots=True)
class EventUpdate:
    agent_id: str
    event: AgentEvent


Update = AliveUpdate | StateUpdate | EventUpdate


@dataclass(frozen=True, slots=True)
class Arrival:
    """The outcome of :meth:`FleetClient.wait_arrival`: who ``arrived``, who is ``pending``."""

    arrived: tuple[str, ...]
    pending: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.pending


def default_name() -> str:
    """An operator name from host and pid, cut to a valid id (``[A-Za-z0-9_-]{1,64}``)."""
    host = re.sub(r"[^A-Za-z0-9_-]", "-", socket.gethostname())[:40] or "host"
    return f"{host}-{os.getpid()}"


def _agent_of_ctl_key(key: str) -> str | None:
    parts = key.split("/")
    if len(parts) >= 4 and parts[0] == keys.ROOT and parts[1] == "agent":
        try:
            return keys.validate_agent_id(parts[2])
        except keys.InvalidIdError:
            return None
    return None


class FleetClient:
    """An operator's connection to one fleet; see the module docstring for an example."""

    def __init__(
        self,
        session: zenoh.Session,
        *,
        name: str | None = None,
        clock: Callable[[], float] = time.monotonic,
        follow: bool = True,
    ) -> None:
        """``follow=False`` declares no fleet subscribers (:meth:`poll` then sees nothing): for
        commands that only query, so no callbacks run while the command works or exits."""
        self.session = session
        self.name = keys.validate_agent_id(name or default_name())
        self.view = FleetView()
        #: Messages rejected by their decoder, by kind (a bad message is counted, never fatal).
        self.rejected: Counter[str] = Counter()
        self._clock = clock
        self._live_lock = threading.Lock()
        self._live_tokens: set[str] = set()
        self._alive_updates: deque[AliveUpdate] = deque(maxlen=16_384)
        self._alive: Inbox[tuple[str, bool]] = Inbox(16_384)
        self._states: Inbox[bytes] = Inbox(65_536)
        self._events: Inbox[tuple[str, bytes]] = Inbox(65_536)
        liveliness = session.liveliness()
        self._handles: list[Any] = []
        if follow:
            self._follow(liveliness)
        self._token = liveliness.declare_token(keys.alive_operator(self.name))

    def _follow(self, liveliness: zenoh.Liveliness) -> None:
        session = self.session
        self._handles = [
            liveliness.declare_subscriber(
                keys.ALL_ALIVE_AGENTS,
                lambda s: self._alive.put((str(s.key_expr), s.kind == zenoh.SampleKind.PUT)),
                history=True,
            ),
            session.declare_subscriber(
                keys.ALL_AGENT_STATES, lambda s: self._states.put(s.payload.to_bytes())
            ),
            session.declare_subscriber(
                keys.ALL_AGENT_EVENTS,
                lambda s: self._events.put((str(s.key_expr), s.payload.to_bytes())),
            ),
        ]

    @classmethod
    @contextmanager
    def connect(
        cls,
        *endpoints: str,
        namespace: str | None = None,
        zenoh_config: Path | None = None,
        name: str | None = None,
        options: BusOptions | None = None,
        follow: bool = True,
    ) -> Iterator[FleetClient]:
        """Open a session (client of the routers at ``endpoints``, default
        ``tcp/127.0.0.1:7447``) and a client on it; close both on exit. Raises
        :class:`zenfleet_protocol.bus.BusError` when no router can be reached."""
        if options is None:
            options = BusOptions(
                connect=tuple(endpoints), namespace=namespace, zenoh_config=zenoh_config
            )
        with open_session(options) as session:
            client = cls(session, name=name, follow=follow)
            try:
                yield client
            finally:
                client.close()

    def close(self) -> None:
        """Undeclare the subscribers and the liveliness token (the session stays open)."""
        for handle in self._handles:
            handle.undeclare()
        self._handles.clear()
        self._token.undeclare()

    def now_s(self) -> float:
        return self._clock()

    # -- following the fleet ------------------------------------------------------------------

    def poll(self) -> list[Update]:
        """Fold everything received since the last call into :attr:`view`; return it."""
        updates: list[Update] = []
        with self._live_lock:
            self._fold_liveliness()
            alive_updates = list(self._alive_updates)
            self._alive_updates.clear()
        now = self._clock()
        for update in alive_updates:
            self.view.on_alive(update.agent_id, update.alive, now)
            updates.append(update)
        for payload in self._states.drain():
            try:
                state = AgentState.decode(payload)
            except ProtocolError:
                self.rejected["state"] += 1
                continue
            self.view.on_state(state, now)
            updates.append(StateUpdate(state))
        for key, payload in self._events.drain():
            try:
                agent_id = keys.parse_agent_key(key).agent_id
                event = AgentEvent.decode(payload)
            except (keys.InvalidIdError, ProtocolError):
                self.rejected["event"] += 1
                continue
            updates.append(EventUpdate(agent_id, event))
        return updates

    def wait(self, timeout_s: float) -> None:
        """Sleep until something arrives on any subscription, at most ``timeout_s``."""
        deadline = self._clock() + timeout_s
        step = min(0.05, timeout_s)
        while self._clock() < deadline:
            if self._states.wait(step) or self._alive.wait(0) or self._events.wait(0):
                return

    def stream(
        self, *, duration_s: float | None = None, until: Callable[[], bool] | None = None
    ) -> Iterator[Update]:
        """Yield updates as they arrive, for ``duration_s`` seconds (forever if None) or until
        ``until()`` is true."""
        end = None if duration_s is None else self._clock() + duration_s
        while (end is None or self._clock() < end) and not (until is not None and until()):
            yield from self.poll()
            self.wait(0.1 if end is None else max(0.0, min(0.1, end - self._clock())))

    def states(self, *, duration_s: float | None = None) -> Iterator[AgentState]:
        """Every agent's states as they arrive (see :meth:`stream`)."""
        for update in self.stream(duration_s=duration_s):
            if isinstance(update, StateUpdate):
                yield update.state

    def events(self, *, duration_s: float | None = None) -> Iterator[EventUpdate]:
        """Every agent's events as they arrive, with the agent id (see :meth:`stream`)."""
        for update in self.stream(duration_s=duration_s):
            if isinstance(update, EventUpdate):
                yield update

    def _fold_liveliness(self) -> None:
        # Caller holds _live_lock. The token set is kept apart from the view so that
        # alive_ids() can use it from any thread (the console queries from worker threads).
        for key, alive in self._alive.drain():
            try:
                agent_id = keys.parse_alive_agent(key)
            except keys.InvalidIdError:
                self.rejected["liveliness"] += 1
                continue
            if alive:
                self._live_tokens.add(agent_id)
            else:
                self._live_tokens.discard(agent_id)
            self._alive_updates.append(AliveUpdate(agent_id, alive))

    def alive_ids(self, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> tuple[str, ...]:
        """The agents whose liveliness token exists right now (sorted ids): a liveliness
        query to the router, joined with the tokens the liveliness subscription has seen.

        Both are needed: Zenoh 1.10 answers an occasional liveliness query with nothing (about
        one in ten, measured, in a busy client session) or with only some of the tokens (seen
        once in CI: one of two live agents), and right after the session opened the
        subscription may not have its history yet. So the query is asked twice and the
        answers joined; while nothing names an agent, both are asked again (woken by the
        subscription) until ``timeout_s``.
        """
        deadline = self._clock() + timeout_s
        found: set[str] = set()
        asked = 0
        while True:
            remaining = max(0.01, deadline - self._clock())
            for reply in self.session.liveliness().get(keys.ALL_ALIVE_AGENTS, timeout=remaining):
                if reply.ok is None:
                    continue
                try:
                    found.add(keys.parse_alive_agent(str(reply.ok.key_expr)))
                except keys.InvalidIdError:
                    self.rejected["liveliness"] += 1
            asked += 1
            with self._live_lock:
                self._fold_liveliness()
                found |= self._live_tokens
            if (found and asked >= 2) or self._clock() >= deadline:
                return tuple(sorted(found, key=natural_key))
            if not found:
                self._alive.wait(min(0.1, max(0.0, deadline - self._clock())))

    def discover(self, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> list[AgentView]:
        """The live agents, each with its latest state if one arrives within ``timeout_s``."""
        deadline = self._clock() + timeout_s
        ids = self.alive_ids(timeout_s=timeout_s)
        seen = self._clock()
        for agent_id in ids:
            self.view.on_alive(agent_id, True, seen)
        while self._clock() < deadline:
            self.poll()
            if all(self.view.agents[a].state is not None for a in ids):
                break
            self.wait(max(0.0, min(0.05, deadline - self._clock())))
        self.poll()
        return [self.view.agents[a] for a in ids]

    # -- commands -----------------------------------------------------------------------------

    def command(
        self,
        target: Target | str,
        verb: str,
        args: dict[str, Any] | None = None,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
    ) -> CommandResult:
        """Send ``verb`` with ``args`` to ``target`` (an id, a glob such as ``a*``, or
        ``all``) and collect one ack per addressed agent within ``timeout_s``.

        ``all`` is one broadcast query (target ALL, no consolidation) expected to be answered
        by every live agent; a glob queries each matching live agent by its own key. An
        addressed agent that does not answer gets an :class:`Ack` with ``replied=False`` and
        the error :data:`NO_REPLY`. Raises :class:`NoAgentsError` when nothing can be
        addressed (no live agent, nothing matches the glob, the id is unknown and silent),
        and ``ValueError`` for a bad target or verb.
        """
        if isinstance(target, str):
            target = parse_target(target)
        keys.validate_verb(verb)
        payload = Command(verb, dict(args or {})).encode()
        live = set(self.alive_ids(timeout_s=timeout_s))
        if target.kind == "all":
            expected: Sequence[str] = sorted(live, key=natural_key)
            selectors = [keys.agent_ctl("*", verb)]
        else:
            expected = target.select(live) if target.kind == "glob" else (target.text,)
            if not expected:
                raise NoAgentsError(f"no live agent matches {target} ({_live_text(live)})")
            selectors = [keys.agent_ctl(agent_id, verb) for agent_id in expected]
        acks = self._query_acks(selectors, verb, payload, timeout_s, target)
        for agent_id in expected:
            if agent_id not in acks:
                acks[agent_id] = Ack(agent_id, verb, ok=False, error=NO_REPLY, replied=False)
        if not any(a.replied for a in acks.values()):
            if target.kind == "all" and not live:
                raise NoAgentsError("no agents reachable (no agent liveliness token seen)")
            if target.kind == "id" and target.text not in live:
                raise NoAgentsError(f"unknown agent {target.text!r}: not live ({_live_text(live)})")
        return CommandResult(target, verb, tuple(acks[a] for a in sorted(acks, key=natural_key)))

    def _query_acks(
        self,
        selectors: Iterable[str],
        verb: str,
        payload: bytes,
        timeout_s: float,
        target: Target,
    ) -> dict[str, Ack]:
        # Every query is sent before any reply is read, so n agents cost one timeout, not n.
        handlers = [
            self.session.get(
                selector,
                payload=payload,
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=timeout_s,
            )
            for selector in selectors
        ]
        acks: dict[str, Ack] = {}
        for handler in handlers:
            for reply in handler:
                ack = self._ack(reply, verb)
                if ack is not None and target.matches(ack.id):
                    acks[ack.id] = ack
        return acks

    def _ack(self, reply: zenoh.Reply, verb: str, *, default_id: str | None = None) -> Ack | None:
        """The ack in ``reply``: the replier is named by the reply's key (an agent's
        ``@ctl`` key), else ``default_id``, else the reply's own ``id``; None if unreadable
        and anonymous."""
        sample = reply.ok
        if sample is not None:
            payload = sample.payload.to_bytes()
            key_id = _agent_of_ctl_key(str(sample.key_expr)) or default_id
        else:
            assert reply.err is not None
            payload = reply.err.payload.to_bytes()
            key_id = default_id
        try:
            decoded = CommandReply.decode(payload)
        except ProtocolError as exc:
            self.rejected["reply"] += 1
            if key_id is None:
                return None
            return Ack(key_id, verb, ok=False, error=f"unreadable reply: {exc}")
        ok = decoded.ok and sample is not None
        error = decoded.error if decoded.error is not None or ok else "error reply"
        return Ack(key_id or decoded.id, verb, ok=ok, error=error, data=decoded.data)

    def world(self, verb: str, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> Ack:
        """Send ``verb`` (pause, resume, reset, status) to the world's ``@ctl``; its ack carries
        the world's status (name, mode, tick, t, paused, live, …) as ``data``. Raises
        :class:`ClientError` when no world answers within ``timeout_s``."""
        keys.validate_verb(verb)
        replies = self.session.get(
            keys.world_ctl(verb), consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s
        )
        for reply in replies:
            ack = self._ack(reply, verb, default_id="world")
            if ack is not None:
                return ack
        raise ClientError(f"world {verb}: the world did not answer ({NO_REPLY})")

    def world_info(self, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> WorldInfo | None:
        """The world's ``world/info`` (arena, obstacles, every slot's body), or None when no
        world answers readably within ``timeout_s``."""
        for reply in self.session.get(keys.WORLD_INFO, timeout=timeout_s):
            if reply.ok is not None:
                try:
                    return WorldInfo.decode(reply.ok.payload.to_bytes())
                except ProtocolError:
                    self.rejected["world info"] += 1
        return None

    # -- logs -------------------------------------------------------------------------------

    def fetch_log(
        self,
        agent_id: str,
        *,
        since: int = 0,
        limit: int | None = None,
        timeout_s: float = 5.0,
    ) -> LogPage:
        """One query of ``zenfleet/agent/<id>/@log?since=SEQ;limit=N`` (chunked replies).

        Only the consecutive run of records from the first one on is returned, so a reply cut
        short (the agent died, the timeout struck) never leaves a hole behind ``next``: the
        rest is fetched by the next query. Raises :class:`ClientError` when the agent sends
        no chunk (not authorised or not reachable) or answers with an error.
        """
        keys.validate_agent_id(agent_id)
        if since < 0 or (limit is not None and limit < 1):
            raise ValueError("since must be >= 0 and limit >= 1")
        selector = f"{keys.agent_log(agent_id)}?since={since}"
        if limit is not None:
            selector += f";limit={limit}"
        chunks: list[LogChunk] = []
        errors: list[str] = []
        rejected_before = self.rejected["log"]
        replies = self.session.get(
            selector, consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s
        )
        for reply in replies:
            if reply.ok is None:
                assert reply.err is not None
                errors.append(_error_text(reply.err.payload.to_bytes()))
                continue
            try:
                chunks.append(LogChunk.decode(reply.ok.payload.to_bytes()))
            except ProtocolError as exc:
                self.rejected["log"] += 1
                errors.append(f"unreadable log chunk: {exc}")
        if not chunks or self.rejected["log"] > rejected_before:
            # A chunk that could not be read leaves a hole where the page would not show one
            # (it may be the first): the whole answer is refused, the caller asks again.
            reason = errors[-1] if errors else NO_REPLY
            raise ClientError(f"{agent_id}: @log since {since}: {reason}")
        return page_from_chunks(agent_id, since, chunks)

    def iter_log(
        self, agent_id: str, *, since: int = 0, chunk: int = 1000, timeout_s: float = 5.0
    ) -> Iterator[LogPage]:
        """Page through an agent's log from ``since`` until it says there is no more."""
        while True:
            page = self.fetch_log(agent_id, since=since, limit=chunk, timeout_s=timeout_s)
            yield page
            if not page.more or page.next <= since:
                return
            since = page.next

    # -- arrival ------------------------------------------------------------------------------

    def wait_arrival(
        self,
        agent_ids: Iterable[str],
        *,
        goal: tuple[float, float] | None = None,
        timeout_s: float,
        on_progress: Callable[[list[AgentView]], None] | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> Arrival:
        """Wait until each agent reports ``arrived`` (at ``goal`` when given) in a state heard
        after this call began, at most ``timeout_s`` or until ``stop()`` is true;
        ``on_progress`` sees the agents' views after every batch of updates."""
        wanted = tuple(sorted(set(agent_ids), key=natural_key))
        start = self._clock()
        deadline = start + timeout_s

        def arrived(agent_id: str) -> bool:
            view = self.view.agents.get(agent_id)
            if view is None or view.state is None or view.heard_s is None:
                return False
            state = view.state
            if view.heard_s < start or state.status != "arrived":
                return False
            if goal is None:
                return True
            return state.goal is not None and (
                abs(state.goal[0] - goal[0]) <= GOAL_MATCH_M
                and abs(state.goal[1] - goal[1]) <= GOAL_MATCH_M
            )

        while True:
            self.poll()
            if on_progress is not None:
                on_progress([self.view.agents.get(a) or AgentView(a, False) for a in wanted])
            done = tuple(a for a in wanted if arrived(a))
            given_up = self._clock() >= deadline or (stop is not None and stop())
            if len(done) == len(wanted) or given_up:
                return Arrival(done, tuple(a for a in wanted if a not in done))
            self.wait(max(0.0, min(0.1, deadline - self._clock())))


def _error_text(payload: bytes) -> str:
    try:
        reply = CommandReply.decode(payload)
    except ProtocolError:
        text = payload[:200].decode("utf-8", "replace").strip().splitlines()
        return text[0] if text else "error reply"
    return reply.error or "error reply"


def page_from_chunks(agent_id: str, since: int, chunks: Sequence[LogChunk]) -> LogPage:
    """Merge the chunks of one ``@log`` query into a page of consecutive records from
    ``since`` on (duplicates dropped; at a hole the page stops and says there is more)."""
    records = sorted(
        {r.seq: r for c in chunks for r in c.records if r.seq >= since}.values(),
        key=lambda r: r.seq,
    )
    run: list[LogRecord] = []
    for record in records:
        if run and record.seq != run[-1].seq + 1:
            break
        run.append(record)
    last = max(chunks, key=lambda c: c.next)
    oldest = min((c.oldest for c in chunks if c.oldest is not None), default=None)
    if len(run) < len(records):  # a hole: stop before it, the next query fills it
        return LogPage(agent_id, tuple(run), run[-1].seq + 1, True, oldest)
    next_seq = max(last.next, run[-1].seq + 1 if run else since)
    return LogPage(agent_id, tuple(run), next_seq, last.more, oldest)


def _live_text(live: Iterable[str]) -> str:
    ids = sorted(live, key=natural_key)
    if not ids:
        return "no agent is live"
    shown = ", ".join(ids[:10]) + (", …" if len(ids) > 10 else "")
    return f"live: {shown}"
