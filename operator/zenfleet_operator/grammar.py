"""The command grammar shared by the console and the one-shot verbs (pure).

One line per command, words separated by blanks::

    goto TARGET X Y [TOLERANCE]      stop TARGET          start TARGET
    enable TARGET drive|dtg|oa       disable TARGET LAYER
    set TARGET NAME VALUE            gripper TARGET open|close
    layer TARGET NAME VERB [JSON]

``TARGET`` is an agent id, a glob (``a*``) or ``all`` (see :mod:`zenfleet_operator.targets`).
Numbers are metres; ``VALUE`` of ``set`` is read as a boolean (``true``/``false``), an integer,
a float, or else kept as text. Every command is finally checked by the protocol's own decoder
(:func:`zenfleet_protocol.messages.decode_command`), so the operator rejects exactly what an
agent would reject, before anything is sent.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final

from zenfleet_operator.targets import Target, TargetError, parse_target
from zenfleet_protocol.messages import (
    GRIPPER_ACTIONS,
    LAYERS,
    Command,
    ProtocolError,
    decode_command,
)


class GrammarError(ValueError):
    """A command line that does not parse; the text is one line naming what was wrong."""


@dataclass(frozen=True, slots=True)
class AgentRequest:
    """A validated command for the agents ``target`` addresses."""

    target: Target
    command: Command


@dataclass(frozen=True, slots=True)
class VerbSpec:
    """How one agent verb is written: its argument words after TARGET, and their builder."""

    usage: str
    min_words: int
    max_words: int
    build: Callable[[Sequence[str]], dict[str, Any]]
    #: Completion candidates of each word after TARGET (empty: free text).
    choices: tuple[tuple[str, ...], ...] = ()


def number(text: str, what: str) -> float:
    """A finite float from ``text``, or GrammarError naming ``what``."""
    try:
        value = float(text)
    except ValueError:
        raise GrammarError(f"bad number {text[:40]!r} for {what}") from None
    if not math.isfinite(value):
        raise GrammarError(f"bad number {text[:40]!r} for {what}: must be finite")
    return value


def setting_value(text: str) -> bool | int | float | str:
    """The value of ``set``: true/false, an integer, a finite float, or the text itself."""
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return text
    return value if math.isfinite(value) else text


def _goto(words: Sequence[str]) -> dict[str, Any]:
    args: dict[str, Any] = {"x": number(words[0], "X"), "y": number(words[1], "Y")}
    if len(words) > 2:
        args["tolerance"] = number(words[2], "TOLERANCE")
    return args


def _layer(words: Sequence[str]) -> dict[str, Any]:
    args: dict[str, Any] = {"name": words[0], "verb": words[1]}
    if len(words) > 2:
        text = " ".join(words[2:])
        try:
            parsed = json.loads(text)
        except ValueError as exc:
            raise GrammarError(f"layer arguments are not a JSON object: {exc}") from None
        if not isinstance(parsed, dict):
            raise GrammarError('layer arguments must be a JSON object, e.g. {"speed": 1}')
        args["args"] = parsed
    return args


AGENT_VERBS: Final[MappingProxyType[str, VerbSpec]] = MappingProxyType(
    {
        "goto": VerbSpec("goto TARGET X Y [TOLERANCE]", 2, 3, _goto),
        "stop": VerbSpec("stop TARGET", 0, 0, lambda _w: {}),
        "start": VerbSpec("start TARGET", 0, 0, lambda _w: {}),
        "enable": VerbSpec(
            "enable TARGET drive|dtg|oa", 1, 1, lambda w: {"layer": w[0]}, (LAYERS,)
        ),
        "disable": VerbSpec(
            "disable TARGET drive|dtg|oa", 1, 1, lambda w: {"layer": w[0]}, (LAYERS,)
        ),
        "set": VerbSpec(
            "set TARGET NAME VALUE", 2, 2, lambda w: {"name": w[0], "value": setting_value(w[1])}
        ),
        "gripper": VerbSpec(
            "gripper TARGET open|close", 1, 1, lambda w: {"action": w[0]}, (GRIPPER_ACTIONS,)
        ),
        "layer": VerbSpec("layer TARGET NAME VERB [JSON-ARGS]", 2, 10_000, _layer),
    }
)


def unknown_verb(verb: str, known: Iterable[str]) -> str:
    """``unknown verb 'x'`` with the nearest known ones, if any, and the list."""
    choices = list(known)
    near = difflib.get_close_matches(verb, choices, n=2, cutoff=0.6)
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    return f"unknown verb {verb[:40]!r}{hint} (known: {', '.join(choices)})"


def parse_agent_command(verb: str, words: Sequence[str]) -> AgentRequest:
    """Parse ``verb TARGET WORDS…`` into a validated request; raise GrammarError."""
    spec = AGENT_VERBS.get(verb)
    if spec is None:
        raise GrammarError(unknown_verb(verb, AGENT_VERBS))
    if not words:
        raise GrammarError(f"{verb}: missing TARGET (usage: {spec.usage})")
    try:
        target = parse_target(words[0])
    except TargetError as exc:
        raise GrammarError(f"{verb}: {exc}") from None
    rest = words[1:]
    if len(rest) < spec.min_words:
        needed = spec.usage.split()[2:][len(rest) : spec.min_words]
        raise GrammarError(f"{verb}: missing {' '.join(needed)} (usage: {spec.usage})")
    if len(rest) > spec.max_words:
        extra = " ".join(rest[spec.max_words :])[:40]
        raise GrammarError(f"{verb}: unexpected {extra!r} at the end (usage: {spec.usage})")
    args = spec.build(rest)
    command = Command(verb, args)
    try:
        checked = decode_command(verb, command.encode())
    except ProtocolError as exc:
        raise GrammarError(str(exc)) from None
    return AgentRequest(target, checked)
