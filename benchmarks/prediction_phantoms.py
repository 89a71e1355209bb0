"""How often the echo tracker (`controllers.extensions.prediction`) "sees" motion, per family
and seed.

The tracker is off in `paper` since 2026-12-18 (this measurement is why); here it runs as
`paper` with the tracker switched back on (`PredictionParams()`'s horizons), registered for
this script only. Runs bench families in-process and counts, through a
wrapper around L1's call of the tracker (`controllers.extensions.prediction.predict`), every tracked
cluster's smoothed speed and the ticks in which mover points were predicted. In a scene with
no movers (clutter) every cluster classified as a mover is a phantom.

    .venv/bin/python benchmarks/prediction_phantoms.py [--family clutter] [--seeds 3]

Prints one line per family and seed: clusters tracked, the share faster than the tracker's
``min_speed_mps`` (a "mover"), the speed percentiles, ticks with predicted points / ticks.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
from collections.abc import Sequence
from typing import Any

from zenfleet.bench import families, runner
from zenfleet_agent.controllers import registry as controllers
from zenfleet_agent.controllers.contract import Platform
from zenfleet_agent.controllers.extensions.prediction import PredictionParams
from zenfleet_agent.controllers.paper import l1_avoidance
from zenfleet_agent.controllers.paper.controller import PaperController, PaperParams

WITH_TRACKER = "paper-echo-tracker"


def register_with_tracker() -> None:
    """``paper`` with the echo tracker on, under :data:`WITH_TRACKER` (bench-only, never in
    the CLI)."""
    base = PaperParams()
    chosen = dataclasses.replace(
        base, avoidance=dataclasses.replace(base.avoidance, prediction=PredictionParams())
    )

    def factory(platform: Platform) -> PaperController:
        return PaperController(platform, chosen, name="paper")

    controllers._FACTORIES[WITH_TRACKER] = factory
    controllers._USES_NEIGHBOURS = controllers._USES_NEIGHBOURS | {WITH_TRACKER}


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", action="append", help="bench family (default clutter, movers)")
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args(argv)
    names = args.family or ["clutter", "movers"]
    min_speed = PredictionParams().min_speed_mps
    speeds: list[float] = []
    ticks = [0, 0]  # ticks with predicted points, ticks
    original = getattr(l1_avoidance, "predict")  # the name L1 calls  # noqa: B009

    def counting(*call: Any, **kw: Any) -> Any:
        tracks, predicted = original(*call, **kw)
        speeds.extend(math.hypot(vx, vy) for vx, vy in tracks.velocities)
        ticks[0] += 1 if len(predicted) else 0
        ticks[1] += 1
        return tracks, predicted

    register_with_tracker()
    setattr(l1_avoidance, "predict", counting)  # measurement only  # noqa: B010
    try:
        for name in names:
            family = getattr(families, name, None)
            if family is None:
                print(f"unknown family {name!r}", file=sys.stderr)
                return 2
            for seed in range(args.seeds):
                speeds.clear()
                ticks[:] = [0, 0]
                runner.run_in_process(family(seed), controller=WITH_TRACKER)
                movers = sum(1 for s in speeds if s >= min_speed)
                share = movers / len(speeds) if speeds else 0.0
                print(
                    f"{name} seed {seed}: {len(speeds)} clusters, {share:.0%} >= {min_speed} m/s"
                    f" (median {statistics.median(speeds) if speeds else math.nan:.2f},"
                    f" p90 {_percentile(speeds, 0.9):.2f} m/s);"
                    f" predicted points in {ticks[0]}/{ticks[1]} ticks"
                )
    finally:
        setattr(l1_avoidance, "predict", original)  # noqa: B010
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
