"""What the monitor shows, as batched numpy arrays: the pure half of ``zenfleet monitor``.

Messages in (``WorldInfo``, ``WorldState``, ``AgentState``, ``AgentEvent``, ``SensorPacket``),
arrays out; no Zenoh, no Rerun (the adapter in :mod:`zenfleet_operator.monitor` logs them).
The whole fleet is a handful of batched arrays — one row per agent — so the viewer draws a
few entities however many agents there are.

Conventions: positions are world metres ``(x, y)`` with y up (the adapter flips the 2D view),
angles radians, speeds m/s, colours RGBA ``uint8``. Every per-agent array has one row per
agent of :class:`FleetIndex`, in its order; a value not known (an agent that has not reported
for a tick) is NaN.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from zenfleet_protocol.messages import (
    AgentEvent,
    AgentState,
    SensorLayout,
    SensorPacket,
    WorldInfo,
    WorldState,
)

Floats = npt.NDArray[np.float64]
Colors = npt.NDArray[np.uint8]

#: The colour of the ring drawn around an agent by status (RGBA); a driving agent has none.
STATUS_COLORS: Final[Mapping[str, tuple[int, int, int, int]]] = {
    "idle": (160, 160, 160, 255),
    "driving": (40, 120, 255, 255),
    "arrived": (40, 200, 80, 255),
    "stopped": (255, 165, 0, 255),
    "blocked": (230, 40, 40, 255),
    "no-world": (170, 80, 220, 255),
}
UNKNOWN_STATUS_COLOR: Final = (255, 255, 255, 255)
#: Statuses without a ring: the usual state of a moving fleet, so only the exceptions show.
PLAIN_STATUSES: Final = frozenset({"driving"})
#: How far outside the body a status ring is drawn (m).
RING_GAP_M: Final = 0.07
#: Agents' ids are drawn on the map up to this fleet size; beyond it they overlap into noise
#: (the viewer still shows an agent's id on hover).
LABEL_LIMIT: Final = 12

#: Controller internals plotted per agent: series name -> display name.
QUANTITIES: Final[Mapping[str, str]] = {
    "A2": "A²",
    "B2": "B²",
    "dphi_oa": "Δφ_OA (rad)",
    "dphi_dtg": "Δφ_DTG (rad)",
    "phi_ref": "φ_ref (rad)",
    "v_ref": "v_ref (m/s)",
    "wheel_ref_right": "v_R ref (m/s)",
    "wheel_ref_left": "v_L ref (m/s)",
}
SPEED: Final = "speed"  # measured from world/state poses, m/s

DEFAULT_RADIUS_M: Final = 0.2
CIRCLE_SEGMENTS: Final = 48

# The first agents' colours: distinct, bright enough on the map's dark background and on the
# plots' (none of them a grey, which is the obstacles' colour).
_PALETTE: Final = np.array(
    [
        (66, 165, 245),
        (255, 152, 0),
        (102, 187, 106),
        (239, 83, 80),
        (171, 71, 188),
        (38, 198, 218),
        (255, 238, 88),
        (236, 64, 122),
        (255, 112, 67),
        (156, 204, 101),
    ],
    dtype=np.uint8,
)
_GOLDEN_TURN: Final = 0.618033988749895


def _hsv_rgb(hue: float, saturation: float, value: float) -> tuple[int, int, int]:
    sector = int(hue * 6.0) % 6
    f = hue * 6.0 - math.floor(hue * 6.0)
    p, q, t = (
        value * (1 - saturation),
        value * (1 - f * saturation),
        value * (1 - (1 - f) * saturation),
    )
    rgb = [(value, t, p), (q, value, p), (p, value, t), (p, q, value), (t, p, value), (value, p, q)]
    return tuple(round(255 * c) for c in rgb[sector])  # type: ignore[return-value]


def agent_colors(count: int) -> Colors:
    """``(count, 4)`` RGBA: one stable colour per agent index, shared by its dot, heading,
    trail, goal and plot lines. The first ten are a hand-picked palette; after them hues step
    by the golden angle (no two neighbours in the index alike), in three brightness bands."""
    rows = [tuple(int(c) for c in _PALETTE[i]) for i in range(min(count, len(_PALETTE)))]
    for i in range(len(_PALETTE), count):
        band = (i // 7) % 3
        rows.append(_hsv_rgb((i * _GOLDEN_TURN) % 1.0, 0.65 + 0.1 * band, 1.0 - 0.12 * band))
    rgba = np.array(rows, dtype=np.uint8).reshape(count, 3)
    return np.hstack([rgba, np.full((count, 1), 255, dtype=np.uint8)])


def labels_shown(count: int) -> bool:
    """Whether ids are drawn on the map for a fleet of ``count`` agents."""
    return count <= LABEL_LIMIT


def status_colors(statuses: Sequence[str | None]) -> Colors:
    """``(N, 4)`` RGBA of each status (white for an agent whose status is not known yet)."""
    rows = [
        STATUS_COLORS.get(s, UNKNOWN_STATUS_COLOR) if s else UNKNOWN_STATUS_COLOR for s in statuses
    ]
    return np.array(rows, dtype=np.uint8).reshape(len(rows), 4)


def circle(center: tuple[float, float], radius_m: float, segments: int = 24) -> Floats:
    """A closed polyline ``(segments + 1, 2)`` around ``center``."""
    angles = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    return np.column_stack(
        [center[0] + radius_m * np.cos(angles), center[1] + radius_m * np.sin(angles)]
    )


@dataclass(frozen=True)
class Rings:
    """Status rings: one closed polyline per agent whose status is not plain, and its colour."""

    strips: tuple[Floats, ...]
    colors: Colors


def status_rings(positions: Floats, radii: Floats, statuses: Sequence[str | None]) -> Rings:
    """A ring :data:`RING_GAP_M` outside each shown agent whose status is known and not in
    :data:`PLAIN_STATUSES`, in :data:`STATUS_COLORS`."""
    strips: list[Floats] = []
    colors: list[tuple[int, int, int, int]] = []
    for row, status in enumerate(statuses):
        if status is None or status in PLAIN_STATUSES or math.isnan(positions[row, 0]):
            continue
        center = (float(positions[row, 0]), float(positions[row, 1]))
        strips.append(circle(center, float(radii[row]) + RING_GAP_M))
        colors.append(STATUS_COLORS.get(status, UNKNOWN_STATUS_COLOR))
    return Rings(tuple(strips), np.array(colors, dtype=np.uint8).reshape(len(colors), 4))


def goal_crosses(goals: Floats, half_m: float = 0.12) -> Floats:
    """``(2G, 2, 2)``: two crossed segments (an ×) per goal, ``half_m`` from its centre."""
    d = half_m / math.sqrt(2.0)
    corners = np.array([[[-d, -d], [d, d]], [[-d, d], [d, -d]]])  # (2 segments, 2 ends, xy)
    crosses: Floats = (goals[:, None, None, :] + corners[None]).reshape(2 * len(goals), 2, 2)
    return crosses


def grid_step_m(size_m: tuple[float, float]) -> float:
    """The map grid's spacing: about ten to twenty cells along the longer side."""
    longest = max(size_m)
    for step in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0):
        if longest / step <= 20.0:
            return step
    return 10.0 ** math.ceil(math.log10(longest / 20.0))


