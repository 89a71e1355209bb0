"""Completion of console command lines: verbs, agent ids and argument words (pure)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Final

from zenfleet_operator.grammar import AGENT_VERBS
from zenfleet_operator.targets import ALL

WORLD_VERBS: Final = ("pause", "resume", "reset", "status")
#: Console verbs besides the agent verbs, with their usage.
CONSOLE_VERBS: Final = {
    "help": "help",
    "fleet": "fleet",
    "logs": "logs ID [SINCE]",
    "world": "world pause|resume|reset|status",
    "clear": "clear",
    "quit": "quit",
}


def candidates(line: str, agent_ids: Iterable[str], *, verbs: Sequence[str]) -> list[str]:
    """Words that can complete the last (partial) word of ``line``, sorted."""
    words = line.split(" ")
    position, partial = len(words) - 1, words[-1]
    ids = sorted(set(agent_ids))
    options: Sequence[str]
    if position == 0:
        options = verbs
    else:
        verb = words[0]
        if verb == "world":
            options = WORLD_VERBS if position == 1 else ()
        elif verb == "logs":
            options = ids if position == 1 else ()
        elif verb in AGENT_VERBS:
            choices = AGENT_VERBS[verb].choices
            if position == 1:
                options = [ALL, *ids]
            elif position - 2 < len(choices):
                options = choices[position - 2]
            else:
                options = ()
        else:
            options = ()
    return sorted(o for o in options if o.startswith(partial))


def complete(line: str, agent_ids: Iterable[str], *, verbs: Sequence[str]) -> str:
    """``line`` with its last word extended to the longest prefix common to every candidate
    (a unique candidate is completed and followed by a blank)."""
    found = candidates(line, agent_ids, verbs=verbs)
    if not found:
        return line
    head, _, partial = line.rpartition(" ")
    prefix = head + " " if head or line.startswith(" ") else ""
    if len(found) == 1:
        return f"{prefix}{found[0]} "
    common = found[0]
    for other in found[1:]:
        while not other.startswith(common):
            common = common[:-1]
    return f"{prefix}{common}" if len(common) > len(partial) else line
