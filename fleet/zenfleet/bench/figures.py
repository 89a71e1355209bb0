"""The report figures of ``zenfleet bench --plots``: a summary chart over seeds, several
controllers overlaid on one scenario (matplotlib, Agg; PNG, SVG or PDF).

The per-run trajectory figure is :func:`zenfleet.bench.plots.plot_run`; the chart's numbers are
per seed (one value per run) so their spread gives the confidence intervals.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.lines import Line2D

from zenfleet.bench.metrics import AgentMetrics
from zenfleet.bench.plots import DPI, draw_scene, plot_run
from zenfleet.bench.runner import RunResult

PLOT_FORMATS: Final = ("png", "svg", "pdf")
# Two-sided 95 % Student t quantiles by degrees of freedom (1 … 30); beyond, the normal's.
_T95: Final = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class Estimate:
    """A mean over seeds and the half-width of its 95 % confidence interval (0 for one seed;
    None when no seed had a value)."""

    mean: float | None
    half_width: float
    seeds: int


def estimate(values: Sequence[float]) -> Estimate:
    """Mean and 95 % t-interval half-width of per-seed ``values``."""
    if not values:
        return Estimate(None, 0.0, 0)
    mean = statistics.fmean(values)
    if len(values) < 2:
        return Estimate(mean, 0.0, 1)
    t = _T95[len(values) - 2] if len(values) - 1 <= len(_T95) else 1.96
    return Estimate(mean, t * statistics.stdev(values) / math.sqrt(len(values)), len(values))


@dataclass(frozen=True, slots=True)
class SeedValues:
    """One run's robots in three numbers: the share that succeeded, the median time of those
    that did (None if none), and the smallest clearance of any."""

    success: float
    time_s: float | None
    clearance_m: float


def seed_values(metrics: Sequence[AgentMetrics]) -> SeedValues | None:
    """The numbers of one run (None without robots)."""
    robots = [m for m in metrics if m.role == "robot"]
    if not robots:
        return None
    times = [m.time_s for m in robots if m.success and m.time_s is not None]
    return SeedValues(
        success=sum(m.success for m in robots) / len(robots),
        time_s=statistics.median(times) if times else None,
        clearance_m=min(m.min_clearance_m for m in robots),
    )


#: (title, SeedValues attribute, axis label) of the summary chart's panels.
_PANELS: Final = (
    ("success", "success", "robots at their goal (share)"),
    ("time", "time_s", "median time to goal (s)"),
    ("clearance", "clearance_m", "closest approach (m)"),
)


def plot_summary(
    runs: dict[tuple[str, str], list[SeedValues]], path: Path, *, title: str = "bench summary"
) -> Path:
    """Grouped bars per case, one per controller, each with its 95 % interval over seeds."""
    cases = list(dict.fromkeys(case for case, _ in runs))
    controllers = list(dict.fromkeys(controller for _, controller in runs))
    width = 0.8 / max(1, len(controllers))
    fig, axes = plt.subplots(
        len(_PANELS), 1, figsize=(max(6.0, 1.4 * len(cases) + 2.5), 8.5), sharex=True
    )
    for ax, (name, attr, label) in zip(axes, _PANELS, strict=True):
        for k, controller in enumerate(controllers):
            xs, means, errors = [], [], []
            for i, case in enumerate(cases):
                values = [getattr(v, attr) for v in runs.get((case, controller), [])]
                est = estimate([v for v in values if v is not None])
                if est.mean is not None:
                    xs.append(i + (k - (len(controllers) - 1) / 2) * width)
                    means.append(est.mean)
                    errors.append(est.half_width)
            ax.bar(xs, means, width, yerr=errors, capsize=3, color=f"C{k % 10}", label=controller)
        ax.set_ylabel(label)
        ax.set_title(name, loc="left", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if attr == "success":
            ax.set_ylim(0, 1.05)
    axes[-1].set_xticks(range(len(cases)), cases, rotation=20, ha="right")
    seeds = max((len(v) for v in runs.values()), default=0)
    fig.suptitle(f"{title} (mean over {seeds} seeds, 95 % interval)", x=0.02, ha="left")
    # The legend outside the axes: it never covers a bar.
    fig.legend(
        *axes[0].get_legend_handles_labels(), loc="upper right", ncols=len(controllers), fontsize=8
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_overlay(results: dict[str, RunResult], path: Path, *, title: str) -> Path:
    """Several controllers' runs of one scenario on one scene: a colour per controller, the
    robots' paths solid and the non-reactive movers' dotted."""
    first = next(iter(results.values()))
    sc = first.scenario
    w, h = sc.world.size_m
    fig, ax = plt.subplots(figsize=(9, 9 * h / w + 0.8))
    draw_scene(ax, first)
    handles = []
    for k, (controller, result) in enumerate(results.items()):
        colour = f"C{k % 10}"
        for trace in result.agents.values():
            style = "-" if trace.oa_enabled else ":"
            ax.plot(trace.poses[:, 0], trace.poses[:, 1], style, color=colour, lw=1.4, alpha=0.85)
            for tick, _ in trace.contacts[:20]:
                ax.plot(*trace.poses[tick + 1, :2], "x", color=colour, ms=9, mew=2)
        handles.append(Line2D([], [], color=colour, lw=2, label=controller))
    for trace in first.agents.values():
        ax.plot(*trace.start[:2], "o", color="black", ms=4)
        if trace.goal is not None:
            ax.plot(*trace.goal, "*", color="black", ms=10)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


@dataclass
class Figures:
    """What ``bench --plots`` draws, gathered run by run: each case's first seed per
    controller (its trajectory figure, and the overlay when there are several controllers) and
    every run's numbers for the summary chart."""

    folder: Path
    fmt: str = "png"
    firsts: dict[str, dict[str, RunResult]] = field(default_factory=dict)
    numbers: dict[tuple[str, str], list[SeedValues]] = field(default_factory=dict)

    def add(
        self, case: str, controller: str, result: RunResult, metrics: Sequence[AgentMetrics]
    ) -> None:
        values = seed_values(metrics)
        if values is not None:
            self.numbers.setdefault((case, controller), []).append(values)
        self.firsts.setdefault(case, {}).setdefault(controller, result)

    def write(self) -> list[Path]:
        """Every figure, in order: per case and controller, the overlays, the summary."""
        paths = [
            plot_run(result, self.folder / f"{case}-{controller}.{self.fmt}")
            for case, by_controller in self.firsts.items()
            for controller, result in by_controller.items()
        ]
        for case, by_controller in self.firsts.items():
            if len(by_controller) > 1:
                title = f"{case} seed {next(iter(by_controller.values())).seed}: controllers"
                paths.append(
                    plot_overlay(
                        by_controller, self.folder / f"{case}-overlay.{self.fmt}", title=title
                    )
                )
        if self.numbers:
            paths.append(plot_summary(self.numbers, self.folder / f"summary.{self.fmt}"))
        return paths