#: At most this many scale steps along a side (so their labels stay apart), marks on every
#: grid line or on every 2nd, 4th, 5th, 10th … (a round number of metres).
MAX_MARKS: Final = 8
_MARK_EVERY: Final = (1, 2, 4, 5, 10, 20, 40, 50, 100)


@dataclass(frozen=True)
class Grid:
    """Grid lines ``(K, 2, 2)`` every ``step_m`` inside the arena and the scale's marks:
    ``mark_positions`` ``(M, 2)`` just outside the arena's lower and left edges, labelled, on
    every grid line or on every few, so that a side has at most :data:`MAX_MARKS` steps."""

    step_m: float
    lines: Floats
    mark_positions: Floats
    mark_labels: tuple[str, ...]


def grid(size_m: tuple[float, float]) -> Grid:
    """The grid and scale of an arena ``(w, h)`` m with its corner at the origin."""
    w, h = size_m
    step = grid_step_m(size_m)
    xs = np.arange(step, w - 1e-9, step)
    ys = np.arange(step, h - 1e-9, step)
    lines = [((x, 0.0), (x, h)) for x in xs] + [((0.0, y), (w, y)) for y in ys]
    every = next(k for k in _MARK_EVERY if max(w, h) / (step * k) <= MAX_MARKS)
    mark_xs = [float(x) for x in np.arange(0.0, w + 1e-9, step * every)]
    mark_ys = [float(y) for y in np.arange(step * every, h + 1e-9, step * every)]
    offset = 0.04 * max(w, h)
    marks = [(x, -offset) for x in mark_xs] + [(-offset, y) for y in mark_ys]
    labels = [f"{v:g} m" for v in (*mark_xs, *mark_ys)]
    return Grid(
        step_m=step,
        lines=np.array(lines, dtype=np.float64).reshape(len(lines), 2, 2),
        mark_positions=np.array(marks, dtype=np.float64).reshape(len(marks), 2),
        mark_labels=tuple(labels),
    )


