"""Environmental scalar fields (``[[fields]]``) sampled at points, vectorized."""

from __future__ import annotations

import numpy as np

from zenfleet_world.geometry import FloatArray
from zenfleet_world.scenario import FieldSpec

__all__ = ["sample_field"]


def sample_field(spec: FieldSpec, points: FloatArray) -> FloatArray:
    """Field value at each point (P, 2) m: ``base + Σ strength·exp(−d²/(2σ²))`` -> (P,)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(pts), spec.base, dtype=np.float64)
    for src in spec.sources:
        d2 = (pts[:, 0] - src.center[0]) ** 2 + (pts[:, 1] - src.center[1]) ** 2
        out += src.strength * np.exp(-d2 / (2.0 * src.sigma_m * src.sigma_m))
    return out
