"""A route as a polyline: arc length, projection of a point, interpolation.

Shared by the localization (``distant_from_route`` is the cross-track
distance to the route) and the trajectory controller (progress along the
route, the pursuit carrot), so both measure the route the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Projection:
    """Where a point falls on a polyline.

    ``along`` is the arc length (m) from the first vertex to the foot point,
    ``cross_track`` the signed distance from the polyline to the point
    (positive = the point is left of the direction of travel), ``segment``
    the index of the segment holding the foot point, ``heading`` that
    segment's direction (rad).
    """

    along: float
    cross_track: float
    segment: int
    foot: tuple[float, float]
    heading: float


class Polyline:
    """An immutable polyline in the plane (N >= 1 vertices, repeats removed).

    A single vertex is a valid (degenerate) route: a point to go to.
    """

    def __init__(self, points: np.ndarray | list[tuple[float, float]]) -> None:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError("a polyline needs at least one point")
        if not np.all(np.isfinite(pts)):
            raise ValueError("a polyline's points must be finite numbers")
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 1e-9, axis=1)
        self.points = pts[keep]
        self.points.setflags(write=False)
        seg = np.diff(self.points, axis=0)
        self._seg = seg
        self._seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self.cumulative = np.concatenate(([0.0], np.cumsum(self._seg_len)))
        self.cumulative.setflags(write=False)

    @property
    def length(self) -> float:
        return float(self.cumulative[-1])

    @property
    def segment_count(self) -> int:
        return len(self._seg_len)

    @property
    def end(self) -> tuple[float, float]:
        return float(self.points[-1, 0]), float(self.points[-1, 1])

    def project(self, x: float, y: float, first_segment: int = 0, last_segment: int | None = None) -> Projection:
        """The nearest point of segments ``first_segment..last_segment`` to (x, y).

        Restricting the segments lets a tracker search only ahead of its
        progress, so a route that doubles back is not short-cut.
        """
        if self.segment_count == 0:
            px, py = self.points[0]
            return Projection(0.0, math.hypot(x - px, y - py), 0, (float(px), float(py)), 0.0)
        lo = max(0, min(first_segment, self.segment_count - 1))
        hi = self.segment_count if last_segment is None else max(lo + 1, min(last_segment + 1, self.segment_count))
        a = self.points[lo:hi]
        d = self._seg[lo:hi]
        length = self._seg_len[lo:hi]
        rel = np.array([x, y]) - a
        t = np.clip(np.einsum("ij,ij->i", rel, d) / (length * length), 0.0, 1.0)
        foot = a + d * t[:, None]
        dist2 = np.sum((np.array([x, y]) - foot) ** 2, axis=1)
        k = int(np.argmin(dist2))
        i = lo + k
        side = d[k, 0] * rel[k, 1] - d[k, 1] * rel[k, 0]
        dist = math.sqrt(float(dist2[k]))
        return Projection(
            along=float(self.cumulative[i] + t[k] * length[k]),
            cross_track=dist if side >= 0.0 else -dist,
            segment=i,
            foot=(float(foot[k, 0]), float(foot[k, 1])),
            heading=math.atan2(float(d[k, 1]), float(d[k, 0])),
        )

    def distance_to(self, x: float, y: float) -> float:
        """Unsigned distance (m) from (x, y) to the nearest point of the polyline."""
        return abs(self.project(x, y).cross_track)

    def point_at(self, along: float) -> tuple[float, float]:
        """The point at arc length ``along`` (clamped to the polyline's ends)."""
        if self.segment_count == 0 or along <= 0.0:
            return float(self.points[0, 0]), float(self.points[0, 1])
        if along >= self.length:
            return self.end
        i = int(np.searchsorted(self.cumulative, along, side="right")) - 1
        i = min(i, self.segment_count - 1)
        t = (along - self.cumulative[i]) / self._seg_len[i]
        p = self.points[i] + t * self._seg[i]
        return float(p[0]), float(p[1])

    def segment_at(self, along: float) -> int:
        """Index of the segment holding arc length ``along``."""
        if self.segment_count == 0:
            return 0
        i = int(np.searchsorted(self.cumulative, along, side="right")) - 1
        return max(0, min(i, self.segment_count - 1))

    def max_turn_within(self, start: float, distance: float) -> float:
        """Largest heading change (rad) at a vertex between ``start`` and ``start + distance``.

        The tracker slows ahead of sharp corners with it.
        """
        if self.segment_count < 2:
            return 0.0
        headings = np.arctan2(self._seg[:, 1], self._seg[:, 0])
        turns = np.abs(np.angle(np.exp(1j * np.diff(headings))))
        vertex_along = self.cumulative[1:-1]
        mask = (vertex_along >= start) & (vertex_along <= start + distance)
        return float(turns[mask].max()) if np.any(mask) else 0.0
