"""The EKF's fast paths against its general ones, to the last digit.

The filter predicts on Python floats, fuses the one-element readings through
columns of P, keeps one history snapshot per instant and hands one estimate
to every reader of an instant. Each must give exactly what the general form
gives: the robot's control loop amplifies a difference in the last digit into
a different mission.
"""

import math
from fractions import Fraction

import numpy as np
import pytest

from robomagellan.functional.localization import filter as ekf
from robomagellan.functional.localization.filter import (
    BIAS, OMEGA, STATE_SIZE, THETA, V, CompassHeading, FilterConfig, GyroRate, PoseFilter, PositionFix, WheelTwist,
    wrap_angle,
)

from .reference_ekf import H_GYRO, H_HEADING, motion_jacobian, propagate, update_scalar


def random_belief(rng) -> tuple[np.ndarray, np.ndarray]:
    x = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-3, 3), rng.uniform(-0.5, 1.5),
                  rng.uniform(-0.8, 0.8), rng.normal(0, 0.02), rng.normal(0, 1.0), rng.normal(0, 1.0)])
    A = rng.normal(0, 0.3, (STATE_SIZE, STATE_SIZE))
    return x, A @ A.T + 0.01 * np.eye(STATE_SIZE)


def general_prediction(filt: PoseFilter, x, P, dt, heading_known, gps_bias_var):
    """The prediction as the model's functions state it: sub-steps of F P F' + Q and ``propagate``."""
    c = filt.config
    remaining = dt
    while remaining > 1e-12:
        step = min(remaining, c.max_step)
        remaining -= step
        decay = math.exp(-step / c.gps_bias_time)
        F = motion_jacobian(x, step, heading_known, decay)
        Q = filt._process_noise(x, step, heading_known, gps_bias_var)
        x = propagate(x, step, heading_known, decay)
        P = F @ P @ F.T + Q
    return x, P


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("heading_known", [True, False])
@pytest.mark.parametrize("dt", [0.02, 0.05, 0.137])  # one sub-step, exactly max_step, three sub-steps
def test_the_prediction_on_floats_equals_the_models_functions_exactly(seed, heading_known, dt):
    rng = np.random.default_rng(seed)
    x, P = random_belief(rng)
    x0, P0 = x.copy(), P.copy()
    filt = PoseFilter(FilterConfig())
    ours_x, ours_P = filt._predicted(x, P, dt, heading_known, 1.7)
    ref_x, ref_P = general_prediction(filt, x, P, dt, heading_known, 1.7)
    assert np.array_equal(ours_x, ref_x)
    assert np.array_equal(ours_P, ref_P)
    assert np.array_equal(x, x0) and np.array_equal(P, P0)  # the inputs are left alone


def test_a_zero_step_prediction_returns_copies():
    x, P = random_belief(np.random.default_rng(9))
    ours_x, ours_P = PoseFilter()._predicted(x, P, 0.0, True, 1.0)
    assert np.array_equal(ours_x, x) and np.array_equal(ours_P, P)
    assert ours_x is not x and ours_P is not P


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("reads, h, angular", [
    (ekf._SPEED_READS, ekf._H_TWIST[0], False),
    (ekf._GYRO_READS, H_GYRO[0], False),
    (ekf._HEADING_READS, H_HEADING[0], True),
])
def test_a_one_element_reading_updates_exactly_as_the_general_scalar_update(seed, reads, h, angular):
    rng = np.random.default_rng(200 + seed)
    x, P = random_belief(rng)
    z = float(h @ x) + rng.normal(0, 0.3)
    if angular:
        z = wrap_angle(z + 3.0)  # the innovation wraps
    r = rng.uniform(0.001, 0.1)
    filt = PoseFilter()
    general = ekf._Snapshot(time=0.0, x=x.copy(), P=P.copy(), heading_known=True)
    fast = ekf._Snapshot(time=0.0, x=x.copy(), P=P.copy(), heading_known=True)
    expected = update_scalar(general, z, h, r, None, angular)
    got = filt._update_unit(fast, z, reads, r, None, angular)
    assert got == expected
    assert np.array_equal(fast.x, general.x)
    assert np.array_equal(fast.P, general.P)


def test_a_one_element_reading_is_gated_like_the_general_one():
    x, P = random_belief(np.random.default_rng(5))
    filt = PoseFilter()
    z = x[THETA] + 20 * math.sqrt(P[THETA, THETA])
    general = ekf._Snapshot(time=0.0, x=x.copy(), P=P.copy(), heading_known=True)
    fast = ekf._Snapshot(time=0.0, x=x.copy(), P=P.copy(), heading_known=True)
    expected = update_scalar(general, z, H_HEADING[0], 0.01, 10.83, True)
    got = filt._update_unit(fast, z, ekf._HEADING_READS, 0.01, 10.83, True)
    assert not got.accepted and got == expected
    assert np.array_equal(fast.x, x) and np.array_equal(fast.P, P)


