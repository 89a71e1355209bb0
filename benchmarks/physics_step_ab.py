"""Physics step before/after on identical inputs, in one process.

    .venv/bin/python benchmarks/physics_step_ab.py --base <commit> [--ticks 30] [--reps 3]

Loads ``world/zenfleet_world/physics.py`` of ``--base`` (``git show``) as a second module next
to this checkout's, records the ``step_bodies`` inputs of ``WorldEngine`` runs (the N = 1000
and N = 100 tick scenes of ``world_scenes.tick_scene``, the IR-SIM compare scene of
``world_tick.py``; seeded random wheel commands as in ``world_tick.engine_ticker``, after 20
warm-up ticks), then, per recorded input, runs both functions alternately (the order flips
every repetition), checks that poses, contact flags and contact lists are the same bit for
bit, and times each call. Prints the median and mean step time per scene and variant, their
ratios and the load average.

Then a whole-tick A/B: two engines of the same scene ticked alternately (sense + step, as in
``world_tick.py``), one with the base ``step_bodies`` patched into the engine module, one
with the current one; their poses are compared after every tick.

Separate processes are not compared: on a shared box their difference is mostly noise. glibc
malloc is tuned as in the world process and ``world_tick.py`` (``--allocator default`` to
leave it alone).
``--cpu`` times with this thread's CPU time (``time.thread_time``) instead of the wall clock:
on a box shared with other busy processes it leaves out the time this process waits for a
core (which the wall clock charges to whichever variant was running).
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from world_scenes import tick_scene
from world_tick import zenfleet_compare_scenario

import zenfleet_world.engine as engine_module
from zenfleet_world import physics
from zenfleet_world.engine import WorldEngine
from zenfleet_world.scenario import Scenario

try:
    from zenfleet_world.allocator import tune_malloc
except ImportError:  # a world tree without it: nothing to tune
    tune_malloc = None

ROOT = Path(__file__).resolve().parent.parent
Call = tuple[tuple[Any, ...], dict[str, Any]]
#: The clock of the timings (``--cpu``: this thread's CPU time).
clock: Callable[[], float] = time.perf_counter


def base_module(commit: str, folder: Path) -> ModuleType:
    """``physics.py`` of ``commit`` imported as ``physics_base`` (its imports resolve to this
    checkout's other modules)."""
    source = subprocess.run(
        ["git", "show", f"{commit}:world/zenfleet_world/physics.py"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    path = folder / "physics_base.py"
    path.write_text(source, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("physics_base", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["physics_base"] = module
    spec.loader.exec_module(module)
    return module


def wheels_for(engine: WorldEngine, rng: np.random.Generator) -> dict[str, tuple[float, float]]:
    ids = engine.agent_ids
    wheels = rng.uniform(-0.1, 0.5, size=(len(ids), 2)).tolist()
    return dict(zip(ids, map(tuple, wheels), strict=True))


def record(scenario: Scenario, ticks: int, warmup: int = 20) -> tuple[Any, list[Call]]:
    """The geometry and the ``step_bodies`` arguments of ``ticks`` engine ticks."""
    calls: list[Call] = []
    original = engine_module.step_bodies

    def recording(*args: Any, **kwargs: Any) -> Any:
        calls.append(copy.deepcopy((args[1:], kwargs)))
        return original(*args, **kwargs)

    engine = WorldEngine(scenario)
    rng = np.random.default_rng(0)
    try:
        for k in range(warmup + ticks):
            engine.sense()
            engine_module.step_bodies = recording if k >= warmup else original
            engine.step(wheels_for(engine, rng))
    finally:
        engine_module.step_bodies = original
    return engine.geometry, calls


def same(a: Any, b: Any) -> bool:
    return bool(
        a.pose.tobytes() == b.pose.tobytes()
        and a.contact.tobytes() == b.contact.tobytes()
        and a.contacts == b.contacts
    )


def step_ab(
    variants: dict[str, Callable[..., Any]], geometry: Any, calls: list[Call], reps: int
) -> dict[str, list[float]]:
    """Per-call times (s) of each variant on the recorded calls, interleaved."""
    times: dict[str, list[float]] = {name: [] for name in variants}
    names = list(variants)
    for args, kwargs in calls:
        for rep in range(reps):
            results = {}
            for name in names if rep % 2 == 0 else names[::-1]:
                # A fresh copy of the proximity tables: they cache answers between calls.
                kw = dict(kwargs, near=copy.deepcopy(kwargs["near"]))
                t0 = clock()
                results[name] = variants[name](geometry, *args, **kw)
                times[name].append(clock() - t0)
            first, *others = results.values()
            if not all(same(first, other) for other in others):
                raise SystemExit("the variants disagree: not bit-identical")
    return times


def tick_ab(
    variants: dict[str, Callable[..., Any]], scenario: Scenario, ticks: int
) -> dict[str, list[float]]:
    """Whole-tick times (s) of one engine per variant, ticked alternately."""
    engines = {name: WorldEngine(scenario) for name in variants}
    rngs = {name: np.random.default_rng(0) for name in variants}
    times: dict[str, list[float]] = {name: [] for name in variants}
    names = list(variants)
    original = engine_module.step_bodies
    try:
        for k in range(ticks + 3):
            for name in names if k % 2 == 0 else names[::-1]:
                engine_module.step_bodies = variants[name]
                engine = engines[name]
                t0 = clock()
                engine.sense()
                engine.step(wheels_for(engine, rngs[name]))
                if k >= 3:
                    times[name].append(clock() - t0)
            poses = [e.poses() for e in engines.values()]
            if any(p != poses[0] for p in poses[1:]):
                raise SystemExit("the engines' poses differ: not bit-identical")
    finally:
        engine_module.step_bodies = original
    return times


def report(label: str, times: dict[str, list[float]]) -> None:
    base, current = times["base"], times["current"]
    mb, mc = statistics.median(base) * 1e3, statistics.median(current) * 1e3
    ab, ac = statistics.mean(base) * 1e3, statistics.mean(current) * 1e3
    print(
        f"  {label:28s} median {mb:7.3f} -> {mc:7.3f} ms ({mb / mc:4.2f}x)   "
        f"mean {ab:7.3f} -> {ac:7.3f} ms ({ab / ac:4.2f}x)",
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", required=True, help="commit whose physics.py is the base")
    parser.add_argument("--ticks", type=int, default=30, help="recorded steps per scene")
    parser.add_argument("--reps", type=int, default=3, help="runs of each variant per step")
    parser.add_argument("--cpu", action="store_true", help="time with thread CPU time")
    parser.add_argument(
        "--allocator",
        choices=("tuned", "default"),
        default="tuned",
        help="glibc malloc as the world process runs it (tuned, as world_tick.py) or untouched",
    )
    args = parser.parse_args(argv)
    tuned = tune_malloc() if tune_malloc is not None and args.allocator == "tuned" else False
    print(f"allocator: {'glibc malloc tuned' if tuned else 'default'}")
    global clock  # noqa: PLW0603 - one switch for the whole run
    clock = time.thread_time if args.cpu else time.perf_counter
    print(f"clock: {'thread CPU time' if args.cpu else 'wall clock'}")
    print(f"load average (1 min) at start: {os.getloadavg()[0]:.2f}")
    scenes = {
        "tick N=1000": tick_scene(1000),
        "tick N=100": tick_scene(100),
        "compare (100 robots)": zenfleet_compare_scenario(),
    }
    with tempfile.TemporaryDirectory(prefix="physics-ab-") as tmp:
        base = base_module(args.base, Path(tmp))
        variants = {"base": base.step_bodies, "current": physics.step_bodies}
        print(f"step_bodies, {args.ticks} recorded steps x {args.reps} runs each, base {args.base}")
        for label, scenario in scenes.items():
            geometry, calls = record(scenario, args.ticks)
            report(label, step_ab(variants, geometry, calls, args.reps))
        print(f"whole tick (sense + step), {args.ticks} ticks per engine, alternating")
        for label, scenario in scenes.items():
            report(label, tick_ab(variants, scenario, args.ticks))
    print(f"load average (1 min) at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
