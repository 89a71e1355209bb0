"""``zenfleet echo`` and ``zenfleet hz`` against a real router, world and agent."""

from __future__ import annotations

import contextlib
import json
import re
import subprocess
import sys

import pytest

from fleet_harness import REPO, Fleet, wait_until, zenfleet
from zenfleet_protocol import keys

pytestmark = pytest.mark.integration


def _fleet_with_one_agent(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    states = probe.watch(keys.agent_state("a1"))
    fleet.start_world("lanes")
    fleet.start_agent("a1")
    wait_until(states, bool, timeout_s=60, what="a1's first state")


def test_echo_prints_decoded_states_world_info_and_liveliness(fleet: Fleet) -> None:
    _fleet_with_one_agent(fleet)
    bus = fleet.bus
    result = zenfleet("echo", keys.agent_state("a1"), "--count", "3", "--json", *bus)
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(lines) == 3
    assert all(line["type"] == "state" and line["message"]["id"] == "a1" for line in lines)
    ticks = [line["message"]["tick"] for line in lines]
    assert ticks == sorted(ticks)

    info = zenfleet("echo", keys.WORLD_INFO, "--count", "1", *bus)
    assert info.returncode == 0, info.stderr
    assert info.stdout.startswith(f"{keys.WORLD_INFO} world-info {{")
    assert '"name":"lanes"' in info.stdout

    alive = zenfleet("echo", "zenfleet/alive/**", "--count", "2", "--json", *bus)
    assert alive.returncode == 0, alive.stderr
    tokens = {json.loads(line)["key"] for line in alive.stdout.splitlines()}
    assert tokens == {keys.ALIVE_WORLD, keys.alive_agent("a1")}


def test_echo_shows_a_garbage_payload_as_one_line_and_goes_on(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    key = keys.agent_state("intruder")
    echo = subprocess.Popen(
        [sys.executable, "-m", "zenfleet", "echo", key, "--count", "2", *fleet.bus],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        # Published until echo has seen two (it may subscribe after the first few).
        publisher = probe.session.declare_publisher(key)
        while echo.poll() is None:
            publisher.put(b"\xc1 not msgpack")
            with contextlib.suppress(subprocess.TimeoutExpired):
                echo.wait(timeout=0.2)
        out, err = echo.communicate(timeout=30)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    assert echo.returncode == 0, err
    lines = out.splitlines()
    assert len(lines) == 2 and "Traceback" not in err
    assert all(line.startswith(f"{key} state error: ") for line in lines)
    assert b"\xc1 not msgpack".hex() in lines[0]


def test_echo_says_how_many_arrived_when_the_time_runs_out(fleet: Fleet) -> None:
    fleet.start_router()
    result = zenfleet(
        "echo", "zenfleet/nothing/here", "--count", "1", "--duration", "1", *fleet.bus
    )
    assert result.returncode == 1
    assert re.fullmatch(
        r"zenfleet echo: error: 0 of 1 messages on zenfleet/nothing/here in \d+\.\d s",
        result.stderr.strip(),
    ), result.stderr


def test_hz_reports_the_world_rate_jitter_and_bandwidth(fleet: Fleet) -> None:
    _fleet_with_one_agent(fleet)
    result = zenfleet(
        "hz", keys.WORLD_STATE, "--duration", "3", "--every", "1", "--json", *fleet.bus
    )
    assert result.returncode == 0, result.stderr
    reports = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(reports) >= 2
    final = reports[-1]
    assert final["key"] == keys.WORLD_STATE and final["total"] >= final["samples"] >= 2
    # The world ticks at 20 Hz when it keeps up; a loaded machine may make it slower, never
    # faster (the bound is loose: only the order of magnitude is checked here).
    assert 1.0 < final["rate_hz"] < 30.0
    assert final["min_s"] <= final["mean_s"] <= final["max_s"] and final["std_s"] >= 0
    assert final["bytes_per_s"] > 0
    text = zenfleet("hz", keys.WORLD_STATE, "--duration", "1.5", *fleet.bus)
    assert text.returncode == 0 and "Hz" in text.stdout.splitlines()[-1]