def test_the_reading_sets_name_the_elements_their_readings_measure():
    assert ekf._SPEED_READS == (V,) and ekf._GYRO_READS == (OMEGA, BIAS) and ekf._HEADING_READS == (THETA,)
    for reads, H in [(ekf._SPEED_READS, ekf._H_TWIST[:1]), (ekf._GYRO_READS, H_GYRO),
                     (ekf._HEADING_READS, H_HEADING)]:
        assert set(np.flatnonzero(H[0])) == set(reads) and np.all(H[0][list(reads)] == 1.0)


def instants(seconds: float, seed: int = 4) -> list:
    """Wheels, gyro and compass at the same 50 Hz instants (as the robot's boards send them), GPS at 5 Hz."""
    rng = np.random.default_rng(seed)
    out = []
    x = y = theta = 0.0
    for k in range(1, int(seconds * 50) + 1):
        t = k / 50
        v, w = (0.0, 0.0) if k < 25 else (1.0, 0.3 * math.sin(0.5 * t))
        theta += w * 0.02
        x += v * math.cos(theta) * 0.02
        y += v * math.sin(theta) * 0.02
        out.append(WheelTwist(t, v, w))
        out.append(GyroRate(t, w + 0.01 + rng.normal(0, 0.01), 1e-4))
        out.append(CompassHeading(t, wrap_angle(theta + rng.normal(0, 0.03)), 0.03**2))
        if k % 10 == 0:
            out.append(PositionFix(t, x + rng.normal(0, 0.5), y + rng.normal(0, 0.5), (0.25, 0, 0, 0.25)))
    return out


@pytest.mark.parametrize("delay", [0.1, 0.3, 0.51])
def test_late_fixes_among_instants_of_several_readings_replay_exactly_as_in_order(delay):
    readings = instants(6.0)
    in_order = PoseFilter(heading=0.0)
    for r in readings:
        in_order.fuse(r)
    shuffled = PoseFilter(heading=0.0)
    delayed: list = []
    for r in readings:
        if isinstance(r, PositionFix):
            delayed.append(r)
            continue
        shuffled.fuse(r)
        # a delay of a whole number of instants lands on an instant's stamp (after its readings)
        while delayed and r.stamp - delayed[0].stamp >= delay - 1e-9:
            result = shuffled.fuse(delayed.pop(0))
            assert result.replayed
    for r in delayed:
        shuffled.fuse(r)
    a, b = in_order.estimate(), shuffled.estimate()
    assert np.array_equal(b.state, a.state)
    assert np.array_equal(b.covariance, a.covariance)
    # the history has one entry per instant, each (but the newest) with its snapshot
    log = list(shuffled._log)
    assert len({i.stamp for i in log}) == len(log)
    assert all(i.after is not None for i in log[:-1]) and log[-1].after is None


def test_the_history_keeps_one_snapshot_per_instant_within_its_span():
    filt = PoseFilter(FilterConfig(history=0.5), heading=0.0)
    for r in instants(3.0):
        filt.fuse(r)
    log = list(filt._log)
    assert [len(i.readings) for i in log[-3:]] == [3, 3, 4]  # the last instant has a GPS fix too
    assert log[0].stamp >= filt.time - 0.5 - 1e-9 and len(log) == 26
    assert filt._base.time <= log[0].stamp


def test_one_estimate_per_instant_and_a_new_one_when_anything_changes():
    filt = PoseFilter(heading=0.0)
    for r in instants(1.0):
        filt.fuse(r)
    first = filt.estimate(1.05)
    assert filt.estimate(1.05) is first
    assert not first.state.flags.writeable and not first.covariance.flags.writeable
    fresh = PoseFilter(heading=0.0)
    for r in instants(1.0):
        fresh.fuse(r)
    expected = fresh._predicted(fresh._state.x, fresh._state.P, 0.05, True, fresh._state.gps_bias_var)
    assert np.array_equal(first.state, expected[0]) and np.array_equal(first.covariance, expected[1])
    assert filt.estimate() is not first and filt.estimate().time == filt.time
    at = filt.estimate(1.05)
    filt.fuse(WheelTwist(1.04, 1.0, 0.0))
    assert filt.estimate(1.05) is not at
    at = filt.estimate(1.05)
    filt.translate(2.0, -1.0)
    moved = filt.estimate(1.05)
    assert moved is not at and moved.x == pytest.approx(at.x + 2.0) and moved.y == pytest.approx(at.y - 1.0)
    filt.config = FilterConfig(accel_noise=5.0)
    noisier = filt.estimate(1.05)
    assert noisier is not moved and noisier.covariance[V, V] > moved.covariance[V, V]


