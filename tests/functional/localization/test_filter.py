"""The localization EKF on its own: accuracy, gating, late and bad readings, heading initialisation."""

import math

import numpy as np
import pytest

from robomagellan.functional.localization.filter import (
    CompassHeading, FilterConfig, GyroRate, MapFix, PoseFilter, PositionFix, WheelTwist, wrap_angle,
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


def test_a_reading_from_before_a_reset_is_dropped_as_such_not_as_late():
    """The reset drops the history a reading in flight across it would be replayed on (the bench's origin, a
    compass reading 4 ms older than it): it is not late, and says so; 1 s back is late still."""
    filt = PoseFilter(FilterConfig(history=0.5), heading=0.0)
    assert filt.fuse(WheelTwist(2.0, 0.5, 0.0)).accepted
    filt.set_position_from_gps(3.0, 4.0, np.diag([0.25, 0.25]))
    in_flight = filt.fuse(CompassHeading(1.996, 0.0))
    assert not in_flight.accepted and "before the estimate's reset (0.004 s before it)" in in_flight.reason
    assert "late" not in in_flight.reason
    assert "1.00 s late" in filt.fuse(CompassHeading(1.0, 0.0)).reason
    assert filt.fuse(CompassHeading(2.01, 0.0)).accepted  # after it: fused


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


def test_the_first_compass_reading_sets_the_heading_alone_at_its_own_variance():
    """The heading takes the reading and its variance, uncorrelated with the rest; nothing else moves. A reading
    without a variance (0) takes the configured heading_sigma."""
    filt = PoseFilter(position=(3.0, -2.0), position_sigma=0.2)
    before = filt.estimate()
    result = filt.fuse(CompassHeading(0.0, 2.0, 0.01))
    est = filt.estimate()
    assert (result.accepted, result.reason, result.reset) == (True, "heading initialised from the compass", True)
    assert est.theta == 2.0 and est.heading_sigma == pytest.approx(0.1)
    assert (est.x, est.y, est.linear, est.angular, est.gyro_bias) == (
        before.x, before.y, before.linear, before.angular, before.gyro_bias)
    cov, was = est.pose_covariance, before.pose_covariance
    assert (cov[2, :2] == 0.0).all() and (cov[:2, 2] == 0.0).all() and (cov[:2, :2] == was[:2, :2]).all()
    filt.translate(1.0, -1.0)  # the local frame moved (a new origin): the pose with it
    assert (filt.estimate().x, filt.estimate().y, filt.estimate().theta) == (4.0, -3.0, 2.0)
    filt = PoseFilter()
    filt.fuse(CompassHeading(0.0, -1.0, 0.0))
    assert filt.estimate().heading_sigma == pytest.approx(FilterConfig().heading_sigma)


def _compass_filter(reading_sigma: float = math.radians(2.0)):
    """A filter facing east (yaw 0) within 2 degrees; the innovation at the compass gate for readings of
    ``reading_sigma`` (its variance: the heading's plus the reading's)."""
    filt = PoseFilter(heading=0.0, heading_sigma=math.radians(2.0))
    return filt, math.sqrt(filt.config.heading_gate * (math.radians(2.0) ** 2 + reading_sigma**2))


def test_the_compass_gate_is_its_chi_square_threshold_and_wraps_round_the_circle():
    """A reading 3 % inside the 99.9 % gate is fused (halfway, at equal variances), 3 % outside refused as an
    outlier with its distance in sigmas; across +-pi the innovation is the short way round."""
    var = math.radians(2.0) ** 2
    filt, gate = _compass_filter()
    result = filt.fuse(CompassHeading(0.0, 1.03 * gate, var))
    assert not result.accepted and result.reason.startswith("outlier") and not result.reset
    assert result.mahalanobis == pytest.approx(1.03 * math.sqrt(filt.config.heading_gate))
    assert filt.estimate().theta == 0.0
    result = filt.fuse(CompassHeading(0.0, 0.97 * gate, var))
    assert result.accepted and filt.estimate().theta == pytest.approx(0.97 * gate / 2)
    across = PoseFilter(heading=3.1, heading_sigma=math.radians(2.0))
    assert across.fuse(CompassHeading(0.0, -3.1, var)).accepted  # 4.8 degrees apart, not 355
    assert abs(wrap_angle(across.estimate().theta - math.pi)) < 1e-3


def test_ten_disagreeing_compass_readings_in_a_row_reset_the_heading_and_an_agreeing_one_clears_the_count():
    var = math.radians(2.0) ** 2
    filt, gate = _compass_filter()
    off = 1.5 * gate
    for _ in range(filt.config.reset_after - 1):
        assert not filt.fuse(CompassHeading(0.0, off, var)).accepted
    before = filt.estimate()
    assert before.theta == 0.0
    result = filt.fuse(CompassHeading(0.0, off, var))
    assert (result.accepted, result.reason, result.reset) == (
        True, f"heading reset to the compass after {filt.config.reset_after} disagreeing readings", True)
    assert result.mahalanobis == pytest.approx(1.5 * math.sqrt(filt.config.heading_gate))
    est = filt.estimate()
    assert est.theta == off and est.heading_sigma == pytest.approx(math.radians(2.0))
    # the heading alone: the rest as it was, the heading uncorrelated with the position
    assert (est.x, est.y, est.linear, est.angular, est.gyro_bias) == (
        before.x, before.y, before.linear, before.angular, before.gyro_bias)
    cov, was = est.pose_covariance, before.pose_covariance
    assert (cov[2, :2] == 0.0).all() and (cov[:2, :2] == was[:2, :2]).all()
    assert (est.covariance[3:, 3:] == before.covariance[3:, 3:]).all()
    # counted afresh after the reset: nine back at 0 are refused, the tenth resets again
    for _ in range(filt.config.reset_after - 1):
        assert not filt.fuse(CompassHeading(0.0, 0.0, var)).accepted
    assert filt.fuse(CompassHeading(0.0, 0.0, var)).reset and filt.estimate().theta == 0.0
    # in a row: an agreeing reading between them starts the count again
    filt, gate = _compass_filter()
    for _ in range(5):
        filt.fuse(CompassHeading(0.0, 1.5 * gate, var))
    assert filt.fuse(CompassHeading(0.0, 0.0, var)).accepted
    results = [filt.fuse(CompassHeading(0.0, 1.5 * gate, var)) for _ in range(filt.config.reset_after)]
    assert [r.reset for r in results] == [False] * (filt.config.reset_after - 1) + [True]


def test_ten_disagreeing_fixes_in_a_row_reset_the_position_and_an_agreeing_one_clears_the_count():
    """A fix 36 m off is an outlier; the tenth in a row is the robot having been carried (or the estimate
    lost): the position resets to the fixes, said so with the fix's distance in sigmas. Counted afresh after
    a reset, and an agreeing fix between disagreeing ones starts the count again."""
    filt = PoseFilter(heading=0.0)
    n = filt.config.reset_after
    first = [filt.fuse(PositionFix(0.0, 30.0, -20.0)) for _ in range(n - 1)]
    assert not any(r.accepted for r in first) and (filt.estimate().x, filt.estimate().y) == (0.0, 0.0)
    result = filt.fuse(PositionFix(0.0, 30.0, -20.0))
    assert (result.accepted, result.reason, result.reset) == (
        True, f"position reset to GPS after {n} disagreeing fixes", True)
    assert result.mahalanobis == first[-1].mahalanobis > 10
    assert (filt.estimate().x, filt.estimate().y) == (30.0, -20.0)
    filt.translate(1.0, 1.0)  # a new origin after the reset: the pose moves with it
    assert (filt.estimate().x, filt.estimate().y) == (31.0, -19.0)
    back = [filt.fuse(PositionFix(0.0, 1.0, 1.0)) for _ in range(n)]
    assert [r.reset for r in back] == [False] * (n - 1) + [True]
    filt = PoseFilter(heading=0.0)
    for _ in range(5):
        filt.fuse(PositionFix(0.0, 30.0, -20.0))
    assert filt.fuse(PositionFix(0.0, 0.1, 0.0)).accepted
    again = [filt.fuse(PositionFix(0.0, 30.0, -20.0)) for _ in range(n)]
    assert [r.reset for r in again] == [False] * (n - 1) + [True]


def test_a_yaw_rate_is_no_angle():
    """Only the heading's innovation is wrapped round the circle: a gyro reading 4 rad/s (a fast spin in place,
    past pi) from standstill pulls the yaw rate up toward it, not backwards."""
    filt = PoseFilter(heading=0.0)
    filt.fuse(GyroRate(0.0, 4.0, 1e-4))
    assert filt.estimate().angular > 3.0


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
              "last_gyro": 3.0, "gps_rejections": 4, "heading_rejections": 5, "drift": (6.0, 7.0), "track": None,
              "last_map_fix": 8.0}
    assert {f.name for f in dataclasses.fields(ekf._Snapshot)} == set(values)
    snap = ekf._Snapshot(**values)
    copy = snap.copy()
    for name, value in values.items():
        got = getattr(copy, name)
        assert np.array_equal(got, value) if isinstance(value, np.ndarray) else got == value, name
    assert copy.x is not snap.x and copy.P is not snap.P


