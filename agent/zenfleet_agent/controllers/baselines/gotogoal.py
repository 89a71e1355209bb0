"""``gotogoal``: a simple go-to-goal controller with a safety stop (no obstacle avoidance).

It is the walking skeleton's controller and a lower bound for comparisons: turn toward the
goal with a proportional heading loop, drive at a speed that falls with the heading error and
near the goal, and stop (status ``blocked``) while any working sensor in the forward half-cone
sees something closer than ``safety_distance_m``. The paper's layered controller replaces it
as the default behind the same :class:`~zenfleet_agent.controllers.contract.Controller` contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenfleet_agent.controllers.contract import (
    ControlOutput,
    Observation,
    Platform,
    pursue_goal,
    unicycle_to_wheels,
    wrap_angle,
)
from zenfleet_protocol.messages import Arbitration


@dataclass(frozen=True, slots=True)
class GoToGoalParams:
    heading_gain_per_s: float = 2.5
    speed_gain_per_s: float = 1.0
    safety_distance_m: float = 0.12
    #: Sensors mounted within this angle of the heading guard the safety stop.
    safety_half_angle_rad: float = math.radians(50.0)


@dataclass(frozen=True, slots=True)
class GoToGoalState:
    """Stateless controller; the empty state keeps the contract uniform."""


class GoToGoal:
    """Implements ``Controller[GoToGoalState]``."""

    name = "gotogoal"

    def __init__(self, platform: Platform, params: GoToGoalParams | None = None) -> None:
        self.platform = platform
        self.params = params or GoToGoalParams()
        angles = np.asarray(platform.sensor_angles_rad, dtype=np.float64)
        wrapped = (angles + math.pi) % (2.0 * math.pi) - math.pi
        self._guard = np.abs(wrapped) <= self.params.safety_half_angle_rad

    def initial_state(self) -> GoToGoalState:
        return GoToGoalState()

    def step(self, state: GoToGoalState, obs: Observation) -> tuple[GoToGoalState, ControlOutput]:
        target = pursue_goal(obs)
        if isinstance(target, ControlOutput):
            return state, target
        distance, bearing, heading = target.distance_m, target.bearing_rad, obs.pose[2]
        error = wrap_angle(bearing - heading)
        v_ref = min(self.platform.max_wheel_speed_mps, self.params.speed_gain_per_s * distance)
        v_ref *= max(0.0, math.cos(error))
        status = "driving"
        guarded = (
            obs.ranges_m[self._guard] if obs.ranges_m.shape == self._guard.shape else obs.ranges_m
        )
        if (
            obs.enables.oa
            and guarded.size
            and float(np.min(guarded)) < self.params.safety_distance_m
        ):
            v_ref = 0.0
            status = "blocked"
        omega = self.params.heading_gain_per_s * error
        wheels = unicycle_to_wheels(
            v_ref,
            omega,
            wheel_base_m=self.platform.wheel_base_m,
            max_wheel_speed_mps=self.platform.max_wheel_speed_mps,
        )
        arb = Arbitration(A=0.0, B=1.0, dphi_oa=0.0, dphi_dtg=error, phi_ref=bearing, v_ref=v_ref)
        return state, ControlOutput(wheels_ref_mps=wheels, arb=arb, status=status)
