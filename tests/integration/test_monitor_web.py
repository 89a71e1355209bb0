"""The served web viewer in a real browser: headless Chromium, driven over the DevTools protocol.

Router, world, agents and ``zenfleet monitor --serve`` run as processes; Chromium opens the
viewer URL the monitor printed, and screenshots are taken until the map shows the fleet.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cdp_browser import Browser
from fleet_harness import Fleet, free_port
from monitor_harness import READY, start_monitor, stop_child, wait_line, world_ticks
from zenfleet_operator.monitor_model import STATUS_COLORS

pytestmark = pytest.mark.integration

OBSTACLE_GREY = (120, 120, 120)
MAP_BACKGROUND = (25, 25, 30)
# Colours no viewer chrome uses (idle grey would match text antialiasing).
SATURATED_STATUSES = ("driving", "arrived", "stopped", "blocked", "no-world")


@pytest.fixture
def browser() -> Iterator[Browser]:
    b = Browser(width=1200, height=760)  # fewer pixels: faster software rendering
    try:
        yield b
    finally:
        b.close()


def map_pixels(png: Path) -> np.ndarray:
    """The map view's part of the screenshot (the default blueprint puts it top left)."""
    image = np.asarray(Image.open(png).convert("RGB")).astype(np.int16)
    height, width, _ = image.shape
    return image[int(0.1 * height) : int(0.65 * height), : int(0.55 * width)]


def near(pixels: np.ndarray, rgb: tuple[int, ...], tolerance: int = 40) -> int:
    """How many pixels are within ``tolerance`` of ``rgb`` on every channel."""
    return int((np.abs(pixels - np.array(rgb[:3])) <= tolerance).all(axis=-1).sum())


def fleet_drawn(png: Path) -> tuple[bool, str]:
    """Is the map view there (its dark background) with agents and obstacles drawn on it?"""
    pixels = map_pixels(png)
    background = near(pixels, MAP_BACKGROUND, 12) / (pixels.shape[0] * pixels.shape[1])
    agents = sum(near(pixels, STATUS_COLORS[s], 40) for s in SATURATED_STATUSES)
    obstacles = near(pixels, OBSTACLE_GREY, 15)
    detail = f"background {background:.0%}, agent px={agents}, obstacle px={obstacles}"
    # At ~70 px/m an agent disc (r = 0.2 m) is ~600 px and an obstacle (r = 0.25 m) ~950 px.
    return background >= 0.3 and agents >= 600 and obstacles >= 600, detail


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

    blank = fleet.tmp / "blank.png"
    browser.screenshot(blank)
    assert not fleet_drawn(blank)[0]  # about:blank: the check can fail
    browser.navigate(url, timeout_s=180.0)
    deadline = time.monotonic() + 240.0
    shot = fleet.tmp / "viewer.png"
    drawn, detail = False, "no screenshot"
    while time.monotonic() < deadline:
        ticks(10)  # half a second of new data between screenshots
        browser.screenshot(shot)
        drawn, detail = fleet_drawn(shot)
        if drawn:
            break
    assert drawn, f"the map never showed the fleet: {detail} (screenshot {shot})"
    assert stop_child(monitor) == 0
