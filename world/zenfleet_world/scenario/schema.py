"""The scenario schema: frozen dataclasses with SI units in every name (metres, seconds, radians).

Per-agent ``body`` / ``sensors`` overrides are already merged into each :class:`AgentSpec`,
so consumers never look at the defaults again. docs/scenarios.md is the TOML form of each.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

from zenfleet_protocol.cells import DEFAULT_RADIUS_M, cell_size_for

__all__ = [
    "MOVER_LOOPS",
    "AgentSpec",
    "BodySpec",
    "CircleObstacle",
    "CommSpec",
    "EnableFlags",
    "FieldSource",
    "FieldSpec",
    "MoverSpec",
    "Obstacle",
    "PolygonObstacle",
    "Scenario",
    "ScenarioError",
    "SegmentObstacle",
    "SensorSpec",
    "WorldSpec",
]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded; the message is one line ``<file>: <key>: <reason>``."""


@dataclass(frozen=True)
class WorldSpec:
    """The arena ``[0, w] x [0, h]`` (m, bordered by walls), control period and run length."""

    size_m: tuple[float, float]
    dt_s: float
    duration_s: float
    border: bool = True


@dataclass(frozen=True)
class BodySpec:
    """A differential-drive body: disc radius, wheel base ``L`` of paper eq. 1, wheel limit."""

    radius_m: float
    wheel_base_m: float
    max_wheel_speed_mps: float

    def to_dict(self) -> dict[str, float]:
        """The scenario's own TOML form (``radius``, ``wheel_base``, ``max_wheel_speed``)."""
        return {
            "radius": self.radius_m,
            "wheel_base": self.wheel_base_m,
            "max_wheel_speed": self.max_wheel_speed_mps,
        }


@dataclass(frozen=True)
class SensorSpec:
    """A ring of range sensors on the body's rim.

    ``angles_rad[i]`` is sensor i's mounting angle from the heading (counter-clockwise, 0 =
    straight ahead); each sensor sees a cone of width ``fov_rad`` sampled by ``rays_per_cone``
    rays, up to ``range_m``. Faults: Gaussian ``noise_m`` (std, m), ``dropout`` probability
    per reading, ``dead`` sensor indices (always read ``range_m``).
    """

    angles_rad: tuple[float, ...]
    range_m: float
    fov_rad: float
    rays_per_cone: int
    noise_m: float
    dropout: float
    dead: tuple[int, ...]

    @property
    def count(self) -> int:
        """Number of sensors S."""
        return len(self.angles_rad)

    def to_dict(self) -> dict[str, Any]:
        """Layout for ``world/info``: ``angles`` (rad), ``range`` (m), ``fov`` (rad), extras."""
        return {
            "angles": list(self.angles_rad),
            "range": self.range_m,
            "fov": self.fov_rad,
            "rays": self.rays_per_cone,
            "noise": self.noise_m,
            "dropout": self.dropout,
            "dead": list(self.dead),
        }


@dataclass(frozen=True)
class EnableFlags:
    """Layer 3 enables of one agent."""

    drive: bool = True
    dtg: bool = True
    oa: bool = True

    def to_dict(self) -> dict[str, bool]:
        """``{drive, dtg, oa}``."""
        return {"drive": self.drive, "dtg": self.dtg, "oa": self.oa}


@dataclass(frozen=True)
class CircleObstacle:
    """A static disc: ``center`` (m), ``radius_m``."""

    center: tuple[float, float]
    radius_m: float

    def to_dict(self) -> dict[str, Any]:
        """The scenario's TOML form ``{type = "circle", center, radius}``."""
        return {"type": "circle", "center": list(self.center), "radius": self.radius_m}


@dataclass(frozen=True)
class SegmentObstacle:
    """A zero-thickness wall from ``start`` to ``end`` (m)."""

    start: tuple[float, float]
    end: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        """The scenario's TOML form ``{type = "segment", start, end}``."""
        return {"type": "segment", "start": list(self.start), "end": list(self.end)}


