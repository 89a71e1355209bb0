"""The paper's experiments and the default scenario, in-process, with the paper controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from zenfleet.bench.metrics import agent_metrics
from zenfleet.bench.runner import run_in_process
from zenfleet.bench.suites import scenario_case
from zenfleet_world.scenario import load_scenario, parse_scenario


def _no_shortest(*_: object) -> None:
    return None


@pytest.mark.parametrize("name", ["paper-stationary", "paper-moving"])
def test_the_paper_scenario_succeeds_with_zero_contacts(name: str) -> None:
    result = run_in_process(scenario_case(name).make(0), controller="paper")
    metrics = agent_metrics(result, shortest=_no_shortest)
    robots = [m for m in metrics if m.role == "robot"]
    assert robots
    for m in robots:
        assert m.success, m
        assert m.contacts == 0
        # Issue 8's target; measured 0.138 / 0.307 (docs/benchmarks.md, 2026-12-18).
        assert m.min_clearance_m >= 0.1
    # Nobody at all touched anything: the movers were dodged, not shoved.
    assert all(m.contacts == 0 for m in metrics)


def test_the_default_scenario_reaches_every_goal_with_zero_contacts() -> None:
    result = run_in_process(load_scenario("default"), controller="paper")
    metrics = agent_metrics(result, shortest=_no_shortest)
    robots = [m for m in metrics if m.role == "robot"]
    assert len(robots) == 3
    assert all(m.success and m.contacts == 0 for m in robots), robots
    # Well under the scenario's minute (measured 24.4 s in-process).
    assert max(m.time_s or math.inf for m in robots) < 40.0
    # The mover is met, not just scenery: some robot passes within 0.5 m of it (0.13 m).
    mover = result.movers[:, 0]
    gaps = [
        np.hypot(*(trace.poses[:, :2] - mover[:, :2]).T) - mover[:, 2] - trace.radius_m
        for trace in result.agents.values()
    ]
    assert 0.0 < min(float(g.min()) for g in gaps) < 0.5
    # Obstacle avoidance is what gets them there: a plain go-to-goal controller gets none.
    plain = agent_metrics(
        run_in_process(load_scenario("default"), controller="gotogoal"), shortest=_no_shortest
    )
    assert not any(m.success for m in plain if m.role == "robot")


@pytest.mark.parametrize(
    "faults",
    [
        {"noise_m": 0.03},
        {"dropout": 0.2},
        {"dead": (0, 3, 9)},  # the front sensor among them
        {"noise_m": 0.02, "dropout": 0.1, "dead": (0,)},
    ],
    ids=["noise", "dropout", "dead", "all"],
)
def test_bad_sensors_still_get_there_without_touching_anything(faults: dict[str, object]) -> None:
    base = load_scenario("paper-stationary")
    agent = base.agents[0]
    faulty = dataclasses.replace(agent, sensors=dataclasses.replace(agent.sensors, **faults))
    scenario = dataclasses.replace(base, agents=(faulty,), seed=3)
    (m,) = agent_metrics(run_in_process(scenario, controller="paper"), shortest=_no_shortest)
    assert m.success and m.contacts == 0, m


def test_the_u_trap_never_collides() -> None:
    from zenfleet.bench.families import utrap

    for seed in range(2):
        (m,) = agent_metrics(run_in_process(utrap(seed), controller="paper"), shortest=_no_shortest)
        assert m.contacts == 0
        assert m.success or m.final_status == "blocked"


@pytest.mark.parametrize("width_d", [1.75, 1.5])
def test_an_l_corridor_is_followed_without_weaving(width_d: float) -> None:
    from zenfleet.bench.families import corridor

    result = run_in_process(corridor(0, width_d=width_d), controller="paper")
    (m,) = agent_metrics(result, shortest=_no_shortest)
    assert m.success and m.contacts == 0, m
    # Before the corridor completion followed the walls: 30 and 35 turn flips per metre.
    assert m.oscillation_per_m <= 1.5, m
    # Along the first leg (x < 4.5 m: in the corridor, the goal ~50° to the left) the goal
    # does not pull the robot into the wall: eq. 26's Δφ_DTG is 0 there.
    trace = result.agents["r1"]
    leg = trace.poses[:-1, 0] < 4.5
    assert leg.sum() > 100
    assert np.count_nonzero(trace.arb[leg, 3]) <= 0.05 * leg.sum()


@pytest.mark.parametrize("seed", [0, 1])
def test_a_gap_between_two_discs_is_passed_without_wobbling(seed: int) -> None:
    from zenfleet.bench.families import gap

    # With A weighed at the current heading only, the heading wobbled at the swept path's
    # edge (the gate depends on the heading): 2.64 / 2.51 turn flips per metre on seeds 0 /
    # 1; weighed at the commanded heading too, 0.74 / 0.42 (2026-12-18).
    (m,) = agent_metrics(run_in_process(gap(seed), controller="paper"), shortest=_no_shortest)
    assert m.success and m.contacts == 0, m
    assert m.oscillation_per_m <= 1.2, m


@pytest.mark.parametrize("seed", [0, 1])
def test_a_narrow_gap_in_a_wall_is_found_and_driven_through(seed: int) -> None:
    from zenfleet.bench.families import wallgap

    # Seeds 0 and 1 start off the gap's line: the robot meets the wall beside the gap and
    # follows it (0/10 seeds passed before the openings completion, 2026-12-18).
    result = run_in_process(wallgap(seed, width_d=1.5), controller="paper")
    (m,) = agent_metrics(result, shortest=_no_shortest)
    assert m.success and m.contacts == 0, m


@pytest.mark.parametrize("seed", [0, 1])
def test_movers_crossing_the_way_are_given_way_not_run_beside(seed: int) -> None:
    from zenfleet.bench.families import movers

    # Before giving way, seed 0's robot turned ahead of the first mover and ran beside it
    # for 16 s, to the arena wall: paths 1.59 / 1.63 times the straight line, closest 0.142
    # / 0.105 m (seeds 0 / 1); giving way: 1.02 / 1.15, 0.305 / 0.301 m (2026-12-18).
    result = run_in_process(movers(seed), controller="paper")
    metrics = agent_metrics(result, shortest=_no_shortest)
    (m,) = [m for m in metrics if m.role == "robot"]
    assert m.success and m.contacts == 0, m
    assert m.straight_ratio is not None and m.straight_ratio <= 1.25, m
    assert m.min_clearance_m >= 0.25, m
    # The course given way on is held while it stays clear and nearly as cheap as the best:
    # re-chosen every tick, seed 1's robot weaved (1.01 turn flips per m; held: 0.40).
    assert m.oscillation_per_m <= 0.6, m


@pytest.mark.parametrize("dt", [0.05, 0.4, 0.8, 1.0])
def test_a_coarse_tick_still_reaches_the_goal(dt: float) -> None:
    # The schema takes dt up to 1 s; eq. 9's dt·D is capped at 1 (l0_motion.lyapunov_step),
    # without which the robot overshot its goal into the wall at 0.8 s.
    scenario = parse_scenario(
        f'name = "coarse"\n[world]\nsize = [10.0, 4.0]\ndt = {dt}\nduration = 60.0\n'
        '[[agents]]\nid = "a1"\nstart = [1.0, 2.0, 0.0]\ngoal = [9.0, 2.0]\n',
        source="coarse.toml",
    )
    (metrics,) = agent_metrics(run_in_process(scenario, controller="paper"), shortest=_no_shortest)
    assert metrics.success and metrics.contacts == 0, metrics