def drive_with_biased_gps(filt: PoseFilter, rng, *, seconds: float, bias=(2.0, -1.0), map_fixes=(), withdrawn=(),
                          sigmas=None):
    """Drive as ``drive`` does, with a GPS whose fixes are off by ``bias`` (m; a hobby receiver's slowly
    wandering error, held still here) and map fixes ``(time, east error, north error)`` of their own; at the
    times ``withdrawn`` the map fixes so far are withdrawn.

    Returns ``{second: position error}`` (and fills ``sigmas``, a dict, with the position sigma)."""
    truth = UnicycleTruth()
    fixes = {round(t * 100): (de, dn) for t, de, dn in map_fixes}
    withdrawals = {round(t * 100) for t in withdrawn}
    errors = {}
    for k in range(1, int(round(seconds * 100)) + 1):
        t = k / 100
        truth.step(*weave(t), 0.01)
        if k % 5 == 0:
            filt.fuse(WheelTwist(t, truth.linear * 1.01 + rng.normal(0, 0.01), truth.angular * 0.85))
        if k % 2 == 0:
            filt.fuse(GyroRate(t, truth.angular + 0.01 + rng.normal(0, 0.01), 1e-4))
            filt.fuse(CompassHeading(t, wrap_angle(truth.theta + rng.normal(0, 0.03)), 0.03**2))
        if k % 20 == 0:
            filt.fuse(PositionFix(t, truth.x + bias[0] + rng.normal(0, 0.5), truth.y + bias[1] + rng.normal(0, 0.5),
                                  (2.25, 0, 0, 2.25)))
        if k in fixes:
            de, dn = fixes[k]
            filt.fuse(MapFix(t, truth.x + de, truth.y + dn, (0.01, 0, 0, 0.01)))
        if k in withdrawals:
            filt.forget_map_fixes()
        if k % 100 == 0:
            est = filt.estimate(t)
            errors[round(t)] = math.hypot(est.x - truth.x, est.y - truth.y)
            if sigmas is not None:
                sigmas[round(t)] = est.position_sigma
    return errors


