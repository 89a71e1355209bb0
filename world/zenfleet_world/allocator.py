"""Keep numpy's per-tick temporaries in the heap: glibc malloc tuning for the world process.

A world tick allocates and frees hundreds of numpy temporaries of 10 kB to a few MB. With
glibc's defaults, a block above the mmap threshold (128 kB at start, raised only as mapped
blocks are freed) is a fresh mapping, and free memory at the top of the heap beyond the trim
threshold goes back to the kernel; either way the next tick page-faults the same memory in
again, zero-filled. On the 1000-agent bench tick that costs about a sixth of the tick
(docs/performance.md). Raising both thresholds keeps the memory in the process: blocks below
``mmap_threshold_bytes`` come from the heap, and up to ``trim_threshold_bytes`` of free heap is
kept for reuse. Results do not change; only where the bytes live.

This is process-wide state, so only program entry points call :func:`tune_malloc` (the world
process, the in-process bench, the world benchmarks), never library code.
"""

from __future__ import annotations

import ctypes
import sys
from collections.abc import Callable
from typing import Final

__all__ = ["tune_malloc"]

#: ``mallopt`` parameter numbers of glibc's <malloc.h>.
_M_TRIM_THRESHOLD: Final = -1
_M_MMAP_THRESHOLD: Final = -3
#: glibc refuses mmap thresholds above HEAP_MAX_SIZE / 2 (32 MiB on 64-bit).
_MAX_MMAP_THRESHOLD_BYTES: Final = 32 << 20


def tune_malloc(
    *, trim_threshold_bytes: int = 256 << 20, mmap_threshold_bytes: int = 32 << 20
) -> bool:
    """Set glibc's trim and mmap thresholds for this process; True if both were applied.

    False (and nothing changed) where the C library is not glibc or has no ``mallopt``.
    Raises ValueError for a threshold that is not a positive int or an mmap threshold above
    32 MiB.
    """
    for name, value in (
        ("trim_threshold_bytes", trim_threshold_bytes),
        ("mmap_threshold_bytes", mmap_threshold_bytes),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    if mmap_threshold_bytes > _MAX_MMAP_THRESHOLD_BYTES:
        raise ValueError(
            f"mmap_threshold_bytes must be at most {_MAX_MMAP_THRESHOLD_BYTES}, "
            f"got {mmap_threshold_bytes}"
        )
    mallopt = _glibc_mallopt()
    if mallopt is None:
        return False
    applied = mallopt(_M_TRIM_THRESHOLD, trim_threshold_bytes) == 1
    return mallopt(_M_MMAP_THRESHOLD, mmap_threshold_bytes) == 1 and applied


def _glibc_mallopt() -> Callable[[int, int], int] | None:
    """glibc's ``mallopt`` of this process, or None elsewhere (musl, macOS, Windows)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        # musl also exports mallopt, as a no-op; gnu_get_libc_version is glibc's alone.
        libc.gnu_get_libc_version  # noqa: B018 - probe: raises AttributeError if absent
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return None
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int

    def call(param: int, value: int) -> int:
        return int(mallopt(param, value))

    return call
