"""The few shapes and frame changes the recording needs, in metres (no rerun, no I/O).

Everything is drawn where it is measured: the robot's body and sensors in
its own frame (x forward, y left), the estimate and the route in the
robot's local east-north frame, the map, the truth, the cones and the GPS
fixes in the map's own frame. The frames are joined by transforms in the
recording, so nothing here converts to pixels.
"""

from __future__ import annotations

import math

import numpy as np

from ..geo.costmap import CostMap, Transform2D
from ..geo.geodesy import LocalFrame


def yaw_quaternions(theta) -> np.ndarray:
    """Rotations about z by ``theta`` (radians, scalar or array) as (N, 4) quaternions, xyzw."""
    half = 0.5 * np.atleast_1d(np.asarray(theta, float))
    zeros = np.zeros_like(half)
    return np.column_stack([zeros, zeros, np.sin(half), np.cos(half)])


def footprint(length: float, width: float) -> np.ndarray:
    """The body's closed outline with a line from the centre to the nose, in the body frame (x forward)."""
    hl, hw = 0.5 * length, 0.5 * width
    return np.array([(0.0, 0.0), (hl, 0.0), (hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw), (hl, 0.0)])


_CIRCLE = np.stack([np.cos(np.linspace(0.0, 2.0 * math.pi, 33)), np.sin(np.linspace(0.0, 2.0 * math.pi, 33))])


def covariance_ellipse(centre: tuple[float, float], cov: np.ndarray, sigmas: float = 2.0) -> np.ndarray:
    """The closed ``sigmas``-sigma ellipse (33 points) of a 2x2 covariance around ``centre``."""
    a, b, d = float(cov[0, 0]), 0.5 * float(cov[0, 1] + cov[1, 0]), float(cov[1, 1])
    mean, half = 0.5 * (a + d), math.hypot(0.5 * (a - d), b)
    angle = 0.5 * math.atan2(2.0 * b, a - d)
    r1, r2 = sigmas * math.sqrt(max(mean + half, 0.0)), sigmas * math.sqrt(max(mean - half, 0.0))
    c, s = math.cos(angle), math.sin(angle)
    u, v = _CIRCLE[0] * r1, _CIRCLE[1] * r2
    return np.column_stack([centre[0] + c * u - s * v, centre[1] + s * u + c * v])


class GeoPlacement:
    """GPS -> the map's own metres, through the map's ``geo:`` corners (None without them)."""

    def __init__(self, costmap: CostMap) -> None:
        self.costmap = costmap
        self._frame = LocalFrame(*costmap.geo.bottom_left) if costmap.geo else None
        self._to_local = costmap.local_transform(self._frame) if self._frame else None

    def to_map(self, lat: float, lon: float) -> tuple[float, float] | None:
        if self._frame is None or self._to_local is None:
            return None
        x, y = self._to_local.inverse(*self._frame.to_xy(lat, lon))
        return float(x), float(y)

    def local_transform(self, frame: LocalFrame) -> Transform2D | None:
        """map -> the robot's local east-north frame at ``frame``'s origin (None: the map has no geo)."""
        return self.costmap.local_transform(frame) if self._frame is not None else None
