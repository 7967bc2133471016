"""The detector's hand-written reductions give numpy's floats exactly.

Per blob the detector takes medians, means and a least-squares line of a
few dozen numbers; written out without numpy's per-call overhead they must
still give the very floats ``np.median``, ``np.mean`` and ``np.var`` give, or
a detection's confidence would change in its last digits.
"""

import numpy as np
import pytest

from robomagellan.functional.vision.detector import _body_rows, _channel_medians, _median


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
