"""Simulated range sensors (ultrasonic ring) and their faults, vectorized over all rays.

Sensor i of a body sits on the body's rim at angle ``angles_rad[i]`` from the heading and sees a
cone of width ``fov_rad`` around the outward direction of that angle. The cone is sampled by
``rays_per_cone`` rays at the centres of equal sub-cones (one ray: the cone axis). A reading is
the distance (m) from the rim point to the nearest hit of any of its rays on a static circle, a
segment (arena walls, thin walls, polygon edges), a mover or another body, capped at
``range_m`` (nothing seen -> exactly ``range_m``), and 0 when the rim point is inside or
touching something.

Cost grows with what each sensor can see, not with the size of the scene: candidate objects
come from uniform grids (:mod:`zenfleet_world.spatial`), are kept per body when within its
sensor reach, per sensor when within its range and (circles) its cone, and only then are the
sensor's rays intersected with them. Small scenes (:func:`zenfleet_world.geometry.is_small`)
whose bodies share one ring shape skip the per-sensor culling: every object within a body's
reach (from the tick's :class:`~zenfleet_world.geometry.Proximity` tables) is intersected with
all its rays at once, which is fewer, larger numpy calls and the same readings, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from zenfleet_world.geometry import (
    BoolArray,
    FloatArray,
    Geometry,
    IntArray,
    Proximity,
    is_small,
    proximity,
)
from zenfleet_world.noise import normals, uniforms
from zenfleet_world.scenario import SensorSpec
from zenfleet_world.spatial import Grid, expand, neighbour_pairs

__all__ = ["FaultTable", "RingTable", "apply_faults", "cast_flat", "cast_ranges", "ray_offsets"]

#: Slack (rad / m) on culling tests so that rounding never drops a true candidate.
_EPS = 1e-9
#: A ray and a segment whose determinant is smaller are parallel: the hit would lie beyond
#: 1e6 m / 1e-300 (every coordinate is at most 1e6 m), and dividing by it overflows.
_PARALLEL = 1e-300
#: Up to this many (body, body-or-mover) pairs, candidates come from a dense distance table.
_DENSE_DISCS_MAX = 256 * 256
#: A small scene (:func:`zenfleet_world.geometry.is_small`) whose bodies share one ring shape
#: is cast by :func:`_cast_dense` (few large numpy calls) instead of the culled path (many
#: small ones); tests set these to force either path.
_FORCE_DENSE = False
_FORCE_CULLED = False


def ray_offsets(spec: SensorSpec) -> FloatArray:
    """Ray directions (rad) relative to a sensor's cone axis: (rays_per_cone,), centred bins."""
    k = np.arange(spec.rays_per_cone, dtype=np.float64)
    out: FloatArray = ((k + 0.5) / spec.rays_per_cone - 0.5) * spec.fov_rad
    return out


