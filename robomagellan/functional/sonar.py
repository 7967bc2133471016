"""The sonar fan's geometry: where each sensor sits and what its echo means.

A sonar echo says "something is at range r, somewhere inside my cone". The
avoidance treats the whole arc at r as occupied (a few points across the
cone), which is conservative: it never assumes a gap a 20-degree beam
cannot see. Shared by the trajectory controller's avoidance and whoever
puts sonar obstacles into a map.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..executive.topics import SONAR_NAMES


@dataclass(frozen=True, slots=True)
class SonarMount:
    """One sonar: name (``us1``..), position on the body (m), axis yaw and cone width (rad)."""

    name: str
    x: float
    y: float
    yaw: float
    field_of_view: float = math.radians(20.0)
    max_range: float = 4.0
    min_range: float = 0.02


def sonar_fan(
    count: int = 11,
    *,
    center: tuple[float, float] = (0.12, 0.0),
    radii: tuple[float, float] = (0.095, 0.15),
    first_yaw: float = -math.pi / 2,
    last_yaw: float = math.pi / 2,
    field_of_view: float = math.radians(20.0),
    max_range: float = 4.0,
) -> tuple[SonarMount, ...]:
    """``count`` sonars on a half-ellipse around ``center`` (semi-axes ``radii`` along x and y),
    each pointing along its angle from the centre, right to left."""
    yaws = np.linspace(first_yaw, last_yaw, count)
    return tuple(
        SonarMount(SONAR_NAMES[k] if k < len(SONAR_NAMES) else f"us{k + 1}",
                   center[0] + radii[0] * math.cos(a), center[1] + radii[1] * math.sin(a), float(a),
                   field_of_view, max_range)
        for k, a in enumerate(yaws)
    )


def bruce_sonar_fan() -> tuple[SonarMount, ...]:
    """Bruce's 11 sonars: us1 at -90 deg (right) to us11 at +90 deg (left), 18-degree steps, on
    the front of the 0.43 x 0.30 m body: us6 at the front edge, us1/us11 on the sides 0.12 m
    ahead of the centre (the simulator's robots/bruce.yaml)."""
    return sonar_fan()


def mounts_from_profile(mounts, field_of_view: float, max_range: float,
                        min_range: float = 0.02) -> tuple[SonarMount, ...]:
    """Mounts from ``(name, x, y, yaw)`` entries (metres, radians), as a robot profile lists them."""
    return tuple(SonarMount(str(name), float(x), float(y), float(yaw), field_of_view, max_range, min_range)
                 for name, x, y, yaw in mounts)


def echo_points(mounts: Sequence[SonarMount], ranges: Sequence[float], arc_points: int = 3) -> np.ndarray:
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
    """Flags a sonar whose finite reading stays identical while the robot moves so that it should change.

    A sensor (or its driver) that hangs may keep reporting its last value
    with fresh stamps: no staleness check sees it. A real echo from a
    static object shortens as the robot closes in, and leaves the cone as
    the robot turns; an identical reading after ``distance`` metres driven
    along the sensor's axis, or after the robot turned by ``turn`` radians
    (twice a cone's width: odometry misjudges a skid-steer robot's turns by
    tens of percent, and a round thing near the axis of the turn keeps its
    range), over at least ``readings`` readings, is a stuck one. (Something
    moving away at the robot's speed - a person walking ahead - looks the
    same; treating it as blind is the safe mistake.)
    """

    distance: float = 0.5
    turn: float = math.radians(45.0)
    readings: int = 8
    #: per sonar: (the reading, how many times in a row, where the robot was when it first gave it: x, y, heading)
    _since: dict[str, tuple[float, int, float, float, float]] = field(default_factory=dict)

    def stuck(self, mount: SonarMount, reading: float, pose: tuple[float, float, float], fresh: bool = True) -> bool:
        """Take ``mount``'s reading (``fresh``: a new one, not the last one read again) at ``pose``."""
        x, y, theta = pose
        if not math.isfinite(reading):
            self._since.pop(mount.name, None)
            return False
        first = self._since.get(mount.name)
        if first is None or first[0] != reading:
            self._since[mount.name] = (reading, 1, x, y, theta)
            return False
        if fresh:
            first = self._since[mount.name] = (reading, first[1] + 1, *first[2:])
        if first[1] < self.readings:
            return False
        axis = theta + mount.yaw
        along = (x - first[2]) * math.cos(axis) + (y - first[3]) * math.sin(axis)
        return along > self.distance or abs(math.remainder(theta - first[4], math.tau)) > self.turn
