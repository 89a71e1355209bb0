"""Text renderings shared by the one-shot verbs and the console (pure: no I/O).

Units on screen: metres for positions and distances, degrees for headings, seconds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Final

from rich.table import Table

from zenfleet_operator.client import Ack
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


def _short(value: object) -> str:
    text = json.dumps(value, separators=(",", ":"), default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def log_line(record: LogRecord) -> str:
    """``SEQ tick=N t=S KIND {data}`` for one log record."""
    return (
        f"{record.seq} tick={record.tick} t={record.t:.3f} {record.kind} "
        f"{json.dumps(record.data, separators=(',', ':'), default=str)}"
    )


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
