"""Where a part sits on the robot: the one mount type of every sensor.

Frames: ``base_link``, the robot body, x forward, y left (metres), yaw
counter-clockwise from x (radians). The simulator casts a sonar's rays from
its mount, the trajectory places its echoes from it, the viewer draws its
beam from it: one description, read by all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..geo.planar import body_to_world


@dataclass(frozen=True, slots=True)
class Mount:
    """A sensor's pose on the robot: ``x`` forward and ``y`` left of the body's centre (m), ``yaw`` (rad, CCW)."""

    x: float
    y: float
    yaw: float = 0.0

    def in_world(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """The sensor's own pose (x, y, axis heading) for the body at ``(x, y, theta)``."""
        wx, wy = body_to_world(x, y, math.cos(theta), math.sin(theta), self.x, self.y)
        return wx, wy, theta + self.yaw
