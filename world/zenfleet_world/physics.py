"""Kinematics of differential-drive bodies (paper eq. 1) and contact handling, vectorized.

Poses are (N, 3) arrays ``[x_m, y_m, heading_rad]``; wheel commands are (N, 2) arrays
``[vR, vL]`` of wheel surface speeds in m/s. Bodies are discs.

Contact model: a body moves along its exact eq. 1 arc until its next position would overlap a
static obstacle or another body, then stops at contact (it never overlaps). A move that makes
an existing overlap no worse (e.g. leaving it) is allowed, so a body that starts overlapping
something (a respawn, a later mover) can escape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from zenfleet_world.geometry import (
    BoolArray,
    FloatArray,
    Geometry,
    point_segment_distances,
    polygon_signed_distances,
)

__all__ = [
    "StepResult",
    "clamp_wheels",
    "integrate_unicycle",
    "step_bodies",
    "wrap_angle",
]

#: |ω·dt| below which the straight-line limit of the arc is used.
_STRAIGHT_EPS: Final = 1e-9
#: Bisection halvings when locating a contact inside a substep (substep <= r/2 -> < 0.1 mm).
_BISECTION_STEPS: Final = 12
#: Largest fraction of its radius a body may move in one substep.
_SUBSTEP_FRACTION: Final = 0.5

_TWO_PI: Final = 2.0 * math.pi


def wrap_angle(angle_rad: FloatArray) -> FloatArray:
    """Angles wrapped to [-π, π) (same shape)."""
    wrapped = np.mod(angle_rad + math.pi, _TWO_PI) - math.pi
    # np.mod may round up to exactly 2π for tiny negative inputs, giving +π.
    out: FloatArray = np.where(wrapped >= math.pi, wrapped - _TWO_PI, wrapped)
    return out


def _integrate(
    pose: FloatArray, wheels: FloatArray, wheel_base_m: FloatArray, dt_s: float | FloatArray
) -> FloatArray:
    """:func:`integrate_unicycle` with a scalar or per-body (N,) duration."""
    v = 0.5 * (wheels[:, 0] + wheels[:, 1])
    omega = (wheels[:, 0] - wheels[:, 1]) / wheel_base_m
    theta = omega * dt_s
    phi = pose[:, 2]
    straight = np.abs(theta) < _STRAIGHT_EPS
    safe_theta = np.where(straight, 1.0, theta)
    # Exact arc: R·(sin(φ+θ) − sin φ), −R·(cos(φ+θ) − cos φ) with R = v/ω, θ = ω·dt.
    arc_x = (v * dt_s) * (np.sin(phi + theta) - np.sin(phi)) / safe_theta
    arc_y = (v * dt_s) * (np.cos(phi) - np.cos(phi + theta)) / safe_theta
    dx = np.where(straight, v * dt_s * np.cos(phi), arc_x)
    dy = np.where(straight, v * dt_s * np.sin(phi), arc_y)
    out = np.empty_like(pose, dtype=np.float64)
    out[:, 0] = pose[:, 0] + dx
    out[:, 1] = pose[:, 1] + dy
    out[:, 2] = wrap_angle(phi + theta)
    return out


def integrate_unicycle(
    pose: FloatArray, wheels: FloatArray, wheel_base_m: FloatArray, dt_s: float
) -> FloatArray:
    """Exact solution of paper eq. 1 over ``dt_s`` for constant wheel speeds.

    pose (N, 3) ``[x, y, φ]`` (m, m, rad); wheels (N, 2) ``[vR, vL]`` (m/s); wheel_base_m (N,)
    (m). With ``v = (vR+vL)/2`` and ``ω = (vR−vL)/L`` every body moves along a circular arc
    (a straight line when ``|ω·dt| < 1e-9``). Returns the new (N, 3) poses, heading wrapped to
    [−π, π).
    """
    return _integrate(
        np.asarray(pose, dtype=np.float64),
        np.asarray(wheels, dtype=np.float64),
        np.asarray(wheel_base_m, dtype=np.float64),
        float(dt_s),
    )


def clamp_wheels(wheels: FloatArray, max_wheel_speed_mps: FloatArray) -> FloatArray:
    """Limit |vR|, |vL| to each body's maximum while keeping the curvature.

    wheels (N, 2) m/s, max_wheel_speed_mps (N,) m/s -> (N, 2): both wheels of a body are scaled
    by the same factor ``min(1, max / max(|vR|, |vL|))``. A row with a non-finite entry is
    treated as a stop (0, 0).
    """
    w = np.asarray(wheels, dtype=np.float64)
    w = np.where(np.isfinite(w).all(axis=1, keepdims=True), w, 0.0)
    limit = np.asarray(max_wheel_speed_mps, dtype=np.float64)
    peak = np.abs(w).max(axis=1) if len(w) else np.zeros(0)
    scale = np.where(peak > limit, limit / np.where(peak > 0.0, peak, 1.0), 1.0)
    out: FloatArray = w * scale[:, None]
    return out


@dataclass(frozen=True, eq=False)
class StepResult:
    """Outcome of :func:`step_bodies`.

    ``pose`` (N, 3) new poses; ``contact`` (N,) whether each body touched something while
    moving (or was hit); ``contacts`` lists ``(i, label)`` for a static contact (geometry label)
    and ``(i, j)`` with ``i < j`` for a body pair, each at most once.
    """

    pose: FloatArray
    contact: BoolArray
    contacts: list[tuple[int, str | int]]


class _Stepper:
    """State of one :func:`step_bodies` call (kept in one object to keep the loop readable)."""

    def __init__(
        self,
        geometry: Geometry,
        pose: FloatArray,
        wheels: FloatArray,
        radius_m: FloatArray,
        wheel_base_m: FloatArray,
    ) -> None:
        self.pose0 = pose
        self.wheels = wheels
        self.radius = radius_m
        self.wheel_base = wheel_base_m
        self.circles = geometry.circles
        self.segments = geometry.free_segments
        self.geometry = geometry
        self.labels: tuple[str, ...] = (
            geometry.circle_labels + geometry.free_segment_labels + geometry.polygon_labels
        )

    def at(self, idx: np.ndarray, t: float | FloatArray) -> FloatArray:
        """Poses (len(idx), 3) of bodies idx after moving for time t along their arcs."""
        return _integrate(self.pose0[idx], self.wheels[idx], self.wheel_base[idx], t)

    def poses_at(self, cur: FloatArray, idx: np.ndarray, stops: FloatArray) -> FloatArray:
        """All (N, 3) poses: bodies idx at arc time ``stops[idx]``, the others at ``cur``."""
        out = cur.copy()
        out[idx] = self.at(idx, stops[idx])
        return out

    def static_clearance(self, xy: FloatArray, radius: FloatArray) -> FloatArray:
        """Gap (m) between each disc (P,) and each static object: (P, O), negative = overlap."""
        d_circ = np.hypot(
            xy[:, None, 0] - self.circles[None, :, 0], xy[:, None, 1] - self.circles[None, :, 1]
        ) - (radius[:, None] + self.circles[None, :, 2])
        d_seg = point_segment_distances(xy, self.segments) - radius[:, None]
        d_poly = polygon_signed_distances(self.geometry, xy) - radius[:, None]
        return np.concatenate([d_circ, d_seg, d_poly], axis=1)


def _blocked(gap: FloatArray, gap0: FloatArray) -> BoolArray:
    """Overlapping, and worse than at the start of the substep (leaving an overlap is fine)."""
    out: BoolArray = (gap < 0.0) & (gap < gap0)
    return out


def _pair_gaps(pose: FloatArray, radius: FloatArray) -> FloatArray:
    """(N, N) gaps between body discs (m); the diagonal is +inf."""
    gap = np.hypot(pose[:, None, 0] - pose[None, :, 0], pose[:, None, 1] - pose[None, :, 1]) - (
        radius[:, None] + radius[None, :]
    )
    np.fill_diagonal(gap, np.inf)
    return gap


def _contact_order(item: tuple[int, str | int]) -> tuple[int, int, str, int]:
    """Static contacts first (by label), then body pairs (by the other body), per body."""
    body, other = item
    if isinstance(other, str):
        return (body, 0, other, 0)
    return (body, 1, "", other)


def step_bodies(  # noqa: PLR0917 - positional order of the documented API
    geometry: Geometry,
    pose: FloatArray,
    wheels: FloatArray,
    radius_m: FloatArray,
    wheel_base_m: FloatArray,
    dt_s: float,
    *,
    frozen: BoolArray | None = None,
) -> StepResult:
    """Move N bodies for ``dt_s`` along their eq. 1 arcs, stopping each at contact.

    pose (N, 3), wheels (N, 2) ``[vR, vL]`` m/s (already clamped), radius_m (N,), wheel_base_m
    (N,); ``frozen`` (N,) bool marks bodies that do not move (obstacles for the others).

    The step is split into equal substeps so that no body moves more than half its radius in
    one (no tunnelling through zero-thickness walls). Within a substep, a body whose arc would
    overlap a static circle, segment or polygon stops where it touches (bisection along its own
    arc); then bodies whose new positions would overlap are stopped at the common time of first
    contact (bisection over the substep's time), repeated until no pair overlaps. A body that
    stops stays stopped for the rest of the step. Overlap is tested at substep ends, so a body
    grazing the tip of a segment may dip into it by at most ~3 % of its radius mid-substep;
    it can never cross a wall. Deterministic: no randomness, fixed order.
    """
    pose = np.array(pose, dtype=np.float64).reshape(-1, 3)
    n = len(pose)
    wheels = np.asarray(wheels, dtype=np.float64).reshape(n, 2)
    radius = np.asarray(radius_m, dtype=np.float64).reshape(n)
    base = np.asarray(wheel_base_m, dtype=np.float64).reshape(n)
    fixed = np.zeros(n, dtype=np.bool_) if frozen is None else np.asarray(frozen, dtype=np.bool_)
    contact = np.zeros(n, dtype=np.bool_)
    contacts: list[tuple[int, str | int]] = []
    moving = ~fixed & (wheels != 0.0).any(axis=1)
    if n == 0 or not moving.any() or dt_s <= 0.0:
        return StepResult(pose=pose, contact=contact, contacts=contacts)

    st = _Stepper(geometry, pose, wheels, radius, base)
    path_m = 0.5 * np.abs(wheels[:, 0] + wheels[:, 1]) * dt_s
    ratio = np.where(moving, path_m / (_SUBSTEP_FRACTION * radius), 0.0)
    n_sub = max(1, math.ceil(float(ratio.max())))

    cur = pose.copy()
    active = moving.copy()
    seen_pairs: set[tuple[int, int]] = set()
    for s in range(n_sub):
        if not active.any():
            break
        t0 = dt_s * s / n_sub
        t1 = dt_s if s == n_sub - 1 else dt_s * (s + 1) / n_sub
        idx = np.flatnonzero(active)
        r_idx = radius[idx]

        # --- static obstacles: each body on its own arc --------------------------------------
        gap0 = st.static_clearance(cur[idx, :2], r_idx)
        t_stop = np.full(len(idx), t1)
        end = st.at(idx, t1)
        hit = _blocked(st.static_clearance(end[:, :2], r_idx), gap0).any(axis=1)
        static_label = np.full(len(idx), -1, dtype=np.intp)
        if hit.any():
            hidx = idx[hit]
            lo = np.full(len(hidx), t0)
            hi = np.full(len(hidx), t1)
            for _ in range(_BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                bad = _blocked(
                    st.static_clearance(st.at(hidx, mid)[:, :2], radius[hidx]), gap0[hit]
                ).any(axis=1)
                hi = np.where(bad, mid, hi)
                lo = np.where(bad, lo, mid)
            gap_hi = st.static_clearance(st.at(hidx, hi)[:, :2], radius[hidx])
            gap_hi = np.where(_blocked(gap_hi, gap0[hit]), gap_hi, np.inf)
            static_label[hit] = np.argmin(gap_hi, axis=1)
            t_stop[hit] = lo

        # --- body pairs: common time of first contact ----------------------------------------
        # Each moving body follows its arc up to its stop time; every other body stays put.
        stop_all = np.full(n, t0)
        stop_all[idx] = t_stop
        pair_gap0 = _pair_gaps(cur, radius)
        body_stopped = np.zeros(n, dtype=np.bool_)

        for _round in range(4 * n + 4):
            now = st.poses_at(cur, idx, stop_all)
            bad_pairs = np.argwhere(np.triu(_blocked(_pair_gaps(now, radius), pair_gap0)))
            if len(bad_pairs) == 0:
                break
            members = np.unique(bad_pairs)
            movable = members[stop_all[members] > t0]
            if _round >= 2 * n + 2 or len(movable) == 0:
                # Fallback that always terminates: put the offenders back where they started.
                stop_all[members] = t0
            else:
                lo_t, hi_t = t0, t1
                for _ in range(_BISECTION_STEPS):
                    mid_t = 0.5 * (lo_t + hi_t)
                    trial = stop_all.copy()
                    trial[movable] = np.minimum(trial[movable], mid_t)
                    probe = st.poses_at(cur, idx, trial)
                    gaps = _pair_gaps(probe, radius)[bad_pairs[:, 0], bad_pairs[:, 1]]
                    if _blocked(gaps, pair_gap0[bad_pairs[:, 0], bad_pairs[:, 1]]).any():
                        hi_t = mid_t
                    else:
                        lo_t = mid_t
                stop_all[movable] = np.minimum(stop_all[movable], lo_t)
            body_stopped[members] = True
            for i, j in bad_pairs:
                pair = (int(i), int(j))
                if pair not in seen_pairs:
                    seen_pairs.add(pair)
                    contacts.append(pair)

        # --- commit the substep --------------------------------------------------------------
        t_final = stop_all[idx]
        cur[idx] = st.at(idx, t_final)
        for k, i in enumerate(idx):
            label = static_label[k]
            if label >= 0 and t_final[k] >= t_stop[k]:
                contacts.append((int(i), st.labels[label]))
                contact[i] = True
        contact |= body_stopped
        active[idx] = (t_final >= t1) & ~body_stopped[idx]

    contacts.sort(key=_contact_order)
    return StepResult(pose=cur, contact=contact, contacts=contacts)
