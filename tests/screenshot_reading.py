"""What a screenshot of the monitor's web viewer shows, counted in pixels (for the tests).

The default blueprint puts the map top left; on it the arena's border is a light line, the
agents are drawn in their own colours (:func:`zenfleet_operator.monitor_model.agent_colors`)
and the viewer draws every label on a flat grey box.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from zenfleet_operator.monitor_model import agent_colors

OBSTACLE_GREY = (120, 120, 120)
MAP_BACKGROUND = (25, 25, 30)
ARENA_BORDER = (200, 200, 200)
# The viewer draws a label on a flat grey box of this colour (measured on its screenshots).
LABEL_BOX = (124, 124, 127)


def map_pixels(png: Path) -> np.ndarray:
    """The map view's part of the screenshot (the default blueprint puts it top left)."""
    image = np.asarray(Image.open(png).convert("RGB")).astype(np.int16)
    height, width, _ = image.shape
    return image[int(0.06 * height) : int(0.7 * height), : int(0.6 * width)]


def near(pixels: np.ndarray, rgb: tuple[int, ...], tolerance: int = 40) -> int:
    """How many pixels are within ``tolerance`` of ``rgb`` on every channel."""
    return int(_near(pixels, rgb, tolerance).sum())


def _near(pixels: np.ndarray, rgb: tuple[int, ...], tolerance: int) -> np.ndarray:
    return (np.abs(pixels - np.array(rgb[:3])) <= tolerance).all(axis=-1)


def arena(pixels: np.ndarray) -> np.ndarray:
    """The inside of the arena's border (its long light lines), a few pixels in; empty if
    there is no border."""
    border = _near(pixels, ARENA_BORDER, 12)
    rows = np.flatnonzero(border.sum(axis=1) > 0.5 * max(1, border.sum(axis=1).max()))
    cols = np.flatnonzero(border.sum(axis=0) > 0.5 * max(1, border.sum(axis=0).max()))
    if len(rows) < 2 or len(cols) < 2 or rows[-1] - rows[0] < 40 or cols[-1] - cols[0] < 40:
        return pixels[:0, :0]
    return pixels[rows[0] + 4 : rows[-1] - 3, cols[0] + 4 : cols[-1] - 3]


@dataclass(frozen=True)
class MapLook:
    """What a screenshot's map shows: its dark ``background`` share, the pixels in the colour
    of some agent (dots, trails, goals) and how many agents' colours are there, obstacle
    pixels, and label-box pixels inside the arena."""

    background: float
    agent_px: int
    agent_colours: int
    obstacle_px: int
    label_px: int

    def fleet_drawn(self, agents: int) -> bool:
        # At ~20-70 px/m an agent disc (r = 0.2 m) is 50-600 px, an obstacle disc more.
        return (
            self.background >= 0.3
            and self.agent_px >= 150 * agents**0.5
            and self.agent_colours >= min(agents, 30)
            and self.obstacle_px >= 300
        )


def look(png: Path, agents: int) -> MapLook:
    pixels = map_pixels(png)
    background = near(pixels, MAP_BACKGROUND, 12) / (pixels.shape[0] * pixels.shape[1])
    per_colour = [near(pixels, tuple(c), 18) for c in agent_colors(agents)]
    inside = arena(pixels)
    return MapLook(
        background=background,
        agent_px=sum(per_colour),
        agent_colours=sum(1 for n in per_colour if n >= 10),
        # the label boxes' grey is near the obstacles': those pixels are not counted
        obstacle_px=int((_near(pixels, OBSTACLE_GREY, 15) & ~_near(pixels, LABEL_BOX, 3)).sum()),
        label_px=near(inside, LABEL_BOX, 3) if inside.size else 0,
    )
