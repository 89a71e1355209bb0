"""World tick time, and zenfleet vs IR-SIM side by side in one run.

    .venv/bin/python benchmarks/world_tick.py            # everything (IR-SIM if installed)
    .venv/bin/python benchmarks/world_tick.py --quick    # fewer ticks

Part 1 — tick time of the in-process world (``WorldEngine``) for N = 10, 100, 1000 agents, each
with 16 sensors x 3 rays (2 m range), among 500 obstacles (80 % circles, 12 % thin walls, 8 %
triangles) in a 60 x 60 m arena. A tick is what the world does per control period: every
sensor reading with faults (``ranges_flat``) plus one physics step with contacts, for random
wheel commands; "with packets" adds building every agent's reading (``sense()``), the last
step before encoding. Median and minimum over the ticks (on a shared machine the minimum is
the better estimate of the uncontended cost).

Part 2 — the same scene in both simulators: N = 100 differential-drive robots (radius 0.2 m)
with a 32-beam 360° range sensor (2 m), 30 circular obstacles (radius 0.4 m), 40 x 40 m,
dt = 0.05 s, collision mode "stop", identical start poses and obstacles. zenfleet: 32 sensors
x 1 ray of zero cone width; IR-SIM (PyPI ``ir-sim``, headless): ``lidar2d`` with 32 beams,
each robot driven by its ``dash`` behaviour toward a goal. Reported as robot-steps per second
and their ratio, by median and by minimum step time.

Both parts run with glibc malloc tuned as the world process runs it
(``zenfleet_world.allocator``; ``--allocator default`` leaves it untouched, to measure what the
tuning buys in alternating runs).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from world_scenes import tick_scene

from zenfleet_world.engine import WorldEngine
from zenfleet_world.scenario import Scenario, parse_scenario

try:
    from zenfleet_world.allocator import tune_malloc
except ImportError:  # an older world tree (world_tick_ab.py --base): nothing to tune
    tune_malloc = None

COMPARE_N = 100
COMPARE_BEAMS = 32
COMPARE_OBSTACLES = 30
COMPARE_SIZE = 40.0


def timings_ms(fn: Callable[[], object], ticks: int, warmup: int = 3) -> tuple[float, float]:
    """(median, min) wall time of ``fn`` in ms. On a shared, loaded machine the minimum is
    the closer estimate of the uncontended cost; both are reported."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(ticks):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(samples), 1000.0 * min(samples)


def engine_ticker(engine: WorldEngine, *, packets: bool) -> Callable[[], object]:
    rng = np.random.default_rng(0)
    ids = engine.agent_ids

    def tick() -> object:
        if packets:
            engine.sense()
        else:
            engine.ranges_flat()
        wheels = rng.uniform(-0.1, 0.5, size=(len(ids), 2)).tolist()
        return engine.step(dict(zip(ids, map(tuple, wheels), strict=True)))

    return tick


def part1(ticks: int) -> list[dict[str, float]]:
    rows = []
    for n in (10, 100, 1000):
        scenario = tick_scene(n)
        core, core_min = timings_ms(engine_ticker(WorldEngine(scenario), packets=False), ticks)
        full, full_min = timings_ms(engine_ticker(WorldEngine(scenario), packets=True), ticks)
        rows.append(
            {
                "agents": n,
                "tick_ms_median": core,
                "tick_ms_min": core_min,
                "with_packets_ms_median": full,
                "with_packets_ms_min": full_min,
            }
        )
        print(
            f"  N = {n:4d}: tick median {core:7.2f} ms (min {core_min:6.2f})   "
            f"with packets median {full:7.2f} ms (min {full_min:6.2f})",
            flush=True,
        )
    return rows


def compare_scene(seed: int = 5) -> tuple[list[list[float]], list[list[float]], list[list[float]]]:
    """Start poses, goals and obstacle centres shared by both simulators."""
    rng = np.random.default_rng(seed)
    obstacles: list[list[float]] = []
    while len(obstacles) < COMPARE_OBSTACLES:
        p = rng.uniform(2.0, COMPARE_SIZE - 2.0, 2)
        if all(math.dist(p, q) > 1.2 for q in obstacles):
            obstacles.append([float(p[0]), float(p[1])])
    starts: list[list[float]] = []
    while len(starts) < COMPARE_N:
        p = rng.uniform(1.0, COMPARE_SIZE - 1.0, 2)
        if all(math.dist(p, q[:2]) > 0.6 for q in starts) and all(
            math.dist(p, q) > 0.8 for q in obstacles
        ):
            starts.append([float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi))])
    goals = [[COMPARE_SIZE - s[0], COMPARE_SIZE - s[1], 0.0] for s in starts]
    return starts, goals, obstacles


