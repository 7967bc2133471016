"""Where a part sits on the robot: the one mount type of every sensor.

Frames: ``base_link``, the robot body, x forward, y left (metres), yaw
counter-clockwise from x (radians). The simulator casts a sonar's rays from
its mount, the trajectory places its echoes from it, the viewer draws its
beam from it: one description, read by all.
"""

from __future__ import annotations

from dataclasses import dataclass



@dataclass(frozen=True, slots=True)
class Mount:
    """A sensor's pose on the robot: ``x`` forward and ``y`` left of the body's centre (m), ``yaw`` (rad, CCW)."""

    x: float
    y: float
    yaw: float = 0.0
