"""Figures like the paper's (Fig. 6, 7): the scene, every agent's trajectory, and a metrics
table. matplotlib with the Agg backend (no display needed); PNG files."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.patches import Circle, Polygon

from zenfleet.bench.runner import RunResult
from zenfleet_world.scenario import CircleObstacle, PolygonObstacle, SegmentObstacle


def plot_run(result: RunResult, path: Path, *, title: str | None = None) -> Path:
    """Draw the scene and the trajectories of ``result`` into the PNG ``path``."""
    sc = result.scenario
    w, h = sc.world.size_m
    fig, ax = plt.subplots(figsize=(8, 8 * h / w + 0.6))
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
    for k, trace in enumerate(result.agents.values()):
        colour = f"C{k % 10}"
        style = "--" if not trace.oa_enabled else "-"
        ax.plot(trace.poses[:, 0], trace.poses[:, 1], style, color=colour, lw=1.5, label=trace.id)
        step = max(1, len(trace.poses) // 12)
        for x, y, _ in trace.poses[::step]:
            ax.add_patch(
                Circle((x, y), trace.radius_m, fill=False, color=colour, lw=0.6, alpha=0.6)
            )
        for tick, _ in trace.contacts[:20]:
            ax.plot(*trace.poses[tick + 1, :2], "x", color="red", ms=10, mew=2)
        ax.plot(*trace.start[:2], "o", color=colour)
        if trace.goal is not None:
            ax.plot(*trace.goal, "*", color=colour, ms=14)
    for k in range(result.movers.shape[1]):
        track = result.movers[:, k]
        ax.plot(track[:, 0], track[:, 1], ":", color="0.5", lw=1)
        ax.add_patch(
            Circle(
                (float(track[-1, 0]), float(track[-1, 1])),
                float(track[-1, 2]),
                color="0.6",
                alpha=0.5,
            )
        )
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or f"{sc.name} seed {result.seed} — {result.controller}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_table(
    rows: Sequence[dict[str, Any]], columns: Sequence[str], path: Path, *, title: str
) -> Path:
    """A metrics table (one row per dict, the given columns) as a PNG."""
    cells = [[_fmt(row.get(c)) for c in columns] for row in rows]
    fig, ax = plt.subplots(figsize=(min(20, 1.3 * len(columns) + 1), 0.35 * len(rows) + 1.2))
    ax.axis("off")
    table = ax.table(
        cellText=cells or [["—"] * len(columns)], colLabels=list(columns), loc="center"
    )
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    table.scale(1.0, 1.3)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)
