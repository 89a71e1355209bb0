from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_agent.controllers.baselines.gotogoal import GoToGoal
from zenfleet_agent.controllers.contract import (
    Observation,
    Platform,
    unicycle_to_wheels,
    wrap_angle,
)
from zenfleet_protocol.messages import Enables

ANGLES = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)
PLATFORM = Platform(
    radius_m=0.2,
    wheel_base_m=0.3,
    max_wheel_speed_mps=0.5,
    sensor_angles_rad=ANGLES,
    sensor_range_m=2.0,
    sensor_fov_rad=math.radians(20),
    dt_s=0.05,
)


def _obs(
    *,
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    goal: tuple[float, float] | None = (5.0, 0.0),
    ranges: np.ndarray | None = None,
    enables: Enables | None = None,
) -> Observation:
    return Observation(
        tick=0,
        t_s=0.0,
        pose=pose,
        wheels_mps=(0.0, 0.0),
        ranges_m=np.full(16, 2.0) if ranges is None else ranges,
        goal=goal,
        goal_tolerance_m=0.1,
        enables=enables or Enables(),
    )


def _step(obs: Observation) -> tuple[tuple[float, float], str]:
    controller = GoToGoal(PLATFORM)
    _, out = controller.step(controller.initial_state(), obs)
    return out.wheels_ref_mps, out.status


def test_drives_straight_at_full_speed_toward_a_goal_ahead() -> None:
    wheels, status = _step(_obs())
    assert status == "driving"
    assert wheels == pytest.approx((0.5, 0.5))


def test_turns_toward_a_goal_on_the_left() -> None:
    (v_right, v_left), _ = _step(_obs(goal=(0.0, 5.0)))
    assert v_right > v_left


def test_arrived_idle_and_stopped_give_zero_wheels() -> None:
    assert _step(_obs(goal=(0.05, 0.0))) == ((0.0, 0.0), "arrived")
    assert _step(_obs(goal=None)) == ((0.0, 0.0), "idle")
    assert _step(_obs(enables=Enables(drive=False))) == ((0.0, 0.0), "stopped")
    assert _step(_obs(enables=Enables(dtg=False))) == ((0.0, 0.0), "idle")


def test_stops_for_something_close_ahead_unless_avoidance_is_disabled() -> None:
    ranges = np.full(16, 2.0)
    ranges[0] = 0.05
    wheels, status = _step(_obs(ranges=ranges))
    assert status == "blocked" and wheels == (0.0, 0.0)
    wheels, status = _step(_obs(ranges=ranges, enables=Enables(oa=False)))
    assert status == "driving" and wheels[0] > 0


def test_something_close_behind_does_not_stop_it() -> None:
    ranges = np.full(16, 2.0)
    ranges[8] = 0.01
    assert _step(_obs(ranges=ranges))[1] == "driving"


@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    heading=st.floats(-10, 10),
    gx=st.floats(-50, 50),
    gy=st.floats(-50, 50),
    ranges=st.lists(st.floats(0.0, 2.0), min_size=16, max_size=16),
)
def test_any_finite_input_gives_finite_wheels_within_limits(
    *, x: float, y: float, heading: float, gx: float, gy: float, ranges: list[float]
) -> None:
    (v_right, v_left), _ = _step(_obs(pose=(x, y, heading), goal=(gx, gy), ranges=np.array(ranges)))
    assert math.isfinite(v_right) and math.isfinite(v_left)
    assert abs(v_right) <= 0.5 + 1e-12 and abs(v_left) <= 0.5 + 1e-12


def test_saturation_preserves_curvature() -> None:
    v_right, v_left = unicycle_to_wheels(1.0, 4.0, wheel_base_m=0.3, max_wheel_speed_mps=0.5)
    assert max(abs(v_right), abs(v_left)) == pytest.approx(0.5)
    v, omega = (v_right + v_left) / 2, (v_right - v_left) / 0.3
    assert omega / v == pytest.approx(4.0)


@given(st.floats(-1e6, 1e6))
def test_wrap_angle_lands_in_the_half_open_interval(angle: float) -> None:
    wrapped = wrap_angle(angle)
    assert -math.pi <= wrapped < math.pi
    assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-6)