# -- the static scene ---------------------------------------------------------------------------


@dataclass(frozen=True)
class StaticScene:
    """What never moves: the arena border, disc obstacles and outlined ones.

    ``arena`` is the closed border ``(5, 2)``; ``disc_centers`` ``(n, 2)`` and ``disc_radii``
    ``(n,)`` are the circle obstacles; ``outlines`` are polylines ``(k_i, 2)`` (segments are
    2 points, polygons closed); ``problems`` names every obstacle that could not be drawn.
    """

    size_m: tuple[float, float]
    arena: Floats
    disc_centers: Floats
    disc_radii: Floats
    outlines: tuple[Floats, ...]
    problems: tuple[str, ...] = ()


def arena_outline(size_m: tuple[float, float]) -> Floats:
    """The closed rectangle ``(0,0)-(w,h)``, ``(5, 2)``."""
    w, h = size_m
    return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h], [0.0, 0.0]])


def _point(value: object) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"expected [x, y], got {str(value)[:40]}")
    x, y = value
    if isinstance(x, bool) or isinstance(y, bool):
        raise ValueError("expected numbers, got a boolean")
    if not isinstance(x, int | float) or not isinstance(y, int | float):
        raise ValueError(f"expected numbers, got {str(value)[:40]}")
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError("expected finite numbers")
    return (float(x), float(y))


def static_scene(info: WorldInfo) -> StaticScene:
    """The drawable scene of ``info``; an obstacle of unknown type or shape is reported in
    ``problems`` and skipped, never fatal (``world/info`` obstacles are free-form maps)."""
    centers: list[tuple[float, float]] = []
    radii: list[float] = []
    outlines: list[Floats] = []
    problems: list[str] = []
    for i, obstacle in enumerate(info.obstacles):
        kind = obstacle.get("type")
        try:
            if kind == "circle":
                radius = obstacle.get("radius")
                if isinstance(radius, bool) or not isinstance(radius, int | float):
                    raise ValueError("radius: expected a number")
                if not (math.isfinite(radius) and radius > 0):
                    raise ValueError("radius: expected a positive number")
                centers.append(_point(obstacle.get("center")))
                radii.append(float(radius))
            elif kind == "segment":
                outlines.append(
                    np.array([_point(obstacle.get("start")), _point(obstacle.get("end"))])
                )
            elif kind == "polygon":
                raw = obstacle.get("points")
                if not isinstance(raw, list | tuple) or len(raw) < 3:
                    raise ValueError("points: expected at least 3 points")
                points = [_point(p) for p in raw]
                outlines.append(np.array([*points, points[0]]))
            else:
                raise ValueError(f"unknown type {str(kind)[:40]!r}")
        except ValueError as exc:
            problems.append(f"obstacle {i}: {exc}")
    return StaticScene(
        size_m=info.size,
        arena=arena_outline(info.size),
        disc_centers=np.array(centers, dtype=np.float64).reshape(-1, 2),
        disc_radii=np.array(radii, dtype=np.float64),
        outlines=tuple(outlines),
        problems=tuple(problems),
    )


# -- the fleet ----------------------------------------------------------------------------------


class FleetIndex:
    """A stable row per agent: the world's slots in ``world/info`` order, then any other id in
    the order it was first seen. Rows are never reordered, so instance ``i`` of every batched
    entity is the same agent for the monitor's lifetime (until :meth:`reset`)."""

    def __init__(self) -> None:
        self._rows: dict[str, int] = {}
        self.version = 0  # bumped whenever an id is added, so labels are re-logged

    def reset(self, ids: Iterable[str] = ()) -> None:
        self._rows = {}
        self.version += 1
        self.add(ids)

    def add(self, ids: Iterable[str]) -> None:
        for agent_id in ids:
            if agent_id not in self._rows:
                self._rows[agent_id] = len(self._rows)
                self.version += 1

    def row(self, agent_id: str) -> int:
        """The row of ``agent_id``, adding it if new."""
        self.add((agent_id,))
        return self._rows[agent_id]

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(self._rows)

    def __len__(self) -> int:
        return len(self._rows)

    def __contains__(self, agent_id: object) -> bool:
        return agent_id in self._rows


