"""Controllers selectable by name (``zenfleet agent --controller NAME``)."""

from __future__ import annotations

from typing import Any

from zenfleet_agent.controller import Controller, Platform
from zenfleet_agent.gotogoal import GoToGoal

DEFAULT_CONTROLLER = "gotogoal"


def controller_names() -> tuple[str, ...]:
    """Names accepted by :func:`make_controller`, default first."""
    return ("gotogoal",)


def make_controller(name: str, platform: Platform) -> Controller[Any]:
    """Build the controller called ``name`` for ``platform``; ValueError names the choices."""
    if name == "gotogoal":
        return GoToGoal(platform)
    raise ValueError(f"unknown controller {name!r} (choose from {', '.join(controller_names())})")
