"""The composed ``paper`` controller: properties, L3 enables, safety, status words."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_agent.comms.neighbours import Neighbour
from zenfleet_agent.controllers.baselines import orca
from zenfleet_agent.controllers.contract import (
    CONTROL_STATUSES,
    ControlOutput,
    Observation,
    Platform,
)
from zenfleet_agent.controllers.paper.controller import PaperController, PaperParams
from zenfleet_agent.controllers.registry import (
    DEFAULT_CONTROLLER,
    controller_names,
    make_controller,
)
from zenfleet_protocol.messages import Enables

ANGLES = np.array([2 * math.pi * i / 16 for i in range(16)])
PLATFORM = Platform(
    radius_m=0.2,
    wheel_base_m=0.3,
    max_wheel_speed_mps=0.5,
    sensor_angles_rad=ANGLES,
    sensor_range_m=2.0,
    sensor_fov_rad=math.radians(20.0),
    dt_s=0.05,
)
FREE = np.full(16, 2.0)


def obs(
    *,
    tick: int = 0,
    pose: tuple[float, float, float] = (1.0, 1.0, 0.0),
    wheels: tuple[float, float] = (0.0, 0.0),
    ranges: np.ndarray = FREE,
    goal: tuple[float, float] | None = (5.0, 1.0),
    enables: Enables = Enables(),  # noqa: B008 - frozen value
) -> Observation:
    return Observation(
        tick=tick,
        t_s=tick * 0.05,
        pose=pose,
        wheels_mps=wheels,
        ranges_m=ranges,
        goal=goal,
        goal_tolerance_m=0.1,
        enables=enables,
    )


def run(controller: PaperController, observations: list[Observation]) -> list[ControlOutput]:
    state, outs = controller.initial_state(), []
    for o in observations:
        state, out = controller.step(state, o)
        outs.append(out)
    return outs


coord = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(
    poses=st.lists(st.tuples(coord, coord, st.floats(-10.0, 10.0)), min_size=1, max_size=6),
    wheels=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    ranges=st.lists(st.floats(0.0, 2.0), min_size=16, max_size=16),
    goal=st.none() | st.tuples(coord, coord),
    drive=st.booleans(),
    dtg=st.booleans(),
    oa=st.booleans(),
)
def test_any_finite_input_gives_finite_wheels_within_limits(
    *,
    poses: list[tuple[float, float, float]],
    wheels: tuple[float, float],
    ranges: list[float],
    goal: tuple[float, float] | None,
    drive: bool,
    dtg: bool,
    oa: bool,
) -> None:
    controller = PaperController(PLATFORM)
    seq = [
        obs(
            tick=k,
            pose=p,
            wheels=wheels,
            ranges=np.array(ranges),
            goal=goal,
            enables=Enables(drive=drive, dtg=dtg, oa=oa),
        )
        for k, p in enumerate(poses)
    ]
    for out in run(controller, seq):
        assert all(math.isfinite(w) and abs(w) <= 0.5 + 1e-12 for w in out.wheels_ref_mps)
        arb = out.arb
        assert 0.0 <= arb.A <= 1.0 and 0.0 <= arb.B <= 1.0
        assert all(math.isfinite(v) for v in (arb.dphi_oa, arb.dphi_dtg, arb.phi_ref, arb.v_ref))
        assert out.status in CONTROL_STATUSES


big = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)


@settings(max_examples=100, deadline=None)
@given(
    neighbours=st.lists(
        st.tuples(
            big | coord,
            big | coord,
            big | st.floats(-1.0, 1.0),
            big | st.floats(-1.0, 1.0),
            st.floats(0.01, 2.0),
            st.booleans(),
        ),
        max_size=5,
    ),
    ranges=st.lists(st.floats(0.0, 2.0), min_size=16, max_size=16),
    pose=st.tuples(coord, coord, st.floats(-10.0, 10.0)),
)
def test_any_finite_neighbours_give_finite_wheels_within_limits(
    neighbours: list[tuple[float, float, float, float, float, bool]],
    ranges: list[float],
    pose: tuple[float, float, float],
) -> None:
    # The Layer-6 neighbours are finite by construction (NeighbourTable drops the rest), but a
    # broadcast may put them anywhere, at any speed.
    heard = tuple(Neighbour(f"n{k}", *n) for k, n in enumerate(neighbours))
    seq = [
        dataclasses.replace(
            obs(tick=k, pose=pose, wheels=(0.2, 0.2), ranges=np.array(ranges)), neighbours=heard
        )
        for k in range(4)
    ]
    for out in run(PaperController(PLATFORM), seq):
        assert all(math.isfinite(w) and abs(w) <= 0.5 + 1e-12 for w in out.wheels_ref_mps)
        assert 0.0 <= out.arb.A <= 1.0
        assert all(math.isfinite(v) for v in (out.arb.dphi_oa, out.arb.phi_ref, out.arb.v_ref))


def test_oa_disabled_gives_way_to_nobody() -> None:
    # A non-reactive agent (the paper's MO1-MO4) keeps its course whatever it hears over
    # Layer 6: giving way, like the shield, is obstacle avoidance (L3's oa).
    crossing = Neighbour("m1", 2.0, 0.2, 0.0, 0.3, 0.2, False)
    blind = Enables(oa=False)
    alone = [obs(tick=k, wheels=(0.3, 0.3), enables=blind) for k in range(10)]
    heard = [dataclasses.replace(o, neighbours=(crossing,)) for o in alone]
    with_oa = [dataclasses.replace(o, enables=Enables()) for o in heard]
    expected = [out.wheels_ref_mps for out in run(PaperController(PLATFORM), alone)]
    assert [out.wheels_ref_mps for out in run(PaperController(PLATFORM), heard)] == expected
    # ... while with oa enabled the same neighbour changes the course.
    assert [out.wheels_ref_mps for out in run(PaperController(PLATFORM), with_oa)] != expected


def test_a_mover_not_given_way_to_is_still_foreseen() -> None:
    # With dtg off nothing is given way to: L1's foresight still turns the robot from where a
    # non-yielding mover coming at it will be, before any sensor sees it.
    coming = Neighbour("m1", 2.4, 1.0, -0.3, 0.0, 0.2, False)
    avoid_only = Enables(dtg=False)
    seq = [
        dataclasses.replace(
            obs(tick=k, wheels=(0.3, 0.3), enables=avoid_only), neighbours=(coming,)
        )
        for k in range(3)
    ]
    assert any(out.arb.dphi_oa != 0.0 for out in run(PaperController(PLATFORM), seq))


def test_drive_disabled_stands_still() -> None:
    (out,) = run(PaperController(PLATFORM), [obs(enables=Enables(drive=False))])
    assert out.wheels_ref_mps == (0.0, 0.0) and out.status == "stopped"


def test_no_goal_is_idle_and_arrival_stops() -> None:
    (idle,) = run(PaperController(PLATFORM), [obs(goal=None)])
    assert idle.status == "idle" and idle.wheels_ref_mps == (0.0, 0.0)
    (arrived,) = run(PaperController(PLATFORM), [obs(goal=(1.05, 1.0))])
    assert arrived.status == "arrived" and arrived.wheels_ref_mps == (0.0, 0.0)


def _wall_ahead(distance: float) -> np.ndarray:
    ranges = FREE.copy()
    ranges[[15, 0, 1]] = distance
    return ranges


def test_it_never_drives_forward_into_what_it_sees() -> None:
    outs = run(
        PaperController(PLATFORM), [obs(tick=k, ranges=_wall_ahead(0.03)) for k in range(20)]
    )
    for out in outs:
        v_right, v_left = out.wheels_ref_mps
        assert (v_right + v_left) / 2 <= 1e-12


def test_a_mover_broadcast_on_what_it_sees_does_not_hide_it() -> None:
    # A non-yielding neighbour heard over Layer 6 on the echo 0.1 m ahead (a wrong or stale
    # broadcast), crossing: giving way finds a clear course and drops that mover's echoes
    # from L1, but never those this near the rim, so L1 still turns from it.
    wall = FREE.copy()
    wall[0] = 0.1  # one echo, dead ahead, inside the ghost's disc + 0.15 m
    ghost = Neighbour("ghost", 1.61, 1.0, 0.0, 0.3, 0.2, False)
    seq = [
        dataclasses.replace(obs(tick=k, ranges=wall, wheels=(0.3, 0.3)), neighbours=(ghost,))
        for k in range(5)
    ]
    last = run(PaperController(PLATFORM), seq)[-1]
    assert last.arb.A == 1.0 and last.arb.dphi_oa != 0.0


def test_an_obstacle_ahead_engages_avoidance_and_oa_disabled_ignores_it() -> None:
    seq = [obs(tick=k, ranges=_wall_ahead(0.4), wheels=(0.3, 0.3)) for k in range(5)]
    with_oa = run(PaperController(PLATFORM), seq)[-1]
    assert with_oa.arb.A == 1.0 and with_oa.arb.dphi_oa != 0.0
    blind = [
        obs(tick=k, ranges=_wall_ahead(0.4), wheels=(0.3, 0.3), enables=Enables(oa=False))
        for k in range(5)
    ]
    without = run(PaperController(PLATFORM), blind)[-1]
    assert without.arb.A == 0.0
    assert sum(without.wheels_ref_mps) / 2 > 0.2  # straight on, as the paper's forklift


def test_dtg_disabled_leaves_only_avoidance() -> None:
    seq = [obs(tick=k, pose=(1.0, 1.0, 2.0), enables=Enables(dtg=False)) for k in range(3)]
    out = run(PaperController(PLATFORM), seq)[-1]
    assert out.arb.dphi_dtg == 0.0 and out.arb.B == 1.0 and out.status == "driving"


def test_no_progress_reports_blocked_and_stops() -> None:
    params = PaperParams(stuck_after_s=2.0)
    seq = [obs(tick=k, ranges=_wall_ahead(0.03)) for k in range(60)]
    outs = run(PaperController(PLATFORM, params), seq)
    assert outs[10].status == "driving"
    assert outs[-1].status == "blocked" and outs[-1].wheels_ref_mps == (0.0, 0.0)
    # A new goal clears the latch.
    state = PaperController(PLATFORM, params).initial_state()
    ctl = PaperController(PLATFORM, params)
    for o in seq:
        state, _ = ctl.step(state, o)
    _, again = ctl.step(state, obs(tick=61, goal=(1.0, 5.0)))
    assert again.status == "driving"


def test_the_registry() -> None:
    names = controller_names()
    assert DEFAULT_CONTROLLER == "paper" == names[0]
    assert {"paper", "paper-static", "apf", "straight", "gotogoal"} <= set(names)
    assert ("orca" in names) == orca.available()
    for name in names:
        assert make_controller(name, PLATFORM).name == name
    with pytest.raises(ValueError, match="unknown controller 'nope'"):
        make_controller("nope", PLATFORM)


@pytest.mark.parametrize("name", ["apf", "straight", "orca"])
def test_baselines_head_for_the_goal_in_free_space(name: str) -> None:
    if name not in controller_names():
        pytest.fail("pyrvo (the orca extra) is part of the dev install")
    controller = make_controller(name, PLATFORM)
    state = controller.initial_state()
    state, out = controller.step(state, obs(pose=(1.0, 1.0, 0.0), wheels=(0.3, 0.3)))
    v_right, v_left = out.wheels_ref_mps
    assert (v_right + v_left) / 2 > 0.2 and abs(v_right - v_left) < 0.05
    assert out.status == "driving"


def test_anti_oscillation_limits_bound_the_fall_of_a_and_the_rate_of_phi_ref() -> None:
    seq = [obs(tick=k, ranges=_wall_ahead(0.4), wheels=(0.3, 0.3)) for k in range(5)]
    seq += [obs(tick=k, wheels=(0.3, 0.3)) for k in range(5, 30)]
    default = [out.arb.A for out in run(PaperController(PLATFORM), seq)]
    assert max(a - b for a, b in itertools.pairwise(default)) > 0.5  # A jumps
    params = PaperParams(weight_release_per_tick=0.1, heading_rate_rad_per_s=1.0)
    limited = run(PaperController(PLATFORM, params), seq)
    weights = [out.arb.A for out in limited]
    assert weights[4] == 1.0 and weights[-1] == 0.0
    assert all(a - b <= 0.1 + 1e-12 for a, b in itertools.pairwise(weights))
    refs = [out.arb.phi_ref for out in limited]
    step = 1.0 * PLATFORM.dt_s
    assert all(abs(b - a) <= step + 1e-12 for a, b in itertools.pairwise(refs))


@pytest.mark.parametrize(("goal_y", "turns_toward"), [(-1.0, True), (3.0, False)])
def test_a_is_weighed_at_the_heading_the_tick_commands_too(
    goal_y: float, turns_toward: bool
) -> None:
    # One echo 0.9 m out on sensor 15 (−22.5°): ~0.12 m beside the swept path, in the gate's
    # fade, so A is small and the goal wins. A goal to the right turns the robot toward the
    # echo (its gate, at the commanded heading, rises), a goal to the left away from it.
    ranges = FREE.copy()
    ranges[15] = 0.9
    seen = [obs(ranges=ranges, goal=(5.0, goal_y))]
    paper = run(PaperController(PLATFORM), seen)[0].arb
    current_only = PaperParams(commanded_threat=0.0)
    at_current = run(PaperController(PLATFORM, current_only), seen)[0].arb
    assert 0.0 < at_current.A < 0.5
    if turns_toward:
        assert at_current.phi_ref < 0.0 and paper.A > at_current.A + 0.02
    else:
        assert at_current.phi_ref > 0.0 and paper.A < at_current.A - 0.02


def _corridor_ranges(half_width_m: float = 0.35) -> np.ndarray:
    """The 16 readings of a robot at the middle of a straight corridor along its heading."""
    out = FREE.copy()
    for i, angle in enumerate(ANGLES):
        s = abs(math.sin(angle))
        if s > 1e-9:
            out[i] = min(2.0, half_width_m / s - PLATFORM.radius_m)
    return out


@pytest.mark.parametrize(
    ("goal", "steers"), [((5.0, 2.5), False), ((5.0, -1.0), False), ((-4.0, 1.5), True)]
)
def test_in_a_corridor_only_a_goal_behind_steers(goal: tuple[float, float], steers: bool) -> None:
    seq = [obs(tick=k, ranges=_corridor_ranges(), goal=goal) for k in range(3)]
    out = run(PaperController(PLATFORM), seq)[-1]
    assert (out.arb.dphi_dtg != 0.0) == steers
    free = run(PaperController(PLATFORM, PaperParams(follow_corridors=False)), seq)[-1]
    assert free.arb.dphi_dtg != 0.0  # the goal's pull, which the corridor rule takes away
