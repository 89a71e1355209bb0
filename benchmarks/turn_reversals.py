"""What a run's turn flips are: each sign change of the commanded turn rate and the swing it
reverses (docs/benchmarks.md, "What `paper-stationary`'s turn flips are").

    .venv/bin/python benchmarks/turn_reversals.py SUITE CASE [SEED] [--controller NAME]...

Runs case CASE (a substring of its label) of bench suite SUITE in-process on each controller
(default ``paper`` and ``apf``) and prints, per agent with a goal, the sign changes of
ω = (v_R − v_L)/L counted as the bench counts them (|ω| > 0.05 rad/s), the path length, the
tick of each change and the swing it reverses: the smaller of the two peaks |ω| of the runs of
one sign either side of it; then the switches of the dominant behaviour (A > B or not, the
bench's chatter), and how many of them have A within 0.1 of 0.5 over the seven ticks round
them (the balance of eq. 26 while sliding past an obstacle).
"""

from __future__ import annotations

import argparse
import itertools
import sys

import numpy as np
import numpy.typing as npt

from zenfleet.bench.metrics import TURN_DEADBAND_RADPS
from zenfleet.bench.runner import run_in_process
from zenfleet.bench.suites import suite

FloatArray = npt.NDArray[np.float64]


def reversals(omega: FloatArray) -> list[tuple[int, float]]:
    """(tick, swing) of each sign change of ``omega`` (T,) outside the bench's dead band: the
    swing is the smaller of the largest |ω| of the run of ticks of one sign before it and of
    the run after it."""
    ticks = np.nonzero(np.abs(omega) > TURN_DEADBAND_RADPS)[0]
    signs = np.sign(omega[ticks])
    # Runs of one sign among the counted ticks: [start, end) into ``ticks``.
    edges = [0, *(np.nonzero(signs[1:] != signs[:-1])[0] + 1).tolist(), len(ticks)]
    peaks = [float(np.max(np.abs(omega[ticks[a:b]]))) for a, b in itertools.pairwise(edges)]
    return [(int(ticks[edges[i]]), min(peaks[i - 1], peaks[i])) for i in range(1, len(edges) - 1)]


def dominance_switches(weight: FloatArray) -> tuple[list[int], int]:
    """The ticks where A (``weight``, (T,)) crosses B = 1 − A, as the bench's chatter counts
    them (A > B or not), and how many of those have A within 0.1 of 0.5 from three ticks
    before to three after."""
    dominant = weight > 1.0 - weight
    ticks = (np.nonzero(dominant[1:] != dominant[:-1])[0] + 1).tolist()
    balanced = sum(
        1 for k in ticks if float(np.max(np.abs(weight[max(0, k - 3) : k + 4] - 0.5))) <= 0.1
    )
    return ticks, balanced


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite")
    parser.add_argument("case")
    parser.add_argument("seed", nargs="?", type=int, default=0)
    parser.add_argument("--controller", action="append", dest="controllers")
    args = parser.parse_args(argv)
    cases = [c for c in suite(args.suite) if args.case in c.label]
    if not cases:
        print(f"turn_reversals: no case matching {args.case!r} in suite {args.suite!r}")
        return 2
    for ctl in args.controllers or ["paper", "apf"]:
        result = run_in_process(cases[0].make(args.seed), controller=ctl, seed=args.seed)
        for trace in result.agents.values():
            if trace.goal is None:
                continue
            omega = (trace.wheels[:, 0] - trace.wheels[:, 1]) / trace.wheel_base_m
            path_m = float(np.sum(np.hypot(*np.diff(trace.poses[:, :2], axis=0).T)))
            found = reversals(omega)
            print(f"{cases[0].label} seed {args.seed} {ctl} {trace.id}: {len(found)} sign changes")
            print(f"  over {path_m:.2f} m ({len(found) / max(path_m, 1e-9):.2f} per m)")
            print("  ticks  " + ", ".join(str(t) for t, _ in found))
            print("  swings " + ", ".join(f"{s:.2f}" for _, s in found) + " rad/s")
            switches, balanced = dominance_switches(trace.arb[:, 0])
            print(f"  {len(switches)} dominance switches, {balanced} with A within 0.1 of 0.5")
            print("  ticks  " + ", ".join(str(t) for t in switches))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
