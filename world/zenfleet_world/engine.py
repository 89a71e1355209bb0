"""The in-process world: bodies, movers, sensors, fields and the clock of one scenario (no I/O).

Tick k is time ``k * dt``. :meth:`WorldEngine.sense` returns the readings of the state at tick
k; :meth:`WorldEngine.step` integrates k -> k+1 with the wheel commands for tick k. The Zenoh
world service and the in-process bench both drive this class, so a lockstep run over Zenoh
reproduces an in-process run to the bit.

Bodies are the scenario's slots, in order, followed by dynamic joiners admitted with
:meth:`WorldEngine.admit` (ids not in the scenario), each placed at a free spot drawn from its
own seeded generator.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field

import numpy as np

from zenfleet_world.fields import sample_field
from zenfleet_world.geometry import (
    FloatArray,
    Geometry,
    Proximity,
    build_geometry,
    is_small,
    proximity,
)
from zenfleet_world.movers import MoverTrack, build_tracks
from zenfleet_world.physics import clamp_wheels, step_bodies, wrap_angle
from zenfleet_world.scenario import AgentSpec, EnableFlags, Placement, Scenario
from zenfleet_world.sensors import FaultTable, RingTable, apply_faults, cast_flat

__all__ = ["BodyReading", "NoFreeSpotError", "WorldEngine", "mover_label"]

#: Bisection halvings when a mover is held at contact with a body.
_MOVER_BISECTION = 12


class NoFreeSpotError(RuntimeError):
    """No free position could be found for a dynamic joiner."""


def mover_label(index: int) -> str:
    """Contact label of mover ``index``: ``"mover:<i>"``."""
    return f"mover:{index}"


@dataclass(frozen=True)
class BodyReading:
    """What one body senses at a tick.

    ``pose`` ``(x_m, y_m, heading_rad)``; ``wheels`` ``(vR, vL)`` m/s actually applied in the
    last step (after clamping; zero at tick 0 and while frozen); ``ranges`` (S,) m with faults;
    ``contact`` whether the body touched something in the last step; ``fields`` the value of
    each scenario field at the body's position.
    """

    pose: tuple[float, float, float]
    wheels: tuple[float, float]
    ranges: tuple[float, ...]
    contact: bool
    fields: dict[str, float] = field(default_factory=dict)


def _reading(
    pose: tuple[float, ...],
    wheels: tuple[float, ...],
    ranges: tuple[float, ...],
    contact: bool,
    fields: dict[str, float],
) -> BodyReading:
    """A :class:`BodyReading` without the frozen dataclass ``__init__`` (five guarded
    ``object.__setattr__`` calls, ~2 µs, a thousand times a tick): the same fields, set at
    once. The caller guarantees the types (tuples of Python floats, a bool, a fresh dict)."""
    reading = object.__new__(BodyReading)
    reading.__dict__.update(pose=pose, wheels=wheels, ranges=ranges, contact=contact, fields=fields)
    return reading


class WorldEngine:
    """Deterministic world of one scenario: same scenario and commands -> same run, bit for bit.

    Sensor faults are counter-based draws of ``(seed, crc32(id), tick, sensor)``
    (:mod:`zenfleet_world.noise`), so one agent's faults do not depend on which other agents
    exist. Movers follow their paths at their speed, and hold where they would overlap a body.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.geometry: Geometry = build_geometry(scenario)
        self._tracks: tuple[MoverTrack, ...] = build_tracks(scenario.movers)
        self._mover_radius = np.array([t.radius_m for t in self._tracks], dtype=np.float64)
        self._mover_labels = tuple(mover_label(i) for i in range(len(self._tracks)))
        self._specs: list[AgentSpec] = list(scenario.agents)
        self.tick = 0
        self._mover_s: FloatArray = np.zeros(len(self._tracks))
        self._pose: FloatArray = np.zeros((0, 3))
        self._wheels: FloatArray = np.zeros((0, 2))
        self._contact: np.ndarray = np.zeros(0, dtype=np.bool_)
        self._readings: dict[str, BodyReading] | None = None
        self._near: Proximity | None = None
        self._rebuild()
        self.reset()

    # ---- membership ------------------------------------------------------------------------

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """Ids of every body: scenario slots in order, then dynamic joiners in joining order."""
        return self._ids

    @property
    def slots(self) -> tuple[AgentSpec, ...]:
        """The spec of every body (a joiner's ``start`` is where it was placed)."""
        return tuple(self._specs)

    def __contains__(self, agent_id: object) -> bool:
        """Whether the world has a body for ``agent_id``."""
        return agent_id in self._index

    def slot(self, agent_id: str) -> AgentSpec | None:
        """The spec of ``agent_id``'s body, or None."""
        i = self._index.get(agent_id)
        return None if i is None else self._specs[i]

    def admit(self, agent_id: str) -> AgentSpec:
        """The body of ``agent_id``; an unknown id gets a new body at a free spot, now.

        The joiner has the scenario's default body, sensors and enables and no goal; its spot
        is drawn from ``default_rng([seed, crc32(id)])``, clear of obstacles, mover paths and
        the other bodies' current positions. Raises :class:`NoFreeSpotError` if none is found.
        """
        spec = self.slot(agent_id)
        if spec is not None:
            return spec
        body = self.scenario.body
        placed = Placement(
            self.scenario.world.size_m,
            list(self.scenario.obstacles),
            [
                (float(p[0]), float(p[1]), float(r))
                for p, r in zip(self._pose, self._radius, strict=True)
            ]
            + [(x, y, r) for x, y, r in self.movers()],
            list(self.scenario.movers),
        )
        rng = np.random.default_rng([self.scenario.seed, zlib.crc32(agent_id.encode())])
        w, h = self.scenario.world.size_m
        spot = placed.find(rng, (0.0, 0.0, w, h), body.radius_m)
        if spot is None:
            raise NoFreeSpotError(f"no free spot for agent {agent_id!r} in the arena")
        heading = float(rng.uniform(-math.pi, math.pi))
        spec = AgentSpec(
            id=agent_id,
            start=(spot[0], spot[1], heading),
            goal=None,
            enable=EnableFlags(),
            body=body,
            sensors=self.scenario.sensors,
            comm_radius_m=self.scenario.comm.radius_m,
        )
        self._specs.append(spec)
        self._rebuild()
        phi = float(wrap_angle(np.array([heading]))[0])
        self._pose = np.vstack([self._pose, [[spot[0], spot[1], phi]]])
        self._wheels = np.vstack([self._wheels, np.zeros((1, 2))])
        self._contact = np.append(self._contact, False)
        self._readings = None
        self._near = None
        return spec

    def withdraw(self, agent_id: str) -> None:
        """Remove the body of a dynamic joiner (one :meth:`admit` placed); the scenario's
        slots are never removed (ValueError), nor is an unknown id."""
        i = self._index.get(agent_id)
        if i is None or i < len(self.scenario.agents):
            raise ValueError(f"{agent_id!r} is not a dynamic joiner's body")
        del self._specs[i]
        self._rebuild()
        keep = np.arange(len(self._pose)) != i
        self._pose = self._pose[keep]
        self._wheels = self._wheels[keep]
        self._contact = self._contact[keep]
        self._readings = None
        self._near = None

    def _rebuild(self) -> None:
        specs = self._specs
        self._ids: tuple[str, ...] = tuple(a.id for a in specs)
        self._index = {agent_id: i for i, agent_id in enumerate(self._ids)}
        self._radius = np.array([a.body.radius_m for a in specs], dtype=np.float64)
        self._wheel_base = np.array([a.body.wheel_base_m for a in specs], dtype=np.float64)
        self._max_speed = np.array([a.body.max_wheel_speed_mps for a in specs], dtype=np.float64)
        layouts = [a.sensors for a in specs]
        self._rings = RingTable.build(layouts)
        self._faults = FaultTable.build(layouts, [zlib.crc32(i.encode()) for i in self._ids])
        self._bounds = np.cumsum(self._rings.body_count)[:-1]

    # ---- clock -----------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        """Simulated time (s) of the current tick: ``tick * dt``."""
        return self.tick * self.scenario.world.dt_s

    def reset(self) -> None:
        """Back to tick 0: every body at its start, wheels 0, no contact, movers at their start."""
        self.tick = 0
        starts = np.array([a.start for a in self._specs], dtype=np.float64).reshape(-1, 3)
        starts[:, 2] = wrap_angle(starts[:, 2])
        self._pose = starts
        self._wheels = np.zeros((len(self._specs), 2))
        self._contact = np.zeros(len(self._specs), dtype=np.bool_)
        self._mover_s = np.zeros(len(self._tracks))
        self._readings = None
        self._near = None

    # ---- state -----------------------------------------------------------------------------

    def movers(self) -> tuple[tuple[float, float, float], ...]:
        """``(x_m, y_m, radius_m)`` of every mover at the current tick."""
        return tuple(
            (*track.position(float(s)), track.radius_m)
            for track, s in zip(self._tracks, self._mover_s, strict=True)
        )

    def _mover_array(self) -> FloatArray:
        if not self._tracks:
            return np.zeros((0, 3))
        return np.array(self.movers(), dtype=np.float64).reshape(-1, 3)

    def poses(self) -> dict[str, tuple[float, float, float]]:
        """Current pose ``(x_m, y_m, heading_rad)`` of every body."""
        return {
            agent_id: (p[0], p[1], p[2])
            for agent_id, p in zip(self._ids, self._pose.tolist(), strict=True)
        }

    def ranges_flat(self) -> FloatArray:
        """Readings (S,) m of every sensor of every body (bodies in order), faults applied."""
        movers = self._mover_array()
        clean = cast_flat(
            self.geometry,
            self._rings,
            self._pose,
            self._radius,
            extra_circles=movers,
            near=self._proximity(movers),
        )
        return apply_faults(
            clean,
            self._rings.sensor_range,
            self._faults,
            seed=self.scenario.seed,
            tick=self.tick,
        )

    def _proximity(self, movers: FloatArray) -> Proximity | None:
        """The current tick's proximity tables (small scenes only; computed once per tick and
        shared by the sensors and the step: neither result depends on whether they are)."""
        if self._near is None and is_small(self.geometry, len(self._pose), len(movers)):
            self._near = proximity(self.geometry, self._pose[:, :2], self._radius, movers)
        return self._near

    def sense(self) -> dict[str, BodyReading]:
        """Readings of every body for the current tick (computed once per tick, then cached)."""
        if self._readings is None:
            flat = self.ranges_flat()
            counts = self._rings.body_count
            n = len(self._ids)
            if n == 0:
                ranges = []  # a world without bodies (yet): agents may still join
            elif bool((counts == counts[0]).all()):
                # Same ring on every body: one (N, S) view, one tolist, a tuple per row.
                ranges = list(map(tuple, flat.reshape(n, int(counts[0])).tolist()))
            else:
                values = flat.tolist()
                ends = np.cumsum(counts).tolist()
                ranges = [tuple(values[a:b]) for a, b in zip([0, *ends[:-1]], ends, strict=True)]
            names = [spec.name for spec in self.scenario.fields]
            per_field = [
                sample_field(spec, self._pose[:, :2]).tolist() for spec in self.scenario.fields
            ]
            fields = (
                [dict(zip(names, row, strict=True)) for row in zip(*per_field, strict=True)]
                if names
                else [{} for _ in range(n)]
            )
            self._readings = {
                agent_id: _reading(pose, wheels, rng, contact, values)
                for agent_id, pose, wheels, rng, contact, values in zip(
                    self._ids,
                    map(tuple, self._pose.tolist()),
                    map(tuple, self._wheels.tolist()),
                    ranges,
                    self._contact.tolist(),
                    fields,
                    strict=True,
                )
            }
        return dict(self._readings)

    # ---- step ------------------------------------------------------------------------------

    def step(
        self, wheels: Mapping[str, tuple[float, float]], *, frozen: Collection[str] = ()
    ) -> list[tuple[str, str]]:
        """Integrate tick k -> k+1.

        ``wheels`` maps agent id -> ``(vR, vL)`` m/s (clamped to the body's limit keeping the
        curvature; a missing id drives 0, a non-finite command stops); bodies in ``frozen`` do
        not move. Bodies stop at contact with obstacles, walls, movers (at their tick-k
        positions) and each other; then movers advance, holding where they would overlap a
        body. Returns the contacts of this step as ``(agent_id, other)`` with ``other`` an
        agent id or a label (``"wall"``, ``"obstacle:<i>"``, ``"mover:<i>"``), each once.
        Unknown ids raise ``KeyError``.
        """
        n = len(self._ids)
        command = np.zeros((n, 2))
        if wheels:
            index = self._index
            try:
                rows = [index[agent_id] for agent_id in wheels]
            except KeyError as exc:
                raise KeyError(f"unknown agent id {exc.args[0]!r}") from None
            command[rows] = np.array(list(wheels.values()), dtype=np.float64).reshape(-1, 2)
        mask = np.zeros(n, dtype=np.bool_)
        for agent_id in frozen:
            mask[self._require(agent_id)] = True
        command = clamp_wheels(command, self._max_speed)
        command[mask] = 0.0
        movers = self._mover_array()
        result = step_bodies(
            self.geometry,
            self._pose,
            command,
            self._radius,
            self._wheel_base,
            self.scenario.world.dt_s,
            frozen=mask,
            extra_circles=movers,
            extra_labels=self._mover_labels,
            near=self._proximity(movers),
        )
        self._pose = result.pose
        self._near = None
        self._wheels = command
        contact = result.contact.copy()
        named = [
            (self._ids[i], other if isinstance(other, str) else self._ids[other])
            for i, other in result.contacts
        ]
        for i, m in self._advance_movers():
            contact[i] = True
            pair = (self._ids[i], self._mover_labels[m])
            if pair not in named:
                named.append(pair)
        self._contact = contact
        self.tick += 1
        self._readings = None
        return named

    def _advance_movers(self) -> list[tuple[int, int]]:
        """Move every mover by ``speed·dt`` along its path, holding at contact with a body.

        Returns ``(body, mover)`` for every body a mover touched (held at). A mover already
        overlapping a body (a joiner placed while it passed) may move away but not deeper.
        """
        dt = self.scenario.world.dt_s
        touched: list[tuple[int, int]] = []
        xy = self._pose[:, :2]
        for m, track in enumerate(self._tracks):
            s0 = float(self._mover_s[m])
            ds = track.speed_mps * dt
            if ds <= 0.0 or track.period_m <= 0.0:
                continue
            reach = ds + track.radius_m + self._radius + 1e-9
            p0 = np.array(track.position(s0))
            near = np.flatnonzero(np.hypot(xy[:, 0] - p0[0], xy[:, 1] - p0[1]) <= reach)
            if len(near) == 0:
                self._mover_s[m] = s0 + ds
                continue
            pts, rad = xy[near], self._radius[near] + track.radius_m
            gap0 = np.hypot(*(pts - p0).T) - rad

            def blocked(
                s: float,
                pts: FloatArray = pts,
                rad: FloatArray = rad,
                gap0: FloatArray = gap0,
                track: MoverTrack = track,
            ) -> np.ndarray:
                gap = np.hypot(*(pts - np.array(track.position(s))).T) - rad
                out: np.ndarray = (gap < 0.0) & (gap < gap0)
                return out

            n_sub = max(1, math.ceil(ds / (0.5 * track.radius_m)))
            stop = s0 + ds
            for k in range(1, n_sub + 1):
                s_k = s0 + ds * k / n_sub
                if blocked(s_k).any():
                    lo, hi = s0 + ds * (k - 1) / n_sub, s_k
                    for _ in range(_MOVER_BISECTION):
                        mid = 0.5 * (lo + hi)
                        if blocked(mid).any():
                            hi = mid
                        else:
                            lo = mid
                    stop = lo
                    touched.extend((int(near[j]), m) for j in np.flatnonzero(blocked(hi)))
                    break
            self._mover_s[m] = stop
        return touched

    def _require(self, agent_id: str) -> int:
        try:
            return self._index[agent_id]
        except KeyError:
            raise KeyError(f"unknown agent id {agent_id!r}") from None
