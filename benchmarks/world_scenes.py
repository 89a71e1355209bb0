"""Scenes shared by the world benchmarks (generated TOML, seeded)."""

from __future__ import annotations

import numpy as np

from zenfleet_world.scenario import Scenario, parse_scenario


def tick_scene(n_agents: int, *, n_obstacles: int = 500, size_m: float = 60.0) -> Scenario:
    """``n_agents`` random agents (16 sensors x 3 rays, 2 m range) among ``n_obstacles``
    obstacles (80 % circles, 12 % thin walls, 8 % triangles) in a square arena."""
    rng = np.random.default_rng(1234)
    lines = [
        'name = "bench"',
        "seed = 1",
        "[world]",
        f"size = [{size_m}, {size_m}]",
        "dt = 0.05",
        "[sensors]",
        "count = 16",
        "rays = 3",
        "range = 2.0",
        "fov_deg = 20.0",
    ]
    n_seg = int(0.12 * n_obstacles)
    n_poly = int(0.08 * n_obstacles)
    for _ in range(n_obstacles - n_seg - n_poly):
        x, y = rng.uniform(1.0, size_m - 1.0, 2)
        lines += [
            "[[obstacles]]",
            'type = "circle"',
            f"center = [{x}, {y}]",
            f"radius = {rng.uniform(0.1, 0.5)}",
        ]
    for _ in range(n_seg):
        x, y = rng.uniform(1.0, size_m - 3.0, 2)
        dx, dy = rng.uniform(-2.0, 2.0, 2)
        lines += [
            "[[obstacles]]",
            'type = "segment"',
            f"start = [{x}, {y}]",
            f"end = [{x + dx}, {y + dy}]",
        ]
    for _ in range(n_poly):
        x, y = rng.uniform(1.0, size_m - 2.0, 2)
        lines += [
            "[[obstacles]]",
            'type = "polygon"',
            f"points = [[{x}, {y}], [{x + 0.8}, {y}], [{x + 0.3}, {y + 0.7}]]",
        ]
    lines += ["[[groups]]", 'pattern = "random"', f"count = {n_agents}", 'prefix = "b"']
    return parse_scenario("\n".join(lines), source="bench.toml")
