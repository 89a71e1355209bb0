"""Simulated range sensors (ultrasonic ring) and their faults, vectorized over all rays.

Sensor i of a body sits on the body's rim at angle ``angles_rad[i]`` from the heading and sees a
cone of width ``fov_rad`` around the outward direction of that angle. The cone is sampled by
``rays_per_cone`` rays at the centres of equal sub-cones (one ray: the cone axis). A reading is
the distance (m) from the rim point to the nearest hit of any of its rays on a static circle, a
segment (arena walls, thin walls, polygon edges) or another body, capped at ``range_m`` (nothing
seen -> exactly ``range_m``), and 0 when the rim point is inside or touching something.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from zenfleet_world.geometry import BoolArray, FloatArray, Geometry, IntArray, inside_polygons
from zenfleet_world.scenario import SensorSpec

__all__ = ["apply_faults", "cast_ranges", "ray_offsets"]


def ray_offsets(spec: SensorSpec) -> FloatArray:
    """Ray directions (rad) relative to a sensor's cone axis: (rays_per_cone,), centred bins."""
    k = np.arange(spec.rays_per_cone, dtype=np.float64)
    out: FloatArray = ((k + 0.5) / spec.rays_per_cone - 0.5) * spec.fov_rad
    return out


def _ray_circle(origin: FloatArray, direction: FloatArray, circles: FloatArray) -> FloatArray:
    """Distance along each ray to its circle, elementwise: origin, direction (P, 2), circles
    (P, 3) ``[x, y, r]`` -> (P,); inf on a miss, 0 when the origin is inside or on the circle.
    """
    mx = origin[:, 0] - circles[:, 0]
    my = origin[:, 1] - circles[:, 1]
    b = mx * direction[:, 0] + my * direction[:, 1]
    c = mx * mx + my * my - circles[:, 2] * circles[:, 2]
    disc = b * b - c
    t_near = -b - np.sqrt(np.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (t_near >= 0.0)
    out: FloatArray = np.where(c <= 0.0, 0.0, np.where(hit, t_near, np.inf))
    return out


def _ray_segment(origin: FloatArray, direction: FloatArray, segments: FloatArray) -> FloatArray:
    """Distance along each ray (T,) to each segment (M, 4): (T, M), inf on a miss.

    A ray parallel to a segment misses it.
    """
    a = segments[None, :, 0:2]
    s = segments[None, :, 2:4] - a
    d = direction[:, None, :]
    ao = a - origin[:, None, :]
    denom = d[..., 0] * s[..., 1] - d[..., 1] * s[..., 0]
    parallel = denom == 0.0
    safe = np.where(parallel, 1.0, denom)
    t = (ao[..., 0] * s[..., 1] - ao[..., 1] * s[..., 0]) / safe
    u = (ao[..., 0] * d[..., 1] - ao[..., 1] * d[..., 0]) / safe
    hit = ~parallel & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    out: FloatArray = np.where(hit, t, np.inf)
    return out


def cast_ranges(
    geometry: Geometry,
    pose: FloatArray,
    radius_m: FloatArray,
    layouts: Sequence[SensorSpec],
    *,
    exclude_self: bool = True,
) -> list[FloatArray]:
    """Noise-free readings of every body's sensors.

    pose (N, 3) ``[x, y, φ]``, radius_m (N,), ``layouts[b]`` the sensor ring of body b. Returns a
    list of N arrays, body b's of shape (S_b,) in metres. Other bodies are discs of their
    radius; with ``exclude_self=False`` a body's own disc is an obstacle too.
    """
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    radius = np.asarray(radius_m, dtype=np.float64).reshape(-1)
    n = len(pose)
    if len(layouts) != n or len(radius) != n:
        raise ValueError(f"got {n} poses, {len(radius)} radii and {len(layouts)} layouts")
    counts = [spec.count for spec in layouts]
    if sum(counts) == 0:
        return [np.zeros(0) for _ in range(n)]

    # Per sensor (S_total,): owner body, mounting angle, range, rays.
    sensor_body = np.repeat(np.arange(n), counts)
    sensor_angle = np.concatenate(
        [np.asarray(spec.angles_rad, dtype=np.float64) for spec in layouts]
    )
    sensor_range = np.repeat([spec.range_m for spec in layouts], counts)
    rays = np.repeat([spec.rays_per_cone for spec in layouts], counts)
    # Per ray (T,): owner sensor and direction offset inside its cone.
    ray_sensor = np.repeat(np.arange(len(sensor_body)), rays)
    tiled: dict[tuple[int, float, int], FloatArray] = {}
    for spec in layouts:
        key = (spec.rays_per_cone, spec.fov_rad, spec.count)
        if key not in tiled:
            tiled[key] = np.tile(ray_offsets(spec), spec.count)
    ray_offset = np.concatenate(
        [tiled[(spec.rays_per_cone, spec.fov_rad, spec.count)] for spec in layouts]
    )

    mount = pose[sensor_body, 2] + sensor_angle
    rim = pose[sensor_body, :2] + radius[sensor_body, None] * np.stack(
        [np.cos(mount), np.sin(mount)], axis=1
    )
    origin = rim[ray_sensor]
    heading = mount[ray_sensor] + ray_offset
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=1)

    dist = np.full(len(ray_sensor), np.inf)
    if len(geometry.segments):
        dist = np.minimum(dist, _ray_segment(origin, direction, geometry.segments).min(axis=1))
    # Static circles and bodies: only the (ray, circle) pairs whose circle comes within the
    # sensor's range of its rim point can change a reading, so cull per sensor first.
    circles = np.concatenate(
        [geometry.circles, np.concatenate([pose[:, :2], radius[:, None]], axis=1)], axis=0
    )
    near = (
        np.hypot(rim[:, None, 0] - circles[None, :, 0], rim[:, None, 1] - circles[None, :, 1])
        - circles[None, :, 2]
        <= sensor_range[:, None]
    )
    if exclude_self:
        near[np.arange(len(sensor_body)), len(geometry.circles) + sensor_body] = False
    ray_idx, circle_idx = np.nonzero(near[ray_sensor])
    if len(ray_idx):
        hits = _ray_circle(origin[ray_idx], direction[ray_idx], circles[circle_idx])
        np.minimum.at(dist, ray_idx, hits)
    in_polygon: BoolArray = np.any(inside_polygons(geometry, origin), axis=1)
    dist = np.where(in_polygon, 0.0, dist)

    starts: IntArray = np.concatenate([[0], np.cumsum(rays)[:-1]]).astype(np.intp)
    per_sensor = np.minimum(np.minimum.reduceat(dist, starts), sensor_range)
    bounds = np.cumsum(counts)[:-1]
    return [np.array(part) for part in np.split(per_sensor, bounds)]


def apply_faults(ranges: FloatArray, spec: SensorSpec, rng: np.random.Generator) -> FloatArray:
    """Readings (S,) m with the layout's faults applied; returns a new array.

    In this fixed order: Gaussian noise of std ``noise_m`` on every reading that saw something
    (result clipped to [0, range_m]; a reading at ``range_m`` stays there), then each reading is
    lost with probability ``dropout`` (reads ``range_m``), then dead sensors read ``range_m``.
    Noise (S normal draws) and dropout (S uniform draws) are drawn for all sensors on every
    call when enabled, and nothing is drawn when both are 0, so the rng stream only depends on
    the layout and the number of calls.
    """
    out = np.array(ranges, dtype=np.float64).reshape(-1)
    if len(out) != spec.count:
        raise ValueError(f"got {len(out)} readings for {spec.count} sensors")
    limit = spec.range_m
    if spec.noise_m > 0.0:
        noise = rng.normal(0.0, spec.noise_m, size=len(out))
        out = np.where(out >= limit, limit, np.clip(out + noise, 0.0, limit))
    if spec.dropout > 0.0:
        lost = rng.random(len(out)) < spec.dropout
        out = np.where(lost, limit, out)
    if spec.dead:
        out[list(spec.dead)] = limit
    return out
