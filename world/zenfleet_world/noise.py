"""Counter-based random draws for sensor faults: vectorized, seeded, order-free.

A draw is a pure function of ``(seed, stream, tick, index, kind)`` (a SplitMix64 hash chain),
so each agent's fault stream (``stream`` = crc32 of its id) is independent of the other agents,
of the order bodies are processed in and of how many draws anyone made before — which is what
makes a lockstep run over Zenoh reproduce the in-process run, and lets one numpy call draw for
every sensor of every agent at once (one generator object per agent cost ~10 µs a tick each).
"""

from __future__ import annotations

import numpy as np

from zenfleet_world.geometry import FloatArray

__all__ = ["normals", "uniforms"]

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_MASK = (1 << 64) - 1
U64Array = np.ndarray


def _mix(x: U64Array) -> U64Array:
    """SplitMix64 finalizer, elementwise on uint64 (wrapping arithmetic)."""
    z = x + _GAMMA
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    out: U64Array = z ^ (z >> np.uint64(31))
    return out


def uniforms(seed: int, stream: U64Array, index: U64Array, *, tick: int, kind: int) -> FloatArray:
    """Uniform draws in [0, 1), elementwise over ``stream`` and ``index`` (same shape).

    ``seed`` and ``tick`` are non-negative ints; ``kind`` separates independent draws of the
    same (stream, tick, index).
    """
    with np.errstate(over="ignore"):
        head = np.array([seed & _MASK, (tick * 8 + kind) & _MASK], dtype=np.uint64)
        head = _mix(head)
        h = _mix(np.asarray(stream, dtype=np.uint64) ^ head[0])
        h = _mix(h ^ head[1])
        h = _mix(h ^ np.asarray(index, dtype=np.uint64))
    out: FloatArray = (h >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))
    return out


def normals(seed: int, stream: U64Array, index: U64Array, *, tick: int, kind: int) -> FloatArray:
    """Standard normal draws (Box–Muller on the uniforms of kinds ``kind`` and ``kind + 1``)."""
    u1 = 1.0 - uniforms(seed, stream, index, tick=tick, kind=kind)  # in (0, 1]
    u2 = uniforms(seed, stream, index, tick=tick, kind=kind + 1)
    out: FloatArray = np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
    return out
