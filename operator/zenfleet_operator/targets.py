"""Who a command addresses: one agent id, a glob over ids (``a*``), or ``all`` (pure).

``all`` (or the bare glob ``*``) is a broadcast: the client sends one query on
``zenfleet/agent/*/@ctl/<verb>`` and expects a reply from every live agent. A glob is resolved
against the ids the operator knows to be alive, and each matching agent is queried by its own
key, so a glob never reaches an agent that was not matched.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from fnmatch import fnmatchcase
from typing import Final, Literal

from zenfleet_operator.fleetview import natural_key
from zenfleet_protocol.keys import InvalidIdError, validate_agent_id

ALL: Final = "all"
_GLOB_PATTERN: Final = re.compile(r"[A-Za-z0-9_\-*?\[\]!]{1,64}")
_GLOB_CHARS: Final = frozenset("*?[")

TargetKind = Literal["all", "glob", "id"]


class TargetError(ValueError):
    """A target that is neither ``all``, a glob over ids, nor a valid agent id."""


@dataclass(frozen=True, slots=True)
class Target:
    """A parsed target; build it with :func:`parse_target`."""

    text: str
    kind: TargetKind

    def matches(self, agent_id: str) -> bool:
        if self.kind == "all":
            return True
        if self.kind == "glob":
            return fnmatchcase(agent_id, self.text)
        return agent_id == self.text

    def select(self, agent_ids: Iterable[str]) -> tuple[str, ...]:
        """The matching ids among ``agent_ids``, sorted."""
        return tuple(sorted((a for a in set(agent_ids) if self.matches(a)), key=natural_key))

    def __str__(self) -> str:
        return self.text


def parse_target(text: str) -> Target:
    """``all`` / ``*`` → broadcast, text with ``* ? [`` → glob, else a validated agent id."""
    if text in (ALL, "*"):
        return Target(ALL, "all")
    if _GLOB_CHARS.intersection(text):
        if _GLOB_PATTERN.fullmatch(text) is None:
            raise TargetError(
                f"invalid target {text[:80]!r}: a glob may use A-Z a-z 0-9 _ - * ? [ ] !"
            )
        return Target(text, "glob")
    try:
        return Target(validate_agent_id(text), "id")
    except InvalidIdError as exc:
        raise TargetError(f"invalid target: {exc}") from None