@dataclass(frozen=True, eq=False)
class RingTable:
    """Flat per-sensor and per-ray tables of N bodies' sensor rings (built once per layout set).

    Per sensor (S,): ``sensor_body``, ``sensor_angle`` (rad), ``sensor_range`` (m),
    ``sensor_half_fov`` (rad), ``sensor_rays``, ``sensor_first_ray``. Per ray (T,):
    ``ray_sensor``, ``ray_offset`` (rad). Per body (N,): ``body_first``, ``body_count``
    (its sensors' slice), ``body_range`` (longest range), ``body_half_fov`` (widest half cone).
    ``ring_key`` / ``ring_sensor`` (2S,): every body's mounting angles sorted in [0, 2π), listed
    twice (the second time + 2π) and offset by ``4π·body``, so one ``searchsorted`` finds the
    sensors of any body whose mounting angle lies in an angular window. ``sensor_cos/sin`` (S,)
    and ``ray_cos/sin`` (T,) are the body-frame unit vectors of each cone axis and each ray.
    """

    sensor_body: IntArray
    sensor_angle: FloatArray
    sensor_range: FloatArray
    sensor_half_fov: FloatArray
    sensor_rays: IntArray
    sensor_first_ray: IntArray
    ray_sensor: IntArray
    ray_offset: FloatArray
    body_first: IntArray
    body_count: IntArray
    body_range: FloatArray
    body_half_fov: FloatArray
    ring_key: FloatArray
    ring_sensor: IntArray
    sensor_cos: FloatArray
    sensor_sin: FloatArray
    ray_cos: FloatArray
    ray_sin: FloatArray
    #: When every body has the same non-empty ring: its doubled sorted mounting angles (2S,),
    #: searched instead of ``ring_key`` (a tiny table, and no 4π·body offsets), else empty.
    ring_one_key: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: When ``ring_one_key`` is set and its angles are evenly spaced (to 1e-9 of a step): the
    #: step (rad), else 0.
    ring_step_rad: float = 0.0
    #: (N,) rays of each body (all its sensors').
    body_rays: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    #: Rays per cone when every sensor has the same number (readings are then a row minimum
    #: of a (S, R) view), else 0.
    uniform_rays: int = 0
    #: Sensors per body when every body has the same number (> 0) and ``uniform_rays`` is
    #: set (rays then form an (N, S, R) block), else 0.
    uniform_sensors: int = 0
    #: Whether every sensor has one ray whose body-frame unit vector equals its axis's, bit
    #: for bit (the ray directions are then the axis directions).
    rays_on_axes: bool = False

    @classmethod
    def build(cls, layouts: Sequence[SensorSpec]) -> RingTable:
        counts = np.array([spec.count for spec in layouts], dtype=np.intp)
        n = len(layouts)
        sensor_body = np.repeat(np.arange(n, dtype=np.intp), counts)
        angle = np.concatenate(
            [np.asarray(spec.angles_rad, dtype=np.float64) for spec in layouts] or [np.zeros(0)]
        )
        rng = np.repeat([spec.range_m for spec in layouts], counts).astype(np.float64)
        half = np.repeat([0.5 * spec.fov_rad for spec in layouts], counts).astype(np.float64)
        rays = np.repeat([spec.rays_per_cone for spec in layouts], counts).astype(np.intp)
        tiled: dict[tuple[int, float, int], FloatArray] = {}
        parts = []
        for spec in layouts:
            key = (spec.rays_per_cone, spec.fov_rad, spec.count)
            if key not in tiled:
                tiled[key] = np.tile(ray_offsets(spec), spec.count)
            parts.append(tiled[key])
        first_ray = (np.cumsum(rays) - rays).astype(np.intp)
        ray_offset = np.concatenate(parts or [np.zeros(0)])
        ray_angle = angle[np.repeat(np.arange(len(rays), dtype=np.intp), rays)] + ray_offset
        body_first = (np.cumsum(counts) - counts).astype(np.intp)
        keys: list[FloatArray] = []
        owners: list[IntArray] = []
        for b, spec in enumerate(layouts):
            wrapped = np.mod(np.asarray(spec.angles_rad, dtype=np.float64), 2.0 * np.pi)
            order = np.argsort(wrapped, kind="stable")
            doubled = np.concatenate([wrapped[order], wrapped[order] + 2.0 * np.pi])
            keys.append(doubled + 4.0 * np.pi * b)
            owners.append(np.tile(body_first[b] + order, 2).astype(np.intp))
        same_ring = n > 0 and all(
            spec.count > 0 and spec.angles_rad == layouts[0].angles_rad for spec in layouts
        )
        uniform = int(rays[0]) if len(rays) and bool((rays == rays[0]).all()) else 0
        ray_cos, ray_sin = np.cos(ray_angle), np.sin(ray_angle)
        sensor_cos, sensor_sin = np.cos(angle), np.sin(angle)
        on_axes = (
            uniform == 1
            and np.array_equal(ray_cos, sensor_cos)
            and np.array_equal(ray_sin, sensor_sin)
        )
        return cls(
            sensor_body=sensor_body,
            sensor_angle=angle,
            sensor_range=rng,
            sensor_half_fov=half,
            sensor_rays=rays,
            sensor_first_ray=first_ray,
            ray_sensor=np.repeat(np.arange(len(rays), dtype=np.intp), rays),
            ray_offset=ray_offset,
            body_first=body_first,
            body_count=counts,
            body_range=np.array(
                [spec.range_m if spec.count else 0.0 for spec in layouts], dtype=np.float64
            ).reshape(n),
            body_half_fov=np.array(
                [0.5 * spec.fov_rad for spec in layouts], dtype=np.float64
            ).reshape(n),
            ring_key=np.concatenate(keys or [np.zeros(0)]),
            ring_sensor=np.concatenate(owners or [np.zeros(0, dtype=np.intp)]),
            sensor_cos=sensor_cos,
            sensor_sin=sensor_sin,
            ray_cos=ray_cos,
            ray_sin=ray_sin,
            ring_one_key=keys[0] if same_ring else np.zeros(0),
            ring_step_rad=_even_step(keys[0]) if same_ring else 0.0,
            body_rays=np.bincount(sensor_body, weights=rays, minlength=n).astype(np.intp),
            uniform_rays=uniform,
            rays_on_axes=bool(on_axes),
            uniform_sensors=(
                int(counts[0]) if uniform and n and bool((counts == counts[0]).all()) else 0
            ),
        )


