"""Per-agent metrics of a run (docs/design.md §6 JSON, extended).

For every agent: ``success`` (within the goal tolerance at some tick, zero contacts, before
the run's end), ``contacts`` (contact events it was part of), ``time_s`` (first tick within
tolerance × dt; None unless success), ``path_m`` (length driven until then, or in all),
``straight_m`` (start to goal), ``shortest_m`` (grid A* on the inflated static map),
``straight_ratio`` / ``shortest_ratio`` (path over those, None unless success),
``min_clearance_m`` (smallest gap between the body and any static obstacle, wall or other
body over the run), ``oscillation_per_m`` (sign changes of the commanded turn rate, counting
only |ω| > 0.05 rad/s, per metre driven), ``chatter_per_m`` (switches of the dominant
behaviour, A > B or not, per metre driven), ``final_status``, and ``role`` (``mover`` for an
agent with OA disabled — the paper's non-reactive moving obstacles — else ``robot``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from zenfleet.bench.runner import AgentTrace, RunResult
from zenfleet.bench.shortest import shortest_path_m, static_clearance
from zenfleet_world.geometry import build_geometry

TURN_DEADBAND_RADPS = 0.05

ShortestFn = Callable[[RunResult, AgentTrace], float | None]


@dataclass(frozen=True)
class AgentMetrics:
    id: str
    role: str
    success: bool
    contacts: int
    time_s: float | None
    path_m: float
    straight_m: float | None
    shortest_m: float | None
    straight_ratio: float | None
    shortest_ratio: float | None
    min_clearance_m: float
    oscillation_per_m: float
    chatter_per_m: float
    final_status: str

    def to_dict(self) -> dict[str, Any]:
        return {k: _json_number(v) for k, v in asdict(self).items()}


def _json_number(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def sign_changes(values: np.ndarray, deadband: float) -> int:
    """How often the sign of ``values`` flips, ignoring entries with |v| <= deadband."""
    signs = np.sign(values[np.abs(values) > deadband])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def reached_tick(trace: AgentTrace, tolerance_m: float) -> int | None:
    """First tick whose pose is within ``tolerance_m`` of the goal (None if never)."""
    if trace.goal is None:
        return None
    d = np.hypot(trace.poses[:, 0] - trace.goal[0], trace.poses[:, 1] - trace.goal[1])
    hits = np.nonzero(d <= tolerance_m + 1e-9)[0]
    return int(hits[0]) if len(hits) else None


def clearances(result: RunResult) -> dict[str, float]:
    """Smallest gap (m) of each body to static geometry and to every other body, over the run."""
    geometry = build_geometry(result.scenario)
    out: dict[str, float] = {}
    traces = list(result.agents.values())
    for trace in traces:
        gap = static_clearance(geometry, trace.poses[:, :2]) - trace.radius_m
        best = float(gap.min())
        for other in traces:
            if other is trace:
                continue
            n = min(len(other.poses), len(trace.poses))
            d = np.hypot(*(trace.poses[:n, :2] - other.poses[:n, :2]).T)
            best = min(best, float((d - trace.radius_m - other.radius_m).min()))
        movers = result.movers
        if movers.shape[1] and len(movers) >= len(trace.poses):
            m = movers[: len(trace.poses)]
            d = np.hypot(m[..., 0] - trace.poses[:, None, 0], m[..., 1] - trace.poses[:, None, 1])
            best = min(best, float((d - m[..., 2] - trace.radius_m).min()))
        out[trace.id] = best
    return out


def default_shortest(result: RunResult, trace: AgentTrace) -> float | None:
    if trace.goal is None:
        return None
    return shortest_path_m(
        build_geometry(result.scenario),
        (trace.start[0], trace.start[1]),
        trace.goal,
        radius_m=trace.radius_m,
    )


def agent_metrics(
    result: RunResult, *, shortest: ShortestFn = default_shortest
) -> list[AgentMetrics]:
    """Metrics of every agent of ``result`` (scenario order)."""
    gaps = clearances(result)
    out: list[AgentMetrics] = []
    for trace in result.agents.values():
        contacts = sum(1 for _ in trace.contacts)
        contacts += sum(
            1
            for other in result.agents.values()
            if other is not trace
            for _, who in other.contacts
            if who == trace.id
        )
        reached = reached_tick(trace, result.goal_tolerance_m)
        success = reached is not None and contacts == 0
        end = reached if reached is not None else len(trace.poses) - 1
        steps = np.diff(trace.poses[: end + 1, :2], axis=0)
        path = float(np.hypot(steps[:, 0], steps[:, 1]).sum()) if len(steps) else 0.0
        straight = None if trace.goal is None else math.dist(trace.start[:2], trace.goal)
        best = shortest(result, trace)
        w = trace.wheels[:end]
        omega = (w[:, 0] - w[:, 1]) / trace.wheel_base_m if len(w) else np.zeros(0)
        per_m = 1.0 / path if path > 1e-6 else 0.0
        dominant = trace.arb[:end, 0] > trace.arb[:end, 1]
        switches = int(np.count_nonzero(dominant[1:] != dominant[:-1])) if len(dominant) else 0
        out.append(
            AgentMetrics(
                id=trace.id,
                role="robot" if trace.oa_enabled else "mover",
                success=success,
                contacts=contacts,
                # ticks × dt, without its float residue (30.700000000000003 s)
                time_s=round(reached * result.dt_s, 9) if success and reached is not None else None,
                path_m=path,
                straight_m=straight,
                shortest_m=best,
                straight_ratio=path / straight if success and straight else None,
                shortest_ratio=path / best if success and best else None,
                min_clearance_m=gaps[trace.id],
                oscillation_per_m=sign_changes(omega, TURN_DEADBAND_RADPS) * per_m,
                chatter_per_m=switches * per_m,
                final_status=trace.status[-1] if trace.status else "idle",
            )
        )
    return out


def run_record(
    result: RunResult, metrics: list[AgentMetrics], *, scenario_name: str
) -> dict[str, Any]:
    """One entry of the bench JSON's ``runs`` list."""
    return {
        "scenario": scenario_name,
        "seed": result.seed,
        "controller": result.controller,
        "mode": result.mode,
        "ticks": result.ticks,
        "agents": [m.to_dict() for m in metrics],
    }
