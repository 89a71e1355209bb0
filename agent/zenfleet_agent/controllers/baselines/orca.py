"""``orca``: Optimal Reciprocal Collision Avoidance (van den Berg et al.) through ``pyrvo``.

ORCA plans for a holonomic disc; here it runs on the robot's own sensor picture: each tick a
fresh ``pyrvo.RVOSimulator`` holds the robot (radius plus a margin, current velocity) and one
small square obstacle per sensed point, the preferred velocity points at the goal, and one
``do_step`` yields the ORCA velocity. It is mapped to differential drive by turning toward it
(ω = k·heading error) at its speed times cos(error) ≥ 0. Sensed points carry no velocity, so
moving obstacles look static to it, as they do to the paper's controller.

Optional: needs the ``orca`` extra (``pip install 'zenfleet[orca]'``); the registry only
offers ``orca`` when :func:`available` is true.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass

from zenfleet_agent.controllers.baselines.straight import echo_points, head_for
from zenfleet_agent.controllers.contract import ControlOutput, Observation, Platform, pursue_goal
from zenfleet_protocol.messages import Arbitration


def available() -> bool:
    """Whether ``pyrvo`` can be imported."""
    return importlib.util.find_spec("pyrvo") is not None


@dataclass(frozen=True, slots=True)
class OrcaParams:
    margin_m: float = 0.04
    neighbor_dist_m: float = 2.0
    time_horizon_s: float = 2.0
    time_horizon_obst_s: float = 1.0
    point_half_size_m: float = 0.03
    heading_gain_per_s: float = 3.0
    cruise_fraction: float = 0.8
    speed_gain_per_s: float = 1.0


@dataclass(frozen=True, slots=True)
class OrcaState:
    """Stateless (the simulator is rebuilt every tick from the sensors)."""


class Orca:
    """Implements ``Controller[OrcaState]``."""

    name = "orca"

    def __init__(self, platform: Platform, params: OrcaParams | None = None) -> None:
        import pyrvo  # the optional extra; fails here, at construction, if missing

        self._rvo = pyrvo
        self.platform = platform
        self.params = params or OrcaParams()

    def initial_state(self) -> OrcaState:
        return OrcaState()

    def step(self, state: OrcaState, obs: Observation) -> tuple[OrcaState, ControlOutput]:
        target = pursue_goal(obs)
        if isinstance(target, ControlOutput):
            return state, target
        p, pf = self.params, self.platform
        x, y, phi = obs.pose
        dx, dy, distance = target.dx_m, target.dy_m, target.distance_m
        speed = min(p.cruise_fraction * pf.max_wheel_speed_mps, p.speed_gain_per_s * distance)
        v_now = 0.5 * (obs.wheels_mps[0] + obs.wheels_mps[1])
        sim = self._rvo.RVOSimulator(
            pf.dt_s,
            p.neighbor_dist_m,
            10,
            p.time_horizon_s,
            p.time_horizon_obst_s,
            pf.radius_m + p.margin_m,
            speed,
        )
        sim.add_agent((x, y))
        sim.set_agent_velocity(0, (v_now * math.cos(phi), v_now * math.sin(phi)))
        sim.set_agent_pref_velocity(0, (speed * dx / distance, speed * dy / distance))
        if obs.enables.oa:
            echoes = echo_points(obs, pf)
            h = p.point_half_size_m
            for px, py in echoes:
                # Counter-clockwise square around the echo, as RVO2 expects.
                sim.add_obstacle(
                    [(px - h, py - h), (px + h, py - h), (px + h, py + h), (px - h, py + h)]
                )
            sim.process_obstacles()
        sim.do_step()
        vel = sim.get_agent_velocity(0)
        vx, vy = float(vel.x), float(vel.y)
        v_orca = math.hypot(vx, vy)
        bearing = math.atan2(vy, vx) if v_orca > 1e-6 else phi
        wheels, error = head_for(obs, pf, bearing, v_orca, p.heading_gain_per_s)
        arb = Arbitration(B=1.0, dphi_dtg=error, phi_ref=bearing, v_ref=v_orca)
        return state, ControlOutput(wheels_ref_mps=wheels, arb=arb, status="driving")
