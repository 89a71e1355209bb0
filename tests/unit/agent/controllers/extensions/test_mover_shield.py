"""The mover shield: the command checked against non-yielding movers heard over Layer 6."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_agent.comms.neighbours import Neighbour
from zenfleet_agent.controllers.extensions.mover_shield import ShieldParams, shield

PARAMS = ShieldParams()
ROBOT = {"radius_m": 0.2, "wheel_base_m": 0.3, "max_wheel_speed_mps": 0.5}


def mover(x: float, y: float, vx: float, vy: float, *, yields: bool = False) -> Neighbour:
    return Neighbour("m1", x, y, vx, vy, 0.2, yields)


def closest_gap_m(
    wheels: tuple[float, float], pose: tuple[float, float, float], m: Neighbour
) -> float:
    """Independent check: Euler-integrate the robot (1 ms steps) and the mover for the
    horizon; the smallest gap between the discs."""
    v = 0.5 * (wheels[0] + wheels[1])
    w = (wheels[0] - wheels[1]) / ROBOT["wheel_base_m"]
    x, y, phi = pose
    gap = math.inf
    for k in range(1, 2501):
        t = k * 1e-3
        x += v * math.cos(phi) * 1e-3
        y += v * math.sin(phi) * 1e-3
        phi += w * 1e-3
        d = math.hypot(x - (m.x_m + m.vx_mps * t), y - (m.y_m + m.vy_mps * t))
        gap = min(gap, d - 0.4)
    return gap


def test_no_mover_near_leaves_the_command_alone() -> None:
    far = mover(9.0, 9.0, -0.3, 0.0)
    slow = mover(1.0, 0.0, 0.0, 0.01)
    yielding = mover(1.0, 0.5, 0.0, -0.3, yields=True)
    for neighbours in ([], [far], [slow], [yielding]):
        out = shield(
            (0.4, 0.4),
            pose=(0.0, 0.0, 0.0),
            neighbours=neighbours,
            echoes=[],
            params=PARAMS,
            **ROBOT,
        )
        assert out == ((0.4, 0.4), False)


def test_a_mover_that_would_cut_the_robot_off_is_avoided_with_the_margin() -> None:
    # Robot heading east at 0.4 m/s; a mover 1 m ahead-left comes down across its path.
    m = mover(1.0, 0.9, 0.0, -0.35)
    assert closest_gap_m((0.4, 0.4), (0.0, 0.0, 0.0), m) < 0.0  # going on would collide
    wheels, replaced = shield(
        (0.4, 0.4), pose=(0.0, 0.0, 0.0), neighbours=[m], echoes=[], params=PARAMS, **ROBOT
    )
    assert replaced
    assert closest_gap_m(wheels, (0.0, 0.0, 0.0), m) >= PARAMS.margin_m - 0.01
    assert max(abs(wheels[0]), abs(wheels[1])) <= 0.5 + 1e-9


def test_a_command_that_keeps_the_margin_is_kept() -> None:
    m = mover(1.0, 3.0, 0.0, 0.3)  # moving away, to the north
    out = shield(
        (0.4, 0.35), pose=(0.0, 0.0, 0.0), neighbours=[m], echoes=[], params=PARAMS, **ROBOT
    )
    assert out == ((0.4, 0.35), False)


def test_the_replacement_never_drives_into_what_the_sensors_see() -> None:
    # A mover coming down at the creeping robot from the left, a wall of echoes 0.25 m ahead
    # of its rim: the cheapest escape would be forward, into the wall; the shield backs off.
    m = mover(0.05, 1.0, 0.0, -0.5)
    wall = [complex(0.45, y) for y in np.linspace(-1.0, 1.0, 21)]
    blind, _ = shield(
        (0.1, 0.1), pose=(0.0, 0.0, 0.0), neighbours=[m], echoes=[], params=PARAMS, **ROBOT
    )
    assert blind[0] + blind[1] > 0.4  # without the echoes it would speed ahead
    wheels, replaced = shield(
        (0.1, 0.1), pose=(0.0, 0.0, 0.0), neighbours=[m], echoes=wall, params=PARAMS, **ROBOT
    )
    assert replaced
    v = 0.5 * (wheels[0] + wheels[1])
    w = (wheels[0] - wheels[1]) / 0.3
    x = y = phi = 0.0
    for _ in range(1000):  # the first second, 1 ms steps
        x, y, phi = x + v * math.cos(phi) * 1e-3, y + v * math.sin(phi) * 1e-3, phi + w * 1e-3
        nearest = min(abs(complex(x, y) - p) for p in wall)
        assert nearest - 0.2 >= 0.5 * PARAMS.margin_m - 0.01


finite = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    wheels=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    pose=st.tuples(finite, finite, st.floats(-7.0, 7.0)),
    movers=st.lists(st.tuples(finite, finite, st.floats(-2, 2), st.floats(-2, 2)), max_size=4),
    echoes=st.lists(st.complex_numbers(max_magnitude=20.0, allow_nan=False), max_size=16),
)
def test_any_finite_input_gives_finite_wheels_within_the_limit(
    wheels: tuple[float, float],
    pose: tuple[float, float, float],
    movers: list[tuple[float, float, float, float]],
    echoes: list[complex],
) -> None:
    neighbours = [Neighbour(f"m{i}", *m, 0.2, False) for i, m in enumerate(movers)]
    out, replaced = shield(
        wheels, pose=pose, neighbours=neighbours, echoes=echoes, params=PARAMS, **ROBOT
    )
    assert all(math.isfinite(v) and abs(v) <= 0.5 + 1e-9 for v in out)
    assert replaced or out == wheels
