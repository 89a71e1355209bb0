"""Layer 3: enabling and disabling features (paper §3.5).

- ``drive`` off: the robot stands still (wheels 0, status ``stopped``) whatever the layers say.
- ``dtg`` off: the goal is disregarded (B = 0); the robot keeps moving under OA alone, which is
  the paper's use ("if the agent is stuck ... temporarily disregard the goal").
- ``oa`` off: no obstacle avoidance (A = 0) and no safety slow-down; the paper's forklift that
  must reach the box, or the non-reactive moving obstacles of §4.2.
"""

from __future__ import annotations

from typing import NamedTuple

from zenfleet_protocol.messages import Enables


class ActiveLayers(NamedTuple):
    """Which layers run this tick (immutable; a ``NamedTuple``: built every tick)."""

    drive: bool
    dtg: bool
    oa: bool


def active_layers(enables: Enables, *, has_goal: bool) -> ActiveLayers:
    """The layers that run under the L3 switches (DTG also needs a goal)."""
    return ActiveLayers(drive=enables.drive, dtg=enables.dtg and has_goal, oa=enables.oa)