@dataclass(frozen=True)
class PolygonObstacle:
    """A solid polygon given by its vertices (m), in order, at least 3, non-degenerate."""

    points: tuple[tuple[float, float], ...]

    def to_dict(self) -> dict[str, Any]:
        """The scenario's TOML form ``{type = "polygon", points}``."""
        return {"type": "polygon", "points": [list(p) for p in self.points]}


Obstacle = CircleObstacle | SegmentObstacle | PolygonObstacle

MOVER_LOOPS: Final = ("bounce", "cycle")


@dataclass(frozen=True)
class MoverSpec:
    """A scripted moving disc: ``radius_m``, waypoints ``path`` (m), ``speed_mps`` along it.

    ``loop = "bounce"`` goes back and forth along the path; ``"cycle"`` returns from the last
    waypoint to the first and goes round. It starts at ``path[0]`` at t = 0.
    """

    radius_m: float
    path: tuple[tuple[float, float], ...]
    speed_mps: float
    loop: str

    def to_dict(self) -> dict[str, Any]:
        """The scenario's TOML form ``{radius, path, speed, loop}``."""
        return {
            "radius": self.radius_m,
            "path": [list(p) for p in self.path],
            "speed": self.speed_mps,
            "loop": self.loop,
        }


@dataclass(frozen=True)
class FieldSource:
    """A Gaussian bump ``strength * exp(-|p - center|^2 / (2 sigma_m^2))``."""

    center: tuple[float, float]
    strength: float
    sigma_m: float


@dataclass(frozen=True)
class FieldSpec:
    """An environmental scalar field: ``base`` plus the sum of its sources, sampled at a point."""

    name: str
    sources: tuple[FieldSource, ...]
    base: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The scenario's TOML form ``{name, base, sources = [{center, strength, sigma}]}``."""
        return {
            "name": self.name,
            "base": self.base,
            "sources": [
                {"center": list(src.center), "strength": src.strength, "sigma": src.sigma_m}
                for src in self.sources
            ],
        }


@dataclass(frozen=True)
class CommSpec:
    """Layer 6 between agents: each hears the others within its communication radius
    (``radius_m``, the default of every agent; centre to centre), over key expressions cut into
    square cells of ``cell_m`` (m; None: sized from the largest radius, see
    :func:`zenfleet_protocol.cells.cell_size_for`)."""

    radius_m: float = DEFAULT_RADIUS_M
    cell_m: float | None = None


@dataclass(frozen=True)
class AgentSpec:
    """One scenario slot, with the default body and sensors already merged with its overrides.

    ``start`` is ``(x_m, y_m, heading_rad)``; ``goal`` is ``(x_m, y_m)`` or None.
    """

    id: str
    start: tuple[float, float, float]
    goal: tuple[float, float] | None
    enable: EnableFlags
    body: BodySpec
    sensors: SensorSpec
    #: Whose states it hears (m, centre to centre; :class:`CommSpec`).
    comm_radius_m: float = DEFAULT_RADIUS_M


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``source`` names where it came from (file path or built-in)."""

    name: str
    description: str
    seed: int
    world: WorldSpec
    body: BodySpec
    sensors: SensorSpec
    obstacles: tuple[Obstacle, ...]
    agents: tuple[AgentSpec, ...]
    source: str = field(default="<string>")
    movers: tuple[MoverSpec, ...] = ()
    fields: tuple[FieldSpec, ...] = ()
    comm: CommSpec = field(default_factory=CommSpec)
    #: What the loader accepted but a user should hear of (one line each, naming the file and
    #: the key): an agent that starts overlapping an obstacle or a mover, a goal on an obstacle.
    warnings: tuple[str, ...] = field(default=(), compare=False)

    @property
    def comm_cell_m(self) -> float:
        """The side of the cells Layer 6 is cut into (m): the scenario's, else sized for the
        largest communication radius of its agents."""
        if self.comm.cell_m is not None:
            return self.comm.cell_m
        return cell_size_for(max([self.comm.radius_m, *(a.comm_radius_m for a in self.agents)]))
