"""Median time of one controller step with 16 range sensors (issue 8 target: <= 50 µs for
``paper``), every controller side by side in one run.

    .venv/bin/pytest benchmarks/controller_step.py --benchmark-only -p no:cacheprovider
    .venv/bin/python benchmarks/controller_step.py               # timeit, prints medians
    .venv/bin/python benchmarks/controller_step.py --base REV    # also REV's paper controllers
    .venv/bin/python benchmarks/controller_step.py --breakdown   # paper's step, part by part

The observation is a robot in clutter: obstacles in range on several sensors, a goal ahead,
so every layer (L0, L1, L2, arbitration) does its full work. It has no Layer-6 neighbours, so
neither the foresight nor the mover shield adds points or checks here.

``--base REV`` (or ``ZENFLEET_BENCH_BASE=REV`` for the pytest variant) loads ``paper.py`` and
``paper_layers/`` of git revision REV into a temporary package and times its ``paper`` and
``paper-static`` next to the current ones, interleaved in the same run (before/after on the
same machine load). Both are checked to give the same output on the benchmark observation.
(The base runs pure Python unless its ``_l1_kernel.c`` is the current one: then it runs the
kernel built from it, copied into the temporary package; ``--base-kernel`` copies the current
build whatever REV's source, for a base whose kernel functions are unchanged.)

``--reference`` also times the current ``paper`` and ``paper-static`` on the pure-Python
references instead of the compiled kernel (``paper_layers/_l1_kernel.c``: since 2026-12-18 it
serves L0, L1, L2 and the arbitration, all switched by ``compiled.KERNEL``), interleaved,
and checks their outputs equal.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import timeit
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from zenfleet_agent.paper_layers import (
    compiled,
    give_way,
    l0_motion,
    l1_avoidance,
    l2_goal,
    openings,
)

from zenfleet_agent.comms.neighbours import Neighbour
from zenfleet_agent.controllers.contract import Controller, Observation, Platform
from zenfleet_agent.controllers.extensions.prediction import PredictionParams, predict
from zenfleet_agent.controllers.paper.controller import PaperController, static_params
from zenfleet_agent.controllers.registry import controller_names, make_controller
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
REPO = Path(__file__).resolve().parents[1]
KERNEL_SOURCE = REPO / "agent" / "zenfleet_agent" / "paper_layers" / "_l1_kernel.c"
BASE_PACKAGE = "zf_base_paper"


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


#: Four non-yielding movers crossing the robot's way (the ``movers`` family's layout, relative
#: to the benchmark pose): the straight course meets the first, so the robot gives way.
MOVERS = tuple(
    Neighbour(f"m{k}", 2.0 + dx, 3.0 + dy, 0.0, vy, 0.2, False)
    for k, (dx, dy, vy) in enumerate(
        ((1.6, -1.3, 0.3), (3.0, 1.5, -0.3), (4.5, -2.0, 0.3), (6.0, 2.0, -0.3))
    )
)


def among_movers(tick: int) -> Observation:
    return dataclasses.replace(observation(tick), neighbours=MOVERS)


def warmed(
    controller: Controller[Any], seen: Callable[[int], Observation] = observation
) -> tuple[Callable[[], Any], Any]:
    """A call of one step on a warm state (memories and tracks filled), and its output."""
    state = controller.initial_state()
    for k in range(20):
        state, _ = controller.step(state, seen(k))
    obs = seen(21)
    return (lambda: controller.step(state, obs)), controller.step(state, obs)[1]


def stepper(name: str) -> Callable[[], Any]:
    return warmed(make_controller(name, PLATFORM))[0]


def base_controllers(rev: str, *, current_kernel: bool = False) -> dict[str, Controller[Any]]:
    """``paper`` and ``paper-static`` as they were at git revision ``rev`` (with the current
    build of the kernel if ``current_kernel``, else only if ``rev``'s source is the current)."""
    root = Path(tempfile.mkdtemp(prefix="zenfleet-bench-base-")) / BASE_PACKAGE
    (root / "paper_layers").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    listing = subprocess.run(
        ["git", "ls-tree", "--name-only", rev, "agent/zenfleet_agent/paper_layers/"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    sources: dict[Path, str] = {}
    for path in ["agent/zenfleet_agent/controllers/paper/controller.py", *listing]:
        text = subprocess.run(
            ["git", "show", f"{rev}:{path}"], cwd=REPO, check=True, capture_output=True, text=True
        ).stdout
        sources[REPO / path] = text
        text = text.replace("zenfleet_agent.paper_layers", f"{BASE_PACKAGE}.paper_layers")
        text = text.replace(
            "zenfleet_agent.controllers.paper.controller ", f"{BASE_PACKAGE}.paper "
        )
        (root / path.removeprefix("agent/zenfleet_agent/")).write_text(text)
    kernel = compiled.KERNEL
    built = Path(kernel.__file__) if kernel is not None and kernel.__file__ else None
    same_source = sources.get(KERNEL_SOURCE) == KERNEL_SOURCE.read_text()
    if built is not None and (same_source or current_kernel):
        # The base runs the kernel built from its source (or the current one, on request).
        shutil.copy(built, root / "paper_layers" / built.name)
    sys.path.insert(0, str(root.parent))
    paper = importlib.import_module(f"{BASE_PACKAGE}.paper")
    return {
        f"paper@{rev}": paper.PaperController(PLATFORM),
        f"paper-static@{rev}": paper.PaperController(
            PLATFORM, paper.static_params(), name="paper-static"
        ),
    }


def on_reference(call: Callable[[], Any]) -> Callable[[], Any]:
    """``call`` with the pure-Python references instead of the compiled kernel (every layer
    it serves: ``compiled.KERNEL`` is the one switch)."""

    def run() -> Any:
        kernel, compiled.KERNEL = compiled.KERNEL, None
        try:
            return call()
        finally:
            compiled.KERNEL = kernel

    return run


def breakdown(repeat: int) -> dict[str, tuple[float, float]]:
    """Median and least µs of the parts of one ``paper`` step on the benchmark observation."""
    controller = PaperController(PLATFORM)
    state = controller.initial_state()
    for k in range(20):
        state, _ = controller.step(state, observation(k))
    obs = observation(21)
    p, pose = controller.params, obs.pose
    angles = [float(a) for a in ANGLES]
    ring = l1_avoidance.ring_points(RANGES.tolist(), angles, pose=pose, radius_m=0.2, range_m=2.0)
    static = static_params().avoidance
    blind = Observation(
        **{**{f: getattr(obs, f) for f in obs.__slots__}, "enables": Enables(oa=False)}
    )

    def l1(params: Any) -> Callable[[], Any]:
        return lambda: l1_avoidance.avoidance_step(
            state.avoidance,
            ring=ring,
            pose=pose,
            radius_m=0.2,
            goal_bearing_rad=0.0,
            goal_distance_m=7.0,
            dt_s=0.05,
            params=params,
        )

    x, y, phi = pose
    centre, rot = complex(x, y), complex(math.cos(phi), -math.sin(phi))
    memory, _ = l1_avoidance.remember(state.avoidance, ring, p.avoidance.memory_ticks)
    _, predicted = predict(state.avoidance.tracks, ring, dt_s=0.05, params=p.avoidance.prediction)
    points = [q for slot in memory for q in slot] + predicted  # what paper's loop sees
    a = p.avoidance
    half = 0.2 + a.lateral_margin_m
    scan_args = (
        *(points, centre, rot, 0.2, -0.2, -0.05, 0.2 + 0.5 * a.lateral_margin_m, half),
        *(a.lateral_fade_m, half + a.lateral_fade_m * (1.0 + 1e-6), a.influence_m),
        *(a.influence_m - a.near_m, a.floor_m, a.min_distance_m, a.centre_m),
        *(max(a.floor_m, a.centre_m), 7.2, -a.k_rep, a.lateral_fade_per_m),
    )
    kernel = compiled.KERNEL
    assert p.openings is not None
    geometry = openings.ring_geometry(angles, fov_rad=PLATFORM.sensor_fov_rad, params=p.openings)

    def footprints_call() -> Any:
        assert p.openings is not None
        return openings.footprints(
            RANGES.tolist(),
            ring=ring,
            geometry=geometry,
            pose=pose,
            radius_m=0.2,
            range_m=2.0,
            params=p.openings,
        )

    found = footprints_call()

    def merge_call() -> Any:
        assert p.openings is not None
        merged = openings.OpeningState()
        for footprint in found:
            merged = openings.merge(merged, footprint, p.openings)
        return merged

    def ring_call() -> Any:
        return l1_avoidance.ring_points(
            RANGES.tolist(), angles, pose=pose, radius_m=0.2, range_m=2.0
        )

    assert p.give_way is not None
    plan = give_way.give_way_plan(p.give_way)
    movers_step, _ = warmed(PaperController(PLATFORM), among_movers)

    def give_way_call() -> Any:
        assert p.give_way is not None
        return give_way.give_way(
            MOVERS,
            x_m=x,
            y_m=y,
            goal=(9.0, 3.0),
            speed_mps=0.4,
            radius_m=0.2,
            side=0,
            plan=plan,
            params=p.give_way,
        )

    parts: dict[str, Callable[[], Any]] = {
        "whole step": lambda: controller.step(state, obs),
        "whole step among 4 crossing movers (giving way)": movers_step,
        "give_way, 4 movers, in conflict": give_way_call,
        "whole step, pure-Python references": on_reference(lambda: controller.step(state, obs)),
        "step with oa disabled (no L1)": lambda: controller.step(state, blind),
        "L1 ring_points": ring_call,
        "L1 ring_points, pure-Python reference": on_reference(ring_call),
        f"L1 per-point loop ({len(points)} points), reference": lambda: l1_avoidance.scan_points(
            *scan_args
        ),
        f"openings footprints ({len(found)} found)": footprints_call,
        "openings footprints, pure-Python reference": on_reference(footprints_call),
        f"openings merge of the {len(found)}": merge_call,
        "L1 avoidance_step": l1(p.avoidance),
        "L1 avoidance_step of paper-static": l1(static),
        # The echo tracker is off in paper (horizons ()); timed with its own defaults.
        "L1 echo tracker (predict, off)": lambda: predict(
            state.avoidance.tracks, ring, dt_s=0.05, params=PredictionParams()
        ),
        "L2 goal_step": lambda: l2_goal.goal_step(
            state.goal, pose=pose, goal=(9.0, 3.0), dt_s=0.05, params=p.goal
        ),
        "L0 motion_step": lambda: l0_motion.motion_step(
            state.motion or l0_motion.initial_motion_state(2.0, 3.0),
            pose=pose,
            applied_wheels_mps=(0.35, 0.3),
            v_ref_mps=0.3,
            phi_ref_rad=0.2,
            wheel_base_m=0.3,
            dt_s=0.05,
            params=p.motion,
        ),
    }
    if kernel is not None:
        parts[f"L1 per-point loop ({len(points)} points), kernel"] = lambda: kernel.scan(*scan_args)
    runs: dict[str, list[float]] = {name: [] for name in parts}
    for _ in range(repeat):
        for name, call in parts.items():
            runs[name].append(min(timeit.repeat(call, number=200, repeat=1)) / 200)
    return {name: (statistics.median(t) * 1e6, min(t) * 1e6) for name, t in runs.items()}


def test_paper_step(benchmark: Any) -> None:
    benchmark(stepper("paper"))


def test_paper_step_among_movers(benchmark: Any) -> None:
    benchmark(warmed(make_controller("paper", PLATFORM), among_movers)[0])


def test_paper_static_step(benchmark: Any) -> None:
    benchmark(stepper("paper-static"))


def test_apf_step(benchmark: Any) -> None:
    benchmark(stepper("apf"))


def test_straight_step(benchmark: Any) -> None:
    benchmark(stepper("straight"))


BASE = os.environ.get("ZENFLEET_BENCH_BASE")


@pytest.mark.skipif(BASE is None, reason="set ZENFLEET_BENCH_BASE=REV to time REV's paper")
@pytest.mark.parametrize("variant", ["paper", "paper-static"])
def test_base_step(benchmark: Any, variant: str) -> None:
    assert BASE is not None
    benchmark(warmed(base_controllers(BASE)[f"{variant}@{BASE}"])[0])


def load_average() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", metavar="REV", help="also time REV's paper controllers")
    parser.add_argument(
        "--reference", action="store_true", help="also time paper on the pure-Python references"
    )
    parser.add_argument(
        "--base-kernel",
        action="store_true",
        help="run REV on the current kernel build even if REV's _l1_kernel.c differs (valid"
        " when the functions REV calls are unchanged)",
    )
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--breakdown", action="store_true", help="time paper's parts instead")
    args = parser.parse_args()
    if args.breakdown:
        parts = breakdown(args.repeat)
        print(f"median of {args.repeat} runs of 200 calls; load average {load_average()}")
        print(f"compiled L1 kernel: {'built' if compiled.KERNEL else 'NOT built'}")
        for name, (median, least) in parts.items():
            print(f"{name:40s} median {median:8.1f} µs (least disturbed run {least:6.1f})")
        return 0
    kernel = "built" if compiled.KERNEL is not None else "NOT built (pure Python)"
    print(f"compiled L1 kernel: {kernel}")
    calls = {name: warmed(make_controller(name, PLATFORM)) for name in controller_names()}
    if args.reference:
        for name in ("paper", "paper-static"):
            call, out = on_reference(partial(warmed, make_controller(name, PLATFORM)))()
            same = "identical" if out == calls[name][1] else "DIFFERENT"
            print(f"{name} on the pure-Python references: output {same} to the kernel's")
            calls[f"{name} (pure-Python)"] = (on_reference(call), out)
    if args.base:
        controllers = base_controllers(args.base, current_kernel=args.base_kernel)
        base = {name: warmed(c) for name, c in controllers.items()}
        # The switch is paper_layers/compiled.py's since 2026-12-18; older revisions kept it
        # in l1_avoidance.
        switch = (
            sys.modules.get(f"{BASE_PACKAGE}.paper_layers.compiled")
            or sys.modules[f"{BASE_PACKAGE}.paper_layers.l1_avoidance"]
        )
        in_use = getattr(switch, "KERNEL", None) is not None
        print(f"{args.base}: compiled L1 kernel {'in use' if in_use else 'NOT in use'}")
        for name, (_, out) in base.items():
            now = calls[name.split("@")[0]][1]
            same = "identical" if out == now else "DIFFERENT"
            print(f"{name}: output on the benchmark observation {same} to the current one")
        calls.update(base)
    runs: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(args.repeat):  # interleaved: every variant sees the same load
        for name, (call, _) in calls.items():
            runs[name].append(min(timeit.repeat(call, number=200, repeat=1)) / 200)
    print(f"median of {args.repeat} runs of 200 steps; load average {load_average()}")
    for name, times in runs.items():
        median, least = statistics.median(times) * 1e6, min(times) * 1e6
        print(f"{name:30s} median {median:8.1f} µs per step (least disturbed run {least:6.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
