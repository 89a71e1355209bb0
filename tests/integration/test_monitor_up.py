"""``zenfleet up`` runs the Rerun monitor and saves the run into its output folder by default."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet_harness import run_up
from rrd_reading import read_rrd
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration


def test_up_saves_a_recording_of_the_whole_run_and_says_how_to_open_it(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = run_up(out, "--rate", "60", timeout_s=180)
    assert result.returncode == 0, result.stdout + result.stderr
    recording = out / "fleet.rrd"
    assert "replay it with: " in result.stdout and f"rerun {recording}" in result.stdout
    rec = read_rrd(recording)
    ids = {a.id for a in load_scenario("default").agents}
    assert set(rec.flat("/map/agents", "Points2D:labels")) == ids
    ticks = rec.ticks("/map/agents")
    # from the first ticks (a publisher may drop its very first puts), each exactly once
    assert ticks[0] <= 5 and ticks == list(range(ticks[0], ticks[-1] + 1))
    assert rec.is_static("/map/obstacles/discs")
    for agent_id in ids:
        lines = rec.flat(f"/events/{agent_id}", "TextLog:text")
        assert any("→ arrived" in line for line in lines), lines
        # up stops the agents before the monitor: their last words are in the recording
        assert lines[-1].endswith(f"{agent_id}: arrived → stopped"), lines
    assert (out / "logs" / "monitor.log").is_file()


def test_up_without_rerun_starts_no_monitor(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = run_up(out, "--duration", "1", "--rerun", "off", timeout_s=120)
    assert "duration of 1 s reached" in result.stdout, result.stdout + result.stderr
    assert not (out / "fleet.rrd").exists() and not (out / "logs" / "monitor.log").exists()