def test_a_map_fix_tells_the_filter_the_gps_bias_and_the_biased_fixes_after_it_do_not_drag_the_position_back():
    # the start known no better than the GPS: the fixes' bias is the position's error until the map says
    errors = drive_with_biased_gps(PoseFilter(heading=0.0, position_sigma=3.0), np.random.default_rng(11),
                                   seconds=60, map_fixes=[(40.0, 0.0, 0.0)])
    assert errors[39] > 1.0  # the GPS's 2.2 m bias, before
    assert errors[40] < 0.15 and errors[60] < 0.4  # the map's position, kept: the bias learned, not the place


def test_withdrawn_map_fixes_leave_the_position_to_the_gps_and_a_right_match_is_taken_again():
    # Two wrong matches that agree (a fence one post off) put the estimate 2.5 m off with a sigma of decimetres;
    # the biased fixes then agree with it (the bias took the difference) and a right match is an outlier to the
    # filter: the wrong fix is locked in. Withdrawn, the position is the GPS's again, as uncertain, and the
    # right match is believed.
    wrong, right = [(20.0, -1.5, 2.0), (21.0, -1.5, 2.0)], [(50.0, 0.0, 0.0)]
    locked = drive_with_biased_gps(PoseFilter(heading=0.0, position_sigma=3.0), np.random.default_rng(12),
                                   seconds=60, bias=(1.0, -1.0), map_fixes=wrong + right)
    assert locked[30] > 2.0 and locked[49] > 2.0 and locked[51] > 2.0  # the right match refused
    sigmas = {}
    errors = drive_with_biased_gps(PoseFilter(heading=0.0, position_sigma=3.0), np.random.default_rng(12),
                                   seconds=60, bias=(1.0, -1.0), map_fixes=wrong + right, withdrawn=[40.0],
                                   sigmas=sigmas)
    assert errors[39] > 2.0 and sigmas[39] < 0.5
    assert errors[41] < 2.0 and errors[41] < 3 * sigmas[41] and sigmas[41] > 1.0  # the GPS's 1.4 m bias, honestly
    assert errors[51] < 0.3 and errors[60] < 0.5  # the right match taken
