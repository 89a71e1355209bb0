"""``straight``: turn toward the goal and drive, no obstacle avoidance at all (a lower bound).

Unlike ``gotogoal`` it has no safety stop: it measures what the scenes cost a robot that
ignores its sensors. Heading loop ω = k·wrap(bearing − φ), speed falls with the heading error
and near the goal; wheels from :func:`~zenfleet_agent.controllers.contract.unicycle_to_wheels`.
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
from zenfleet_agent.controllers.paper.l1_avoidance import FloatArray, sensed_points
from zenfleet_protocol.messages import Arbitration


@dataclass(frozen=True, slots=True)
class StraightParams:
    heading_gain_per_s: float = 3.0
    speed_gain_per_s: float = 1.0
    cruise_fraction: float = 0.8


@dataclass(frozen=True, slots=True)
class StraightState:
    """Stateless."""


def echo_points(obs: Observation, platform: Platform) -> FloatArray:
    """World points (K, 2) of the echoes the baselines avoid: eq. 11's obstacle points, valid
    readings only (a reading at the sensor range sees nothing)."""
    pts, valid = sensed_points(
        obs.ranges_m,
        np.asarray(platform.sensor_angles_rad, dtype=np.float64),
        pose=obs.pose,
        radius_m=platform.radius_m,
        range_m=platform.sensor_range_m,
    )
    echoes: FloatArray = pts[valid]
    return echoes


def head_for(
    obs: Observation, platform: Platform, bearing_rad: float, speed_mps: float, gain: float
) -> tuple[tuple[float, float], float]:
    """Wheels that turn toward ``bearing_rad`` at ``speed_mps`` scaled by cos(error) ≥ 0.

    Shared by the baselines: returns the wheels and the heading error (rad).
    """
    error = wrap_angle(bearing_rad - obs.pose[2])
    v = speed_mps * max(0.0, math.cos(error))
    wheels = unicycle_to_wheels(
        v,
        gain * error,
        wheel_base_m=platform.wheel_base_m,
        max_wheel_speed_mps=platform.max_wheel_speed_mps,
    )
    return wheels, error


class Straight:
    """Implements ``Controller[StraightState]``."""

    name = "straight"

    def __init__(self, platform: Platform, params: StraightParams | None = None) -> None:
        self.platform = platform
        self.params = params or StraightParams()

    def initial_state(self) -> StraightState:
        return StraightState()

    def step(self, state: StraightState, obs: Observation) -> tuple[StraightState, ControlOutput]:
        target = pursue_goal(obs)
        if isinstance(target, ControlOutput):
            return state, target
        dx, dy, distance = target.dx_m, target.dy_m, target.distance_m
        p = self.params
        speed = min(
            p.cruise_fraction * self.platform.max_wheel_speed_mps, p.speed_gain_per_s * distance
        )
        bearing = math.atan2(dy, dx)
        wheels, error = head_for(obs, self.platform, bearing, speed, p.heading_gain_per_s)
        arb = Arbitration(B=1.0, dphi_dtg=error, phi_ref=bearing, v_ref=speed)
        return state, ControlOutput(wheels_ref_mps=wheels, arb=arb, status="driving")
