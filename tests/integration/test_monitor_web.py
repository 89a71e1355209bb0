"""The served web viewer in a real browser: headless Chromium, driven over the DevTools protocol.

Router, world, agents and ``zenfleet monitor --serve`` run as processes; Chromium opens the
viewer URL the monitor printed, and screenshots are taken until the map shows the fleet.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from cdp_browser import Browser
from fleet_harness import Fleet, free_port, run_up
from fleet_player import READY as PLAYING
from monitor_harness import (
    READY,
    start_monitor,
    start_player,
    stop_child,
    wait_line,
    world_ticks,
)
from screenshot_reading import MapLook, look

pytestmark = pytest.mark.integration

TESTS = Path(__file__).resolve().parents[1]
DATA = TESTS / "data"

#: Where a test keeps its screenshots when set (docs/monitor.md shows them).
SCREENSHOTS_ENV = "ZENFLEET_SCREENSHOTS"
KEEP_AFTER = 12  # turns of `between` before the kept screenshot


@pytest.fixture
def browser() -> Iterator[Browser]:
    b = Browser(width=1400, height=900)
    try:
        yield b
    finally:
        b.close()


def keep(browser: Browser, shot: Path, name: str, *, between: Callable[[], object]) -> None:
    """With ``ZENFLEET_SCREENSHOTS=DIR`` set, a later screenshot (the fleet under way, the
    viewer's start-up notices gone) goes to ``DIR/name`` for docs/monitor.md."""
    folder = os.environ.get(SCREENSHOTS_ENV)
    if folder:
        for _ in range(KEEP_AFTER):
            between()
        browser.screenshot(shot)
        shutil.copyfile(shot, Path(folder) / name)


def shoot_until_drawn(
    browser: Browser, url: str, shot: Path, agents: int, *, between: Callable[[], object]
) -> MapLook:
    """Open ``url`` and take screenshots (``between`` them) until the map shows the fleet."""
    blank = shot.with_name("blank.png")
    browser.screenshot(blank)
    assert not look(blank, agents).fleet_drawn(agents)  # about:blank: the check can fail
    browser.navigate(url, timeout_s=180.0)
    deadline = time.monotonic() + 240.0
    seen = look(blank, agents)
    while time.monotonic() < deadline:
        between()
        browser.screenshot(shot)
        seen = look(shot, agents)
        if seen.fleet_drawn(agents):
            return seen
    raise AssertionError(f"the map never showed the fleet: {seen} (screenshot {shot})")


@pytest.mark.timeout(480)  # software WebGL on a loaded 2-core box is slow to first paint
def test_web_viewer_shows_the_fleet_in_a_real_browser(fleet: Fleet, browser: Browser) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    ticks = world_ticks(probe)
    grpc_port, web_port = free_port(), free_port()
    monitor = start_monitor(
        fleet, "monitor", "--serve", "--grpc-port", str(grpc_port), "--web-port", str(web_port)
    )
    line = wait_line(monitor, "web viewer at ")
    url = line.split("web viewer at ", 1)[1].strip()
    assert url.startswith(f"http://127.0.0.1:{web_port}/?url=")  # loopback unless --bind
    wait_line(monitor, READY)
    fleet.start_world("default")
    for agent_id in ("a1", "a2", "a3"):
        fleet.start_agent(agent_id)
    ticks(20)  # the data is flowing before the page opens
    shot = fleet.tmp / "viewer.png"
    seen = shoot_until_drawn(browser, url, shot, 3, between=lambda: ticks(10))
    # A small fleet is labelled: the check for label boxes below can fail.
    assert seen.label_px >= 300, seen
    keep(browser, shot, "monitor-3-agents.png", between=lambda: ticks(20))
    assert stop_child(monitor) == 0


@pytest.mark.timeout(480)
@pytest.mark.parametrize(
    ("scenario", "agents", "ticks"), [("crowd20", 20, 300), ("crowd100", 100, 120)]
)
def test_a_big_fleet_is_drawn_in_its_colours_without_label_boxes(
    fleet: Fleet, browser: Browser, scenario: str, agents: int, ticks: int
) -> None:
    # A hundred agent processes do not fit this machine: tests/fleet_player.py plays an
    # in-process run of them onto the bus, as the world and the agents would publish it.
    fleet.start_router()
    grpc_port, web_port = free_port(), free_port()
    monitor = start_monitor(
        fleet, "monitor", "--serve", "--grpc-port", str(grpc_port), "--web-port", str(web_port)
    )
    url = wait_line(monitor, "web viewer at ").split("web viewer at ", 1)[1].strip()
    wait_line(monitor, READY)
    player = start_player(fleet, DATA / f"{scenario}.toml", "--ticks", str(ticks), "--rate", "20")
    wait_line(player, PLAYING, timeout_s=240)
    shot = fleet.tmp / f"viewer-{agents}.png"
    seen = shoot_until_drawn(browser, url, shot, agents, between=lambda: time.sleep(1.0))
    # Nearly every agent's own colour is on the map, and no id is drawn over it.
    assert seen.agent_colours >= min(agents, 30) and seen.label_px < 150, seen
    keep(browser, shot, f"monitor-{agents}-agents.png", between=lambda: time.sleep(1.0))
    assert stop_child(monitor) == 0


@pytest.mark.timeout(480)
def test_a_saved_run_opens_in_a_headless_browser_as_up_prints(
    tmp_path: Path, browser: Browser
) -> None:
    out = tmp_path / "run"
    result = run_up(out, "--scenario", "lanes", "--rate", "60", timeout_s=180)
    assert result.returncode == 0, result.stdout + result.stderr
    hint = next(line for line in result.stdout.splitlines() if "view it in a browser" in line)
    argv = shlex.split(hint.split("(no display needed): ", 1)[1])
    assert argv[1:3] == ["monitor", "--view"] and Path(argv[3]) == out / "fleet.rrd"
    assert Path(argv[0]).is_file()  # the zenfleet next to this Python, not whatever PATH has
    web_port, grpc_port = free_port(), free_port()
    # As printed, plus ports of its own: other tests and people share this machine.
    view = subprocess.Popen(
        [*argv, "--web-port", str(web_port), "--grpc-port", str(grpc_port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")},
    )
    try:
        assert view.stdout is not None
        first = view.stdout.readline()
        assert "web viewer of" in first, first
        url = first.rsplit(" at ", 1)[1].strip()
        assert url.startswith(f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1")
        shot = tmp_path / "recording.png"
        seen = shoot_until_drawn(browser, url, shot, 3, between=lambda: time.sleep(1.0))
        assert seen.label_px >= 300, seen  # the whole recording's map, labelled
        keep(browser, shot, "monitor-recording.png", between=lambda: time.sleep(1.0))
    finally:
        view.send_signal(signal.SIGINT)
        try:
            rest, _ = view.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            view.kill()
            view.communicate()
            raise
    assert view.returncode == 0, rest
    assert rest.strip().endswith("received SIGINT; stopped"), rest
