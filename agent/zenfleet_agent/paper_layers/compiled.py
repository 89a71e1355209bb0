"""The one switch between the compiled kernel and the pure-Python references of the layers.

``_l1_kernel.c`` (built by hatch_build.py) serves L0's ``motion_step``, L1's loops and
steering, L2's ``goal_step`` and ``paper``'s arbitration tick, each doing the same IEEE
operations in the same order as the Python code it mirrors (tests/unit/agent/test_l1_kernel.py
proves them equal to the bit). Every layer reads :data:`KERNEL` at call time, so setting it to
None (tests, ``benchmarks/controller_step.py --reference``) runs every reference; its own
module, so that every layer can import it without import cycles between the layers.
"""

from __future__ import annotations

import os
from types import ModuleType

__all__ = ["KERNEL", "load_kernel"]


def load_kernel() -> ModuleType | None:
    """The compiled kernel, or None when it is not built or ``ZENFLEET_L1_KERNEL=0``: the
    layers then run their pure-Python references."""
    if os.environ.get("ZENFLEET_L1_KERNEL", "1") == "0":
        return None
    try:
        from zenfleet_agent.paper_layers import _l1_kernel
    except ImportError:
        return None
    return _l1_kernel


#: The kernel this process uses (None: the pure-Python references). Tests swap it.
KERNEL = load_kernel()
