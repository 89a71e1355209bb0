"""``zenfleet up`` end to end: it starts everything itself and reports per agent."""

from __future__ import annotations

import json
import uuid
from pathlib import Path

import pytest

from fleet_harness import free_port, zenfleet
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration


def test_up_runs_the_default_fleet_to_its_goals(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = zenfleet(
        "up",
        "--listen",
        f"tcp/127.0.0.1:{free_port()}",
        "--namespace",
        f"test-{uuid.uuid4().hex[:12]}",
        "--out",
        str(out),
        "--rate",
        "60",
        "--no-progress",
        timeout_s=180,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / "summary.json").read_text())
    ids = {a.id for a in load_scenario("default").agents}
    assert summary["success"] is True
    assert {a["id"] for a in summary["agents"]} == ids
    for agent in summary["agents"]:
        assert agent["status"] == "arrived" and agent["contacts"] == 0
        assert agent["time_s"] > 0 and agent["path_m"] > 0
    assert summary["outcome"] == "every agent reached its goal"
    for agent_id in ids:
        assert agent_id in result.stdout
        assert (out / "logs" / f"agent-{agent_id}.log").is_file()
    assert (out / "logs" / "world.log").is_file()


def test_up_ends_at_the_duration_and_says_so(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = zenfleet(
        "up",
        "--listen",
        f"tcp/127.0.0.1:{free_port()}",
        "--namespace",
        f"test-{uuid.uuid4().hex[:12]}",
        "--out",
        str(out),
        "--duration",
        "1",
        "--no-progress",
        timeout_s=120,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "duration of 1 s reached"
    assert summary["success"] is False
    assert 1.0 <= summary["t_s"] < 2.0
