"""glibc malloc tuning of the world process: large numpy temporaries come from the heap."""

from __future__ import annotations

import subprocess
import sys

import pytest

from zenfleet_world.allocator import _glibc_mallopt, tune_malloc

# Run in a fresh interpreter: the tuning is process-wide and must not leak into the test
# process. Prints how many bytes of mmapped blocks one 8 MiB array added (mallinfo2's hblkhd).
_PROBE = """
import ctypes, sys
import numpy as np
from zenfleet_world.allocator import tune_malloc

class MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (
        "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
        "uordblks", "fordblks", "keepcost")]

libc = ctypes.CDLL(None)
libc.mallinfo2.restype = MallInfo2
applied = tune_malloc() if sys.argv[1] == "tuned" else None
before = libc.mallinfo2().hblkhd
block = np.ones(1 << 20)
print(applied, libc.mallinfo2().hblkhd - before)
"""


def _glibc() -> bool:
    return _glibc_mallopt() is not None


def _probe(mode: str) -> tuple[str, int]:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, check=True
    ).stdout.split()
    return out[0], int(out[1])


@pytest.mark.skipif(not _glibc(), reason="glibc's mallopt is Linux/glibc only")
def test_tuned_process_takes_an_8_mib_array_from_the_heap_not_a_fresh_mapping() -> None:
    applied, mapped = _probe("tuned")
    assert applied == "True"
    assert mapped < 1 << 20


@pytest.mark.skipif(not _glibc(), reason="glibc's mallopt is Linux/glibc only")
def test_default_process_maps_an_8_mib_array() -> None:
    # The control: without the tuning the same array is a fresh mapping (so the test above
    # measures the tuning, not the probe).
    applied, mapped = _probe("default")
    assert applied == "None"
    assert mapped >= 8 << 20


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"trim_threshold_bytes": 0}, "trim_threshold_bytes must be a positive int, got 0"),
        ({"mmap_threshold_bytes": -5}, "mmap_threshold_bytes must be a positive int, got -5"),
        ({"trim_threshold_bytes": 1.5}, "trim_threshold_bytes must be a positive int, got 1.5"),
        ({"mmap_threshold_bytes": True}, "mmap_threshold_bytes must be a positive int, got True"),
        ({"mmap_threshold_bytes": (32 << 20) + 1}, "must be at most 33554432"),
    ],
)
def test_bad_thresholds_are_refused_with_the_name_and_value(
    kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        tune_malloc(**kwargs)  # type: ignore[arg-type]