@pytest.mark.parametrize("seed", range(5))
def test_the_closed_form_2x2_distance_equals_lapacks_to_rounding(seed):
    rng = np.random.default_rng(300 + seed)
    B = rng.normal(0, 1.0, (2, 2))
    S = B @ B.T + 0.1 * np.eye(2)
    v = rng.normal(0, 2.0, 2)
    expected = float(v @ np.linalg.solve(S, v))
    assert ekf._squared_distance_2x2(S.tolist(), v.tolist()) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("covariance, white", [
    ((2.0, 0.5, 0.5, 1.0), (0.4, 0.1, 0.1, 0.2)),  # positive definite: its own
    ((1.0, 2.0, 2.0, 1.0), (0.45, 0.0, 0.0, 0.45)),  # not positive definite: the default (1.5 m)
    ((0.0, 0.0, 0.0, 0.0), (0.45, 0.0, 0.0, 0.45)),  # none reported: the default
])
def test_a_fix_without_a_usable_covariance_gets_the_default(covariance, white):
    filt = PoseFilter()
    s = filt._state.copy()
    R = filt._split_fix_covariance(s, np.array(covariance).reshape(2, 2))
    np.testing.assert_allclose(R.ravel(), white, rtol=1e-12)


def test_readings_after_an_estimate_of_their_instant_reuse_its_prediction_exactly():
    """The publisher often asks for the instant the next readings come at; fusing them then predicts no more."""
    readings = instants(3.0)
    asked = PoseFilter(heading=0.0)
    plain = PoseFilter(heading=0.0)
    calls = []
    predicted = asked._predicted

    def counting(*args):
        calls.append(args[2])
        return predicted(*args)

    asked._predicted = counting
    for r in readings:
        if r.stamp > asked.time:
            asked.estimate(r.stamp)  # the estimate of the instant about to come
        asked.fuse(r)
        plain.fuse(r)
        a, b = asked.estimate(), plain.estimate()
        assert np.array_equal(a.state, b.state) and np.array_equal(a.covariance, b.covariance)
    assert len(calls) == 150  # one prediction per instant: the estimate's, not a second one for the readings
    # the reused arrays are the state's own, not the (read-only) estimate's
    assert asked._state.x.flags.writeable and asked._state.P.flags.writeable


def test_the_pose_covariance_a_message_carries_is_the_pose_block_row_major():
    filt = PoseFilter(heading=0.0)
    for r in instants(2.0):
        filt.fuse(r)
    est = filt.estimate(2.01)
    assert est.pose_covariance_row_major == tuple(est.pose_covariance.ravel().tolist())
    assert all(type(v) is float for v in est.pose_covariance_row_major)
    assert (est.x, est.y, est.theta) == tuple(float(v) for v in est.state[:3]) and type(est.x) is float


def exact_inverse_2x2(S: np.ndarray) -> list[list[Fraction]]:
    """The inverse of ``S``'s floats in rational arithmetic: no rounding at all."""
    (a, b), (c, d) = ([Fraction(v) for v in row] for row in S.tolist())
    det = a * d - b * c
    return [[d / det, -b / det], [-c / det, a / det]]


@pytest.mark.parametrize("seed", range(4))
def test_the_2x2_inverse_is_the_exact_one_to_rounding(seed):
    """Covariances (as GPS fixes and the wheels make them), diagonal ones, any matrix, over twelve decades.

    Each entry within a few units of rounding, times the matrix's condition
    number, of the exact inverse - as LAPACK's LU with partial pivoting is -
    and a diagonal matrix's zeros stay zeros.
    """
    rng = np.random.default_rng(400 + seed)
    eps = np.finfo(float).eps
    for k in range(500):
        scale = 10.0 ** rng.uniform(-6, 6)
        B = rng.normal(0, scale, (2, 2))
        S = B @ B.T + rng.uniform(0.0, 2.0) * scale**2 * np.eye(2) if k % 3 else B
        if k % 7 == 0:
            S[0, 1] = S[1, 0] = 0.0
        ours = ekf._inverse_2x2(S)
        exact = exact_inverse_2x2(S)
        size = max(abs(float(v)) for row in exact for v in row)
        bound = 8 * eps * np.linalg.cond(S) * size
        for i in range(2):
            for j in range(2):
                assert abs(Fraction(float(ours[i, j])) - exact[i][j]) <= bound, (S, ours)
        if k % 7 == 0:
            assert ours[0, 1] == ours[1, 0] == 0.0 and ours[0, 0] == 1.0 / S[0, 0] and ours[1, 1] == 1.0 / S[1, 1]


def test_a_singular_2x2_is_refused_as_lapack_refuses_it():
    for S in (np.zeros((2, 2)), np.array([[1.0, 2.0], [2.0, 4.0]])):
        with pytest.raises(np.linalg.LinAlgError):
            ekf._inverse_2x2(S)


def test_the_snapshots_that_take_the_states_arrays_share_none_with_it_or_each_other():
    filt = PoseFilter(FilterConfig(history=0.5), heading=0.0)
    for r in instants(2.0):
        filt.fuse(r)
        filt.estimate(r.stamp + 0.02)  # the next instant's estimate too: its arrays are reused
    snaps = [filt._state, filt._base, *(i.after for i in filt._log if i.after is not None)]
    arrays = [a for snap in snaps for a in (snap.x, snap.P)]
    assert len(snaps) > 20
    assert not any(np.shares_memory(a, b) for k, a in enumerate(arrays) for b in arrays[k + 1:])
    assert all(a.flags.writeable for a in arrays)
