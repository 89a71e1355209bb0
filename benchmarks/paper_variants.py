"""Side-by-side A/B of ``paper`` parameter variants on the bench families (issue 8 tuning).

    .venv/bin/python benchmarks/paper_variants.py FAMILIES SEEDS NAME=KEY:VALUE,... ...

FAMILIES is a comma list of bench suites (``corridor,gap``, ``families``, ``paper``); every
variant runs on seeds 0..SEEDS-1 of every case in one process, so rows are comparable. A KEY is
a field of ``PaperParams`` or, prefixed ``av_``, of ``AvoidanceParams`` (``op_``: of
``OpeningParams``, ``gw_``: of ``GiveWayParams``; the VALUE ``none`` is None); ``old=`` (no
keys) is the default controller. Printed per case and variant: success (within the goal tolerance at
some tick, zero contacts, within the scenario's duration — as ``zenfleet bench``), robots with
contact, the median turn-rate sign changes per metre (|ω| > 0.05 rad/s, as the bench), and the
minimum / median over the robots of each robot's minimum clearance (the bench's
``metrics.clearances``: static geometry, other bodies and movers), and the median path length
to the goal over the straight line of the successful robots.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import numpy as np

from zenfleet.bench.metrics import clearances
from zenfleet.bench.runner import run_in_process
from zenfleet.bench.suites import suite
from zenfleet_agent.controllers import registry as controllers
from zenfleet_agent.controllers.contract import Platform
from zenfleet_agent.controllers.paper.controller import PaperController, PaperParams


def params(overrides: dict[str, Any]) -> PaperParams:
    base = PaperParams()
    av = {k[3:]: v for k, v in overrides.items() if k.startswith("av_")}
    op = {k[3:]: v for k, v in overrides.items() if k.startswith("op_")}
    gw = {k[3:]: v for k, v in overrides.items() if k.startswith("gw_")}
    top = {k: v for k, v in overrides.items() if not k.startswith(("av_", "op_", "gw_"))}
    avoidance = dataclasses.replace(base.avoidance, **av)
    if op and base.openings is not None:
        top["openings"] = dataclasses.replace(base.openings, **op)
    if gw and base.give_way is not None:
        top["give_way"] = dataclasses.replace(base.give_way, **gw)
    return dataclasses.replace(base, avoidance=avoidance, **top)


def register(name: str, overrides: dict[str, float]) -> None:
    chosen = params(overrides)

    def factory(platform: Platform) -> Any:
        return PaperController(platform, chosen, name="paper")

    controllers._FACTORIES[name] = factory  # bench-only variant, never in the CLI
    # It hears the Layer-6 neighbours as paper does (the foresight and the mover shield).
    controllers._USES_NEIGHBOURS = controllers._USES_NEIGHBOURS | {name}


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__)
        return 2
    variants: list[str] = []
    for spec in argv[2:]:
        name, _, kv = spec.partition("=")
        overrides = {}
        for item in filter(None, kv.split(",")):
            key, value = item.split(":")
            overrides[key] = (
                None if value == "none" else int(value) if key.endswith("_ticks") else float(value)
            )
        register(name, overrides)
        variants.append(name)
    seeds = int(argv[1])
    for case in [c for f in argv[0].split(",") for c in suite(f)]:
        for name in variants:
            ok = n = contact = 0
            flips: list[float] = []
            gaps: list[float] = []
            ratios: list[float] = []
            for seed in range(seeds):
                result = run_in_process(case.make(seed), controller=name, seed=seed)
                clear = clearances(result)
                for t in result.agents.values():
                    if t.goal is None or not t.oa_enabled:
                        continue
                    n += 1
                    gaps.append(clear[t.id])
                    omega = (t.wheels[:, 0] - t.wheels[:, 1]) / t.wheel_base_m
                    path = float(np.sum(np.hypot(*np.diff(t.poses[:, :2], axis=0).T)))
                    signs = np.sign(omega[np.abs(omega) > 0.05])
                    flips.append(np.count_nonzero(signs[1:] != signs[:-1]) / max(path, 1e-9))
                    d = np.hypot(t.poses[:, 0] - t.goal[0], t.poses[:, 1] - t.goal[1])
                    reached = bool(np.any(d <= result.goal_tolerance_m + 1e-9))
                    ok += reached and not t.contacts
                    if reached and not t.contacts:
                        end = int(np.argmax(d <= result.goal_tolerance_m + 1e-9))
                        steps = np.diff(t.poses[: end + 1, :2], axis=0)
                        line = float(np.hypot(*(np.asarray(t.goal) - t.poses[0, :2])))
                        ratios.append(float(np.sum(np.hypot(*steps.T))) / max(line, 1e-9))
                    contact += bool(t.contacts)
            print(
                f"{case.label:16s} {name:8s} success {ok}/{n} contacts {contact} "
                f"flips/m median {float(np.median(flips)):.1f} "
                f"clearance min {min(gaps):.3f} median {float(np.median(gaps)):.3f} "
                f"path/line median {float(np.median(ratios)) if ratios else math.nan:.2f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
