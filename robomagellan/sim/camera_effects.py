"""What a real camera adds to a frame beyond the scene: motion blur and the glare of a low sun.

Pure functions on an RGB frame, applied by the renderer before the sensor
noise:

- **motion blur**: while the shutter is open the robot turns; each point
  of the scene sweeps ``yaw rate x exposure x focal`` pixels sideways, and
  the frame is the average along that sweep (a horizontal box filter).
  Driving forward smears radially as well, much less at these speeds: left
  out.
- **glare**: the sun low in front of the camera scatters in the lens:
  a veil of light over the whole frame that fades with the angle to the
  sun (contrast and colour washed out - a cone's orange turns pale), a
  bright bloom around the sun's image when it is in the frame, and a row of
  faint ghosts across the optical centre.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

#: how strongly a sun right on the optical axis veils the frame (share of white added), and the angle (rad)
#: over which the veil fades
VEIL = 0.45
VEIL_FADE = math.radians(35.0)
#: sun elevations (degrees) from which the glare fades out: a high sun is out of the lens's reach
GLARE_ELEVATION = (25.0, 40.0)


def motion_blur(frame: np.ndarray, yaw_rate: float, exposure: float, focal: float) -> np.ndarray:
    """``frame`` smeared by the turn during the exposure (the same array when the smear is under a pixel)."""
    length = abs(yaw_rate) * exposure * focal
    if length < 1.0:
        return frame
    k = int(round(length)) | 1  # odd: centred on the pixel
    return cv2.blur(frame, (k, 1), borderType=cv2.BORDER_REFLECT)


def glare(frame: np.ndarray, sun_bearing: float, sun_elevation: float, focal: float, centre: tuple[float, float],
          gain: np.ndarray) -> np.ndarray:
    """``frame`` with the sun's glare, for the sun at ``sun_bearing`` (rad, + left of the optical axis) and
    ``sun_elevation`` (rad above the horizon); ``centre`` is the image of the horizon straight ahead
    (cx, horizon row), ``gain`` the light's colour (RGB multipliers)."""
    elevation_deg = math.degrees(sun_elevation)
    fade = 1.0 - min(1.0, max(0.0, (elevation_deg - GLARE_ELEVATION[0]) / (GLARE_ELEVATION[1] - GLARE_ELEVATION[0])))
    off_axis = math.acos(max(-1.0, min(1.0, math.cos(sun_bearing) * math.cos(sun_elevation))))
    strength = VEIL * fade * max(0.0, 1.0 - off_axis / VEIL_FADE)
    if strength <= 0.01 or abs(sun_bearing) >= 0.5 * math.pi:
        return frame
    h, w = frame.shape[:2]
    cx, horizon = centre
    su = cx - focal * math.tan(sun_bearing)
    sv = horizon - focal * math.tan(sun_elevation) / math.cos(sun_bearing)
    light = np.clip(np.asarray(gain, np.float32) * 255.0, 0.0, 255.0)
    # the veil is smooth: worked out on a grid a quarter the size, then scaled up
    ys, xs = _grid(h, w)
    r = np.hypot(xs - su, ys - sv) / float(max(w, h))
    # the veil: everywhere, brighter towards the sun; the bloom: a tight core around it
    veil = strength * (0.5 + 0.5 * np.exp(-r * 3.0)) + 1.4 * fade * np.exp(-(r / 0.06) ** 2)
    # ghosts: faint discs along the line from the sun through the optical centre
    for t, radius, level in ((0.6, 0.03, 0.10), (1.3, 0.05, 0.07), (1.8, 0.02, 0.12)):
        gu, gv = su + t * (cx - su) * 2.0, sv + t * (0.5 * h - sv) * 2.0
        veil += level * strength * (np.hypot(xs - gu, ys - gv) / max(w, h) < radius)
    alpha = cv2.resize(np.clip(veil, 0.0, 1.0).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    out = frame.astype(np.float32) * (1.0 - alpha[..., None]) + light * alpha[..., None]
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=4)
def _grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates of every 4th pixel's centre (read-only: shared by every frame of that size)."""
    ys, xs = np.mgrid[0:(h + 3) // 4, 0:(w + 3) // 4].astype(np.float32) * 4.0 + 1.5
    ys.setflags(write=False)
    xs.setflags(write=False)
    return ys, xs
