"""Controllers selectable by name (``zenfleet agent --controller NAME``, ``zenfleet bench``).

``paper`` (the default) is the layered controller of the paper with our completions;
``paper-static`` the same without velocity awareness (the paper-only ablation: no Layer-6
foresight, no mover shield);
``apf``, ``orca`` and ``straight`` are the baselines it is measured against, ``gotogoal`` the
walking skeleton's.
``orca`` is offered only when its optional dependency (``pyrvo``, extra ``orca``) imports.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from zenfleet_agent.controllers.baselines import orca
from zenfleet_agent.controllers.baselines.apf import Apf
from zenfleet_agent.controllers.baselines.gotogoal import GoToGoal
from zenfleet_agent.controllers.baselines.straight import Straight
from zenfleet_agent.controllers.contract import Controller, Platform
from zenfleet_agent.controllers.paper.controller import PaperController, static_params

DEFAULT_CONTROLLER = "paper"

_FACTORIES: dict[str, Callable[[Platform], Controller[Any]]] = {
    "paper": PaperController,
    "paper-static": lambda platform: PaperController(
        platform, static_params(), name="paper-static"
    ),
    "apf": Apf,
    "straight": Straight,
    "gotogoal": GoToGoal,
}
if orca.available():
    _FACTORIES["orca"] = orca.Orca


#: Controllers that read ``Observation.neighbours`` (the agent then listens to the others'
#: broadcast states; for the rest it would be traffic for nothing).
_USES_NEIGHBOURS = frozenset({"paper"})


def uses_neighbours(name: str) -> bool:
    """Whether the controller called ``name`` reads the other agents' broadcast states."""
    return name in _USES_NEIGHBOURS


def controller_names() -> tuple[str, ...]:
    """Names accepted by :func:`make_controller`, default first."""
    return tuple(_FACTORIES)


def make_controller(name: str, platform: Platform) -> Controller[Any]:
    """Build the controller called ``name`` for ``platform``; ValueError names the choices."""
    factory = _FACTORIES.get(name)
    if factory is None:
        raise ValueError(
            f"unknown controller {name!r} (choose from {', '.join(controller_names())})"
        )
    return factory(platform)
