"""Layer-6 foresight: where the moving neighbours will be, as points L1 avoids."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_agent.comms.neighbours import Neighbour
from zenfleet_agent.controllers.contract import Observation, Platform
from zenfleet_agent.controllers.extensions.neighbour_prediction import (
    NeighbourPredictionParams,
    predicted_points,
)
from zenfleet_agent.controllers.paper.controller import PaperController
from zenfleet_protocol.messages import Enables

PARAMS = NeighbourPredictionParams()
STILL = (0.0, 0.0)


def neighbour(x: float, y: float, vx: float, vy: float, *, yields: bool = True) -> Neighbour:
    return Neighbour("n1", x, y, vx, vy, 0.2, yields)


def test_points_lie_on_the_near_rim_of_the_disc_at_each_horizon() -> None:
    params = NeighbourPredictionParams(horizons_s=(0.5, 1.0), flank_points=1)
    n = neighbour(2.0, 1.0, 0.0, -0.4)
    points = predicted_points([n], x_m=0.0, y_m=0.0, params=params, robot_velocity_mps=STILL)
    assert len(points) == 2 * 3
    for k, h in enumerate(params.horizons_s):
        centre = complex(2.0, 1.0 - 0.4 * h)
        rim = points[3 * k : 3 * k + 3]
        for p in rim:
            assert math.isclose(abs(p - centre), 0.2, rel_tol=1e-12)
        # The first is the nearest point of the disc to the robot, on the line of centres.
        assert math.isclose(abs(rim[0]), abs(centre) - 0.2, rel_tol=1e-12)
        assert all(abs(rim[0]) < abs(p) for p in rim[1:])
        # The flanks are symmetric about that line.
        assert math.isclose(abs(rim[1]), abs(rim[2]), rel_tol=1e-9)


def test_slow_or_far_neighbours_give_no_points() -> None:
    slow = neighbour(1.0, 0.0, 0.05, 0.0)
    far = neighbour(9.0, 0.0, -0.3, 0.0)
    for n in (slow, far):
        assert (
            predicted_points([n], x_m=0.0, y_m=0.0, params=PARAMS, robot_velocity_mps=STILL) == []
        )


def test_placement_is_relative_to_the_robots_own_motion() -> None:
    # A neighbour keeping pace beside the robot does not come nearer: its points stay where it
    # is now, whatever the horizon.
    n = neighbour(0.0, 0.6, 0.4, 0.0)
    pace = predicted_points([n], x_m=0.0, y_m=0.0, params=PARAMS, robot_velocity_mps=(0.4, 0.0))
    assert pace and all(math.isclose(abs(p - 0.6j), 0.2, rel_tol=1e-12) for p in pace)
    # Against a standing robot the same neighbour runs ahead of it.
    ahead = predicted_points([n], x_m=0.0, y_m=0.0, params=PARAMS, robot_velocity_mps=STILL)
    assert max(p.real for p in ahead) > 0.9


@given(
    st.lists(
        st.tuples(*(st.floats(-1e3, 1e3) for _ in range(4)), st.floats(0.01, 2.0)), max_size=6
    ),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
)
def test_any_finite_neighbours_give_finite_points_within_range(
    discs: list[tuple[float, float, float, float, float]],
    robot: tuple[float, float],
    velocity: tuple[float, float],
) -> None:
    neighbours = [Neighbour(f"n{i}", *d[:4], d[4], True) for i, d in enumerate(discs)]
    points = predicted_points(
        neighbours, x_m=robot[0], y_m=robot[1], params=PARAMS, robot_velocity_mps=velocity
    )
    here = complex(*robot)
    biggest = max((d[4] for d in discs), default=0.0)
    for p in points:
        assert math.isfinite(p.real) and math.isfinite(p.imag)
        assert abs(p - here) <= PARAMS.range_m + biggest + 1e-6


PLATFORM = Platform(
    radius_m=0.2,
    wheel_base_m=0.3,
    max_wheel_speed_mps=0.5,
    sensor_angles_rad=np.array([2 * math.pi * i / 16 for i in range(16)]),
    sensor_range_m=2.0,
    sensor_fov_rad=math.radians(20.0),
    dt_s=0.05,
)


def test_the_paper_controller_yields_early_to_a_neighbour_coming_head_on() -> None:
    # Nothing is sensed yet (all readings at the range); a reactive neighbour 2.4 m ahead
    # comes straight at the robot. With foresight L1 engages and the robot turns off the line
    # before its sensors see anything; without Layer 6 it drives straight on.
    head_on = neighbour(2.4, 0.02, -0.4, 0.0, yields=True)
    turns = {}
    for label, neighbours in (("told", (head_on,)), ("blind", ())):
        controller = PaperController(PLATFORM)
        state = controller.initial_state()
        obs = Observation(
            tick=1,
            t_s=0.05,
            pose=(0.0, 0.0, 0.0),
            wheels_mps=(0.4, 0.4),
            ranges_m=np.full(16, 2.0),
            goal=(6.0, 0.0),
            goal_tolerance_m=0.1,
            enables=Enables(),
            neighbours=neighbours,
        )
        state, out = controller.step(state, obs)
        assert out.arb is not None
        turns[label] = (out.arb.A, out.wheels_ref_mps[0] - out.wheels_ref_mps[1])
    assert turns["blind"] == (0.0, 0.0)
    assert turns["told"][0] > 0.0 and abs(turns["told"][1]) > 1e-3