@dataclass(frozen=True)
class MapFrame:
    """The fleet on the map at one world tick (``N`` = agents in the index).

    ``positions`` ``(N, 2)`` m (NaN for an agent absent from this world state);
    ``headings`` ``(N, 2)`` arrow vectors (length 1.5 body radii along the heading);
    ``radii`` ``(N,)`` m; ``colors`` ``(N, 4)`` each agent's own (:func:`agent_colors`);
    ``rings`` the status rings; ``speeds`` ``(N,)`` m/s measured from the previous world
    state (NaN when unknown).
    """

    tick: int
    t_s: float
    positions: Floats
    headings: Floats
    radii: Floats
    colors: Colors
    rings: Rings
    speeds: Floats
    movers: Floats  # (M, 3): x, y, radius
    contacts: int  # contact pairs reported in this state


@dataclass(frozen=True)
class Rays:
    """Sensor rays: ``segments`` ``(K, 2, 2)`` from each sensor's mount point on the rim to
    its reading; ``hits`` ``(K,)`` true where the sensor saw something (reading < range)."""

    segments: Floats
    hits: npt.NDArray[np.bool_]


def ray_segments(
    pose: tuple[float, float, float], radius_m: float, layout: SensorLayout, ranges: Sequence[float]
) -> Rays:
    """Rays of one body at ``pose`` (x m, y m, phi rad): sensor i sits on the rim at angle
    ``layout.angles[i]`` from the heading and reads ``ranges[i]`` metres outward.

    Sensors without a reading (``ranges`` shorter than the layout) are left out."""
    count = min(len(layout.angles), len(ranges))
    x, y, phi = pose
    angles = phi + np.asarray(layout.angles[:count], dtype=np.float64)
    reach = np.asarray(ranges[:count], dtype=np.float64)
    direction = np.column_stack([np.cos(angles), np.sin(angles)])
    start = np.array([x, y]) + radius_m * direction
    end = start + reach[:, None] * direction
    return Rays(
        segments=np.stack([start, end], axis=1).reshape(count, 2, 2),
        hits=reach < layout.range,
    )


@dataclass
class _Trail:
    last: tuple[float, float] | None = None


