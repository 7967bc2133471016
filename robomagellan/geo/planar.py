"""Planar geometry every level shares: a body's point in the world, an angle wrapped.

Written once here so that the simulator, the modules and the viewer place a
sensor on the robot with the same arithmetic (and so the same numbers, to
the last bit: a simulated run is reproducible only if they are).
"""

from __future__ import annotations

import math

TAU = 2.0 * math.pi


def body_to_world(x: float, y: float, cos_theta: float, sin_theta: float, u: float, v: float) -> tuple[float, float]:
    """The world point of ``(u, v)`` on a body at ``(x, y)`` heading ``theta`` (given as its cosine and sine:
    callers placing several points on one body compute them once)."""
    return x + cos_theta * u - sin_theta * v, y + sin_theta * u + cos_theta * v


def wrap_angle(angle: float) -> float:
    """``angle`` (radians) wrapped into [-pi, pi], exactly (``math.remainder`` rounds nothing)."""
    return math.remainder(angle, TAU)
