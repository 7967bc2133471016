"""A route as a polyline: arc length, projection of a point, interpolation.

Shared by the localization (``distant_from_route`` is the cross-track
distance to the route) and the trajectory controller (progress along the
route, the pursuit carrot), so both measure the route the same way.

Both ask every control tick (20 Hz), and routes are short lists of
vertices (a planned route is simplified to a few dozen at most), so the
queries run on plain floats kept beside the arrays: numpy's fixed cost per
call is tens of times that of a loop over ten segments. A search over more
than :data:`LOOP_SEGMENTS` segments still runs vectorized; both give the same
bits (the same operations in the same order).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from dataclasses import dataclass

import numpy as np

#: a projection onto at most this many segments loops over plain floats; more go through numpy
LOOP_SEGMENTS = 40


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
        # Plain-float copies for the per-tick queries (see the module docstring).
        self._length = float(self.cumulative[-1])
        self._start = float(self.points[0, 0]), float(self.points[0, 1])
        self._end = float(self.points[-1, 0]), float(self.points[-1, 1])
        self._cum = self.cumulative.tolist()
        self._lens = self._seg_len.tolist()
        #: per segment: start x, y, direction vector x, y, squared length
        self._segments = list(zip(self.points[:-1, 0].tolist(), self.points[:-1, 1].tolist(), seg[:, 0].tolist(),
                                  seg[:, 1].tolist(), (self._seg_len * self._seg_len).tolist()))
        self._headings = [math.atan2(vy, vx) for _, _, vx, vy, _ in self._segments]
        headings = np.arctan2(seg[:, 1], seg[:, 0])
        #: the heading change at each inner vertex, and the vertices' arc lengths
        self._turns = np.abs(np.angle(np.exp(1j * np.diff(headings)))).tolist()
        self._vertex_along = self._cum[1:-1]

    @property
    def length(self) -> float:
        return self._length

    @property
    def segment_count(self) -> int:
        return len(self._seg_len)

    @property
    def end(self) -> tuple[float, float]:
        return self._end

    def project(self, x: float, y: float, first_segment: int = 0, last_segment: int | None = None) -> Projection:
        """The nearest point of segments ``first_segment..last_segment`` to (x, y).

        Restricting the segments lets a tracker search only ahead of its
        progress, so a route that doubles back is not short-cut. Of equally
        near segments the first wins.
        """
        n = len(self._lens)
        if n == 0:
            px, py = self._start
            return Projection(0.0, math.hypot(x - px, y - py), 0, (px, py), 0.0)
        lo = max(0, min(first_segment, n - 1))
        hi = n if last_segment is None else max(lo + 1, min(last_segment + 1, n))
        if hi - lo > LOOP_SEGMENTS or not (math.isfinite(x) and math.isfinite(y)):
            return self.project_vectorized(x, y, lo, hi)
        best = math.inf
        k = lo
        for i, (ax, ay, vx, vy, length2) in enumerate(self._segments[lo:hi], lo):
            rx, ry = x - ax, y - ay
            t = (rx * vx + ry * vy) / length2
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            ex, ey = x - (ax + vx * t), y - (ay + vy * t)
            dist2 = ex * ex + ey * ey
            if dist2 < best:
                best, k = dist2, i
        # The winner's numbers again (cheaper than keeping every candidate's).
        ax, ay, vx, vy, length2 = self._segments[k]
        rx, ry = x - ax, y - ay
        t = (rx * vx + ry * vy) / length2
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        dist = math.sqrt(best)
        return Projection(
            along=self._cum[k] + t * self._lens[k],
            cross_track=dist if vx * ry - vy * rx >= 0.0 else -dist,
            segment=k,
            foot=(ax + vx * t, ay + vy * t),
            heading=self._headings[k],
        )

    def project_vectorized(self, x: float, y: float, lo: int, hi: int) -> Projection:
        """:meth:`project` onto segments ``lo..hi-1`` (valid indices) with numpy: for long searches."""
        a = self.points[lo:hi]
        d = self._seg[lo:hi]
        length = self._seg_len[lo:hi]
        rel = np.array([x, y]) - a
        t = np.clip((rel[:, 0] * d[:, 0] + rel[:, 1] * d[:, 1]) / (length * length), 0.0, 1.0)
        foot = a + d * t[:, None]
        err = np.array([x, y]) - foot
        dist2 = err[:, 0] * err[:, 0] + err[:, 1] * err[:, 1]
        k = int(np.argmin(dist2))
        i = lo + k
        side = d[k, 0] * rel[k, 1] - d[k, 1] * rel[k, 0]
        dist = math.sqrt(float(dist2[k]))
        return Projection(
            along=float(self.cumulative[i] + t[k] * length[k]),
            cross_track=dist if side >= 0.0 else -dist,
            segment=i,
            foot=(float(foot[k, 0]), float(foot[k, 1])),
            heading=self._headings[i],
        )

    def distance_to(self, x: float, y: float) -> float:
        """Unsigned distance (m) from (x, y) to the nearest point of the polyline."""
        return abs(self.project(x, y).cross_track)

    def point_at(self, along: float) -> tuple[float, float]:
        """The point at arc length ``along`` (clamped to the polyline's ends)."""
        if not self._lens or along <= 0.0:
            return self._start
        if along >= self._length:
            return self._end
        i = min(bisect_right(self._cum, along) - 1, len(self._lens) - 1)
        t = (along - self._cum[i]) / self._lens[i]
        ax, ay, vx, vy, _ = self._segments[i]
        return ax + t * vx, ay + t * vy

    def segment_at(self, along: float) -> int:
        """Index of the segment holding arc length ``along``."""
        if not self._lens:
            return 0
        return max(0, min(bisect_right(self._cum, along) - 1, len(self._lens) - 1))

    def max_turn_within(self, start: float, distance: float) -> float:
        """Largest heading change (rad) at a vertex between ``start`` and ``start + distance``.

        The tracker slows ahead of sharp corners with it.
        """
        stop = start + distance
        if not self._turns or not start <= stop:  # (NaN: no vertex)
            return 0.0
        lo, hi = bisect_left(self._vertex_along, start), bisect_right(self._vertex_along, stop)
        return max(self._turns[lo:hi]) if hi > lo else 0.0
