"""Fitting any picture to the camera's resolution, and boxes back to the picture's own pixels.

The detector works at the camera's resolution (320 x 240 on Bruce): a
photo of another size is scaled to fit inside it, keeping its
proportions, and centred on a black background (a *letterbox*); what the
detector finds there is mapped back to the photo's pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True, slots=True)
class Letterbox:
    """How a ``source`` (width, height) picture sits in a ``target`` frame: scale, then offset."""

    source: tuple[int, int]
    target: tuple[int, int]
    scale: float
    offset: tuple[int, int]

    @classmethod
    def fit(cls, source: tuple[int, int], target: tuple[int, int]) -> "Letterbox":
        sw, sh = source
        tw, th = target
        if min(sw, sh, tw, th) <= 0:
            raise ValueError(f"cannot fit a {sw}x{sh} picture into {tw}x{th}")
        scale = min(tw / sw, th / sh)
        w, h = max(1, round(sw * scale)), max(1, round(sh * scale))
        return cls(source, target, scale, ((tw - w) // 2, (th - h) // 2))

    @property
    def picture(self) -> tuple[int, int, int, int]:
        """Where the picture lies in the frame: x0, y0, x1, y1."""
        sw, sh = self.source
        ox, oy = self.offset
        return ox, oy, ox + max(1, round(sw * self.scale)), oy + max(1, round(sh * self.scale))

    def apply(self, image: np.ndarray) -> np.ndarray:
        """The frame: ``image`` (source-sized, H x W x 3) scaled into the target, padded with black."""
        x0, y0, x1, y1 = self.picture
        tw, th = self.target
        if (x0, y0, x1, y1) == (0, 0, tw, th) and image.shape[1::-1] == (tw, th):
            return image
        frame = np.zeros((th, tw, 3), np.uint8)
        shrink = self.scale < 1.0
        frame[y0:y1, x0:x1] = cv2.resize(image, (x1 - x0, y1 - y0),
                                         interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        return frame

    def to_frame(self, box: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """A source-pixel box (x0, y0, x1, y1) in frame pixels."""
        s, (ox, oy) = self.scale, self.offset
        return box[0] * s + ox, box[1] * s + oy, box[2] * s + ox, box[3] * s + oy

    def to_source(self, box: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """A frame-pixel box (x0, y0, x1, y1) in the source's pixels, clipped to it."""
        s, (ox, oy) = self.scale, self.offset
        sw, sh = self.source
        x0, y0, x1, y1 = ((box[0] - ox) / s, (box[1] - oy) / s, (box[2] - ox) / s, (box[3] - oy) / s)
        return (min(max(x0, 0.0), sw), min(max(y0, 0.0), sh), min(max(x1, 0.0), sw), min(max(y1, 0.0), sh))
