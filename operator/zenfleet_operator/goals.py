"""Goals several agents cannot all reach: one point for bodies that cannot share it (pure).

The scenario loader warns of two goals nearer than their bodies' radii; a ``goto`` of several
agents to one point is the same case, and the operator says so on the reply: at most one of
them can stand there, the others end ``blocked`` next to it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Final

from zenfleet_protocol.messages import WorldInfo

#: A body's radius when the world does not say (the scenario default), m.
DEFAULT_RADIUS_M: Final = 0.2
#: How many ids a warning names before "and N more".
IDS_NAMED: Final = 6


def radii_of(info: WorldInfo | None) -> dict[str, float]:
    """Every slot's body radius from ``world/info`` (empty without one)."""
    if info is None:
        return {}
    return {agent_id: slot.body.radius for agent_id, slot in info.agents.items()}


def shared_goal_warning(
    goal: tuple[float, float], ids: Sequence[str], radii: Mapping[str, float]
) -> str | None:
    """The warning for sending ``ids`` all to ``goal`` (None for fewer than two)."""
    if len(ids) < 2:
        return None
    sizes = sorted((radii.get(a, DEFAULT_RADIUS_M) for a in ids), reverse=True)
    named = ", ".join(ids[:IDS_NAMED]) + (
        f" and {len(ids) - IDS_NAMED} more" if len(ids) > IDS_NAMED else ""
    )
    return (
        f"{len(ids)} agents ({named}) sent to one point ({goal[0]:g}, {goal[1]:g}): bodies "
        f"{sizes[0] + sizes[1]:g} m apart at the least cannot all stand there, so at most one "
        "of them arrives (the others end blocked); give each its own goal"
    )


def goto_warnings(
    verb: str,
    acked: Sequence[str],
    args: Mapping[str, object],
    world_info: Callable[[], WorldInfo | None],
) -> list[str]:
    """What the reply to a command warns of: a goto that several agents acknowledged, to one
    point (``world_info`` is asked for their radii only then)."""
    if verb != "goto" or len(acked) < 2:
        return []
    x, y = args["x"], args["y"]
    assert isinstance(x, float) and isinstance(y, float)  # a decoded goto's
    warning = shared_goal_warning((x, y), acked, radii_of(world_info()))
    return [warning] if warning else []
