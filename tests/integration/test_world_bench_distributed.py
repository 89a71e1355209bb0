"""``zenfleet bench --distributed`` (router, world --lockstep, one process per agent)
reproduces the in-process run bit for bit: trajectories, commands, arbitration, statuses,
contacts, movers, and the bench JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import zenoh

from fleet_harness import Fleet, zenfleet
from zenfleet.bench.distributed import run_distributed
from zenfleet.bench.families import FAMILIES
from zenfleet.bench.runner import RunResult, run_in_process
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions

pytestmark = pytest.mark.integration


def assert_same(a: RunResult, b: RunResult) -> None:
    assert (a.ticks, a.seed, a.controller) == (b.ticks, b.seed, b.controller)
    assert a.same_trajectories(b)
    assert np.array_equal(a.movers, b.movers)
    for agent_id, trace in a.agents.items():
        other = b.agents[agent_id]
        assert np.array_equal(trace.arb, other.arb), agent_id
        assert trace.status == other.status, agent_id
        assert trace.contacts == other.contacts, agent_id


@pytest.mark.parametrize(("family", "seed"), [("swap", 1), ("movers", 2)])
def test_distributed_run_equals_in_process_run(family: str, seed: int, tmp_path: Path) -> None:
    scenario = FAMILIES[family](seed)
    reference = run_in_process(scenario, controller="paper", seed=seed, max_ticks=300)
    distributed = run_distributed(
        scenario, controller="paper", seed=seed, max_ticks=300, workdir=tmp_path
    )
    assert distributed.mode == "lockstep" and reference.mode == "in-process"
    assert_same(distributed, reference)
    moved = [t for t in reference.agents.values() if not np.array_equal(t.poses[0], t.poses[-1])]
    assert moved  # the comparison is about motion, not about standing still


def test_bench_cli_distributed_json_equals_in_process_json(tmp_path: Path) -> None:
    local = tmp_path / "local.json"
    remote = tmp_path / "remote.json"
    common = ("bench", "--scenario", "paper-moving", "--quiet")
    first = zenfleet(*common, "--json", str(local), timeout_s=300)
    assert first.returncode == 0, first.stderr
    second = zenfleet(*common, "--distributed", "--json", str(remote), timeout_s=300)
    assert second.returncode == 0, second.stderr
    a = json.loads(local.read_text())
    b = json.loads(remote.read_text())
    assert [r["mode"] for r in a["runs"]] == ["in-process"]
    assert [r["mode"] for r in b["runs"]] == ["lockstep"]
    for run in (*a["runs"], *b["runs"]):
        del run["mode"]
    assert a == b
    assert all(run["ticks"] > 50 for run in a["runs"])


def test_distributed_run_joins_the_router_and_namespace_it_is_given(fleet: Fleet) -> None:
    # docs/design.md §6: every process takes the bus flags; bench --distributed hands them on, each
    # run in a fresh namespace of its own under the one given (nothing else mixes into it).
    fleet.start_router()
    probe = fleet.open_probe()
    worlds = probe.watch_liveliness(f"*/{keys.ALIVE_WORLD}")
    scenario = FAMILIES["swap"](1)
    bus = BusOptions(connect=(fleet.endpoint,), namespace=fleet.namespace)
    distributed = run_distributed(
        scenario, controller="paper", seed=1, max_ticks=100, workdir=fleet.tmp / "bench", bus=bus
    )
    assert_same(distributed, run_in_process(scenario, controller="paper", seed=1, max_ticks=100))
    seen = [(str(s.key_expr), s.kind) for s in worlds.drain()]
    assert any(kind == zenoh.SampleKind.PUT and key.startswith("bench-") for key, kind in seen), (
        f"its world never appeared on the given router, under the given namespace: {seen}"
    )


@pytest.mark.parametrize(
    ("flags", "code", "expected"),
    [
        (("--namespace", "a/*"), 2, "invalid namespace 'a/*'"),
        (("--connect", "tcp/127.0.0.1:1"), 1, "cannot reach a Zenoh router at tcp/127.0.0.1:1"),
    ],
)
def test_distributed_bus_errors_are_one_line(
    flags: tuple[str, ...], code: int, expected: str
) -> None:
    result = zenfleet("bench", "--scenario", "default", "--distributed", *flags, timeout_s=120)
    assert result.returncode == code, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in result.stderr


def test_distributed_with_a_config_file_gives_it_to_its_own_router(tmp_path: Path) -> None:
    # As for `zenfleet up`: a client's or a router's config must not reach the other side.
    config = tmp_path / "router.json5"
    config.write_text("{ mode: 'router', scouting: { multicast: { enabled: false } } }")
    common = ("bench", "--scenario", "paper-moving", "--quiet", "--seeds", "1")
    result = zenfleet(*common, "--distributed", "--zenoh-config", str(config), timeout_s=300)
    assert result.returncode == 0, result.stderr
