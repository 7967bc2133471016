"""The localization EKF on its own: accuracy, gating, late and bad readings, heading initialisation."""

import math

import numpy as np
import pytest

from robomagellan.functional.localization.filter import (
    CompassHeading, FilterConfig, GyroRate, PoseFilter, PositionFix, WheelTwist, wrap_angle,
)
from robomagellan.sim.synthetic import UnicycleTruth


def drive(filt: PoseFilter, rng, *, seconds: float, command, gps: bool = True, compass: bool = True,
          truth: UnicycleTruth | None = None, start: float = 0.0, gyro_bias: float = 0.01):
    """Drive a unicycle at 100 Hz; feed odometry 20 Hz, IMU 50 Hz, GPS 5 Hz (white, sigma 0.5 m).

    Returns the truth and the per-second position errors.
    """
    truth = truth or UnicycleTruth()
    errors = []
    steps = int(round(seconds * 100))
    for k in range(1, steps + 1):
        t = start + k / 100
        truth.step(*command(t), 0.01)
        if k % 5 == 0:
            filt.fuse(WheelTwist(t, truth.linear * 1.01 + rng.normal(0, 0.01), truth.angular * 0.85))
        if k % 2 == 0:
            filt.fuse(GyroRate(t, truth.angular + gyro_bias + rng.normal(0, 0.01), 1e-4))
            if compass:
                filt.fuse(CompassHeading(t, wrap_angle(truth.theta + rng.normal(0, 0.03)), 0.03**2))
        if gps and k % 20 == 0:
            filt.fuse(PositionFix(t, truth.x + rng.normal(0, 0.5), truth.y + rng.normal(0, 0.5), (0.25, 0, 0, 0.25)))
        if k % 100 == 0:
            est = filt.estimate(t)
            errors.append(math.hypot(est.x - truth.x, est.y - truth.y))
    return truth, np.array(errors)


def weave(t: float) -> tuple[float, float]:
    return (0.0, 0.0) if t < 2.0 else (1.0, 0.25 * math.sin(0.3 * t))


def test_with_gps_the_error_stays_within_a_metre_and_the_covariance_covers_it():
    rng = np.random.default_rng(1)
    filt = PoseFilter(FilterConfig(gps_bias_fraction=0.01), heading=0.0)  # white GPS, as the drive makes it
    _, errors = drive(filt, rng, seconds=120, command=weave)
    assert np.median(errors) < 0.4 and errors.max() < 1.0
    assert filt.estimate().position_sigma > np.median(errors) / 2  # honest: not claiming centimetres


def test_an_outlier_fix_is_rejected_and_does_not_move_the_pose():
    rng = np.random.default_rng(2)
    filt = PoseFilter(heading=0.0)
    truth, _ = drive(filt, rng, seconds=20, command=weave)
    before = filt.estimate(20.0)
    result = filt.fuse(PositionFix(20.0, truth.x + 30.0, truth.y - 20.0))
    after = filt.estimate(20.0)
    assert not result.accepted and result.reason.startswith("outlier") and result.mahalanobis > 10
    assert math.hypot(after.x - before.x, after.y - before.y) == 0.0


def test_the_gps_gate_is_its_chi_square_threshold_for_fixes_a_few_sigma_off():
    """Not only a 36 m jump: a fix just inside the 99.9 % gate is fused, one just outside it is not."""
    from robomagellan.functional.localization.filter import CHI2_999, GPS_E, GPS_N, X, Y

    def driven() -> PoseFilter:
        filt = PoseFilter(heading=0.0)
        drive(filt, np.random.default_rng(3), seconds=20, command=weave)
        return filt

    t, cov = 20.1, (0.25, 0.0, 0.0, 0.25)
    probe = driven()
    s = probe.estimate(t).state
    east, north = s[X] + s[GPS_E], s[Y] + s[GPS_N]  # where the filter expects the fix: innovation zero
    far = probe.fuse(PositionFix(t, east + 10.0, north, cov))
    assert not far.accepted
    edge = math.sqrt(CHI2_999[2]) * 10.0 / far.mahalanobis  # metres east where the distance is the gate's
    assert 0.5 < edge < 5.0  # a few sigma of a 0.5 m receiver, not a jump
    inside = driven().fuse(PositionFix(t, east + 0.97 * edge, north, cov))
    outside = driven().fuse(PositionFix(t, east + 1.03 * edge, north, cov))
    assert inside.accepted and inside.mahalanobis**2 <= CHI2_999[2]
    assert not outside.accepted and outside.reason.startswith("outlier")
    assert outside.mahalanobis == pytest.approx(1.03 * math.sqrt(CHI2_999[2]), rel=1e-6)


def test_consistent_disagreeing_fixes_reset_the_position():
    """A run of fixes that all disagree means the estimate (not the sensor) is wrong."""
    filt = PoseFilter(FilterConfig(reset_after=5), heading=0.0)
    results = [filt.fuse(PositionFix(0.2 * k, 40.0, 40.0, (0.25, 0, 0, 0.25))) for k in range(1, 6)]
    assert [r.accepted for r in results] == [False] * 4 + [True] and results[-1].reset
    est = filt.estimate()
    assert (est.x, est.y) == pytest.approx((40.0, 40.0))


