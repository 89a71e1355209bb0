"""Shared steps of the monitor's integration tests: start it, wait on its output, stop it."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import zenoh

from fleet_harness import Fleet, Probe, wait_until
from zenfleet.children import Child
from zenfleet_protocol import keys
from zenfleet_protocol.messages import WorldState

READY = "following the fleet"
PLAYER = Path(__file__).resolve().parent / "fleet_player.py"


def start_monitor(fleet: Fleet, name: str, *args: str) -> Child:
    return fleet.group.start(name, ["monitor", *fleet.bus, *args])


def start_player(fleet: Fleet, scenario: Path, *args: str) -> Child:
    """``tests/fleet_player.py`` on the fleet's bus, stopped with the fleet's other children."""
    log_path = fleet.group.log_dir / "player.log"
    fleet.group.log_dir.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, str(PLAYER), "--scenario", str(scenario), *args, *fleet.bus]
    with log_path.open("ab") as log:
        process = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT
        )
    child = Child("player", argv, log_path, process)
    fleet.group.children.append(child)
    return child


def wait_line(child: Child, needle: str, *, timeout_s: float = 60.0) -> str:
    """Wait until the child's log has a line containing ``needle``; return that line."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            lines = child.log_path.read_text(errors="replace").splitlines()
        except OSError:
            lines = []
        for line in lines:
            if needle in line:
                return line
        code = child.exited()
        assert code is None, f"{child.name} exited with {code}: {child.last_line()}"
        time.sleep(0.1)  # polling the child's log file: it has no other signal
    raise AssertionError(f"{child.name} never printed {needle!r}; last: {child.last_line()!r}")


def stop_child(child: Child, *, timeout_s: float = 30.0) -> int:
    """SIGTERM (what ``zenfleet up`` sends) and wait for a clean exit."""
    child.process.send_signal(signal.SIGTERM)
    try:
        return child.process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        child.process.kill()
        raise AssertionError(f"{child.name} did not stop within {timeout_s:.0f} s") from None


def world_ticks(probe: Probe) -> Callable[[int, float], int]:
    """``wait(n, timeout)``: wait until ``n`` more world ticks passed; returns the newest tick."""
    inbox = probe.watch(keys.WORLD_STATE)
    newest = [-1]

    def wait(count: int, timeout_s: float = 90.0) -> int:
        inbox.drain()  # only ticks from now on count
        seen = [0]

        def fold(samples: list[zenoh.Sample]) -> bool:
            for sample in samples:
                newest[0] = WorldState.decode(sample.payload.to_bytes()).tick
                seen[0] += 1
            return seen[0] >= count

        wait_until(inbox, fold, timeout_s=timeout_s, what=f"{count} world ticks")
        return newest[0]

    return wait
