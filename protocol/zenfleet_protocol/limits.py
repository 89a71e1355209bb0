"""The wire's limits: what every decoder of :mod:`zenfleet_protocol.messages` accepts.

Public for loaders whose output goes on the wire (the scenario loader): a scenario the world
accepts must not give world info, sensor packets or states that every agent then refuses.
"""

from __future__ import annotations

from zenfleet_protocol._validate import (
    MAX_COORD,
    MAX_ITEMS,
    MAX_NAME_LEN,
    MAX_PAYLOAD_BYTES,
    MAX_RANGE,
    MAX_TEXT_LEN,
    MAX_WHEEL_SPEED,
)

__all__ = [
    "MAX_COORD",
    "MAX_ITEMS",
    "MAX_NAME_LEN",
    "MAX_PAYLOAD_BYTES",
    "MAX_RANGE",
    "MAX_TEXT_LEN",
    "MAX_WHEEL_SPEED",
]
