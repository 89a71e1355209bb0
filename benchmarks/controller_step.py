"""Median time of one controller step with 16 range sensors (issue 8 target: <= 50 µs for
``paper``), every controller side by side in one run.

    .venv/bin/pytest benchmarks/controller_step.py --benchmark-only -p no:cacheprovider
    .venv/bin/python benchmarks/controller_step.py          # timeit, prints medians

The observation is a robot in clutter: obstacles in range on several sensors, a goal ahead,
so every layer (L0, L1 with prediction, L2, arbitration) does its full work.
"""

from __future__ import annotations

import math
import statistics
import sys
import timeit
from typing import Any

import numpy as np

from zenfleet_agent.controller import Observation, Platform
from zenfleet_agent.controllers import controller_names, make_controller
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
RANGES = np.array(
    [0.9, 1.2, 2.0, 2.0, 0.6, 0.55, 2.0, 2.0, 2.0, 2.0, 2.0, 1.4, 0.35, 0.3, 0.5, 0.8]
)


def observation(tick: int) -> Observation:
    return Observation(
        tick=tick,
        t_s=tick * 0.05,
        pose=(2.0 + 0.001 * tick, 3.0, 0.1),
        wheels_mps=(0.35, 0.3),
        ranges_m=RANGES,
        goal=(9.0, 3.0),
        goal_tolerance_m=0.1,
        enables=Enables(),
    )


def stepper(name: str) -> Any:
    controller = make_controller(name, PLATFORM)
    state = controller.initial_state()
    for k in range(20):  # warm: memories and tracks filled
        state, _ = controller.step(state, observation(k))
    obs = observation(21)
    return lambda: controller.step(state, obs)


def test_paper_step(benchmark: Any) -> None:
    benchmark(stepper("paper"))


def test_paper_static_step(benchmark: Any) -> None:
    benchmark(stepper("paper-static"))


def test_apf_step(benchmark: Any) -> None:
    benchmark(stepper("apf"))


def test_straight_step(benchmark: Any) -> None:
    benchmark(stepper("straight"))


def main() -> int:
    for name in controller_names():
        call = stepper(name)
        runs = timeit.repeat(call, number=200, repeat=15)
        print(f"{name:13s} median {statistics.median(runs) / 200 * 1e6:8.1f} µs per step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
