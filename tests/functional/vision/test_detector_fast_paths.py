"""The detector's hand-written reductions give numpy's floats exactly.

Per blob the detector takes medians, means and a least-squares line of a
few dozen numbers; written out without numpy's per-call overhead they must
still give the very floats ``np.median``, ``np.mean`` and ``np.var`` give, or
a detection's confidence would change in its last digits. And the masks
worked only in the box of the seeds (and a margin) equal those worked over the
whole frame.
"""

import cv2
import numpy as np
import pytest

from robomagellan.functional.vision.detector import (
    _CLOSE_KERNEL,
    _OPEN_KERNEL,
    ConeDetector,
    ConeDetectorConfig,
    _body_rows,
    _channel_medians,
    _median,
)


def body_rows_with_numpy(extent: np.ndarray) -> int:
    """``_body_rows`` as first written, with numpy's mean and variance."""
    h = extent.shape[0]
    fit = max(2, int(0.6 * h))
    if h < 5:
        return h
    rows = np.arange(fit, dtype=np.float64)
    y = extent[:fit]
    slope = float(np.mean((rows - rows.mean()) * (y - y.mean())) / np.var(rows))
    intercept = float(y.mean()) - slope * float(rows.mean())
    below = np.arange(fit, h, dtype=np.float64)
    jumps = np.flatnonzero(extent[fit:] > 1.15 * (intercept + slope * below) + 1.5)
    return fit + int(jumps[0]) if jumps.size else h


@pytest.mark.parametrize("seed", range(40))
def test_median_is_numpys(seed):
    rng = np.random.default_rng(seed)
    for n in range(1, 60):
        values = rng.integers(0, 200, n).astype(np.float64)  # widths: whole numbers
        assert _median(values) == float(np.median(values))
        noisy = rng.normal(30.0, 10.0, n)
        assert _median(noisy) == float(np.median(noisy))


@pytest.mark.parametrize("seed", range(20))
def test_channel_medians_are_numpys(seed):
    rng = np.random.default_rng(seed)
    for n in (1, 2, 3, 8, 99, 100, 600, 601):
        pixels = rng.integers(0, 256, (n, 3)).astype(np.uint8)
        np.testing.assert_array_equal(_channel_medians(pixels), np.median(pixels, axis=0))


@pytest.mark.parametrize("seed", range(40))
def test_body_rows_are_the_numpy_versions(seed):
    rng = np.random.default_rng(seed)
    for h in range(1, 120):
        # cone-like width profiles (growing, then a base slab), and noise
        grow = np.round(np.linspace(rng.uniform(1, 4), rng.uniform(4, 60), h) + rng.normal(0.0, 1.0, h))
        base = int(rng.integers(0, max(1, h // 4)))
        if base:
            grow[-base:] += rng.integers(2, 15)
        for extent in (np.maximum(grow, 1.0), rng.integers(1, 80, h).astype(np.float64)):
            assert _body_rows(extent) == body_rows_with_numpy(extent)


def closed_mask_over_the_whole_frame(det: ConeDetector) -> np.ndarray:
    """The closed mask as first computed: every step over the whole frame (from the detector's HSV)."""
    c = det.config
    strong = cv2.inRange(det._hsv, *det._strong_range)
    seeds = cv2.dilate(cv2.erode(strong, _OPEN_KERNEL, anchor=(0, 0)), _OPEN_KERNEL, anchor=(1, 1))
    if c.grow_steps:
        weak = cv2.inRange(det._hsv, *det._weak_range)
        for _ in range(c.grow_steps):
            seeds = cv2.bitwise_and(cv2.dilate(seeds, _CLOSE_KERNEL), weak)
    return cv2.morphologyEx(seeds, cv2.MORPH_CLOSE, _CLOSE_KERNEL)


def orange_frame(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Grass and sky with orange and pale-orange shapes anywhere, edges and corners included, and noise."""
    frame = np.empty((h, w, 3), np.uint8)
    frame[: h // 2] = (150, 190, 230)
    frame[h // 2:] = (90, 125, 60)
    for _ in range(rng.integers(0, 8)):
        colour = tuple(int(v) for v in rng.choice([(250, 90, 10), (240, 150, 90), (230, 60, 30), (255, 120, 60)]))
        x, y = int(rng.integers(-10, w + 10)), int(rng.integers(-10, h + 10))
        if rng.random() < 0.5:
            cv2.rectangle(frame, (x, y), (x + int(rng.integers(1, 40)), y + int(rng.integers(1, 60))), colour, -1)
        else:
            pts = np.array([(x, y), (x - int(rng.integers(1, 20)), y + int(rng.integers(2, 50))),
                            (x + int(rng.integers(1, 20)), y + int(rng.integers(2, 50)))], np.int32)
            cv2.fillConvexPoly(frame, pts, colour)
    noise = rng.normal(0.0, rng.uniform(0.0, 25.0), frame.shape)
    return np.clip(frame + noise, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("grow_steps", [0, 1, 2])
def test_the_masks_worked_in_the_seeds_box_equal_the_whole_frames(grow_steps):
    rng = np.random.default_rng(grow_steps)
    det = ConeDetector(config=ConeDetectorConfig(grow_steps=grow_steps))
    for _ in range(150):
        h, w = int(rng.integers(40, 240)), int(rng.integers(40, 320))
        result = det.detect(orange_frame(rng, h, w), 1.0, trace=True)
        closed = closed_mask_over_the_whole_frame(det)
        np.testing.assert_array_equal(det._closed, closed)
        np.testing.assert_array_equal(result.trace.mask, closed)


def lighting_gains_with_numpy(det: ConeDetector, frame: np.ndarray, camera) -> tuple[float, float, float]:
    """``_lighting_gains`` as first written, with np.median and np.mean."""
    c = det.config
    step = max(1, min(frame.shape[0], frame.shape[1]) // 30)
    first_ground_row = int(np.ceil(camera.horizon_row())) + 2
    if first_ground_row < 0.75 * frame.shape[0]:
        frame = frame[max(0, first_ground_row):]
    medians = np.maximum(np.median(frame[::step, ::step].reshape(-1, 3), axis=0), 1.0)
    grey = float(medians.mean())
    exposure = min(c.max_exposure_gain, max(1.0 / c.max_exposure_gain, c.target_grey / grey))
    limit = c.max_white_balance_gain
    return tuple(min(limit, max(1.0 / limit, grey / float(m))) * exposure for m in medians)


@pytest.mark.parametrize("seed", range(10))
def test_lighting_gains_are_the_numpy_versions(seed):
    rng = np.random.default_rng(seed)
    det = ConeDetector()
    for _ in range(40):
        h, w = int(rng.integers(16, 260)), int(rng.integers(16, 340))
        frame = (rng.integers(0, 256, (h, w, 3)) * rng.uniform(0.0, 1.0, 3)).astype(np.uint8)
        camera = det.camera_for(w, h, float(rng.uniform(0.5, 1.8)))
        assert det._lighting_gains(frame, camera) == lighting_gains_with_numpy(det, frame, camera)
