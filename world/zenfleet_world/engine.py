"""The in-process world: bodies, sensors and the clock of one scenario (no I/O).

Tick k is time ``k * dt``. :meth:`WorldEngine.sense` returns the readings of the state at tick
k; :meth:`WorldEngine.step` integrates k -> k+1 with the wheel commands for tick k. The Zenoh
world service and the in-process bench both drive this class, so a lockstep run over Zenoh
reproduces an in-process run to the bit.
"""

from __future__ import annotations

import zlib
from collections.abc import Collection, Mapping
from dataclasses import dataclass

import numpy as np

from zenfleet_world.geometry import FloatArray, Geometry, build_geometry
from zenfleet_world.physics import clamp_wheels, step_bodies, wrap_angle
from zenfleet_world.scenario import Scenario
from zenfleet_world.sensors import apply_faults, cast_ranges

__all__ = ["BodyReading", "WorldEngine"]


@dataclass(frozen=True)
class BodyReading:
    """What one body senses at a tick.

    ``pose`` ``(x_m, y_m, heading_rad)``; ``wheels`` ``(vR, vL)`` m/s actually applied in the
    last step (after clamping; zero at tick 0 and while frozen); ``ranges`` (S,) m with faults;
    ``contact`` whether the body touched something in the last step.
    """

    pose: tuple[float, float, float]
    wheels: tuple[float, float]
    ranges: tuple[float, ...]
    contact: bool


class WorldEngine:
    """Deterministic world of one scenario: same scenario and commands -> same run, bit for bit.

    Each agent owns a noise generator ``np.random.default_rng([seed, crc32(id)])``, so one
    agent's sensor faults do not depend on which other agents exist.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.geometry: Geometry = build_geometry(scenario)
        agents = scenario.agents
        self.agent_ids: tuple[str, ...] = tuple(a.id for a in agents)
        self._index = {agent_id: i for i, agent_id in enumerate(self.agent_ids)}
        self._radius = np.array([a.body.radius_m for a in agents], dtype=np.float64)
        self._wheel_base = np.array([a.body.wheel_base_m for a in agents], dtype=np.float64)
        self._max_speed = np.array([a.body.max_wheel_speed_mps for a in agents], dtype=np.float64)
        self._layouts = tuple(a.sensors for a in agents)
        self.tick = 0
        self._pose: FloatArray = np.zeros((len(agents), 3))
        self._wheels: FloatArray = np.zeros((len(agents), 2))
        self._contact = np.zeros(len(agents), dtype=np.bool_)
        self._rngs: tuple[np.random.Generator, ...] = ()
        self._readings: dict[str, BodyReading] | None = None
        self.reset()

    @property
    def t_s(self) -> float:
        """Simulated time (s) of the current tick: ``tick * dt``."""
        return self.tick * self.scenario.world.dt_s

    def reset(self) -> None:
        """Back to tick 0: scenario starts, wheels 0, no contact, fresh noise generators."""
        self.tick = 0
        starts = np.array([a.start for a in self.scenario.agents], dtype=np.float64).reshape(-1, 3)
        starts[:, 2] = wrap_angle(starts[:, 2])
        self._pose = starts
        self._wheels = np.zeros((len(self.agent_ids), 2))
        self._contact = np.zeros(len(self.agent_ids), dtype=np.bool_)
        self._rngs = tuple(
            np.random.default_rng([self.scenario.seed, zlib.crc32(agent_id.encode())])
            for agent_id in self.agent_ids
        )
        self._readings = None

    def sense(self) -> dict[str, BodyReading]:
        """Readings of every body for the current tick (computed once per tick, then cached)."""
        if self._readings is None:
            clean = cast_ranges(self.geometry, self._pose, self._radius, self._layouts)
            readings: dict[str, BodyReading] = {}
            for i, agent_id in enumerate(self.agent_ids):
                ranges = apply_faults(clean[i], self._layouts[i], self._rngs[i])
                x, y, phi = (float(v) for v in self._pose[i])
                readings[agent_id] = BodyReading(
                    pose=(x, y, phi),
                    wheels=(float(self._wheels[i, 0]), float(self._wheels[i, 1])),
                    ranges=tuple(float(r) for r in ranges),
                    contact=bool(self._contact[i]),
                )
            self._readings = readings
        return dict(self._readings)

    def step(
        self, wheels: Mapping[str, tuple[float, float]], *, frozen: Collection[str] = ()
    ) -> list[tuple[str, str]]:
        """Integrate tick k -> k+1.

        ``wheels`` maps agent id -> ``(vR, vL)`` m/s (clamped to the body's limit keeping the
        curvature; a missing id drives 0, a non-finite command stops); bodies in ``frozen`` do
        not move. Returns the contacts of this step as ``(agent_id, other)`` with ``other`` an
        agent id or a geometry label (``"wall"``, ``"obstacle:<i>"``). Unknown ids raise
        ``KeyError``.
        """
        n = len(self.agent_ids)
        command = np.zeros((n, 2))
        for agent_id, (v_right, v_left) in wheels.items():
            command[self._require(agent_id)] = (v_right, v_left)
        mask = np.zeros(n, dtype=np.bool_)
        for agent_id in frozen:
            mask[self._require(agent_id)] = True
        command = clamp_wheels(command, self._max_speed)
        command[mask] = 0.0
        result = step_bodies(
            self.geometry,
            self._pose,
            command,
            self._radius,
            self._wheel_base,
            self.scenario.world.dt_s,
            frozen=mask,
        )
        self._pose = result.pose
        self._wheels = command
        self._contact = result.contact
        self.tick += 1
        self._readings = None
        return [
            (self.agent_ids[i], other if isinstance(other, str) else self.agent_ids[other])
            for i, other in result.contacts
        ]

    def poses(self) -> dict[str, tuple[float, float, float]]:
        """Current pose ``(x_m, y_m, heading_rad)`` of every body."""
        return {
            agent_id: (float(p[0]), float(p[1]), float(p[2]))
            for agent_id, p in zip(self.agent_ids, self._pose, strict=True)
        }

    def _require(self, agent_id: str) -> int:
        try:
            return self._index[agent_id]
        except KeyError:
            raise KeyError(f"unknown agent id {agent_id!r}") from None
