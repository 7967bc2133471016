"""The EKF's model and scalar update as first written: the general forms the filter's fast paths must equal.

Only the tests use these (the filter predicts on floats and fuses one-element
readings through columns of P, robomagellan/functional/localization/filter.py):
they state the model - the motion model, its Jacobian, the measurement rows of
the gyro and the compass, the Kalman update of one reading - in the plainest
form, for test_filter_fast_paths.py (the fast paths equal them to the last
digit) and test_filter_vs_filterpy.py (they equal filterpy's).
"""

import math

import numpy as np

from robomagellan.functional.localization.filter import (
    BIAS, GPS_E, GPS_N, OMEGA, STATE_SIZE, THETA, V, X, Y, FusionResult, wrap_angle,
)

#: a gyro reads the yaw rate plus its bias; a compass the heading
H_GYRO = np.zeros((1, STATE_SIZE))
H_GYRO[0, OMEGA] = 1.0
H_GYRO[0, BIAS] = 1.0
H_HEADING = np.zeros((1, STATE_SIZE))
H_HEADING[0, THETA] = 1.0


def propagate(x: np.ndarray, dt: float, heading_known: bool = True, gps_decay: float = 1.0) -> np.ndarray:
    """The motion model: constant speed and yaw rate over ``dt`` (midpoint heading)."""
    out = x.copy()
    if heading_known:
        mid = x[THETA] + 0.5 * x[OMEGA] * dt
        out[X] += x[V] * dt * math.cos(mid)
        out[Y] += x[V] * dt * math.sin(mid)
    out[THETA] = wrap_angle(x[THETA] + x[OMEGA] * dt)
    out[GPS_E:GPS_N + 1] *= gps_decay
    return out


def motion_jacobian(x: np.ndarray, dt: float, heading_known: bool = True, gps_decay: float = 1.0) -> np.ndarray:
    """d propagate / d x."""
    F = np.eye(STATE_SIZE)
    F[GPS_E, GPS_E] = F[GPS_N, GPS_N] = gps_decay
    F[THETA, OMEGA] = dt
    if heading_known:
        mid = x[THETA] + 0.5 * x[OMEGA] * dt
        c, s = math.cos(mid), math.sin(mid)
        vdt = x[V] * dt
        F[X, THETA] = -vdt * s
        F[X, V] = dt * c
        F[X, OMEGA] = -vdt * s * 0.5 * dt
        F[Y, THETA] = vdt * c
        F[Y, V] = dt * s
        F[Y, OMEGA] = vdt * c * 0.5 * dt
    return F


def update_scalar(s, z: float, h: np.ndarray, r: float, gate: float | None, angular: bool) -> FusionResult:
    """One scalar reading (any ``h``) fused into the snapshot ``s``: vectors, no matrix products.

    The same update as the matrix form: with ``K = P h / S`` the Joseph
    form ``(I - K h') P (I - K h')' + K r K'`` equals ``P - S K K'``,
    and that is exactly symmetric as computed (no symmetrising needed).
    """
    y = z - float(h @ s.x)
    if angular:
        y = wrap_angle(y)
    Ph = s.P @ h
    S = float(h @ Ph) + r
    d2 = y * y / S
    if gate is not None and d2 > gate:
        return FusionResult(False, f"outlier: innovation {math.sqrt(d2):.1f} sigma", math.sqrt(d2))
    K = Ph / S
    s.x = s.x + K * y
    s.x[THETA] = wrap_angle(s.x[THETA])
    s.P = s.P - S * np.outer(K, K)
    return FusionResult(True, "", math.sqrt(d2))
