"""``zenfleet spawn`` as a real process: agents join, a killed agent comes back, SIGTERM
stops them all."""

from __future__ import annotations

import os
import re
import signal

import pytest

from fleet_harness import Fleet, agent_ids_alive, wait_until, zenfleet

pytestmark = pytest.mark.integration


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_spawn_restarts_a_killed_agent_and_stops_all_on_sigterm(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    alive = probe.watch_liveliness("zenfleet/alive/agent/*")
    fleet.start_world("default")
    spawn = fleet.group.start(
        "spawn",
        ["spawn", "--count", "2", *fleet.bus, "--out", str(fleet.tmp / "agents"),
         "--backoff", "0.2"],
    )  # fmt: skip
    live: set[str] = set()
    wait_until(
        alive, lambda s: agent_ids_alive(s, live) >= {"a1", "a2"}, timeout_s=60, what="a1, a2"
    )
    log = spawn.log_path.read_text()
    pids = {m[0]: int(m[1]) for m in re.findall(r"(a\d) pid (\d+)", log)}
    assert set(pids) == {"a1", "a2"}, log

    os.kill(pids["a1"], signal.SIGKILL)
    gone: set[str] = set(live)
    wait_until(alive, lambda s: "a1" not in agent_ids_alive(s, gone), timeout_s=30, what="a1 gone")
    back = set(gone)
    wait_until(alive, lambda s: "a1" in agent_ids_alive(s, back), timeout_s=30, what="a1 back")
    log = spawn.log_path.read_text()
    assert "agent a1 exited with code -9; restart 1 in 0.2 s" in log
    restarted = re.search(r"agent a1 restarted \(pid (\d+)\)", log)
    assert restarted is not None, log
    new_pid = int(restarted[1])
    assert new_pid != pids["a1"] and _pid_alive(pids["a2"])

    spawn.process.send_signal(signal.SIGTERM)
    assert spawn.process.wait(timeout=30) == 0
    assert "received SIGTERM; every agent stopped" in spawn.log_path.read_text()
    # spawn waits for (reaps) every agent before it exits.
    assert not _pid_alive(new_pid) and not _pid_alive(pids["a2"]), "an agent outlived spawn"
    final = set(back)
    wait_until(alive, lambda s: not agent_ids_alive(s, final), timeout_s=30, what="no agents")


def test_spawn_stops_with_the_agents_usage_error_instead_of_retrying(fleet: Fleet) -> None:
    bad = fleet.tmp / "a1.json5"
    bad.write_text("{ mode: 'client', no_such_section: { x: 1 } }")
    result = zenfleet(
        "spawn", "--count", "1", "--zenoh-config", str(fleet.tmp / "{id}.json5"),
        "--out", str(fleet.tmp / "agents"), timeout_s=60,
    )  # fmt: skip
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("zenfleet spawn: error: agent a1 exited"), lines
    assert "a1.json5" in lines[0]
    assert "restart" not in result.stdout
