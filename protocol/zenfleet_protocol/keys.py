"""Key expressions of docs/design.md §3 (contract): builders and parsers.

Every key lives under the root ``zenfleet``. Parallel runs are isolated by Zenoh's own
``namespace`` option (see :mod:`zenfleet_protocol.bus`), which is transparent here: keys are
always written and parsed without the namespace prefix.

Agent ids match ``[A-Za-z0-9_-]{1,64}``; anything else is refused with :class:`InvalidIdError`,
so an id can never smuggle a ``/``, a wildcard or an ``@`` chunk into a key.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final, Literal

ROOT: Final = "zenfleet"

_ID_PATTERN: Final = re.compile(r"[A-Za-z0-9_-]{1,64}")
_VERB_PATTERN: Final = re.compile(r"[a-z][a-z0-9_-]{0,31}")
_CELL_INDEX: Final = re.compile(r"-?[0-9]{1,12}")

WORLD_INFO: Final = f"{ROOT}/world/info"
WORLD_STATE: Final = f"{ROOT}/world/state"
ALIVE_WORLD: Final = f"{ROOT}/alive/world"

#: Wildcard subscriptions used by the world, monitors and operators.
ALL_AGENT_WHEELS: Final = f"{ROOT}/agent/*/wheels"
ALL_AGENT_STATES: Final = f"{ROOT}/agent/*/state"
ALL_NEAR_STATES: Final = f"{ROOT}/near/**"
ALL_AGENT_EVENTS: Final = f"{ROOT}/agent/*/events"
ALL_ALIVE_AGENTS: Final = f"{ROOT}/alive/agent/*"
ALL_ALIVE_OPERATORS: Final = f"{ROOT}/alive/operator/*"

AgentTopic = Literal["sensors", "wheels", "state", "events"]
AGENT_TOPICS: Final[tuple[AgentTopic, ...]] = ("sensors", "wheels", "state", "events")


class InvalidIdError(ValueError):
    """An agent id, operator name or verb that cannot be part of a key."""


def is_agent_id(text: str) -> bool:
    """Whether ``text`` is a valid agent id (``[A-Za-z0-9_-]{1,64}``)."""
    return _ID_PATTERN.fullmatch(text) is not None


def validate_agent_id(agent_id: object) -> str:
    """Return ``agent_id`` if it matches ``[A-Za-z0-9_-]{1,64}``, else raise InvalidIdError."""
    if not isinstance(agent_id, str):
        raise InvalidIdError(f"agent id must be a string, got {type(agent_id).__name__}")
    if not is_agent_id(agent_id):
        raise InvalidIdError(f"invalid agent id {agent_id[:80]!r}: use 1 to 64 of A-Z a-z 0-9 _ -")
    return agent_id


def validate_verb(verb: object) -> str:
    """Return ``verb`` if it is a lower-case command word (``[a-z][a-z0-9_-]{0,31}``)."""
    if not isinstance(verb, str) or _VERB_PATTERN.fullmatch(verb) is None:
        raise InvalidIdError(f"invalid verb {str(verb)[:40]!r}: use a lower-case word")
    return verb


def agent_topic(agent_id: str, topic: AgentTopic) -> str:
    """``zenfleet/agent/<id>/<topic>`` for sensors, wheels, state or events."""
    return f"{ROOT}/agent/{validate_agent_id(agent_id)}/{topic}"


def agent_sensors(agent_id: str) -> str:
    return agent_topic(agent_id, "sensors")


def agent_wheels(agent_id: str) -> str:
    return agent_topic(agent_id, "wheels")


def agent_state(agent_id: str) -> str:
    return agent_topic(agent_id, "state")


def agent_events(agent_id: str) -> str:
    return agent_topic(agent_id, "events")


def agent_ctl(agent_id: str, verb: str) -> str:
    """``zenfleet/agent/<id>/@ctl/<verb>``; ``agent_id="*"`` addresses every agent."""
    target = "*" if agent_id == "*" else validate_agent_id(agent_id)
    return f"{ROOT}/agent/{target}/@ctl/{validate_verb(verb)}"


def agent_ctl_queryable(agent_id: str) -> str:
    """The expression an agent declares to answer every verb: ``zenfleet/agent/<id>/@ctl/*``."""
    return f"{ROOT}/agent/{validate_agent_id(agent_id)}/@ctl/*"


def agent_log(agent_id: str) -> str:
    return f"{ROOT}/agent/{validate_agent_id(agent_id)}/@log"


def agent_msg(agent_id: str, subject: str = "**") -> str:
    """``zenfleet/agent/<id>/msg/<subject>`` (agent-to-agent cooperation messages)."""
    return f"{ROOT}/agent/{validate_agent_id(agent_id)}/msg/{subject}"


def near_state(cell: tuple[int, int], agent_id: str) -> str:
    """``zenfleet/near/<i>/<j>/<id>``: an agent's :class:`NearState` in the cell ``(i, j)``
    under it (:mod:`zenfleet_protocol.cells`)."""
    return f"{ROOT}/near/{int(cell[0])}/{int(cell[1])}/{validate_agent_id(agent_id)}"


def near_cell(cell: tuple[int, int]) -> str:
    """``zenfleet/near/<i>/<j>/*``: every agent's near state in the cell ``(i, j)``."""
    return f"{ROOT}/near/{int(cell[0])}/{int(cell[1])}/*"


def parse_near_key(key: str) -> tuple[tuple[int, int], str]:
    """The cell and the agent id of a ``zenfleet/near/<i>/<j>/<id>`` key."""
    parts = str(key).split("/")
    if (
        len(parts) == 5
        and parts[:2] == [ROOT, "near"]
        and _CELL_INDEX.fullmatch(parts[2])
        and _CELL_INDEX.fullmatch(parts[3])
    ):
        return (int(parts[2]), int(parts[3])), validate_agent_id(parts[4])
    raise InvalidIdError(f"not a near-state key: {str(key)[:120]!r}")


def world_ctl(verb: str) -> str:
    return f"{ROOT}/world/@ctl/{validate_verb(verb)}"


def alive_agent(agent_id: str) -> str:
    return f"{ROOT}/alive/agent/{validate_agent_id(agent_id)}"


def alive_operator(name: str) -> str:
    return f"{ROOT}/alive/operator/{validate_agent_id(name)}"


def alive_monitor(name: str) -> str:
    """``zenfleet/alive/monitor/<name>``: a ``zenfleet monitor`` that is following the fleet."""
    return f"{ROOT}/alive/monitor/{validate_agent_id(name)}"


@dataclass(frozen=True, slots=True)
class AgentKey:
    """A parsed ``zenfleet/agent/<id>/<topic>`` key."""

    agent_id: str
    topic: AgentTopic


def parse_agent_key(key: str) -> AgentKey:
    """Parse ``zenfleet/agent/<id>/<topic>``; raise InvalidIdError on anything else."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != ROOT or parts[1] != "agent":
        raise InvalidIdError(f"not an agent topic key: {str(key)[:120]!r}")
    topic = parts[3]
    for known in AGENT_TOPICS:
        if topic == known:
            return AgentKey(validate_agent_id(parts[2]), known)
    raise InvalidIdError(f"unknown agent topic {topic[:40]!r} in key {str(key)[:120]!r}")


def parse_alive_agent(key: str) -> str:
    """The agent id of a ``zenfleet/alive/agent/<id>`` liveliness key."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[:3] != [ROOT, "alive", "agent"]:
        raise InvalidIdError(f"not an agent liveliness key: {str(key)[:120]!r}")
    return validate_agent_id(parts[3])


def parse_ctl_verb(key: str) -> str:
    """The verb of a ``…/@ctl/<verb>`` key (agent or world)."""
    head, sep, verb = str(key).rpartition("/@ctl/")
    if not sep or not head.startswith(f"{ROOT}/"):
        raise InvalidIdError(f"not a command key: {str(key)[:120]!r}")
    return validate_verb(verb)