def zenfleet_compare_scenario() -> Scenario:
    starts, _, obstacles = compare_scene()
    lines = [
        'name = "compare"',
        "[world]",
        f"size = [{COMPARE_SIZE}, {COMPARE_SIZE}]",
        "dt = 0.05",
        "[body]",
        "radius = 0.2",
        "[sensors]",
        f"count = {COMPARE_BEAMS}",
        "rays = 1",
        "range = 2.0",
        "fov_deg = 1e-9",
    ]
    for x, y in obstacles:
        lines += ["[[obstacles]]", 'type = "circle"', f"center = [{x}, {y}]", "radius = 0.4"]
    for i, (x, y, phi) in enumerate(starts):
        lines += ["[[agents]]", f'id = "r{i}"', f"start = [{x}, {y}, {phi}]"]
    return parse_scenario("\n".join(lines), source="compare.toml")


def irsim_yaml() -> str:
    starts, goals, obstacles = compare_scene()
    return f"""
world:
  height: {COMPARE_SIZE}
  width: {COMPARE_SIZE}
  step_time: 0.05
  sample_time: 0.05
  collision_mode: 'stop'
robot:
  - number: {COMPARE_N}
    distribution: {{name: 'manual'}}
    state: {json.dumps(starts)}
    goal: {json.dumps(goals)}
    kinematics: {{name: 'diff'}}
    shape: {{name: 'circle', radius: 0.2}}
    vel_max: [0.5, 1.0]
    behavior: {{name: 'dash'}}
    sensors:
      - name: 'lidar2d'
        range_min: 0
        range_max: 2.0
        angle_range: {2 * math.pi}
        number: {COMPARE_BEAMS}
obstacle:
  - number: {COMPARE_OBSTACLES}
    distribution: {{name: 'manual'}}
    state: {json.dumps([[x, y, 0.0] for x, y in obstacles])}
    shape: {{name: 'circle', radius: 0.4}}
"""


def part2(ticks: int) -> dict[str, object]:
    engine = WorldEngine(zenfleet_compare_scenario())
    ours_med, ours_min = timings_ms(engine_ticker(engine, packets=True), ticks)
    print(f"  zenfleet: median {ours_med:8.2f} ms/step (min {ours_min:7.2f})", flush=True)
    out: dict[str, object] = {"zenfleet_ms_median": ours_med, "zenfleet_ms_min": ours_min}
    try:
        import irsim  # type: ignore[import-untyped]
    except ImportError:
        print("  IR-SIM not installed (pip install 'zenfleet[bench]'): no comparison")
        return out
    folder = tempfile.mkdtemp(prefix="irsim-")
    path = os.path.join(folder, "compare.yaml")
    Path(path).write_text(irsim_yaml(), encoding="utf-8")
    env = irsim.make(path, display=False, disable_all_plot=True, log_level="ERROR", seed=1)
    assert len(env.robot_list) == COMPARE_N and len(env.obstacle_list) == COMPARE_OBSTACLES
    theirs_med, theirs_min = timings_ms(env.step, max(5, ticks // 2))
    print(f"  IR-SIM {irsim.__version__}: median {theirs_med:8.2f} ms/step (min {theirs_min:7.2f})")
    for label, ours, theirs in (("median", ours_med, theirs_med), ("min", ours_min, theirs_min)):
        rate_ours = COMPARE_N / (ours / 1000.0)
        rate_theirs = COMPARE_N / (theirs / 1000.0)
        print(
            f"  robot-steps/s by {label}: zenfleet {rate_ours:9.0f}, IR-SIM {rate_theirs:7.0f}, "
            f"ratio {rate_ours / rate_theirs:5.1f}x",
            flush=True,
        )
        out[f"ratio_{label}"] = rate_ours / rate_theirs
    out.update(
        {
            "irsim_version": irsim.__version__,
            "irsim_ms_median": theirs_med,
            "irsim_ms_min": theirs_min,
        }
    )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer ticks")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument(
        "--allocator",
        choices=("tuned", "default"),
        default="tuned",
        help="glibc malloc as the world process runs it (tuned, the default) or untouched; "
        "IR-SIM runs in the same process, so it gets the same allocator",
    )
    args = parser.parse_args(argv)
    ticks = 10 if args.quick else 40
    tuned = tune_malloc() if tune_malloc is not None and args.allocator == "tuned" else False
    load_start = os.getloadavg()[0]
    print(f"load average (1 min) at start: {load_start:.2f}")
    print(f"allocator: {'glibc malloc tuned' if tuned else 'default'}")
    print(f"world tick: 16 sensors x 3 rays, 500 obstacles ({ticks} ticks)")
    rows = part1(ticks)
    print(
        f"zenfleet vs IR-SIM: {COMPARE_N} robots, {COMPARE_BEAMS} beams, "
        f"{COMPARE_OBSTACLES} circles"
    )
    compare = part2(ticks)
    load_end = os.getloadavg()[0]
    print(f"load average (1 min) at end: {load_end:.2f}")
    if args.json:
        result = {
            "tick": rows,
            "compare": compare,
            "load_avg_1min": [load_start, load_end],
            "malloc_tuned": tuned,
        }
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