class MapModel:
    """Folds world info, world states and agent states into :class:`MapFrame` s.

    Status and goal come from each agent's newest ``AgentState``; poses from ``WorldState``
    (the world's truth). ``trail_every`` world ticks, :meth:`trail_step` yields one segment
    per agent from its previous trail point to its current position; the viewer shows the
    recent ones as the trail (a time-range view), so nothing is logged twice.
    """

    def __init__(self, *, trail_every: int = 5) -> None:
        if trail_every < 1:
            raise ValueError("trail_every must be >= 1")
        self.index = FleetIndex()
        self.trail_every = trail_every
        self.info: WorldInfo | None = None
        self._radius: dict[str, float] = {}
        self._status: dict[str, str] = {}
        self._status_tick: dict[str, int] = {}
        self._goal: dict[str, tuple[float, float] | None] = {}
        self.goals_version = 0
        self._prev: WorldState | None = None
        self._trails: dict[str, _Trail] = {}
        self.restarts = 0

    # inputs -----------------------------------------------------------------------------------

    def on_world_info(self, info: WorldInfo) -> None:
        """A (new) world: its slots come first in the index; bodies and goals from its slots."""
        self.info = info
        self._radius = {agent_id: slot.body.radius for agent_id, slot in info.agents.items()}
        self.index.add(info.agents)
        for agent_id, slot in info.agents.items():
            if agent_id not in self._goal:
                self._goal[agent_id] = slot.goal
                self.goals_version += 1

    def on_world_restart(self) -> None:
        """The world went away and came back: ticks start over, so forget motion history."""
        self._prev = None
        self._trails = {}
        self._status_tick = {}
        self.restarts += 1

    def on_agent_state(self, state: AgentState) -> None:
        self.index.row(state.id)
        if state.tick >= self._status_tick.get(state.id, -1) or state.status == "no-world":
            self._status[state.id] = state.status
            self._status_tick[state.id] = state.tick
        if self._goal.get(state.id, "unset") != state.goal:
            self._goal[state.id] = state.goal
            self.goals_version += 1

    # outputs ----------------------------------------------------------------------------------

    def radius(self, agent_id: str) -> float:
        return self._radius.get(agent_id, DEFAULT_RADIUS_M)

    def statuses(self) -> list[str | None]:
        return [self._status.get(agent_id) for agent_id in self.index.ids]

    def goals(self) -> tuple[tuple[str, ...], Floats]:
        """Agents that have a goal, and their goals ``(G, 2)``."""
        ids = tuple(a for a in self.index.ids if self._goal.get(a) is not None)
        goals = [self._goal[a] for a in ids]
        return ids, np.array(goals, dtype=np.float64).reshape(len(ids), 2)

    def goal_colors(self, ids: Sequence[str]) -> Colors:
        """Each goal in its agent's colour (``ids`` as :meth:`goals` returns them)."""
        colors = agent_colors(len(self.index))
        return colors[[self.index.row(a) for a in ids]].reshape(len(ids), 4)

    def frame(self, state: WorldState) -> MapFrame:
        """The map at ``state``; detects a world restart (tick going backwards)."""
        if self._prev is not None and state.tick < self._prev.tick:
            self.on_world_restart()
        self.index.add(state.agents)
        n = len(self.index)
        ids = self.index.ids
        positions = np.full((n, 2), np.nan)
        phis = np.full(n, np.nan)
        for row, agent_id in enumerate(ids):
            pose = state.agents.get(agent_id)
            if pose is not None:
                positions[row] = pose[:2]
                phis[row] = pose[2]
        radii = np.array([self.radius(a) for a in ids], dtype=np.float64)
        headings = 1.5 * radii[:, None] * np.column_stack([np.cos(phis), np.sin(phis)])
        speeds = np.full(n, np.nan)
        prev = self._prev
        if prev is not None and state.t > prev.t:
            dt = state.t - prev.t
            for row, agent_id in enumerate(ids):
                before = prev.agents.get(agent_id)
                if before is not None and not math.isnan(positions[row, 0]):
                    speeds[row] = (
                        math.hypot(positions[row, 0] - before[0], positions[row, 1] - before[1])
                        / dt
                    )
        self._prev = state
        return MapFrame(
            tick=state.tick,
            t_s=state.t,
            positions=positions,
            headings=headings,
            radii=radii,
            colors=agent_colors(n),
            rings=status_rings(positions, radii, self.statuses()),
            speeds=speeds,
            movers=np.array(state.movers, dtype=np.float64).reshape(len(state.movers), 3),
            contacts=len(state.contacts),
        )

    def trail_step(self, state: WorldState) -> Floats | None:
        """Every ``trail_every`` ticks: ``(N, 2, 2)`` segments previous → current point per
        agent (NaN rows for agents without one yet); None on the other ticks."""
        if state.tick % self.trail_every != 0:
            return None
        ids = self.index.ids
        segments = np.full((len(ids), 2, 2), np.nan)
        for row, agent_id in enumerate(ids):
            pose = state.agents.get(agent_id)
            if pose is None:
                continue
            trail = self._trails.setdefault(agent_id, _Trail())
            here = (pose[0], pose[1])
            if trail.last is not None:
                segments[row] = (trail.last, here)
            trail.last = here
        return segments

    def rays(self, packets: Mapping[str, SensorPacket]) -> Rays:
        """Every agent's rays from its newest sensor packet (layouts from ``world/info``)."""
        parts: list[Rays] = []
        if self.info is not None:
            for agent_id, packet in packets.items():
                slot = self.info.agents.get(agent_id)
                if slot is not None:
                    parts.append(
                        ray_segments(packet.pose, slot.body.radius, slot.sensors, packet.ranges)
                    )
        if not parts:
            return Rays(np.zeros((0, 2, 2)), np.zeros(0, dtype=np.bool_))
        return Rays(
            np.concatenate([p.segments for p in parts]), np.concatenate([p.hits for p in parts])
        )


# -- controller time series ---------------------------------------------------------------------


def quantities_of(state: AgentState) -> tuple[float, ...]:
    """The values of :data:`QUANTITIES` for one state, in that order."""
    arb = state.arb
    return (
        arb.A * arb.A,
        arb.B * arb.B,
        arb.dphi_oa,
        arb.dphi_dtg,
        arb.phi_ref,
        arb.v_ref,
        state.wheels_ref[0],
        state.wheels_ref[1],
    )


