"""``paper``: the layered reactive controller of the paper (§3.1–3.5), composed from layers/.

Per tick: L3 enables decide which layers run; L1 (obstacle avoidance) and L2 (drive toward
goal) each produce a desired orientation change; arbitration fuses them by geometry (eq. 26–27)
into φ_ref, which is smoothed, and a speed v_ref; L0 turns (v_ref, φ_ref) into wheel references
(eq. 2–10), capped so the robot never drives into a point it sees in its path. Beyond the
paper: a goal latch (``arrived``), a progress monitor that reports ``blocked`` and stops
when the robot made no progress for ``stuck_after_s`` (the U-trap), and three uses of the
other agents heard over Layer 6 (``Observation.neighbours``): L1 also avoids where the moving
reactive ones will be (:mod:`zenfleet_agent.controllers.extensions.neighbour_prediction`), L2 aims
along a course that gives way to the non-yielding ones
(:mod:`zenfleet_agent.controllers.extensions.give_way`), and the mover shield checks the
command against them (:mod:`zenfleet_agent.controllers.extensions.mover_shield`); and the
openings completion (:mod:`zenfleet_agent.controllers.extensions.openings`): a gap in a wall
between the robot and its goal, certified free by the sensors, is driven through (the point L2
drives to, and L1's goal bearing, are then one before or through the gap).

All the layers' internals are exposed in ``ControlOutput.arb`` (A, B, Δφ_OA, Δφ_DTG, φ_ref,
v_ref) and ``wheels_ref_mps``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from zenfleet_agent.controllers.contract import (
    ControlOutput,
    Observation,
    Platform,
    stopped,
    wrap_angle,
)
from zenfleet_agent.controllers.extensions.give_way import (
    GiveWayParams,
    give_way,
    give_way_movers,
    give_way_plan,
    off_movers,
)
from zenfleet_agent.controllers.extensions.mover_shield import ShieldParams, shield
from zenfleet_agent.controllers.extensions.neighbour_prediction import (
    NeighbourPredictionParams,
    predicted_points,
)
from zenfleet_agent.controllers.extensions.openings import (
    OpeningParams,
    OpeningState,
    opening_step,
    ring_geometry,
)
from zenfleet_agent.controllers.extensions.prediction import Ring
from zenfleet_agent.controllers.paper.arbitration import arbitration_step, threat_counts
from zenfleet_agent.controllers.paper.enables import active_layers
from zenfleet_agent.controllers.paper.l0_motion import (
    MotionParams,
    MotionState,
    initial_motion_state,
    motion_step,
    saturate_wheels,
    wheels_from_controls,
)
from zenfleet_agent.controllers.paper.l1_avoidance import (
    AvoidanceOutput,
    AvoidanceParams,
    AvoidanceState,
    avoidance_step,
    ring_points,
    threat_at,
)
from zenfleet_agent.controllers.paper.l2_goal import GoalParams, GoalState, goal_step
from zenfleet_protocol.messages import Arbitration


@dataclass(frozen=True, slots=True)
class PaperParams:
    """Tuning of the composed controller (speeds m/s, distances m from the rim, times s)."""

    motion: MotionParams = field(default_factory=MotionParams)
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    goal: GoalParams = field(default_factory=GoalParams)
    cruise_fraction: float = 0.8  # of the wheel limit
    goal_gain_per_s: float = 1.0  # v <= gain * distance to the goal
    slow_m: float = 0.6
    stop_m: float = 0.04
    min_speed_fraction: float = 0.25
    heading_smoothing: float = 0.4  # α of the φ_ref low-pass, per tick
    # Anti-oscillation (docs/controller.md "Oscillation"): A rises at once (safety) but falls
    # by at most this much per tick, and φ_ref moves by at most this rate. 1.0 / inf = off.
    weight_release_per_tick: float = 1.0
    heading_rate_rad_per_s: float = math.inf
    urgent_floor: float = 2.0  # floor depth above which neither limit applies (>1: never)
    # Beyond the paper: the threat that scales A is this much L1's threat at the heading the
    # tick commands, the rest at the current heading (0: the paper's, at the current heading
    # only). A depends on the heading through the swept path; evaluated at the current one
    # alone, the heading loop through A overshoots at a 20 Hz tick (docs/controller.md "The
    # threat at the commanded heading").
    commanded_threat: float = 0.5
    arrive_hysteresis: float = 2.0  # stay arrived until distance > this * tolerance
    stuck_after_s: float = 30.0
    follow_corridors: bool = True  # in a corridor a goal ahead (±90°) does not steer (step)
    progress_m: float = 0.25
    # Beyond the paper: the command checked against non-yielding movers heard over Layer 6
    # (controllers/extensions/mover_shield.py); None = off.
    shield: ShieldParams | None = field(default_factory=ShieldParams)
    # Beyond the paper: L1 also avoids where the moving Layer-6 neighbours will be
    # (controllers/extensions/neighbour_prediction.py); None = off.
    foresight: NeighbourPredictionParams | None = field(default_factory=NeighbourPredictionParams)
    # Beyond the paper: a gap in a wall between the robot and its goal, certified free by the
    # sensors, is driven through (controllers/extensions/openings.py); None = off.
    openings: OpeningParams | None = field(default_factory=OpeningParams)
    # Beyond the paper: L2 aims along a heading that gives way to the non-yielding movers
    # heard over Layer 6 when the straight course meets one (extensions/give_way.py); None = off.
    give_way: GiveWayParams | None = field(default_factory=GiveWayParams)


class PaperState(NamedTuple):
    """Everything the controller remembers between ticks (immutable; a ``NamedTuple``, as the
    layers' states, because it is built every tick)."""

    motion: MotionState | None = None
    avoidance: AvoidanceState = AvoidanceState()
    goal: GoalState = GoalState()
    phi_ref: float | None = None
    weight: float = 0.0  # A of the last tick (its release is rate-limited)
    target: tuple[float, float] | None = None  # the goal the latches below refer to
    arrived: bool = False
    blocked: bool = False
    best_distance_m: float = math.inf
    best_t_s: float = 0.0
    opening: OpeningState = OpeningState()  # the opening watched or driven through
    give_way_side: int = 0  # the side of the goal a give-way aim lies on (0: none)
    give_way_course: tuple[float, float] | None = None  # its (world heading, speed fraction)


def arbitrated(args: tuple[Any, ...], tuning: tuple[Any, ...]) -> tuple[float, float, float, float]:
    """Arbitration (eq. 26-27), φ_ref's smoothing and rate limit, v_ref and its hard cap from
    :func:`.arbitration_step`'s positional arguments (L1's and L2's outputs ``args``, then
    the memories and the ``tuning``): the kernel's when built (None: an input it does not
    take), else the reference."""
    return arbitration_step(*args, *tuning)


def static_params() -> PaperParams:
    """The ablation: everything as ``paper`` but without velocity awareness (no Layer-6
    foresight in L1, no mover shield, no giving way; the echo tracker is off in both)."""
    return dataclasses.replace(PaperParams(), shield=None, foresight=None, give_way=None)


#: L1's output when it does not run (``oa`` disabled).
NO_AVOIDANCE = AvoidanceOutput(False, 0.0, 0.0, 0.0, math.inf, 0.0, 0)


class PaperController:
    """Implements ``Controller[PaperState]`` for one platform."""

    name = "paper"

    def __init__(
        self, platform: Platform, params: PaperParams | None = None, *, name: str = "paper"
    ) -> None:
        self.name = name
        self.platform = platform
        self.params = params or PaperParams()
        self._angles = [float(a) for a in platform.sensor_angles_rad]
        openings = self.params.openings
        self._ring_geometry = (
            None
            if openings is None
            else ring_geometry(self._angles, fov_rad=platform.sensor_fov_rad, params=openings)
        )
        way = self.params.give_way
        self._give_way_plan = () if way is None else give_way_plan(way)

    def initial_state(self) -> PaperState:
        return PaperState()

    def step(self, state: PaperState, obs: Observation) -> tuple[PaperState, ControlOutput]:
        p, pf = self.params, self.platform
        x, y, phi = obs.pose
        goal = obs.goal
        layers = active_layers(obs.enables, has_goal=goal is not None)
        if goal != state.target:
            state = PaperState(avoidance=state.avoidance, target=goal)
        if not layers.drive:
            return state._replace(motion=None, phi_ref=None), stopped("stopped")
        if goal is None:
            return state._replace(motion=None, phi_ref=None), stopped("idle")
        distance = math.hypot(goal[0] - x, goal[1] - y)
        limit = obs.goal_tolerance_m * (p.arrive_hysteresis if state.arrived else 1.0)
        if distance <= limit:
            rest = state._replace(motion=None, phi_ref=None, arrived=True)
            return rest, stopped("arrived")
        # The progress monitor (the new state is built once, below).
        best_distance, best_t, blocked = state.best_distance_m, state.best_t_s, state.blocked
        if distance < best_distance - p.progress_m or math.isinf(best_distance):
            best_distance, best_t = distance, obs.t_s
        elif obs.t_s - best_t > p.stuck_after_s:
            blocked = True
        if blocked:
            rest = PaperState(
                avoidance=state.avoidance,
                goal=state.goal,
                weight=state.weight,
                target=state.target,
                blocked=True,
                best_distance_m=best_distance,
                best_t_s=best_t,
            )
            return rest, stopped("blocked")

        ring: Ring = ()
        ranges: list[float] = []
        if layers.oa:
            ranges = obs.ranges_m.tolist()
            ring = ring_points(
                ranges,
                self._angles,
                pose=obs.pose,
                radius_m=pf.radius_m,
                range_m=pf.sensor_range_m,
            )
        # Openings (a completion): the point driven to may be one before or through a gap.
        opening, aim, turn_first = state.opening, goal, False
        geometry = self._ring_geometry
        if p.openings is not None and geometry is not None and layers.oa and layers.dtg:
            opening, via, turn_first = opening_step(
                state.opening,
                ranges_m=ranges,
                ring=ring,
                geometry=geometry,
                pose=obs.pose,
                goal=goal,
                t_s=obs.t_s,
                obstructed=state.avoidance.side != 0,
                others=[(complex(n.x_m, n.y_m), n.radius_m) for n in obs.neighbours],
                radius_m=pf.radius_m,
                range_m=pf.sensor_range_m,
                params=p.openings,
            )
            aim = via or goal
        cruise = p.cruise_fraction * pf.max_wheel_speed_mps
        # Giving way to non-yielding movers (a completion), unless an opening is being used.
        side, clear_of, course = 0, [], None
        if (
            p.give_way is not None
            and obs.neighbours
            and layers.oa
            and layers.dtg
            and opening.phase == 0
        ):
            movers = give_way_movers(obs.neighbours, x_m=x, y_m=y, params=p.give_way)
            way = give_way(
                movers,
                x_m=x,
                y_m=y,
                goal=goal,
                speed_mps=cruise,
                radius_m=pf.radius_m,
                side=state.give_way_side,
                plan=self._give_way_plan,
                params=p.give_way,
                kept=state.give_way_course,
            )
            side, aim, cruise, course = way.side, way.aim or goal, way.speed_mps, way.course
            if way.clear:
                clear_of = movers
        same_aim = opening.phase == state.opening.phase and (side != 0) == (
            state.give_way_side != 0
        )
        goal_memory = state.goal if same_aim else GoalState()
        aim_distance = distance if aim is goal else math.hypot(aim[0] - x, aim[1] - y)
        goal_bearing = math.atan2(aim[1] - y, aim[0] - x)
        # What L1 weighs, at this heading and (below) at the commanded one: the aim's
        # distance (none without dtg), and whether an opening is being threaded.
        l1_reach = aim_distance if layers.dtg else None
        threading = opening.phase == 2
        oa = NO_AVOIDANCE
        avoidance = state.avoidance
        if layers.oa:
            foreseen: list[complex] = []
            if p.foresight is not None and obs.neighbours:
                v = 0.5 * (obs.wheels_mps[0] + obs.wheels_mps[1])
                # A course clear of the movers given way to keeps clear of their paths; their
                # foreseen points would only push the robot along them.
                given_way_to = {m.id for m in clear_of}
                foreseen = predicted_points(
                    [n for n in obs.neighbours if n.id not in given_way_to],
                    x_m=x,
                    y_m=y,
                    params=p.foresight,
                    robot_velocity_mps=(v * math.cos(phi), v * math.sin(phi)),
                )
            # Nor need it turn from their echoes: it passes behind them where they are now
            # (the shield still checks it).
            seen = ring
            if clear_of and p.give_way is not None:
                seen = off_movers(
                    ring,
                    clear_of,
                    centre=complex(x, y),
                    keep_within_m=pf.radius_m + p.give_way.echo_keep_m,
                    margin_m=p.give_way.echo_margin_m,
                )
            avoidance, oa = avoidance_step(
                avoidance,
                ring=seen,
                pose=obs.pose,
                radius_m=pf.radius_m,
                goal_bearing_rad=goal_bearing if layers.dtg else None,
                goal_distance_m=l1_reach,
                dt_s=pf.dt_s,
                params=p.avoidance,
                predicted=foreseen,
                passage=threading,
            )
        dphi_dtg = 0.0
        if layers.dtg:
            goal_memory, dphi_dtg, _ = goal_step(
                goal_memory, pose=obs.pose, goal=aim, dt_s=pf.dt_s, params=p.goal
            )
        else:
            goal_memory = GoalState()
        if (
            p.follow_corridors
            and oa.corridor
            and abs(wrap_angle(goal_bearing - phi)) < 0.5 * math.pi
        ):
            # In a corridor the way to a goal ahead is along it: the goal no longer pulls the
            # robot into a wall (where the gate then kicks it back, tick after tick); a goal
            # behind (its bearing, not Δφ_DTG, which is about half of it) still turns the
            # robot round.
            dphi_dtg = 0.0
        # Arbitration (eq. 26-27), φ_ref's smoothing and rate limit, v_ref and its hard cap
        # (:func:`arbitrated`). Turning in place toward an opening moves no part of a
        # disc-shaped body: L1 does not steer then (it would hold the heading along the wall),
        # and u1 is 0 below.
        steering = NO_AVOIDANCE if turn_first else oa
        args = (
            steering.engaged,
            steering.theta,
            steering.threat,
            steering.floor,
            steering.dphi,
            steering.dphi_centre,
            dphi_dtg,
        )
        memory = (phi, state.weight, state.phi_ref, p.weight_release_per_tick, p.urgent_floor)
        heading = (p.heading_smoothing, p.heading_rate_rad_per_s, pf.dt_s)
        # Turning toward an opening before going through it: at the least speed.
        speed_distance = 0.0 if turn_first else aim_distance
        speeds = (cruise, pf.max_wheel_speed_mps, speed_distance if layers.dtg else None)
        shaping = (p.goal_gain_per_s, oa.d_ahead_m if layers.oa else math.inf, p.slow_m)
        limits = (p.stop_m, p.min_speed_fraction)
        tuning = (*memory, *heading, *speeds, *shaping, *limits)
        A, phi_ref, v_ref, v_safe = arbitrated(args, tuning)
        share = p.commanded_threat
        if share > 0.0 and steering.engaged and threat_counts(steering.theta):
            # The threat at the heading this tick commands, averaged with the current one's
            # (a half-implicit step of the heading loop through A), and arbitrated again
            # (with the force abeam or behind, eq. 27's A ignores the threat).
            ahead = threat_at(
                oa.points,
                pose=(x, y, phi_ref),
                radius_m=pf.radius_m,
                goal_distance_m=l1_reach,
                params=p.avoidance,
                passage=threading,
            )
            threat = (1.0 - share) * steering.threat + share * ahead
            A, phi_ref, v_ref, v_safe = arbitrated((*args[:2], threat, *args[3:]), tuning)
        B = 1.0 - A
        motion, (u1, u2) = motion_step(
            state.motion or initial_motion_state(x, y),
            pose=obs.pose,
            applied_wheels_mps=obs.wheels_mps,
            v_ref_mps=v_ref,
            phi_ref_rad=phi_ref,
            wheel_base_m=pf.wheel_base_m,
            dt_s=pf.dt_s,
            params=p.motion,
        )
        u1 = min(max(u1, 0.0), 2.0 * v_safe) if math.isfinite(u1) and not turn_first else 0.0
        u2 = u2 if math.isfinite(u2) else 0.0
        wheels = saturate_wheels(
            *wheels_from_controls(u1, u2), max_wheel_speed_mps=pf.max_wheel_speed_mps
        )
        if p.shield is not None and obs.neighbours and layers.oa:
            wheels, _ = shield(
                wheels,
                pose=obs.pose,
                radius_m=pf.radius_m,
                wheel_base_m=pf.wheel_base_m,
                max_wheel_speed_mps=pf.max_wheel_speed_mps,
                neighbours=obs.neighbours,
                echoes=ring,
                params=p.shield,
            )
        # The fields in order (motion, avoidance, goal, phi_ref, weight, target, arrived,
        # blocked, best_distance_m, best_t_s, opening, give_way_side, give_way_course),
        # positional: keywords cost ~1 µs more per tick.
        new_state = PaperState(
            motion,
            avoidance,
            goal_memory,
            phi_ref,
            A,
            state.target,
            False,
            False,
            best_distance,
            best_t,
            opening,
            side,
            course,
        )
        arb = Arbitration(
            A=A, B=B, dphi_oa=oa.dphi, dphi_dtg=dphi_dtg, phi_ref=phi_ref, v_ref=v_ref
        )
        return new_state, ControlOutput(wheels_ref_mps=wheels, arb=arb, status="driving")
