"""The in-process runner (determinism, seeds, early end) and the metrics."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from zenfleet.bench.families import FAMILIES, scene
from zenfleet.bench.metrics import agent_metrics, reached_tick, sign_changes
from zenfleet.bench.runner import run_in_process
from zenfleet.bench.shortest import shortest_path_m
from zenfleet_world.geometry import build_geometry


def _noisy_goalnear(seed: int = 0):  # type: ignore[no-untyped-def]
    base = FAMILIES["goalnear"](seed)
    a = base.agents[0]
    noisy = dataclasses.replace(a, sensors=dataclasses.replace(a.sensors, noise_m=0.02))
    return dataclasses.replace(base, agents=(noisy,))


def test_two_runs_are_bit_identical_and_a_seed_changes_the_noise() -> None:
    scenario = _noisy_goalnear()
    first = run_in_process(scenario, controller="paper", max_ticks=200)
    second = run_in_process(scenario, controller="paper", max_ticks=200)
    assert first.same_trajectories(second)
    assert first.agents["r1"].poses.shape == (first.ticks + 1, 3)
    assert first.agents["r1"].wheels.shape == (first.ticks, 2)
    other = run_in_process(scenario, controller="paper", seed=7, max_ticks=200)
    assert other.seed == 7 and other.scenario.seed == 7
    assert not first.same_trajectories(other)


def test_the_run_ends_when_every_robot_arrived() -> None:
    result = run_in_process(FAMILIES["goalnear"](1), controller="paper")
    limit = round(result.scenario.world.duration_s / result.dt_s)
    assert result.ticks < limit
    assert result.agents["r1"].status[-1] == "arrived"
    (m,) = agent_metrics(result)
    assert m.success and m.contacts == 0 and m.time_s is not None
    assert m.straight_ratio is not None and m.straight_ratio >= 1.0 - 1e-9
    assert m.min_clearance_m > 0.0


def test_the_time_to_goal_has_no_float_residue() -> None:
    # goalnear seed 0 arrives at tick 269: 269 × 0.05 is 13.450000000000001 in floats.
    result = run_in_process(FAMILIES["goalnear"](0), controller="paper")
    (m,) = agent_metrics(result)
    assert m.time_s == 13.45 and json.dumps(m.time_s) == "13.45"


def test_straight_collides_and_the_metrics_say_so() -> None:
    result = run_in_process(FAMILIES["wall"](0), controller="straight", max_ticks=400)
    (m,) = agent_metrics(result)
    assert m.contacts > 0 and not m.success and m.time_s is None
    assert m.min_clearance_m < 1e-3  # contact is resolved to better than 0.1 mm


def test_sign_changes_ignore_the_dead_band() -> None:
    assert sign_changes(np.array([0.2, -0.2, 0.01, -0.01, 0.3, 0.3, -0.5]), 0.05) == 3
    assert sign_changes(np.zeros(5), 0.05) == 0


def test_reached_tick() -> None:
    result = run_in_process(FAMILIES["goalnear"](0), controller="paper")
    trace = result.agents["r1"]
    tick = reached_tick(trace, 0.1)
    assert tick is not None
    assert math.dist(trace.poses[tick, :2], trace.goal) <= 0.1 + 1e-9  # type: ignore[arg-type]
    assert math.dist(trace.poses[tick - 1, :2], trace.goal) > 0.1  # type: ignore[arg-type]


def test_shortest_path_is_straight_in_free_space_and_longer_around_a_wall() -> None:
    free = scene("free", seed=0, size=(6.0, 4.0), duration_s=10.0, obstacles=[], agents=[])
    d = shortest_path_m(build_geometry(free), (1.0, 2.0), (5.0, 2.0), radius_m=0.2)
    assert d == pytest.approx(4.0, abs=0.1)
    walled = scene(
        "walled",
        seed=0,
        size=(6.0, 4.0),
        duration_s=10.0,
        obstacles=[{"type": "segment", "start": [3.0, 0.0], "end": [3.0, 3.0]}],
        agents=[],
    )
    around = shortest_path_m(build_geometry(walled), (1.0, 2.0), (5.0, 2.0), radius_m=0.2)
    assert around is not None and around > 4.5
    closed = scene(
        "closed",
        seed=0,
        size=(6.0, 4.0),
        duration_s=10.0,
        obstacles=[{"type": "segment", "start": [3.0, 0.0], "end": [3.0, 4.0]}],
        agents=[],
    )
    assert shortest_path_m(build_geometry(closed), (1.0, 2.0), (5.0, 2.0), radius_m=0.2) is None


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_family_generates_valid_seeded_scenes(family: str) -> None:
    scenes = [FAMILIES[family](seed) for seed in range(3)]
    assert [s.seed for s in scenes] == [0, 1, 2]
    assert all(any(a.goal is not None for a in s.agents) for s in scenes)
    assert FAMILIES[family](1) == scenes[1]  # deterministic


def test_shortest_path_in_a_huge_arena_uses_coarser_cells() -> None:
    # 1e6 m at 5 cm would be a 2e7 x 2e7 grid (the bench ran out of memory): 1 km cells.
    huge = scene("huge", seed=0, size=(1e6, 1e6), duration_s=10.0, obstacles=[], agents=[])
    d = shortest_path_m(build_geometry(huge), (1e3, 5e5), (9e5, 5e5), radius_m=0.2)
    assert d == pytest.approx(9e5 - 1e3, abs=2e3)


def test_shortest_path_in_a_long_narrow_arena_keeps_cells_inside_it() -> None:
    # Square cells sized by the area, never wider than the narrow side (1 m here): sized by
    # the long side they would have been 10 m, their centres outside the arena.
    narrow = scene("narrow", seed=0, size=(1e4, 1.0), duration_s=10.0, obstacles=[], agents=[])
    d = shortest_path_m(build_geometry(narrow), (1.0, 0.5), (9e3, 0.5), radius_m=0.2)
    assert d == pytest.approx(9e3 - 1.0, abs=2.0)
