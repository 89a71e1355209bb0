"""``zenfleet up`` runs the Rerun monitor and saves the run into its output folder by default."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet_harness import free_port, run_up
from rrd_reading import read_rrd
from zenfleet_world.scenario import load_scenario

pytestmark = pytest.mark.integration


def test_up_saves_a_recording_of_the_whole_run_and_says_how_to_open_it(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = run_up(out, "--scenario", "lanes", "--rate", "60", timeout_s=180)
    assert result.returncode == 0, result.stdout + result.stderr
    recording = out / "fleet.rrd"
    assert f"monitor --view {recording}" in result.stdout and f"rerun {recording}" in result.stdout
    rec = read_rrd(recording)
    ids = {a.id for a in load_scenario("lanes").agents}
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


def test_up_serves_the_web_viewer_on_the_ports_it_is_given(tmp_path: Path) -> None:
    web, grpc = free_port(), free_port()
    args = ("--scenario", "lanes", "--duration", "1", "--rerun", "serve")
    result = run_up(tmp_path / "run", *args, "--web-port", str(web), "--grpc-port", str(grpc))
    assert result.returncode == 0, result.stdout + result.stderr
    line = next(x for x in result.stdout.splitlines() if "web viewer at " in x)
    assert f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy" in line
