"""``zenfleet monitor --spawn``: the native viewer on a virtual screen (Xvfb, software Vulkan).

The viewer must start, take the live stream while the fleet runs, outlive the monitor, and
take the stream of a later ``--spawn`` on the same port.
(Its pixels are not checked: Xvfb cannot show a Vulkan swapchain; the browser test checks
what the viewer draws.)
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from apt_install import ensure_packages
from fleet_harness import Fleet, free_port
from monitor_harness import READY, start_monitor, stop_child, wait_line, world_ticks
from rrd_reading import assert_complete, read_rrd

pytestmark = pytest.mark.integration


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.fixture
def xdisplay() -> Iterator[str]:
    ensure_packages("xvfb", "mesa-vulkan-drivers")
    number = next(
        n for n in range(90, 400) if not Path(f"/tmp/.X11-unix/X{n}").exists()
        and not Path(f"/tmp/.X{n}-lock").exists()
    )  # fmt: skip
    xvfb = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1400x900x24", "-nolisten", "tcp"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while not Path(f"/tmp/.X11-unix/X{number}").exists():
            assert xvfb.poll() is None, f"Xvfb exited with {xvfb.returncode}"
            assert time.monotonic() < deadline, "Xvfb did not create its socket"
            time.sleep(0.05)  # polling for the X socket: Xvfb has no other readiness signal
        yield f":{number}"
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)


def test_spawn_streams_into_a_native_viewer_that_outlives_the_monitor(
    fleet: Fleet, xdisplay: str
) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    ticks = world_ticks(probe)
    rrd = fleet.tmp / "spawn.rrd"
    port = str(free_port())
    fleet.group.env = dict(os.environ, DISPLAY=xdisplay, WGPU_BACKEND="vulkan")
    monitor = start_monitor(fleet, "monitor", "--spawn", "--spawn-port", port, "--save", str(rrd))
    line = wait_line(monitor, "native viewer started (pid ")
    pid = int(line.split("(pid ", 1)[1].split(")", 1)[0])
    try:
        wait_line(monitor, READY)
        fleet.start_world("default")
        for agent_id in ("a1", "a2", "a3"):
            fleet.start_agent(agent_id)
        # 60 ticks are asserted in the recording below; the monitor, another process, may be
        # a tick or two behind the probe when it is stopped (59 of 60 once, 2026-12-18).
        ticks(65)
        assert _alive(pid), "the native viewer died while the fleet streamed into it"
        assert stop_child(monitor) == 0
        log = monitor.log_path.read_text(errors="replace")
        for problem in ("transport error", "connection severed", "ERROR"):
            assert problem not in log, log  # the stream to the viewer held
        assert _alive(pid), "the native viewer should outlive the monitor"
        assert_complete(rrd)  # the file sink ran beside it
        assert len(read_rrd(rrd).ticks("/map/agents")) >= 60
        # A second --spawn on that port streams into the viewer that is already open.
        again = start_monitor(fleet, "monitor-again", "--spawn", "--spawn-port", port)
        wait_line(again, f"streaming into the native viewer already on port {port}")
        wait_line(again, READY)
        ticks(20)
        assert stop_child(again) == 0
        log = again.log_path.read_text(errors="replace")
        assert "ERROR" not in log and "transport error" not in log, log
        assert _alive(pid)
    finally:
        fleet.group.env = None
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
