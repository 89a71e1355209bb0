"""The controller interface every zenfleet controller implements (pure: no I/O).

A controller is a small functional core in the Gymnasium style: its parameters and the robot's
platform are fixed at construction, its evolving state is a value passed in and returned, and
one ``step`` maps (state, observation) to (new state, output). The agent service owns the
state; the in-process bench can run the same controller without Zenoh.

The output carries the wheel references *and* the arbitration internals of the paper (§3.4:
A, B, Δφ_OA, Δφ_DTG, φ_ref, v_ref) so the agent can publish them as telemetry; controllers
without such internals report what is meaningful for them and zeros elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from zenfleet_agent.comms.neighbours import Neighbour
from zenfleet_protocol.messages import Arbitration, Enables

StateT = TypeVar("StateT")

#: What a controller says about itself; the agent maps it onto the state message's ``status``.
CONTROL_STATUSES = ("idle", "driving", "arrived", "stopped", "blocked")


@dataclass(frozen=True, slots=True)
class Platform:
    """The robot a controller drives (platform independence: every agent may differ).

    ``sensor_angles_rad`` has shape (S,): the mounting angle of each range sensor on the rim,
    counter-clockwise from the heading.
    """

    radius_m: float
    wheel_base_m: float
    max_wheel_speed_mps: float
    sensor_angles_rad: npt.NDArray[np.float64]
    sensor_range_m: float
    sensor_fov_rad: float
    dt_s: float


@dataclass(frozen=True, slots=True)
class Observation:
    """What the controller sees at tick ``tick``.

    ``ranges_m`` has shape (S,) matching ``Platform.sensor_angles_rad``; a reading equal to the
    sensor range means nothing seen. ``pose`` is (x_m, y_m, heading_rad) in the world frame.
    ``neighbours``: the other agents as heard over Layer 6 (:mod:`zenfleet_agent.comms.neighbours`;
    empty for controllers that do not ask for them, see ``controllers.uses_neighbours``).
    """

    tick: int
    t_s: float
    pose: tuple[float, float, float]
    wheels_mps: tuple[float, float]
    ranges_m: npt.NDArray[np.float64]
    goal: tuple[float, float] | None
    goal_tolerance_m: float
    enables: Enables
    neighbours: tuple[Neighbour, ...] = ()


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Wheel surface-speed references (vR, vL) in m/s, telemetry and a status word."""

    wheels_ref_mps: tuple[float, float]
    arb: Arbitration
    status: str


class Controller(Protocol[StateT]):
    """The contract: ``initial_state()`` then ``step(state, obs) -> (state, output)``."""

    name: str

    def initial_state(self) -> StateT: ...

    def step(self, state: StateT, obs: Observation) -> tuple[StateT, ControlOutput]: ...


ControllerFactory = Callable[[Platform], "Controller[Any]"]


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-π, π)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def unicycle_to_wheels(
    v_mps: float, omega_radps: float, *, wheel_base_m: float, max_wheel_speed_mps: float
) -> tuple[float, float]:
    """Inverse of paper eq. 1 with saturation that preserves the curvature ω/v.

    vR = v + ωL/2, vL = v − ωL/2; if either exceeds the wheel limit both are scaled by the same
    factor, so the robot follows the same arc, only slower.
    """
    v_right = v_mps + omega_radps * wheel_base_m / 2.0
    v_left = v_mps - omega_radps * wheel_base_m / 2.0
    peak = max(abs(v_right), abs(v_left))
    if peak > max_wheel_speed_mps > 0.0:
        scale = max_wheel_speed_mps / peak
        v_right *= scale
        v_left *= scale
    return (v_right, v_left)


STOPPED_OUTPUT_ARB = Arbitration()


def stopped(status: str) -> ControlOutput:
    """Wheels at rest with the given status."""
    return ControlOutput(wheels_ref_mps=(0.0, 0.0), arb=STOPPED_OUTPUT_ARB, status=status)


@dataclass(frozen=True, slots=True)
class GoalOffset:
    """From the robot to its goal, in the world frame (m)."""

    dx_m: float
    dy_m: float
    distance_m: float

    @property
    def bearing_rad(self) -> float:
        return math.atan2(self.dy_m, self.dx_m)


def pursue_goal(obs: Observation) -> GoalOffset | ControlOutput:
    """The common start of a go-to-goal baseline: the offset to pursue, or the stop to make.

    Drive disabled → ``stopped``; no goal, or drive-toward-goal disabled → ``idle`` (a baseline
    has nothing else to do); within the goal tolerance → ``arrived``.
    """
    if not obs.enables.drive:
        return stopped("stopped")
    if obs.goal is None or not obs.enables.dtg:
        return stopped("idle")
    dx, dy = obs.goal[0] - obs.pose[0], obs.goal[1] - obs.pose[1]
    distance = math.hypot(dx, dy)
    if distance <= obs.goal_tolerance_m:
        return stopped("arrived")
    return GoalOffset(dx, dy, distance)
