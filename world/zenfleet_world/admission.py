"""Which wheel commands the world accepts (pure: no Zenoh, so hypothesis can hammer it).

A wheel sample is ``(key, payload)`` as it arrived on ``zenfleet/agent/*/wheels``. It is
accepted only if the key names a body the world has, the payload decodes as a
:class:`~zenfleet_protocol.messages.WheelCommand` (types, shape, finiteness — NaN and
infinities never pass), its speeds are not absurd (``|v| <= absurd_mps``; speeds above the
body's own limit but below that are clamped later, keeping the curvature), and its tick is
neither in the future nor older than the newest command already accepted from that agent
(lockstep additionally wants exactly the current tick, and only the first command for it).
In lockstep, a command equal to the one last accepted from its agent is a :class:`Repeated`,
neither applied nor counted: an agent answers a resent packet again, and its answer may cross
the step. Everything else is rejected, counted per sender, and reported as ``first`` once per
sender so the service logs each sender once.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Container
from dataclasses import dataclass

from zenfleet_protocol import keys
from zenfleet_protocol.messages import ProtocolError, WheelCommand

__all__ = ["Accepted", "Rejected", "Repeated", "WheelGate"]

#: Default bound on a credible wheel speed (m/s); a command beyond it is garbage, not a wish.
ABSURD_MPS = 100.0


@dataclass(frozen=True, slots=True)
class Accepted:
    """A valid command of ``agent_id`` for ``command.tick``."""

    agent_id: str
    command: WheelCommand


@dataclass(frozen=True, slots=True)
class Repeated:
    """Lockstep: ``agent_id`` sent its last accepted command again (nothing to do)."""

    agent_id: str


@dataclass(frozen=True, slots=True)
class Rejected:
    """A rejected sample: ``sender`` (agent id, or the key when it has none), one-line
    ``reason``, and ``first`` — whether this is the sender's first rejection."""

    sender: str
    reason: str
    first: bool


class WheelGate:
    """Admission of wheel samples, with per-sender rejection counts.

    ``counts[sender]`` is how many samples of ``sender`` were rejected; ``total`` all of them.
    """

    def __init__(self, *, absurd_mps: float = ABSURD_MPS) -> None:
        self.absurd_mps = absurd_mps
        self.counts: Counter[str] = Counter()
        self._newest: dict[str, int] = {}
        self._accepted: dict[str, WheelCommand] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def forget(self, agent_id: str) -> None:
        """Drop ``agent_id``'s newest tick (it left; a rejoined agent starts afresh)."""
        self._newest.pop(agent_id, None)
        self._accepted.pop(agent_id, None)

    def reset(self) -> None:
        """Forget every newest tick (the world went back to tick 0)."""
        self._newest.clear()
        self._accepted.clear()

    def check(
        self,
        key: str,
        payload: object,
        *,
        tick: int,
        bodies: Container[str],
        exact_tick: bool = False,
    ) -> Accepted | Repeated | Rejected:
        """Accept or reject one sample arriving while the world is at ``tick``.

        ``bodies`` are the ids the world has a body for; with ``exact_tick`` (lockstep) only
        a command for ``tick`` itself is accepted. Never raises.
        """
        try:
            agent_id = keys.parse_agent_key(key).agent_id
        except (keys.InvalidIdError, TypeError, ValueError) as exc:
            return self._reject(str(key)[:120], f"bad key: {exc}")
        if agent_id not in bodies:
            return self._reject(agent_id, "no body with this id in the world")
        if not isinstance(payload, bytes | bytearray | memoryview):
            return self._reject(agent_id, f"payload is {type(payload).__name__}, not bytes")
        try:
            command = WheelCommand.decode(payload)
        except ProtocolError as exc:
            return self._reject(agent_id, str(exc))
        peak = max(abs(command.wheels[0]), abs(command.wheels[1]))
        if peak > self.absurd_mps:
            return self._reject(
                agent_id, f"wheel speed {peak:g} m/s is absurd (limit {self.absurd_mps:g})"
            )
        if exact_tick and command == self._accepted.get(agent_id):
            return Repeated(agent_id)
        if command.tick > tick:
            return self._reject(agent_id, f"tick {command.tick} is in the future (now {tick})")
        newest = self._newest.get(agent_id, -1)
        if command.tick < newest:
            return self._reject(agent_id, f"stale tick {command.tick} (already have tick {newest})")
        if exact_tick and command.tick != tick:
            return self._reject(agent_id, f"stale tick {command.tick} (waiting for tick {tick})")
        if exact_tick and command.tick == newest:
            # Lockstep steps with an agent's answer to the packet; a later command for the same
            # tick (a stop after its sensor timeout while the world waited) must not replace it.
            return self._reject(agent_id, f"second command for tick {tick} (the first counts)")
        self._newest[agent_id] = command.tick
        self._accepted[agent_id] = command
        return Accepted(agent_id, command)

    def _reject(self, sender: str, reason: str) -> Rejected:
        self.counts[sender] += 1
        return Rejected(sender=sender, reason=reason, first=self.counts[sender] == 1)
