"""The numbers behind the report figures: intervals over seeds, the time-matched instants."""

from __future__ import annotations

import pytest

from zenfleet.bench.figures import estimate, seed_values
from zenfleet.bench.metrics import agent_metrics
from zenfleet.bench.plots import FOOTPRINTS, footprint_ticks, has_movers
from zenfleet.bench.runner import run_in_process
from zenfleet_world.scenario import load_scenario


def test_the_interval_is_students_t_over_the_seeds() -> None:
    est = estimate([1.0, 2.0, 3.0])
    assert est.mean == 2.0 and est.seeds == 3
    assert est.half_width == pytest.approx(4.303 * 1.0 / 3**0.5)  # t(0.975, 2 dof)
    assert estimate([5.0]).half_width == 0.0 and estimate([]).mean is None
    wide = estimate([float(i % 2) for i in range(100)])
    assert wide.half_width == pytest.approx(1.96 * 0.50251 / 10, rel=1e-3)


def test_one_runs_numbers_and_the_instants_shared_by_every_body() -> None:
    result = run_in_process(load_scenario("paper-moving"), controller="paper", max_ticks=200)
    values = seed_values(agent_metrics(result))
    assert values is not None and values.clearance_m > 0
    # The four non-reactive agents are movers: their footprints and S's are time-matched.
    assert has_movers(result)
    ticks = footprint_ticks(result)
    assert ticks[0] == 0 and ticks[-1] == result.ticks and len(ticks) == FOOTPRINTS + 1
    assert not has_movers(run_in_process(load_scenario("lanes"), controller="paper", max_ticks=5))
