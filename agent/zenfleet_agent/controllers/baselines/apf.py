"""``apf``: the classic artificial potential field (Khatib 1985), summed forces, tuned fairly.

F = k_att·(goal − p)/max(1, |goal − p|) (attraction, saturated to unit length far away)
  + Σ_i k_rep (1/d_i − 1/d0)/d_i² · (−r̂_i) for every sensed point with d_i < d0,
and the robot heads along F with speed falling with |heading error| and near obstacles — the
textbook method the paper argues against (local minima, oscillation in corridors). The
parameters are the best of a small sweep on the bench families (docs/benchmarks.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenfleet_agent.controllers.baselines.straight import echo_points, head_for
from zenfleet_agent.controllers.contract import ControlOutput, Observation, Platform, pursue_goal
from zenfleet_protocol.messages import Arbitration


@dataclass(frozen=True, slots=True)
class ApfParams:
    k_att: float = 1.0
    k_rep: float = 0.02
    influence_m: float = 0.7  # d0
    heading_gain_per_s: float = 3.0
    cruise_fraction: float = 0.8
    speed_gain_per_s: float = 1.0
    stop_m: float = 0.04
    slow_m: float = 0.5


@dataclass(frozen=True, slots=True)
class ApfState:
    """Stateless."""


class Apf:
    """Implements ``Controller[ApfState]``."""

    name = "apf"

    def __init__(self, platform: Platform, params: ApfParams | None = None) -> None:
        self.platform = platform
        self.params = params or ApfParams()

    def initial_state(self) -> ApfState:
        return ApfState()

    def step(self, state: ApfState, obs: Observation) -> tuple[ApfState, ControlOutput]:
        target = pursue_goal(obs)
        if isinstance(target, ControlOutput):
            return state, target
        p, pf = self.params, self.platform
        x, y, phi = obs.pose
        dx, dy, distance = target.dx_m, target.dy_m, target.distance_m
        att = p.k_att / max(1.0, distance)
        fx, fy = att * dx, att * dy
        d_ahead = math.inf
        rep_x = rep_y = 0.0
        if obs.enables.oa:
            echoes = echo_points(obs, pf)
            rel = echoes - np.array([x, y])
            dist = np.hypot(rel[:, 0], rel[:, 1])
            d = np.maximum(dist - pf.radius_m, 0.01)
            close = d < p.influence_m
            mag = np.where(close, p.k_rep * (1.0 / d - 1.0 / p.influence_m) / (d * d), 0.0)
            rep_x = float(-np.sum(mag * rel[:, 0] / dist))
            rep_y = float(-np.sum(mag * rel[:, 1] / dist))
            c, s = math.cos(phi), math.sin(phi)
            x_r = rel[:, 0] * c + rel[:, 1] * s
            y_r = -rel[:, 0] * s + rel[:, 1] * c
            ahead = (x_r > 0.0) & (np.abs(y_r) < pf.radius_m + 0.03)
            if np.any(ahead):
                d_ahead = float(np.min(d[ahead]))
        fx, fy = fx + rep_x, fy + rep_y
        bearing = math.atan2(fy, fx)
        speed = min(p.cruise_fraction * pf.max_wheel_speed_mps, p.speed_gain_per_s * distance)
        if d_ahead <= p.stop_m:
            speed = 0.0
        elif d_ahead < p.slow_m:
            speed *= 0.25 + 0.75 * (d_ahead - p.stop_m) / (p.slow_m - p.stop_m)
        wheels, error = head_for(obs, pf, bearing, speed, p.heading_gain_per_s)
        rep = math.hypot(rep_x, rep_y)
        share = rep / (rep + att * distance) if rep > 0.0 else 0.0
        arb = Arbitration(A=share, B=1.0 - share, dphi_dtg=error, phi_ref=bearing, v_ref=speed)
        return state, ControlOutput(wheels_ref_mps=wheels, arb=arb, status="driving")