@dataclass(frozen=True)
class SeriesRows:
    """Controller internals for ``R`` ticks: ``ticks`` ``(R,)``, ``t_s`` ``(R,)`` and
    ``values[name]`` ``(R, N)`` for every name of :data:`QUANTITIES` (NaN where an agent did not
    report that tick). ``N`` is the index size when the rows were cut."""

    ticks: npt.NDArray[np.int64]
    t_s: Floats
    values: dict[str, Floats]

    def __len__(self) -> int:
        return len(self.ticks)


@dataclass
class _PendingTick:
    t_s: float
    first_seen_s: float
    values: dict[int, tuple[float, ...]] = field(default_factory=dict)


class SeriesAssembler:
    """Groups agent states by tick into whole rows, so each tick is logged once for the fleet.

    Agents answer the same tick at slightly different moments. A tick's row is cut when every
    *active* agent (one heard from within ``active_window_s``) reported it, or ``hold_s`` after
    its first state arrived, whichever comes first; a state for a tick already cut is counted in
    ``late`` and dropped (heartbeats repeat the last tick). ``now_s`` is any monotonic clock.
    """

    def __init__(
        self, index: FleetIndex, *, hold_s: float = 0.25, active_window_s: float = 1.0
    ) -> None:
        self.index = index
        self.hold_s = hold_s
        self.active_window_s = active_window_s
        self._pending: dict[int, _PendingTick] = {}
        self._last_heard: dict[str, float] = {}
        self._cut_up_to = -1
        self.late = 0

    def reset(self) -> None:
        """Ticks start over (a new world)."""
        self._pending = {}
        self._cut_up_to = -1

    def push(self, state: AgentState, now_s: float) -> None:
        row = self.index.row(state.id)
        self._last_heard[state.id] = now_s
        if state.tick <= self._cut_up_to:
            if state.tick < self._cut_up_to - 10_000:
                # Far behind what was cut: the world restarted without our noticing.
                self.reset()
            else:
                self.late += 1
                return
        pending = self._pending.get(state.tick)
        if pending is None:
            pending = self._pending[state.tick] = _PendingTick(state.t, now_s)
        pending.values[row] = quantities_of(state)

    def pop_ready(self, now_s: float, *, flush: bool = False) -> SeriesRows | None:
        """Rows of every tick that is complete or held long enough (all if ``flush``)."""
        if not self._pending:
            return None
        active = {
            self.index.row(a)
            for a, heard in self._last_heard.items()
            if now_s - heard <= self.active_window_s
        }
        ready: list[int] = []
        for tick in sorted(self._pending):
            pending = self._pending[tick]
            complete = active <= pending.values.keys()
            if flush or complete or now_s - pending.first_seen_s >= self.hold_s:
                ready.append(tick)
            else:
                break  # keep ticks in order: a later tick waits for an earlier one
        if not ready:
            return None
        n = len(self.index)
        values = {name: np.full((len(ready), n), np.nan) for name in QUANTITIES}
        columns = tuple(QUANTITIES)
        t_s = np.empty(len(ready))
        for r, tick in enumerate(ready):
            pending = self._pending.pop(tick)
            t_s[r] = pending.t_s
            for row, quantities in pending.values.items():
                for name, value in zip(columns, quantities, strict=True):
                    values[name][r, row] = value
        self._cut_up_to = max(self._cut_up_to, ready[-1])
        return SeriesRows(ticks=np.array(ready, dtype=np.int64), t_s=t_s, values=values)


# -- events -------------------------------------------------------------------------------------

_WARN_KINDS: Final = frozenset({"blocked", "contact", "error"})
_WARN_STATUSES: Final = frozenset({"blocked", "no-world", "stopped"})


def event_line(agent_id: str, event: AgentEvent) -> tuple[str, str]:
    """``(text, level)`` of one agent event for the text log (level ``INFO`` or ``WARN``)."""
    data: dict[str, Any] = event.data
    if event.kind == "status" and "from" in data and "to" in data:
        to = data["to"]
        text = f"{agent_id}: {_short(data['from'])} → {_short(to)}"
        level = "WARN" if isinstance(to, str) and to in _WARN_STATUSES else "INFO"
    else:
        detail = ", ".join(f"{k}={_short(v)}" for k, v in sorted(data.items()))
        text = f"{agent_id}: {event.kind}" + (f" ({detail})" if detail else "")
        level = "WARN" if event.kind in _WARN_KINDS else "INFO"
    return f"t={event.t:.2f} s  {text}", level


def _short(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_short(v) for v in value[:6]) + (", …]" if len(value) > 6 else "]")
    return str(value)[:60]
