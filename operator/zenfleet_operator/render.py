"""Text renderings shared by the one-shot verbs and the console (pure: no I/O).

Units on screen: metres for positions and distances, degrees for headings, seconds.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from typing import Final

from rich.console import Console
from rich.table import Table

from zenfleet_operator.client import Ack, CommandResult
from zenfleet_operator.fleetview import SILENT_AFTER_S, AgentView, distance_to_goal_m
from zenfleet_protocol.messages import AgentEvent, LogRecord

FLEET_COLUMNS: Final = (
    "id",
    "status",
    "pose",
    "goal",
    "enables",
    "controller",
    "heard",
)


#: The width of output that goes to a pipe or a file (rich's default there is 80 columns,
#: which breaks paths and table rows); a terminal's own width wins, and so does $COLUMNS.
PIPE_WIDTH: Final = 200


def console(*, stderr: bool = False) -> Console:
    """A rich console whose lines of text are never wrapped (a path in them stays one piece;
    a terminal folds them itself) and whose tables fit a terminal, or 200 columns in a pipe
    rather than rich's 80."""
    out = Console(stderr=stderr, soft_wrap=True)
    if out.is_terminal or "COLUMNS" in os.environ:
        return out
    return Console(stderr=stderr, soft_wrap=True, width=PIPE_WIDTH)


def fleet_row(
    view: AgentView, now_s: float, silent_after_s: float = SILENT_AFTER_S
) -> tuple[str, ...]:
    """One fleet-table row of :data:`FLEET_COLUMNS` (``silent_after_s``: see
    :meth:`AgentView.silent_s`)."""
    s = view.state
    since = view.since_heard_s(now_s)
    if s is None:
        pose = goal = enables = controller = "-"
    else:
        x, y, phi = s.pose
        pose = f"{x:.2f} {y:.2f} {round(math.degrees(phi))}°"  # round: never "-0°"
        goal = f"{s.goal[0]:.2f} {s.goal[1]:.2f}" if s.goal is not None else "-"
        e = s.enables
        enables = " ".join(name if on else f"-{name}" for name, on in e.to_dict().items())
        controller = s.controller
    heard = f"{since:.1f} s" if since is not None else "-"
    silent = view.silent_s(now_s, silent_after_s)
    if not view.alive:
        status = f"{view.status} (gone)"
    elif silent is not None:
        status = f"{view.status} (silent {silent:.0f} s)"
    else:
        status = view.status
    return (
        view.id,
        status,
        pose,
        goal,
        enables,
        controller,
        heard,
    )


def fleet_table(
    views: Sequence[AgentView], now_s: float, silent_after_s: float = SILENT_AFTER_S
) -> Table:
    table = Table(title=f"{len(views)} agents")
    for column in FLEET_COLUMNS:
        table.add_column(column, no_wrap=column in ("id", "status", "pose"))
    for view in views:
        table.add_row(*fleet_row(view, now_s, silent_after_s))
    return table


def ack_line(ack: Ack) -> str:
    """``a1: ok`` or ``a1: error: <reason>`` (``no reply — …`` for a silent agent)."""
    if ack.ok:
        extra = ", ".join(f"{k}={_short(v)}" for k, v in sorted(ack.data.items()))
        return f"{ack.id}: ok" + (f" ({extra})" if extra else "")
    if not ack.replied:
        return f"{ack.id}: {ack.error}"
    return f"{ack.id}: error: {ack.error}"


def result_text(result: CommandResult) -> str:
    """One line for the acks of a command: ``a1: ok`` for one agent, ``ok: 3 agents``, or
    every failure and how many were ok."""
    failed = [ack_line(a) for a in result.acks if not a.ok]
    oks = len(result.acks) - len(failed)
    if not failed:
        return ack_line(result.acks[0]) if oks == 1 else f"ok: {oks} agents"
    return "; ".join(failed) + (f"; {oks} ok" if oks else "")


def _short(value: object) -> str:
    text = json.dumps(rounded(value), separators=(",", ":"), default=str)
    return text if len(text) <= 60 else text[:57] + "..."


#: Significant digits of a float on screen (``t=317.95``, not ``317.95000000000005``).
DIGITS: Final = 6
#: A list of more numbers than this is shown by its first ones and its count.
LIST_SHOWN: Final = 4


def rounded(value: object, digits: int = DIGITS) -> object:
    """``value`` with every float rounded to ``digits`` significant digits (for display)."""
    if isinstance(value, float):
        return float(f"{value:.{digits}g}")
    if isinstance(value, dict):
        return {k: rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [rounded(v, digits) for v in value]
    return value


def compact(value: object) -> str:
    """A record's data for a human: ``key=value`` pairs, floats to 3 significant digits,
    nested maps as ``key.sub=…``, long lists of numbers as their first few and a count."""
    if isinstance(value, dict):
        return " ".join(_pairs("", value))
    return _value(value)


def _pairs(prefix: str, data: dict[str, object]) -> list[str]:
    out: list[str] = []
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out += _pairs(f"{prefix}{key}.", value)
        else:
            out.append(f"{prefix}{key}={_value(value)}")
    return out


def _value(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, list | tuple):
        if len(value) > LIST_SHOWN and all(isinstance(v, int | float) for v in value):
            head = ",".join(_value(v) for v in value[:LIST_SHOWN])
            return f"[{head},… {len(value)} values]"
        return "[" + ",".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + compact(value) + "}"
    return json.dumps(value, default=str) if isinstance(value, str) and " " in value else str(value)


def log_line(record: LogRecord) -> str:
    """``SEQ tick=N t=S KIND key=value …`` for one log record (--json keeps every digit)."""
    data = compact(record.data)
    return f"{record.seq} tick={record.tick} t={record.t:.3f} {record.kind}" + (
        f" {data}" if data else ""
    )


def no_records_line(
    agent_id: str, since: int, oldest: int | None, end: int, kinds: Sequence[str] = ()
) -> str:
    """Why ``logs`` printed nothing: what the log holds (``oldest`` … ``end`` - 1)."""
    what = f"no {'/'.join(kinds)} records" if kinds else "no records"
    held = "its log is empty" if oldest is None else f"its log holds seq {oldest} … {end - 1}"
    return f"{agent_id}: {what} from seq {since} ({held})"


def event_line(agent_id: str, event: AgentEvent) -> str:
    return (
        f"{agent_id} t={event.t:.2f} {event.kind} "
        f"{json.dumps(event.data, separators=(',', ':'), default=str)}"
    )


def progress_text(view: AgentView) -> str:
    """``ID STATUS [d.dd m to goal]`` while waiting for arrival."""
    s = view.state
    dist = distance_to_goal_m(s) if s is not None else None
    return f"{view.id} {view.status}" + (f" {dist:.2f} m to goal" if dist is not None else "")


def progress_table(views: Sequence[AgentView]) -> Table:
    table = Table(title="waiting for arrival")
    for column in ("id", "status", "to goal"):
        table.add_column(column)
    for view in views:
        s = view.state
        dist = distance_to_goal_m(s) if s is not None else None
        table.add_row(view.id, view.status, f"{dist:.2f} m" if dist is not None else "-")
    return table
