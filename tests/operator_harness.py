"""Helpers of the operator's integration tests: a running fleet and the operator against it."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import zenoh

from fleet_harness import Fleet, agent_ids_alive, wait_until, zenfleet
from zenfleet.children import Child
from zenfleet_operator.client import FleetClient
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions

RATE = "60"  # world ticks per wall second: 3x real time keeps the tests short


def wait_alive(fleet: Fleet, agents: Sequence[str], *, timeout_s: float = 60.0) -> None:
    """Wait until every one of ``agents`` has its liveliness token."""
    assert fleet.probe is not None
    inbox = fleet.probe.watch_liveliness(keys.ALL_ALIVE_AGENTS)
    live: set[str] = set()
    wait_until(
        inbox,
        lambda s: agent_ids_alive(s, live) >= set(agents),
        timeout_s=timeout_s,
        what=f"liveliness of {', '.join(agents)}",
    )


def start_fleet(
    fleet: Fleet,
    agents: Sequence[str] = ("a1", "a2"),
    *,
    agent_args: dict[str, Sequence[str]] | None = None,
) -> None:
    """Router, world (the lanes scenario: free straight lanes) and one process per agent;
    return once all are live."""
    fleet.start_router()
    probe = fleet.open_probe()
    world_alive = probe.watch_liveliness(keys.ALIVE_WORLD)
    fleet.start_world("lanes", "--rate", RATE)
    wait_until(
        world_alive,
        lambda s: any(x.kind == zenoh.SampleKind.PUT for x in s),
        timeout_s=60,
        what="the world's liveliness token",
    )
    for agent_id in agents:
        start_agent(fleet, agent_id, *(agent_args or {}).get(agent_id, ()))
    wait_alive(fleet, agents)


def start_agent(fleet: Fleet, agent_id: str, *extra: str) -> Child:
    """An agent process with its Layer-4 log under the test's folder (kept across restarts)."""
    return fleet.start_agent(agent_id, "--log-dir", str(fleet.tmp / "agent-logs"), *extra)


def operator(
    fleet: Fleet, *args: str, timeout_s: float = 120.0
) -> subprocess.CompletedProcess[str]:
    """``zenfleet operator ARGS`` against ``fleet``, run to completion."""
    return zenfleet("operator", *args, *fleet.bus, timeout_s=timeout_s)


@contextmanager
def client_of(fleet: Fleet) -> Iterator[FleetClient]:
    options = BusOptions(connect=(fleet.endpoint,), namespace=fleet.namespace)
    with FleetClient.connect(options=options, name="test-operator") as client:
        yield client