def _even_step(doubled: FloatArray) -> float:
    """The spacing (rad) of sorted angles ``doubled`` (2S,) if they are evenly spaced to 1e-9 of
    a step (so an arithmetic window widened by 1e-6 of a step is a superset), else 0."""
    step = 2.0 * np.pi / (len(doubled) // 2)
    offsets = doubled - doubled[0] - step * np.arange(len(doubled))
    return step if float(np.abs(offsets).max()) <= 1e-9 * step else 0.0


def _point_segment_sq(points: FloatArray, segments: FloatArray) -> FloatArray:
    """Elementwise squared distance (P,) m² from points (P, 2) to segments (P, 4) (for culling
    against a squared limit: no square root)."""
    dx = segments[:, 2] - segments[:, 0]
    dy = segments[:, 3] - segments[:, 1]
    rx = points[:, 0] - segments[:, 0]
    ry = points[:, 1] - segments[:, 1]
    length2 = dx * dx + dy * dy
    u = np.minimum(
        np.maximum((rx * dx + ry * dy) / np.where(length2 > 0.0, length2, 1.0), 0.0), 1.0
    )
    ex = rx - u * dx
    ey = ry - u * dy
    out: FloatArray = ex * ex + ey * ey
    return out


def _to_sensors(
    table: RingTable, pose: FloatArray, body: IntArray, item: IntArray, discs: FloatArray
) -> tuple[IntArray, IntArray]:
    """(sensor, item) pairs: for each (body, item) pair, the body's sensors whose cone can meet
    the item's bounding disc ``discs[item]`` (``[x, y, r]``).

    A ray leaves the rim at ``c + r_b·u_i`` within ``F`` (half the fov, <= π/2) of the sensor
    axis ``u_i``; every point it reaches is then seen from the body centre ``c`` within ``F`` of
    ``u_i`` too (a sum of two vectors of a convex cone stays in it). The disc is seen from
    ``c`` within ``asin(r/d)`` of its bearing, so only sensors mounted within ``F + asin(r/d)``
    of that bearing can see it: one window over the body's sorted angles (``searchsorted``,
    or arithmetic for an evenly spaced ring). A window may hold an extra sensor, never miss one.
    """
    d = np.take(discs, item, axis=0)
    at = np.take(pose, body, axis=0)
    vx = d[:, 0] - at[:, 0]
    vy = d[:, 1] - at[:, 1]
    dist = np.sqrt(vx * vx + vy * vy)
    half = np.arcsin(np.minimum(d[:, 2] / np.maximum(dist, 1e-300), 1.0))
    fov = table.body_half_fov[body]
    width = 2.0 * (fov + half) + 4.0 * _EPS
    everything = (dist <= d[:, 2]) | (fov >= 0.5 * np.pi) | (width >= 2.0 * np.pi)
    lo = np.mod(np.arctan2(vy, vx) - at[:, 2] - fov - half - 2.0 * _EPS, 2.0 * np.pi)
    if table.ring_step_rad:
        # Evenly spaced shared ring: the window's first and last key by arithmetic, widened by
        # a millionth of a step so that rounding can only add a sensor (whose rays then miss:
        # the readings are the same), never drop one.
        block = 2 * table.body_first[body]
        last = 2 * table.body_count[body]
        first_key = table.ring_one_key[0]
        steps_lo = np.ceil((lo - first_key) / table.ring_step_rad - 1e-6)
        steps_hi = np.floor((lo + width - first_key) / table.ring_step_rad + 1e-6) + 1.0
        start = block + np.clip(steps_lo, 0.0, last).astype(np.intp)
        stop = block + np.clip(steps_hi, 0.0, last).astype(np.intp)
    elif len(table.ring_one_key):
        # Body b's block of ``ring_key`` starts at 2·body_first[b] and equals the shared ring.
        block = 2 * table.body_first[body]
        start = block + np.searchsorted(table.ring_one_key, lo, side="left")
        stop = block + np.searchsorted(table.ring_one_key, lo + width, side="right")
    else:
        base = 4.0 * np.pi * body
        start = np.searchsorted(table.ring_key, base + lo, side="left")
        stop = np.searchsorted(table.ring_key, base + lo + width, side="right")
    start = np.where(everything, 2 * table.body_first[body], start)
    count = np.where(everything, table.body_count[body], stop - start)
    k, pos = expand(start, count)
    return table.ring_sensor[pos], item[k]


def _rims_and_rays(
    table: RingTable, pose: FloatArray, radius_m: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(rim_x, rim_y, dir_x, dir_y)``: the world-frame rim point (S,) m of every sensor and
    the unit direction (T,) of every ray, bodies in order.

    The body-frame unit vectors (built once) are rotated by each heading: two trig calls per
    body instead of per sensor and per ray. When every body has the same numbers of sensors
    and rays, per-body values broadcast over (N, S) and (N, S·R) views; otherwise they are
    spread with ``repeat`` (a body's sensors and rays are contiguous). Both do the same
    products in the same order, so the same bits.
    """
    cos_b = np.cos(pose[:, 2])
    sin_b = np.sin(pose[:, 2])
    n = len(pose)
    if table.uniform_sensors:
        cs, ss = cos_b[:, None], sin_b[:, None]
        cr, sr = cs, ss
        x, y, r = pose[:, 0:1], pose[:, 1:2], radius_m[:, None]
        scos = table.sensor_cos.reshape(n, -1)
        ssin = table.sensor_sin.reshape(n, -1)
        rcos = table.ray_cos.reshape(n, -1)
        rsin = table.ray_sin.reshape(n, -1)
    else:
        counts = table.body_count
        cs, ss = np.repeat(cos_b, counts), np.repeat(sin_b, counts)
        cr, sr = np.repeat(cos_b, table.body_rays), np.repeat(sin_b, table.body_rays)
        x, y, r = (
            np.repeat(pose[:, 0], counts),
            np.repeat(pose[:, 1], counts),
            np.repeat(radius_m, counts),
        )
        scos, ssin = table.sensor_cos, table.sensor_sin
        rcos, rsin = table.ray_cos, table.ray_sin
    axis_x = cs * scos - ss * ssin
    axis_y = ss * scos + cs * ssin
    rim_x: FloatArray = (x + r * axis_x).reshape(-1)
    rim_y: FloatArray = (y + r * axis_y).reshape(-1)
    if table.rays_on_axes:
        # One ray per cone, on the axis: the same unit vectors, so the same directions.
        return rim_x, rim_y, axis_x.reshape(-1), axis_y.reshape(-1)
    dir_x: FloatArray = (cr * rcos - sr * rsin).reshape(-1)
    dir_y: FloatArray = (sr * rcos + cr * rsin).reshape(-1)
    return rim_x, rim_y, dir_x, dir_y


def _sensor_rays(
    table: RingTable, sensor: IntArray, dir_x: FloatArray, dir_y: FloatArray
) -> tuple[IntArray, Callable[[FloatArray], FloatArray], FloatArray, FloatArray]:
    """Every ray of each (sensor, item) pair: ``(ray, spread, ray_dir_x, ray_dir_y)``.

    ``ray`` holds the rays' indices, ``ray_dir_x/y`` their directions, and ``spread`` maps a
    per-pair array (P,) to the rays' shape, so per-ray arithmetic is written once for both
    layouts: (R, P) blocks when every sensor has R rays (ray j of every pair in one
    contiguous row: numpy's inner loops then run over P, not over R), else flat (M,) arrays
    expanded over each sensor's rays.
    """
    n_r = table.uniform_rays
    if n_r:
        ray = sensor[None, :] * n_r + np.arange(n_r, dtype=np.intp)[:, None]
        by_ray_x = np.ascontiguousarray(dir_x.reshape(-1, n_r).T)
        by_ray_y = np.ascontiguousarray(dir_y.reshape(-1, n_r).T)
        return ray, _as_row, np.take(by_ray_x, sensor, axis=1), np.take(by_ray_y, sensor, axis=1)
    k, ray = expand(table.sensor_first_ray[sensor], table.sensor_rays[sensor])

    def spread(per_pair: FloatArray) -> FloatArray:
        out: FloatArray = per_pair[k]
        return out

    return ray, spread, dir_x[ray], dir_y[ray]


def _as_row(per_pair: FloatArray) -> FloatArray:
    out: FloatArray = per_pair[None, :]
    return out


def _cast_dense(
    geometry: Geometry,
    table: RingTable,
    pose: FloatArray,
    radius_m: FloatArray,
    extra: FloatArray,
    *,
    exclude_self: bool,
    near: Proximity | None = None,
) -> FloatArray:
    """:func:`cast_flat` for small scenes whose bodies all have S sensors of R rays each.

    The same per-(ray, object) arithmetic as the culled path, on every (body, object) pair
    within the body's reach (from the proximity tables ``near``, computed here if not given),
    each pair against all the body's rays at once as a (P, S, R) block; the few rays that hit
    are scattered into the per-ray minimum. Objects the culled path drops (outside a cone or
    out of range) only add misses or hits beyond the range, so the readings are the same, bit
    for bit. Returns
    the (N·S·R,) nearest hit per ray (``inf`` when nothing is hit), not yet capped at the range.
    """
    n = len(pose)
    n_s = int(table.body_count[0])
    n_r = table.uniform_rays
    flat_rim_x, flat_rim_y, flat_dir_x, flat_dir_y = _rims_and_rays(table, pose, radius_m)
    rim_x, rim_y = flat_rim_x.reshape(n, n_s), flat_rim_y.reshape(n, n_s)
    dir_x, dir_y = flat_dir_x.reshape(n, n_s, n_r), flat_dir_y.reshape(n, n_s, n_r)
    reach = radius_m + table.body_range
    dist = np.full((n, n_s, n_r), np.inf)

    # Discs: static circles, then the bodies themselves and the movers.
    if near is None:
        near = proximity(geometry, pose[:, :2], radius_m, extra)
    cx, cy, cr = near.disc_x, near.disc_y, near.disc_r
    # One limit for all pairs (the largest reach plus the largest radius): a superset of the
    # pairs within reach.
    b, c, _ = near.disc_pairs(float(reach.max()) + float(cr.max()) + _EPS)
    if exclude_self:
        own = c != near.n_static + b
        b, c = b[own], c[own]
    if len(b):
        mx = rim_x[b] - cx[c][:, None]
        my = rim_y[b] - cy[c][:, None]
        r_c = cr[c]
        cterm = mx * mx + my * my - (r_c * r_c)[:, None]
        bk = mx[:, :, None] * dir_x[b] + my[:, :, None] * dir_y[b]
        root = bk * bk - cterm[:, :, None]
        # Most rays miss: the root (and the hit distance) only where the ray meets the circle.
        meets = np.flatnonzero(root >= 0.0)
        if len(meets):
            t_near = -bk.reshape(-1)[meets] - np.sqrt(root.reshape(-1)[meets])
            # A rim point inside (or on) a circle reads 0 on all its rays; those rays all
            # meet the circle (b² − c >= 0 when c <= 0), so they are among ``meets``.
            inside = cterm.reshape(-1)[meets // n_r] <= 0.0
            take = inside | (t_near >= 0.0)
            per_body = n_s * n_r
            pair = meets // per_body
            ray = b[pair] * per_body + (meets - pair * per_body)
            np.minimum.at(dist.reshape(-1), ray[take], np.where(inside, 0.0, t_near)[take])

    # Segments: walls, thin walls and polygon edges.
    segments = geometry.segments
    if len(segments):
        sx, sy = geometry.segment_dx, geometry.segment_dy
        # One limit (the largest reach): a superset of the pairs within each body's reach.
        b, g = near.segment_pairs(float(reach.max()) + (_EPS + 2e-9))
        if len(b):
            seg = segments[g]
            ax = seg[:, 0:1] - rim_x[b]
            ay = seg[:, 1:2] - rim_y[b]
            sxg = sx[g][:, None]
            syg = sy[g][:, None]
            num_t = (ax * syg - ay * sxg)[:, :, None]
            dxb, dyb = dir_x[b], dir_y[b]
            syk = syg[:, :, None]
            sxk = sxg[:, :, None]
            denom = dxb * syk - dyb * sxk
            parallel = np.abs(denom) < _PARALLEL
            safe = np.where(parallel, 1.0, denom)
            t = num_t / safe
            uu = (ax[:, :, None] * dyb - ay[:, :, None] * dxb) / safe
            hit = ~parallel & (t >= 0.0) & (uu >= 0.0) & (uu <= 1.0)
            if geometry.polygons:
                # Back-facing polygon edges are skipped, as in the culled path.
                side = geometry.segment_side[g][:, None]
                facing = sxg * (rim_y[b] - seg[:, 1:2]) - syg * (rim_x[b] - seg[:, 0:1])
                hit &= (side * facing <= 0.0)[:, :, None]
            # Few rays hit a segment: scatter just those hits.
            hits = np.flatnonzero(hit)
            per_body = n_s * n_r
            pair = hits // per_body
            np.minimum.at(
                dist.reshape(-1), b[pair] * per_body + (hits - pair * per_body), t.reshape(-1)[hits]
            )
    out: FloatArray = dist.reshape(-1)
    return out


def cast_flat(
    geometry: Geometry,
    table: RingTable,
    pose: FloatArray,
    radius_m: FloatArray,
    *,
    extra_circles: FloatArray | None = None,
    exclude_self: bool = True,
    near: Proximity | None = None,
) -> FloatArray:
    """Noise-free readings (S,) m of every sensor of ``table``, bodies' sensors in order.

    pose (N, 3), radius_m (N,): the bodies ``table`` was built for (other bodies are discs of
    their radius; with ``exclude_self=False`` a body's own disc is an obstacle too);
    ``extra_circles`` (K, 3) ``[x, y, r]`` further discs (movers). ``near``: the
    :func:`~zenfleet_world.geometry.proximity` of these bodies and discs, if the caller has
    it (small scenes; the readings are the same with or without it).
    """
    n_sensors = len(table.sensor_body)
    if n_sensors == 0:
        return np.zeros(0)
    extra = np.zeros((0, 3)) if extra_circles is None else np.asarray(extra_circles).reshape(-1, 3)
    small = _FORCE_DENSE or (not _FORCE_CULLED and is_small(geometry, len(pose), len(extra)))
    if table.uniform_sensors and small:
        dist = _cast_dense(
            geometry, table, pose, radius_m, extra, exclude_self=exclude_self, near=near
        )
        return _finish(geometry, table, pose, radius_m, dist)
    rim_x, rim_y, dir_x, dir_y = _rims_and_rays(table, pose, radius_m)
    dist = np.full(len(table.ray_sensor), np.inf)
    reach = radius_m + table.body_range
    centre = pose[:, :2]
    qlo = centre - reach[:, None]
    qhi = centre + reach[:, None]

    # Discs: static circles, then bodies and movers (gridded afresh, they move).
    dynamic = np.concatenate([np.column_stack([centre, radius_m]), extra], axis=0)
    # Grids dilated by the sensing reach: one cell lookup per body finds its candidates.
    far = float(reach.max()) + _EPS
    static_ok = float(reach.max()) <= geometry.sense_reach_m
    # One pass over both kinds of disc: static (index < K) and dynamic (index >= K).
    n_static = len(geometry.circles)
    circles = np.concatenate([geometry.circles, dynamic], axis=0)
    if static_ok:
        b_s, c_s = geometry.circle_sense_grid.query_points(centre)
    else:
        b_s, c_s = geometry.circle_grid.query(qlo, qhi)
    if len(centre) * len(dynamic) <= _DENSE_DISCS_MAX:
        # Few bodies: a dense (N, N + movers) table beats building and querying a grid; the
        # distance test below decides either way.
        dx = centre[:, None, 0] - dynamic[None, :, 0]
        dy = centre[:, None, 1] - dynamic[None, :, 1]
        lim = reach[:, None] + dynamic[None, :, 2] + _EPS
        b_d, c_d = np.nonzero(dx * dx + dy * dy <= lim * lim)
    else:
        # Many bodies: body-body candidates from one sort of the centres (each unordered pair
        # once, taken both ways; no grid of boxes built per tick), movers from their own grid.
        n = len(centre)
        a, o = neighbour_pairs(centre, far + float(radius_m.max()))
        b_parts, c_parts = [a, o], [o, a]
        if not exclude_self:
            b_parts.append(np.arange(n, dtype=np.intp))
            c_parts.append(np.arange(n, dtype=np.intp))
        if len(extra):
            mover_grid = Grid(
                extra[:, :2] - extra[:, 2:3] - far,
                extra[:, :2] + extra[:, 2:3] + far,
                cell_m=geometry.cell_m,
            )
            q, m = mover_grid.query_points(centre)
            b_parts.append(q)
            c_parts.append(m + n)
        b_d, c_d = np.concatenate(b_parts), np.concatenate(c_parts)
    b = np.concatenate([b_s, b_d])
    c = np.concatenate([c_s, c_d + n_static])
    # Squared distances against (reach + r + ε)²: no square root per candidate.
    cx = centre[b, 0] - circles[c, 0]
    cy = centre[b, 1] - circles[c, 1]
    lim = reach[b] + circles[c, 2] + _EPS
    keep = cx * cx + cy * cy <= lim * lim
    if exclude_self:
        keep &= c != b + n_static
    s, c = _to_sensors(table, pose, b[keep], c[keep], circles)
    # Per (sensor, disc) pair what all its rays share — the rim-to-centre vector and
    # |m|² − r² — then per ray only b = m·d; the nearest root -b - sqrt(b² − c), 0 inside.
    disc_ = circles[c]
    mx = rim_x[s] - disc_[:, 0]
    my = rim_y[s] - disc_[:, 1]
    cterm = mx * mx + my * my - disc_[:, 2] * disc_[:, 2]
    reach_s = table.sensor_range[s] + disc_[:, 2]
    in_range = mx * mx + my * my <= reach_s * reach_s + _EPS
    s, mx, my, cterm = s[in_range], mx[in_range], my[in_range], cterm[in_range]
    ray, spread, dx, dy = _sensor_rays(table, s, dir_x, dir_y)
    if ray.size:
        bk = spread(mx) * dx + spread(my) * dy
        ck = spread(cterm)
        root = bk * bk - ck
        # Most rays miss: the root (and the hit distance) only where the ray meets the circle.
        # A rim point inside (or on) a circle (c <= 0) reads 0 on all its rays; those rays all
        # meet it (b² − c >= 0), so they are among ``meets``.
        meets = np.flatnonzero(root >= 0.0)
        t_near = -bk.reshape(-1)[meets] - np.sqrt(root.reshape(-1)[meets])
        inside = np.broadcast_to(ck, bk.shape).reshape(-1)[meets] <= 0.0
        take = inside | (t_near >= 0.0)
        np.minimum.at(dist, ray.reshape(-1)[meets[take]], np.where(inside, 0.0, t_near)[take])

    # Segments: walls, thin walls and polygon edges.
    segments = geometry.segments
    if static_ok:
        b, g = geometry.segment_sense_grid.query_points(centre)
    else:
        b, g = geometry.segment_grid.query(qlo, qhi)
    lim = reach[b] + _EPS
    keep = _point_segment_sq(centre[b], segments[g]) <= lim * lim
    s, g = _to_sensors(table, pose, b[keep], g[keep], geometry.segment_discs)
    lim = table.sensor_range[s] + _EPS
    keep = _point_segment_sq(np.column_stack([rim_x[s], rim_y[s]]), segments[g]) <= lim * lim
    # A ray from outside enters a convex polygon through an edge that faces it: an edge whose
    # line has the rim point strictly on the polygon's side is never the nearest hit (a rim
    # point inside the polygon reads 0 anyway, below).
    if geometry.polygons:
        side = geometry.segment_side[g]
        seg = segments[g]
        facing = (seg[:, 2] - seg[:, 0]) * (rim_y[s] - seg[:, 1]) - (seg[:, 3] - seg[:, 1]) * (
            rim_x[s] - seg[:, 0]
        )
        keep &= side * facing <= 0.0
    s, g = s[keep], g[keep]
    # Per (sensor, segment) pair: the segment from the rim and its numerator of t; per ray
    # only the determinant and u (solving rim + t·d = a + u·(b − a) by Cramer's rule). A ray
    # parallel to its segment misses it.
    seg = segments[g]
    ax = seg[:, 0] - rim_x[s]
    ay = seg[:, 1] - rim_y[s]
    sx = seg[:, 2] - seg[:, 0]
    sy = seg[:, 3] - seg[:, 1]
    num_t = ax * sy - ay * sx
    ray, spread, dx, dy = _sensor_rays(table, s, dir_x, dir_y)
    if ray.size:
        sxk, syk, axk, ayk = spread(sx), spread(sy), spread(ax), spread(ay)
        denom = dx * syk - dy * sxk
        parallel = np.abs(denom) < _PARALLEL
        safe = np.where(parallel, 1.0, denom)
        t = spread(num_t) / safe
        u = (axk * dy - ayk * dx) / safe
        # Few rays hit a segment: scatter just those hits.
        hits = np.flatnonzero(~parallel & (t >= 0.0) & (u >= 0.0) & (u <= 1.0))
        np.minimum.at(dist, ray.reshape(-1)[hits], t.reshape(-1)[hits])
    return _finish(geometry, table, pose, radius_m, dist, rim=(rim_x, rim_y))


def _finish(
    geometry: Geometry,
    table: RingTable,
    pose: FloatArray,
    radius_m: FloatArray,
    dist: FloatArray,
    *,
    rim: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Readings (S,) from the nearest hit of every ray ``dist`` (T,): the minimum over each
    sensor's rays capped at its range, and 0 for a rim point inside a polygon. ``rim``: the
    sensors' rim points ``(x, y)``, each (S,) (computed here if not given)."""
    if table.uniform_rays:
        # Same left-to-right minimum as reduceat, as R − 1 elementwise calls on a (S, R) view.
        rows = dist.reshape(-1, table.uniform_rays)
        nearest = rows[:, 0]
        for j in range(1, table.uniform_rays):
            nearest = np.minimum(nearest, rows[:, j])
    else:
        nearest = np.minimum.reduceat(dist, table.sensor_first_ray)
    per_sensor: FloatArray = np.minimum(nearest, table.sensor_range)
    if not geometry.polygons:
        return per_sensor
    centre = pose[:, :2]
    rim_x, rim_y = _rims_and_rays(table, pose, radius_m)[:2] if rim is None else rim
    # A rim point inside a polygon reads 0 (even-odd rule over the polygon's edges).
    if float(radius_m.max()) <= geometry.body_radius_m:
        b, pg = geometry.polygon_rim_grid.query_points(centre)
    else:
        b, pg = geometry.polygon_grid.query(
            centre - radius_m[:, None] - _EPS, centre + radius_m[:, None] + _EPS
        )
    if len(b):
        k, s = expand(table.body_first[b], table.body_count[b])
        pg = pg[k]
        k, e = expand(geometry.polygon_edge_starts[pg], geometry.polygon_edge_counts[pg])
        edges = geometry.polygon_edges[e]
        x, y = rim_x[s[k]], rim_y[s[k]]
        y1, y2 = edges[:, 1], edges[:, 3]
        straddles = (y1 > y) != (y2 > y)
        dy = np.where(straddles, y2 - y1, 1.0)
        crossing = straddles & (x < edges[:, 0] + (y - y1) * (edges[:, 2] - edges[:, 0]) / dy)
        odd = np.bincount(k, weights=crossing, minlength=len(s)).astype(np.intp) % 2 == 1
        per_sensor[s[odd]] = 0.0
    return per_sensor


def cast_ranges(
    geometry: Geometry,
    pose: FloatArray,
    radius_m: FloatArray,
    layouts: Sequence[SensorSpec],
    *,
    exclude_self: bool = True,
    extra_circles: FloatArray | None = None,
) -> list[FloatArray]:
    """Noise-free readings of every body's sensors: a list of N arrays, body b's (S_b,) m.

    pose (N, 3) ``[x, y, φ]``, radius_m (N,), ``layouts[b]`` the sensor ring of body b (see
    :func:`cast_flat`, which this wraps).
    """
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    radius = np.asarray(radius_m, dtype=np.float64).reshape(-1)
    n = len(pose)
    if len(layouts) != n or len(radius) != n:
        raise ValueError(f"got {n} poses, {len(radius)} radii and {len(layouts)} layouts")
    table = RingTable.build(layouts)
    flat = cast_flat(
        geometry, table, pose, radius, extra_circles=extra_circles, exclude_self=exclude_self
    )
    bounds = np.cumsum(table.body_count)[:-1]
    return [np.array(part) for part in np.split(flat, bounds)]


@dataclass(frozen=True, eq=False)
class FaultTable:
    """Per-sensor fault parameters (S,): ``noise_m`` std, ``dropout`` probability, ``dead``
    flags, ``stream`` (the owner agent's noise stream, crc32 of its id) and ``index`` (the
    sensor's index on its body)."""

    noise_m: FloatArray
    dropout: FloatArray
    dead: BoolArray
    stream: np.ndarray
    index: np.ndarray

    @classmethod
    def build(cls, layouts: Sequence[SensorSpec], streams: Sequence[int]) -> FaultTable:
        counts = [spec.count for spec in layouts]
        dead = np.zeros(sum(counts), dtype=np.bool_)
        offset = 0
        for spec in layouts:
            dead[[offset + i for i in spec.dead]] = True
            offset += spec.count
        return cls(
            noise_m=np.repeat([spec.noise_m for spec in layouts], counts).astype(np.float64),
            dropout=np.repeat([spec.dropout for spec in layouts], counts).astype(np.float64),
            dead=dead,
            stream=np.repeat(np.asarray(streams, dtype=np.uint64), counts),
            index=np.concatenate(
                [np.arange(c, dtype=np.uint64) for c in counts] or [np.zeros(0, dtype=np.uint64)]
            ),
        )


def apply_faults(
    ranges: FloatArray, range_m: FloatArray, faults: FaultTable, *, seed: int, tick: int
) -> FloatArray:
    """Readings (S,) m with faults applied (a new array); ``range_m`` (S,) each sensor's range.

    In this fixed order: Gaussian noise of std ``noise_m`` on every reading that saw something
    (clipped to [0, range]; a reading at its range stays there), then each reading is lost with
    probability ``dropout`` (reads its range), then dead sensors read their range. Every draw
    is :mod:`zenfleet_world.noise` of ``(seed, stream, tick, sensor index)``: reproducible,
    and independent of the other agents.
    """
    out = np.array(ranges, dtype=np.float64).reshape(-1)
    if len(out) != len(faults.dead):
        raise ValueError(f"got {len(out)} readings for {len(faults.dead)} sensors")
    if faults.noise_m.any():
        noise = faults.noise_m * normals(seed, faults.stream, faults.index, tick=tick, kind=0)
        out = np.where(out >= range_m, range_m, np.clip(out + noise, 0.0, range_m))
    if faults.dropout.any():
        lost = uniforms(seed, faults.stream, faults.index, tick=tick, kind=2) < faults.dropout
        out = np.where(lost, range_m, out)
    if faults.dead.any():
        out = np.where(faults.dead, range_m, out)
    return out
