"""The scenario loader's self-crossing check: the broad phase on edge boxes against every pair.

    .venv/bin/python benchmarks/polygon_check.py [--points 4096] [--rounds 7]

Times :func:`zenfleet_world.polygons.self_crossing` and, interleaved round by round on the
same polygons, the check it replaced (all n² edge pairs through the orientation tests, rows in
blocks of 256: ``all_pairs`` below, kept here as the baseline). The polygons are a valid
4096-point star (random radii, sorted angles) and circle, which both variants must scan
whole. Prints each variant's median and minimum and the ratio of the medians.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from zenfleet_world.polygons import self_crossing

Points = Sequence[tuple[float, float]]


def all_pairs(points: Points) -> tuple[int, int] | None:
    """The first self-crossing edge pair, every pair tested (commit bd566f6's check)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = len(p)
    s = p[:, 0] + 1j * p[:, 1]
    e = np.roll(s, -1)
    index = np.arange(n)

    def turn(
        a: npt.NDArray[np.complex128], b: npt.NDArray[np.complex128], c: npt.NDArray[np.complex128]
    ) -> npt.NDArray[np.float64]:
        return np.sign(((b - a).conj() * (c - a)).imag)

    for start in range(0, n, 256):
        rows = slice(start, min(n, start + 256))
        a, b = s[rows, None], e[rows, None]
        boxes = np.ones((len(index[rows]), n), dtype=bool)
        for part in (np.real, np.imag):
            lo, hi = np.minimum(part(a), part(b)), np.maximum(part(a), part(b))
            boxes &= (lo <= np.maximum(part(s), part(e))) & (np.minimum(part(s), part(e)) <= hi)
        i = index[rows, None]
        apart = (index[None, :] > i + 1) & ~((i == 0) & (index[None, :] == n - 1))
        meet = (turn(a, b, s) * turn(a, b, e) <= 0) & (turn(s, e, a) * turn(s, e, b) <= 0)
        hits = np.argwhere(meet & boxes & apart)
        if len(hits):
            return int(start + hits[0][0]), int(hits[0][1])
    return None


def polygons(n: int) -> dict[str, list[tuple[float, float]]]:
    rng = np.random.default_rng(0)
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
    radii = rng.uniform(0.5, 1.0, n)
    circle = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return {
        "star": [
            (float(r * math.cos(a)), float(r * math.sin(a)))
            for r, a in zip(radii, angles, strict=True)
        ],
        "circle": [(math.cos(a), math.sin(a)) for a in circle],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    variants: dict[str, Callable[[Points], tuple[int, int] | None]] = {
        "all pairs": all_pairs,
        "broad phase": self_crossing,
    }
    for name, points in polygons(args.points).items():
        assert all_pairs(points) is None and self_crossing(points) is None, name
        times: dict[str, list[float]] = {v: [] for v in variants}
        for _ in range(args.rounds):
            for variant, check in variants.items():
                started = time.perf_counter()
                check(points)
                times[variant].append(time.perf_counter() - started)
        medians = {v: statistics.median(t) for v, t in times.items()}
        for variant, t in times.items():
            print(f"{name:7s} {variant:12s} median {medians[variant]:.3f} s  min {min(t):.3f} s")
        ratio = medians["all pairs"] / medians["broad phase"]
        print(f"{name:7s} ratio all pairs / broad phase: {ratio:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
