"""Before/after of the world tick benchmark: this checkout against an older commit, interleaved.

    .venv/bin/python benchmarks/world_tick_ab.py --base <commit> [--rounds 3] [--quick]

Exports ``world/`` of ``--base`` (``git archive``) to a temporary folder and runs
``benchmarks/world_tick.py`` alternately with that tree and with this checkout first on
``PYTHONPATH`` (base, untuned, current, base, ...), so the variants see the same machine load
over the same minutes; "untuned" is this checkout with glibc malloc left alone
(``world_tick.py --allocator default``), "current" tuned as the world process runs. Prints
the median over the rounds of each variant's per-round medians (and minima), the ratios, and
the load averages seen. Everything else (numpy, IR-SIM, the
scenes in ``benchmarks/world_scenes.py``) is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def export_world(commit: str, folder: Path) -> Path:
    """``world/`` of ``commit`` unpacked under ``folder``; returns the package root."""
    archive = folder / "world.tar"
    with archive.open("wb") as out:
        subprocess.run(["git", "archive", commit, "world"], cwd=ROOT, stdout=out, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(folder, filter="data")
    return folder / "world"


def run_once(
    world_root: Path, out: Path, *, quick: bool, allocator: str = "tuned"
) -> dict[str, object]:
    cmd = [
        sys.executable,
        str(ROOT / "benchmarks" / "world_tick.py"),
        "--json",
        str(out),
        "--allocator",
        allocator,
    ]
    if quick:
        cmd.append("--quick")
    env = {**os.environ, "PYTHONPATH": str(world_root), "MPLBACKEND": "Agg"}
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    result: dict[str, object] = json.loads(out.read_text())
    return result


def summary(runs: list[dict[str, object]]) -> dict[str, float]:
    """Median over rounds of each number of interest."""
    values: dict[str, list[float]] = {}
    for run in runs:
        for row in run["tick"]:  # type: ignore[attr-defined]
            n = row["agents"]
            for key in ("tick_ms_median", "tick_ms_min", "with_packets_ms_median"):
                values.setdefault(f"N={n} {key}", []).append(row[key])
        compare = run["compare"]
        for key in ("zenfleet_ms_median", "zenfleet_ms_min", "irsim_ms_median", "ratio_median"):
            if key in compare:  # type: ignore[operator]
                values.setdefault(f"compare {key}", []).append(compare[key])  # type: ignore[index]
        values.setdefault("load", []).extend(run["load_avg_1min"])  # type: ignore[arg-type]
    return {k: statistics.median(v) for k, v in values.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", required=True, help="commit to compare against")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each variant")
    parser.add_argument("--quick", action="store_true", help="fewer ticks per run")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="world-ab-") as tmp:
        folder = Path(tmp)
        base_root = export_world(args.base, folder)
        # (world tree, allocator): the base runs as its tree can (a tree without
        # zenfleet_world.allocator stays untuned); "untuned" is this checkout with glibc
        # malloc left alone, separating the code's gain from the allocator's.
        variants = {
            "base": (base_root, "tuned"),
            "untuned": (ROOT / "world", "default"),
            "current": (ROOT / "world", "tuned"),
        }
        runs: dict[str, list[dict[str, object]]] = {name: [] for name in variants}
        for r in range(args.rounds):
            for name, (root, allocator) in variants.items():
                path = folder / f"{name}-{r}.json"
                runs[name].append(run_once(root, path, quick=args.quick, allocator=allocator))
                print(f"round {r + 1}/{args.rounds}: {name} done", flush=True)
    base, untuned, cur = (summary(runs[name]) for name in ("base", "untuned", "current"))
    print(
        f"{'median over rounds':42s} {'base':>10s} {'untuned':>10s} {'current':>10s} "
        f"{'base/untuned':>13s} {'base/current':>13s}"
    )
    for key in base:
        if key in cur and key in untuned:
            ratios = [base[key] / v[key] if v[key] else float("nan") for v in (untuned, cur)]
            print(
                f"{key:42s} {base[key]:10.2f} {untuned[key]:10.2f} {cur[key]:10.2f} "
                f"{ratios[0]:12.2f}x {ratios[1]:12.2f}x"
            )
    for name, variant in runs.items():
        ratios = [run["compare"].get("ratio_median") for run in variant]  # type: ignore[attr-defined]
        if all(isinstance(r, float) for r in ratios):
            shown = ", ".join(f"{r:.1f}" for r in ratios)
            print(f"IR-SIM ratio (by median) per round, {name}: {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
