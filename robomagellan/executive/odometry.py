"""Wheel odometry: dead reckoning from the distances each side rolled.

Shared by the simulator and the hardware conversion layer, so ``/odom`` and
its covariance mean the same on both: the upper levels (localization tuned
in simulation) cannot tell them apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class WheelOdometry:
    """Dead reckoning from the side distances the encoders report (the robot's own geometry)."""

    track_width: float
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    distance: float = 0.0
    turned: float = 0.0

    def integrate(self, left: float, right: float) -> None:
        """Advance by side distances ``left`` / ``right`` (m) along the arc they describe."""
        ds = 0.5 * (left + right)
        dtheta = (right - left) / self.track_width
        mid = self.theta + 0.5 * dtheta
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.theta = (self.theta + dtheta + math.pi) % (2.0 * math.pi) - math.pi
        self.distance += abs(ds)
        self.turned += abs(dtheta)

    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        self.x, self.y, self.theta = x, y, theta

    def covariance(self) -> tuple[float, ...]:
        """A rough uncertainty: 2 % of the distance driven in position, plus heading from turning."""
        s_xy = 0.01 + 0.02 * self.distance
        s_th = 0.01 + 0.02 * self.turned + 0.01 * self.distance
        return (s_xy**2, 0.0, 0.0, 0.0, s_xy**2, 0.0, 0.0, 0.0, s_th**2)
