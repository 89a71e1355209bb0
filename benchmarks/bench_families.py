"""The controller benchmark: every family and the paper scenarios, every
controller, side by side in one run; writes the bench JSON (docs/design.md §6) and prints summaries.

    .venv/bin/python benchmarks/bench_families.py --out benchmarks/results/families.json

Seeds per (case, controller): 100 seeds of random clutter for the default controller, fewer
for the baselines and the other families (a full sweep on one core takes about half an hour).
The current results, with this command, are in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from zenfleet.bench.cli import SUMMARY_COLUMNS, summarize
from zenfleet.bench.metrics import AgentMetrics, agent_metrics, run_record
from zenfleet.bench.runner import run_in_process
from zenfleet.bench.suites import Case, suite
from zenfleet_agent.controllers.registry import controller_names

#: (controller, case label prefix or "*") -> seeds
PLAN: list[tuple[str, str, int]] = [
    ("paper", "paper-", 1),  # no sensor noise in the paper scenarios: every seed is the same run
    ("paper", "circle", 20),
    ("paper", "*", 5),
    ("paper-static", "paper-", 1),
    ("paper-static", "circle", 20),
    ("paper-static", "*", 5),
    ("apf", "paper-", 1),
    ("apf", "clutter", 10),
    ("apf", "*", 3),
    ("orca", "paper-", 1),
    ("orca", "*", 3),
    ("straight", "paper-", 1),
    ("straight", "*", 2),
    # The issue's >= 100-seed targets (clutter; four movers), and the families where both
    # paper and apf succeed on few seeds, on the same 100 seeds for both, last; "-100" is
    # dropped.
    ("paper-100", "clutter", 100),
    ("paper-100", "movers", 100),
    ("paper-100", "crossing", 100),
    ("paper-100", "swap", 100),
    ("apf-100", "clutter", 100),
    ("apf-100", "movers", 100),
    ("apf-100", "crossing", 100),
    ("apf-100", "swap", 100),
]


def seeds_for(controller: str, label: str, scale: float) -> int:
    for name, prefix, seeds in PLAN:
        if name == controller and (prefix == "*" or label.startswith(prefix)):
            return max(1, round(seeds * scale))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every seed count")
    parser.add_argument("--controller", action="append", default=[])
    args = parser.parse_args()
    cases: list[Case] = suite("all")
    controllers = args.controller or [
        c for c in dict.fromkeys(p[0] for p in PLAN) if c in controller_names()
    ]
    runs: list[dict[str, Any]] = []
    summary: list[dict[str, Any]] = []
    for controller in controllers:
        for case in cases:
            n = seeds_for(controller, case.label, args.scale)
            if not n:
                continue
            started = time.perf_counter()
            collected: list[AgentMetrics] = []
            real = controller.removesuffix("-100")
            for seed in range(n):
                result = run_in_process(case.make(seed), controller=real, seed=seed)
                metrics = agent_metrics(result)
                collected += metrics
                runs.append(run_record(result, metrics, scenario_name=case.label))
            row = summarize(case.label, real, collected)
            row["seeds"] = n
            row["wall_s"] = round(time.perf_counter() - started, 1)
            summary.append(row)
            print(
                " ".join(f"{k}={row[k]}" for k in (*SUMMARY_COLUMNS, "seeds", "wall_s")), flush=True
            )
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps({"runs": runs, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
