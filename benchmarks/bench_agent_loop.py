"""The agent loop's own costs per tick: runtime step, user layers, Layer-4 commits.

Run: ``.venv/bin/python benchmarks/bench_agent_loop.py``. Prints the median time per tick of
each variant and its ratio to the bare runtime step, side by side in one run (one process,
same machine state), so the numbers compare even on a busy machine.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from zenfleet_agent.comms.commands import Control
from zenfleet_agent.controllers.registry import make_controller
from zenfleet_agent.memory.store import Memory
from zenfleet_agent.runtime import AgentRuntime
from zenfleet_agent.user_layers.contract import UserLayer
from zenfleet_agent.user_layers.follow import Follow
from zenfleet_agent.user_layers.gripper import Gripper
from zenfleet_agent.user_layers.patrol import Patrol
from zenfleet_protocol.messages import (
    BodyInfo,
    Enables,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WorldInfo,
)

TICKS = 2000
ANGLES = tuple(2 * math.pi * i / 16 for i in range(16))
INFO = WorldInfo(
    name="bench",
    size=(1000.0, 10.0),
    dt=0.05,
    mode="realtime",
    agents={
        "a1": SlotInfo(
            start=(1.0, 5.0, 0.0),
            goal=(999.0, 5.0),
            enable=Enables(),
            body=BodyInfo(radius=0.2, wheel_base=0.3, max_wheel_speed=0.5),
            sensors=SensorLayout(angles=ANGLES, range=2.0, fov=0.35),
        )
    },
)


def _packet(tick: int) -> SensorPacket:
    return SensorPacket(
        tick=tick,
        t=tick * 0.05,
        pose=(1.0 + 0.02 * tick, 5.0, 0.0),
        wheels=(0.4, 0.4),
        ranges=(2.0,) * 16,
        contact=False,
        fields={"radiation": 0.1},
    )


def _runtime(log_every: int, layers: tuple[UserLayer, ...] = ()) -> AgentRuntime:
    runtime = AgentRuntime(
        agent_id="a1",
        controller_name="gotogoal",
        make_controller=lambda p: make_controller("gotogoal", p),
        control=Control(log_every=log_every),
        layers=layers,
    )
    runtime.on_world_info(INFO)
    return runtime


def _per_tick(step: Callable[[int], None]) -> tuple[float, float, float]:
    """Mean, median and 99th percentile seconds per tick (the mean counts the commit ticks
    that the median hides when only every 10th tick writes)."""
    samples = []
    for tick in range(TICKS):
        start = time.perf_counter()
        step(tick)
        samples.append(time.perf_counter() - start)
    p99 = statistics.quantiles(samples, n=100)[98]
    return statistics.fmean(samples), statistics.median(samples), p99


def main() -> None:
    rows: list[tuple[str, tuple[float, float, float]]] = []
    runtime = _runtime(10)
    rows.append(("runtime step (gotogoal, no layers)", _per_tick(lambda k: _discard(runtime, k))))
    layered = _runtime(10, (Gripper(), Patrol(), Follow()))
    rows.append(
        ("runtime step + gripper, patrol, follow", _per_tick(lambda k: _discard(layered, k)))
    )
    for sync in ("normal", "full"):
        for every in (10, 1):
            with tempfile.TemporaryDirectory() as tmp:
                memory = Memory(Path(tmp), "a1", sync=sync)  # type: ignore[arg-type]
                rt = _runtime(every)

                def step(k: int, rt: AgentRuntime = rt, memory: Memory = memory) -> None:
                    out = rt.on_sensors(_packet(k), now_s=k * 0.05)
                    memory.write(out.records, out.control.to_dict() if out.control else None)

                rows.append((f"step + commit, sync={sync}, log_every={every}", _per_tick(step)))
                memory.close()
    base = rows[0][1][0]
    print(f"{'variant':<48} {'mean':>9} {'median':>9} {'p99':>9} {'mean ratio':>10}")
    for name, (mean, median, p99) in rows:
        print(
            f"{name:<48} {mean * 1e6:>6.0f} us {median * 1e6:>6.0f} us {p99 * 1e6:>6.0f} us "
            f"{mean / base:>9.1f}x"
        )


def _discard(runtime: AgentRuntime, tick: int) -> None:
    runtime.on_sensors(_packet(tick), now_s=tick * 0.05)


if __name__ == "__main__":
    main()