def test_non_finite_and_too_late_readings_are_refused_with_a_reason():
    filt = PoseFilter(FilterConfig(history=0.5), heading=0.0)
    assert "not finite" in filt.fuse(WheelTwist(0.1, math.nan, 0.0)).reason
    assert "not finite" in filt.fuse(PositionFix(0.1, 1.0, math.inf)).reason
    assert "not finite" in filt.fuse(GyroRate(math.nan, 0.0)).reason
    assert filt.fuse(WheelTwist(2.0, 0.5, 0.0)).accepted
    late = filt.fuse(WheelTwist(1.0, 0.5, 0.0))
    assert not late.accepted and "1.00 s late" in late.reason
    assert np.all(np.isfinite(filt.estimate().state))


def test_a_late_reading_is_fused_at_its_stamp_as_if_it_had_come_in_order():
    rng = np.random.default_rng(3)
    readings = []
    truth = UnicycleTruth()
    for k in range(1, 201):
        t = k / 50
        truth.step(0.8, 0.2, 0.02)
        readings.append(WheelTwist(t, truth.linear, truth.angular))
        if k % 10 == 0:
            readings.append(PositionFix(t, truth.x + rng.normal(0, 0.5), truth.y + rng.normal(0, 0.5)))
    in_order = PoseFilter(heading=0.0)
    for r in readings:
        in_order.fuse(r)
    shuffled = PoseFilter(heading=0.0)
    late = {i for i, r in enumerate(readings) if isinstance(r, PositionFix)}
    delayed: list = []
    for i, r in enumerate(readings):
        if i in late:
            delayed.append(r)  # arrives 0.3 s later (15 odometry readings)
        else:
            shuffled.fuse(r)
        while delayed and r.stamp - delayed[0].stamp >= 0.3:
            assert shuffled.fuse(delayed.pop(0)).replayed
    for r in delayed:
        shuffled.fuse(r)
    a, b = in_order.estimate(), shuffled.estimate()
    np.testing.assert_allclose(b.state, a.state, atol=1e-9)
    np.testing.assert_allclose(b.covariance, a.covariance, atol=1e-9)


def test_without_gps_the_covariance_grows_and_dead_reckoning_drift_stays_bounded():
    rng = np.random.default_rng(4)
    filt = PoseFilter(heading=0.0)
    truth, _ = drive(filt, rng, seconds=30, command=weave)
    sigma_before = filt.estimate().position_sigma
    truth, errors = drive(filt, rng, seconds=30, command=weave, gps=False, truth=truth, start=30.0)
    sigma_after = filt.estimate(60.0).position_sigma
    assert sigma_after > 1.3 * sigma_before
    assert errors.max() < 1.5  # 30 m driven on wheels, gyro and compass
    assert errors[-1] < 3 * sigma_after


def test_at_rest_the_wheels_calibrate_the_gyro_bias():
    rng = np.random.default_rng(5)
    filt = PoseFilter(heading=0.0)
    drive(filt, rng, seconds=10, command=lambda t: (0.0, 0.0), compass=False, gyro_bias=0.02)
    assert filt.estimate().gyro_bias == pytest.approx(0.02, abs=0.003)


def test_heading_initialised_from_the_compass():
    filt = PoseFilter()
    assert not filt.heading_known
    result = filt.fuse(CompassHeading(0.1, 2.0, 0.01))
    assert result.accepted and result.reset and filt.heading_known
    assert filt.estimate().theta == pytest.approx(2.0)


@pytest.mark.parametrize("start_heading", [-2.5, 0.4, 2.0])
def test_without_a_compass_the_heading_is_found_from_gps_motion(start_heading):
    rng = np.random.default_rng(6)
    filt = PoseFilter()
    truth, errors = drive(filt, rng, seconds=40, command=weave, compass=False,
                          truth=UnicycleTruth(theta=start_heading))
    est = filt.estimate()
    assert filt.heading_known
    assert abs(wrap_angle(est.theta - truth.theta)) < math.radians(8)
    assert errors[-10:].max() < 1.0


def test_a_snapshot_copy_keeps_every_field_and_shares_no_array():
    # the history's snapshots are copied field by field: a field added later must be copied too
    import dataclasses

    from robomagellan.functional.localization import filter as ekf

    values = {"time": 1.5, "x": np.arange(8.0), "P": np.eye(8) * 2, "heading_known": True, "gps_bias_var": 2.0,
              "last_gyro": 3.0, "gps_rejections": 4, "heading_rejections": 5, "drift": (6.0, 7.0), "track": None}
    assert {f.name for f in dataclasses.fields(ekf._Snapshot)} == set(values)
    snap = ekf._Snapshot(**values)
    copy = snap.copy()
    for name, value in values.items():
        got = getattr(copy, name)
        assert np.array_equal(got, value) if isinstance(value, np.ndarray) else got == value, name
    assert copy.x is not snap.x and copy.P is not snap.P
