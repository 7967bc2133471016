"""Sonar echoes as obstacles: the points an echo occupies, and a sonar that hangs.

A sonar echo says "something is at range r, somewhere inside my cone" (what
a reading means is the robot description's :func:`robomagellan.robot.sonar_echo`;
where each sonar sits, its :class:`robomagellan.robot.Sonar`). The
avoidance treats the whole arc at r as occupied (a few points across the
cone), which is conservative: it never assumes a gap a 20-degree beam
cannot see.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..robot.sonar import Sonar


def echo_points(mounts: Sequence[Sonar], ranges: Sequence[float], arc_points: int = 3) -> np.ndarray:
    """Body-frame points (N x 2) occupied according to the echoes.

    ``ranges[k]`` belongs to ``mounts[k]``: finite = an echo (clamped up to the
    sensor's minimum range), ``inf`` or beyond the maximum = nothing seen,
    NaN = unknown (the caller decides what unknown means; no points here).
    Each echo gives ``arc_points`` points across the cone at that range.
    """
    pts = []
    cones: dict[float, list[float]] = {}  # the offsets across a cone, per cone width (the fan's are alike)
    for mount, r in zip(mounts, ranges):
        if not math.isfinite(r) or r > mount.max_range:
            continue
        r = max(r, mount.min_range)
        offsets = cones.get(mount.field_of_view)
        if offsets is None:
            half = mount.field_of_view / 2
            offsets = cones[mount.field_of_view] = np.linspace(-half, half, arc_points).tolist() if arc_points > 1 \
                else [0.0]
        for a in offsets:
            ang = mount.yaw + a
            pts.append((mount.x + r * math.cos(ang), mount.y + r * math.sin(ang)))
    return np.array(pts, dtype=float).reshape(-1, 2)


@dataclass
class StuckSonarDetector:
    """Flags a sonar whose finite reading stays identical while the robot drives toward what it saw.

    A sensor (or its driver) that hangs may keep reporting its last value
    with fresh stamps: no staleness check sees it. A real echo from a
    static object shortens as the robot closes in; an identical reading
    after ``distance`` metres driven along the sensor's axis is a stuck one.
    (Something moving away at the robot's speed - a person walking ahead -
    looks the same; treating it as blind is the safe mistake.)
    """

    distance: float = 0.5
    #: per sonar: (the reading, where the robot was when it first gave it)
    _since: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def stuck(self, mount: Sonar, reading: float, pose: tuple[float, float, float]) -> bool:
        x, y, theta = pose
        if not math.isfinite(reading):
            self._since.pop(mount.name, None)
            return False
        first = self._since.get(mount.name)
        if first is None or first[0] != reading:
            self._since[mount.name] = (reading, x, y)
            return False
        axis = theta + mount.yaw
        along = (x - first[1]) * math.cos(axis) + (y - first[2]) * math.sin(axis)
        return along > self.distance
