"""The camera's geometry: a pinhole with square pixels, mounted on the robot.

Image coordinates are continuous: pixel column ``u`` spans ``[u, u + 1)``,
so the principal point of a ``W x H`` frame is ``(W / 2, H / 2)``. The body
frame is ``base_link`` (x forward, y left, z up); the camera looks forward,
tilted down by ``pitch``, from ``height`` metres above flat ground.

Every ray is described by its *azimuth* (radians, positive to the left, the
bearing a target seen along it has) and its *slope* (height gained per metre
of horizontal travel: negative below the horizon). Those two numbers are all
the cone geometry needs: a point at horizontal distance ``d`` along a ray of
slope ``k`` is ``d * k`` metres above the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class CameraMount:
    """Where the camera sits on the robot (from the robot profile)."""

    #: metres above the ground
    height: float = 0.2
    #: radians, positive = looking down
    pitch: float = 0.0
    #: metres ahead of base_link's origin (to place sightings in the map)
    forward: float = 0.2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.height) and self.height > 0.0):
            raise ValueError(f"camera height must be > 0 m, got {self.height!r}")
        if not (math.isfinite(self.pitch) and abs(self.pitch) < math.radians(80.0)):
            raise ValueError(f"camera pitch must be within +-80 degrees, got {self.pitch!r} rad")
        if not math.isfinite(self.forward):
            raise ValueError(f"camera forward offset must be finite, got {self.forward!r}")


@dataclass(frozen=True, slots=True)
class PinholeCamera:
    """Intrinsics of one frame size and field of view, plus the mount."""

    width: int
    height: int
    horizontal_fov: float
    mount: CameraMount

    def __post_init__(self) -> None:
        if not (0.0 < self.horizontal_fov < math.radians(170.0)):
            raise ValueError(f"horizontal field of view must be in (0, 170) degrees, got {self.horizontal_fov!r} rad")

    @property
    def focal(self) -> float:
        """Focal length in pixels (square pixels: the same both ways)."""
        return 0.5 * self.width / math.tan(0.5 * self.horizontal_fov)

    @property
    def vertical_fov(self) -> float:
        return 2.0 * math.atan(0.5 * self.height / self.focal)

    def _body_ray(self, x: float, y: float) -> tuple[float, float, float]:
        f = self.focal
        a = (x - 0.5 * self.width) / f  # right
        b = (y - 0.5 * self.height) / f  # down
        sp, cp = math.sin(self.mount.pitch), math.cos(self.mount.pitch)
        return cp - b * sp, -a, -sp - b * cp

    def azimuth(self, x: float, y: float) -> float:
        """Bearing (rad, + left) of the ray through image point (x, y)."""
        fwd, left, _ = self._body_ray(x, y)
        return math.atan2(left, fwd)

    def slope(self, x: float, y: float) -> float:
        """Rise per metre of horizontal travel along the ray through (x, y)."""
        fwd, left, up = self._body_ray(x, y)
        return up / math.hypot(fwd, left)

    def horizon_row(self) -> float:
        """Image row of the horizon at the centre column."""
        return 0.5 * self.height - self.focal * math.tan(self.mount.pitch)
