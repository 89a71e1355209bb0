"""Figures like the paper's (Fig. 6, 7): the scene and every agent's trajectory, drawn with
matplotlib's Agg backend (no display needed) into PNG, SVG or PDF (by the file's suffix).

Where something else moves — scripted movers, or agents with avoidance off (the paper's
non-reactive "moving obstacles") — the footprints are time-matched: every body and every mover
is drawn at the same instants, coloured by the time, so the figure shows who was where when.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.patches import Circle, Polygon

from zenfleet.bench.runner import RunResult
from zenfleet_world.scenario import CircleObstacle, PolygonObstacle, SegmentObstacle

#: Resolution of the raster figures (PNG); SVG and PDF are vector.
DPI: Final = 150
#: About how many footprints are drawn along a trajectory.
FOOTPRINTS: Final = 12
TIME_COLORMAP: Final = "viridis"


def draw_scene(ax: Axes, result: RunResult) -> None:
    """The arena, its obstacles and the movers' tracks, with metres on the axes."""
    sc = result.scenario
    w, h = sc.world.size_m
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="black", lw=2)
    for obstacle in sc.obstacles:
        if isinstance(obstacle, CircleObstacle):
            ax.add_patch(Circle(obstacle.center, obstacle.radius_m, color="0.45"))
        elif isinstance(obstacle, SegmentObstacle):
            xs, ys = zip(obstacle.start, obstacle.end, strict=True)
            ax.plot(xs, ys, color="0.3", lw=3)
        elif isinstance(obstacle, PolygonObstacle):
            ax.add_patch(Polygon(obstacle.points, closed=True, color="0.45"))
    for k in range(result.movers.shape[1]):
        track = result.movers[:, k]
        ax.plot(track[:, 0], track[:, 1], ":", color="0.5", lw=1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def has_movers(result: RunResult) -> bool:
    """Scripted movers, or agents that do not avoid (non-reactive moving obstacles)."""
    return result.movers.shape[1] > 0 or any(not t.oa_enabled for t in result.agents.values())


def footprint_ticks(result: RunResult) -> np.ndarray:
    """The instants (ticks) footprints are drawn at: evenly spaced, the first and the last."""
    return np.unique(np.linspace(0, result.ticks, FOOTPRINTS + 1).round().astype(int))


def _time_matched_footprints(ax: Axes, result: RunResult) -> ScalarMappable:
    ticks = footprint_ticks(result)
    norm = Normalize(0.0, max(result.ticks * result.dt_s, 1e-9))
    cmap = plt.get_cmap(TIME_COLORMAP)
    for tick in ticks:
        colour = cmap(norm(tick * result.dt_s))
        for trace in result.agents.values():
            x, y, _ = trace.poses[min(tick, len(trace.poses) - 1)]
            ax.add_patch(Circle((x, y), trace.radius_m, fill=False, color=colour, lw=1.0))
        for x, y, r in result.movers[min(tick, len(result.movers) - 1)]:
            ax.add_patch(Circle((x, y), r, color=colour, alpha=0.35, lw=0))
    return ScalarMappable(norm=norm, cmap=cmap)


def plot_run(result: RunResult, path: Path, *, title: str | None = None) -> Path:
    """Draw the scene and the trajectories of ``result`` into ``path`` (its suffix names the
    format: .png, .svg or .pdf)."""
    sc = result.scenario
    w, h = sc.world.size_m
    fig, ax = plt.subplots(figsize=(9, 9 * h / w + 0.8))
    draw_scene(ax, result)
    matched = has_movers(result)
    for k, trace in enumerate(result.agents.values()):
        colour = f"C{k % 10}"
        style = "--" if not trace.oa_enabled else "-"
        ax.plot(trace.poses[:, 0], trace.poses[:, 1], style, color=colour, lw=1.5, label=trace.id)
        if not matched:
            step = max(1, len(trace.poses) // FOOTPRINTS)
            for x, y, _ in trace.poses[::step]:
                ax.add_patch(
                    Circle((x, y), trace.radius_m, fill=False, color=colour, lw=0.6, alpha=0.6)
                )
        for tick, _ in trace.contacts[:20]:
            ax.plot(*trace.poses[tick + 1, :2], "x", color="red", ms=10, mew=2)
        ax.plot(*trace.start[:2], "o", color=colour)
        if trace.goal is not None:
            ax.plot(*trace.goal, "*", color=colour, ms=14)
    if matched:
        times = _time_matched_footprints(ax, result)
        fig.colorbar(times, ax=ax, shrink=0.8, label="t (s): footprints at the same instants")
    # Outside the axes: a legend inside covers paths.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0) if not matched else (1.25, 1.0))
    ax.set_title(title or f"{sc.name} seed {result.seed} — {result.controller}")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
