"""The shipped configs' 3 s lease: a frozen agent (SIGSTOP) is noticed in seconds, and it
rejoins by itself when it thaws."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from fleet_harness import Fleet, agent_ids_alive, wait_port, wait_until

pytestmark = pytest.mark.integration

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
LEASE_S = 3.0


def test_a_frozen_agent_is_dropped_within_the_lease_and_rejoins_when_thawed(fleet: Fleet) -> None:
    router = fleet.group.start(
        "router",
        ["router", "--zenoh-config", str(DEPLOY / "router.json5"), "--listen", fleet.endpoint],
    )
    wait_port(fleet.port, router)
    probe = fleet.open_probe()
    alive = probe.watch_liveliness("zenfleet/alive/agent/*")
    client = ["--zenoh-config", str(DEPLOY / "client.json5")]
    fleet.start_world("default", *client)
    agent = fleet.start_agent("a1", *client)
    live: set[str] = set()
    wait_until(alive, lambda s: "a1" in agent_ids_alive(s, live), timeout_s=60, what="a1 alive")

    os.kill(agent.process.pid, signal.SIGSTOP)
    frozen_at = time.monotonic()
    try:
        wait_until(
            alive,
            lambda s: "a1" not in agent_ids_alive(s, live),
            timeout_s=LEASE_S + 10,
            what="the router to drop the frozen agent",
        )
        noticed_s = time.monotonic() - frozen_at
    finally:
        os.kill(agent.process.pid, signal.SIGCONT)
    thawed_at = time.monotonic()
    wait_until(
        alive, lambda s: "a1" in agent_ids_alive(s, live), timeout_s=30, what="a1 back after thaw"
    )
    back_s = time.monotonic() - thawed_at
    assert agent.exited() is None
    # Within the lease plus scheduling slack, far below zenoh's default 10 s lease.
    assert noticed_s < LEASE_S + 4, noticed_s
    print(f"\nlease: frozen agent dropped after {noticed_s:.2f} s, back {back_s:.2f} s after thaw")
