"""Scripted moving obstacles (``[[movers]]``): positions along their paths, vectorized.

A mover's state is its travelled arc length ``s_m`` (m). Its position is a pure function of
``s_m``: along the waypoints, and back (``bounce``, period 2·L) or round to the first waypoint
(``cycle``, period L of the closed path). The engine advances ``s_m`` by ``speed·dt`` per tick,
unless the advance would make the mover overlap a body: then the mover holds where it touches
(so nothing ever overlaps, and the contact is reported).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenfleet_world.geometry import FloatArray
from zenfleet_world.scenario import MoverSpec

__all__ = ["MoverTrack", "build_tracks"]


@dataclass(frozen=True, eq=False)
class MoverTrack:
    """One mover's path as arrays: ``points`` (P, 2) m including the closing point of a cycle,
    ``cum`` (P,) arc length at each point, ``period_m`` the arc length of one full round."""

    radius_m: float
    speed_mps: float
    points: FloatArray
    cum: FloatArray
    bounce: bool
    period_m: float

    def position(self, s_m: float) -> tuple[float, float]:
        """Position (m) after travelling ``s_m`` metres from ``points[0]``."""
        length = float(self.cum[-1])
        if length <= 0.0 or self.period_m <= 0.0:
            return (float(self.points[0, 0]), float(self.points[0, 1]))
        u = float(np.fmod(s_m, self.period_m))
        if self.bounce and u > length:
            u = self.period_m - u
        k = int(np.clip(np.searchsorted(self.cum, u, side="right") - 1, 0, len(self.cum) - 2))
        seg = float(self.cum[k + 1] - self.cum[k])
        f = 0.0 if seg <= 0.0 else (u - float(self.cum[k])) / seg
        a, b = self.points[k], self.points[k + 1]
        return (float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1])))


def build_tracks(movers: tuple[MoverSpec, ...]) -> tuple[MoverTrack, ...]:
    """The :class:`MoverTrack` of every mover spec, in order."""
    tracks = []
    for spec in movers:
        pts = [*spec.path]
        if spec.loop == "cycle" and len(pts) > 1:
            pts.append(pts[0])
        if len(pts) == 1:
            pts.append(pts[0])
        points = np.array(pts, dtype=np.float64)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        bounce = spec.loop == "bounce"
        length = float(cum[-1])
        tracks.append(
            MoverTrack(
                radius_m=spec.radius_m,
                speed_mps=spec.speed_mps,
                points=points,
                cum=cum,
                bounce=bounce,
                period_m=2.0 * length if bounce else length,
            )
        )
    return tuple(tracks)
