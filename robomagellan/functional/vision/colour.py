"""How much each pixel looks like cone orange: a colour model fit on real photographs.

A fixed HSV box cannot hold under real light: a cone in the shade, under
a warm evening sun or behind a camera's white balance is a different
orange each time, and brick, skin, autumn leaves and a running track sit
right next to it. So the model is *learned*: a histogram of cone pixels
and one of everything else, both in CIELAB (a space where distances are
perceptual, so smoothing a histogram spreads a colour to the ones that
look alike, not to arbitrary RGB neighbours), and per bin the probability
that a pixel of that colour belongs to a cone.

At run time nothing is converted to CIELAB: the probability of every
colour of a 5-bit-per-channel RGB cube is worked out once (32768 entries)
and a frame is one table look-up per pixel.

Before the look-up the frame's light is evened out (:func:`light_gains`):
a camera without automatic exposure and white balance - the simulator's,
a cheap one, one fixed by hand - makes a dusk frame dark and a tungsten
frame orange everywhere. The median grey is brought to a mid grey and the
channels halfway to neutral (half of grey world, so grass or a cone that
fills the frame keeps most of its colour), both clamped; photos from
cameras that balance their own frames barely change.
The colour model is fit on frames evened out the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

#: histogram bins along OpenCV's 8-bit L, a and b (L* is coarse: a cone in the shade is the same cone)
L_BINS = 8
AB_BINS = 64
#: bits per RGB channel of the run-time look-up table
LUT_BITS = 5
#: histogram smoothing, in bins of (L, a, b)
SMOOTHING = (0.7, 1.0, 1.0)


@dataclass(frozen=True)
class ColourModel:
    """P(cone | colour) on a CIELAB grid (``L_BINS x AB_BINS x AB_BINS``, 0..1)."""

    table: np.ndarray

    def __post_init__(self) -> None:
        if self.table.shape != (L_BINS, AB_BINS, AB_BINS):
            raise ValueError(f"colour table must be {L_BINS}x{AB_BINS}x{AB_BINS}, got {self.table.shape}")

    def of_lab(self, lab: np.ndarray) -> np.ndarray:
        """Probabilities of N x 3 OpenCV 8-bit Lab pixels."""
        lab = lab.astype(np.intp)
        return self.table[lab[:, 0] * L_BINS // 256, lab[:, 1] * AB_BINS // 256, lab[:, 2] * AB_BINS // 256]

    def lookup_table(self) -> np.ndarray:
        """The run-time table: the probability (0..255) of each 5-bit RGB colour, indexed r << 10 | g << 5 | b."""
        q = 1 << LUT_BITS
        centres = (np.arange(q) * (256 // q) + (128 // q)).astype(np.uint8)
        r, g, b = np.meshgrid(centres, centres, centres, indexing="ij")
        rgb = np.stack([r, g, b], axis=-1).reshape(-1, 1, 3)
        lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).reshape(-1, 3)
        return np.round(self.of_lab(lab) * 255.0).astype(np.uint8)


def fit_colour_model(cone: np.ndarray, background: np.ndarray, prior: float = 0.05) -> ColourModel:
    """The model from samples of cone pixels and of other pixels (each N x 3, OpenCV 8-bit Lab).

    ``prior`` is the share of cone pixels assumed in a frame: it sets how
    sure a colour must be before it counts (a frame is mostly not cone).
    """
    if len(cone) == 0 or len(background) == 0:
        raise ValueError("the colour model needs both cone pixels and background pixels")
    cone_p = _smoothed_histogram(cone)
    background_p = _smoothed_histogram(background)
    table = cone_p * prior / (cone_p * prior + background_p * (1.0 - prior) + 1e-12)
    return ColourModel(table.astype(np.float32))


def _smoothed_histogram(lab: np.ndarray) -> np.ndarray:
    from scipy.ndimage import gaussian_filter  # training only: the robot's run needs numpy and OpenCV alone

    lab = lab.astype(np.intp)
    index = (lab[:, 0] * L_BINS // 256) * AB_BINS * AB_BINS + (lab[:, 1] * AB_BINS // 256) * AB_BINS \
        + lab[:, 2] * AB_BINS // 256
    counts = np.bincount(index, minlength=L_BINS * AB_BINS * AB_BINS).reshape(L_BINS, AB_BINS, AB_BINS)
    smooth = gaussian_filter(counts.astype(np.float64), SMOOTHING, mode="nearest")
    return smooth / smooth.sum()


#: the grey the picture's median is brought to, the largest exposure gain (either way), the largest gain of
#: one channel over the others
TARGET_GREY = 110.0
MAX_EXPOSURE_GAIN = 3.0
MAX_BALANCE_GAIN = 1.4


def light_gains(frame: np.ndarray, picture: tuple[int, int, int, int]) -> tuple[float, float, float]:
    """Per-channel gains for ``picture`` (x0, y0, x1, y1: the part of the frame holding the image).

    Exposure: the median grey brought to ``TARGET_GREY``. White balance:
    half of grey world's correction (the channels' medians brought towards
    each other by the square root of their ratios), clamped - a colour cast
    of the light is mostly undone, while grass or a cone filling the frame is
    not turned grey.
    """
    x0, y0, x1, y1 = picture
    region = frame[y0:y1, x0:x1]
    if region.size == 0:
        return 1.0, 1.0, 1.0
    step = max(1, min(region.shape[0], region.shape[1]) // 32)
    pixels = region[::step, ::step].reshape(-1, 3)
    k = len(pixels) // 2
    medians = np.maximum(np.partition(pixels, k, axis=0)[k].astype(np.float64), 1.0)
    grey = float(medians.sum()) / 3.0
    exposure = min(MAX_EXPOSURE_GAIN, max(1.0 / MAX_EXPOSURE_GAIN, TARGET_GREY / grey))
    limit = MAX_BALANCE_GAIN
    r, g, b = (min(limit, max(1.0 / limit, math.sqrt(grey / m))) * exposure for m in medians.tolist())
    return r, g, b


_LEVELS = np.arange(256, dtype=np.float64)


def even_out(frame: np.ndarray, picture: tuple[int, int, int, int]) -> np.ndarray:
    """The frame with its light evened out by :func:`light_gains` (the frame itself when they are ~1)."""
    gains = light_gains(frame, picture)
    if max(abs(g - 1.0) for g in gains) < 0.02:
        return frame
    curves = np.stack([np.minimum(_LEVELS * g + 0.5, 255.0) for g in gains], axis=-1).astype(np.uint8)
    return cv2.LUT(frame, curves[None, :, :])


class ColourMap:
    """Per-frame probability map from the look-up table; reuses its buffers (not thread-safe)."""

    def __init__(self, model: ColourModel) -> None:
        self.model = model
        self._lut = model.lookup_table()
        self._shape: tuple[int, int] | None = None

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        """H x W uint8: 255 x P(cone | the pixel's colour), for an H x W x 3 uint8 RGB frame (evened out)."""
        h, w = frame.shape[:2]
        if self._shape != (h, w):
            self._shape = (h, w)
            self._index = np.empty((h, w), np.uint16)
            self._channel = np.empty((h, w), np.uint16)
        shift = 8 - LUT_BITS
        index, channel = self._index, self._channel
        np.right_shift(frame[..., 0], shift, out=index, dtype=np.uint16)
        np.left_shift(index, 2 * LUT_BITS, out=index)
        np.right_shift(frame[..., 1], shift, out=channel, dtype=np.uint16)
        np.left_shift(channel, LUT_BITS, out=channel)
        np.bitwise_or(index, channel, out=index)
        np.right_shift(frame[..., 2], shift, out=channel, dtype=np.uint16)
        np.bitwise_or(index, channel, out=index)
        return self._lut.take(index)

    def maps(self, frame: np.ndarray, picture: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the rest of the detector reads, from the frame evened out: the colour probability, the
        luminance and the saturation (max - min of the channels), H x W uint8 each."""
        even = even_out(frame, picture)
        lum = cv2.cvtColor(even, cv2.COLOR_RGB2GRAY)
        r, g, b = cv2.split(even)
        sat = cv2.subtract(cv2.max(cv2.max(r, g), b), cv2.min(cv2.min(r, g), b))
        return self(even), lum, sat


