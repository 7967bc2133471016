"""The EKF's predict and update, step for step against filterpy's ``ExtendedKalmanFilter``.

The filter writes its equations out in numpy (a third of filterpy's time per
reading, and no filterpy import at run time); filterpy stays the reference:
the same Jacobian, process noise and readings must give the same state and
covariance as its ``predict`` / ``update`` (both use the Joseph form).
"""

import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from robomagellan.functional.localization import filter as ekf
from robomagellan.functional.localization.filter import (
    BIAS, GPS_E, GPS_N, OMEGA, STATE_SIZE, THETA, V, X, Y, FilterConfig, PoseFilter,
)

from .reference_ekf import H_GYRO, motion_jacobian, propagate, update_scalar


def random_belief(rng) -> tuple[np.ndarray, np.ndarray]:
    x = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-3, 3), rng.uniform(0, 1.2),
                  rng.uniform(-0.8, 0.8), rng.normal(0, 0.02), rng.normal(0, 1.0), rng.normal(0, 1.0)])
    A = rng.normal(0, 0.3, (STATE_SIZE, STATE_SIZE))
    return x, A @ A.T + 0.01 * np.eye(STATE_SIZE)


def reference(x: np.ndarray, P: np.ndarray) -> ExtendedKalmanFilter:
    ref = ExtendedKalmanFilter(dim_x=STATE_SIZE, dim_z=1)
    ref.x, ref.P = x.copy(), P.copy()
    return ref


def snapshot(x: np.ndarray, P: np.ndarray) -> ekf._Snapshot:
    return ekf._Snapshot(time=0.0, x=x.copy(), P=P.copy(), heading_known=True)


@pytest.mark.parametrize("seed", range(5))
def test_prediction_equals_filterpys_with_the_same_jacobian_and_process_noise(seed):
    rng = np.random.default_rng(seed)
    x, P = random_belief(rng)
    filt = PoseFilter(FilterConfig())
    dt = 0.02  # one sub-step
    decay = math.exp(-dt / filt.config.gps_bias_time)
    ref = reference(x, P)
    ref.F = motion_jacobian(x, dt, True, decay)
    ref.Q = filt._process_noise(x, dt, True, 1.0)
    ref.predict_x = lambda u=0: setattr(ref, "x", propagate(ref.x, dt, True, decay))
    ref.predict()
    ours_x, ours_P = filt._predicted(x, P, dt, True, 1.0)
    np.testing.assert_allclose(ours_x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours_P, ref.P, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("reading", ["gyro", "wheels", "gps"])
def test_update_equals_filterpys(seed, reading):
    rng = np.random.default_rng(100 + seed)
    x, P = random_belief(rng)
    H = {"gyro": H_GYRO, "wheels": ekf._H_TWIST, "gps": ekf._H_POSITION}[reading]
    m = H.shape[0]
    z = H @ x + rng.normal(0, 0.3, m)
    B = rng.normal(0, 0.2, (m, m))
    R = B @ B.T + 0.05 * np.eye(m)
    ref = reference(x, P)
    ref.dim_z = m
    ref.update(z, HJacobian=lambda _x: H, Hx=lambda s: H @ s, R=R)
    s = snapshot(x, P)
    if m == 1:  # the general scalar update the filter's one-element fast path equals (test_filter_fast_paths)
        result = update_scalar(s, float(z[0]), H[0], float(R[0, 0]), None, False)
    else:
        result = PoseFilter(FilterConfig())._update(s, z, H, R)
    assert result.accepted
    expected_x = ref.x.copy()
    expected_x[THETA] = math.remainder(expected_x[THETA], 2 * math.pi)
    np.testing.assert_allclose(s.x, expected_x, rtol=0, atol=1e-10)
    # ours is symmetrised after the Joseph form; filterpy's is the Joseph form as computed
    np.testing.assert_allclose(s.P, 0.5 * (ref.P + ref.P.T), rtol=1e-10, atol=1e-12)


def test_the_state_layout_the_comparison_relies_on():
    # the Jacobian's structure in the indices the filter documents
    x = np.zeros(STATE_SIZE)
    x[V], x[THETA] = 1.0, 0.0
    F = motion_jacobian(x, 0.1)
    assert F[X, V] == pytest.approx(0.1) and F[Y, THETA] == pytest.approx(0.1) and F[THETA, OMEGA] == 0.1
    assert F[BIAS, BIAS] == 1.0 and F[GPS_E, GPS_E] == F[GPS_N, GPS_N] == 1.0
    assert F[OMEGA, V] == 0.0
