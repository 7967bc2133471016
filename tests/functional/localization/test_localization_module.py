"""The localization module on a runtime, against the synthetic robot's ground truth."""

import math

import numpy as np
import pytest

from robomagellan.executive.topics import GPS_FIX, IMU, ODOM, ODOM_FILTERED, ORIGIN, ROUTE
from robomagellan.sim.synthetic import SITE, SensorNoise, UnicycleTruth
from robomagellan.geo.geodesy import geodesic_distance
from robomagellan.runtime.messages import Imu, Level, NavSatFix, Odometry, Path, Pose2D

from ..helpers import drive_with_localization


def test_with_gps_the_error_beats_the_raw_fixes_and_the_estimate_is_published_in_the_map_frame():
    """GPS: 1.5 m per axis, 80 % of it a bias wandering over a minute (the simulator's model)."""
    result = drive_with_localization(seed=1, seconds=90)
    errors = result.errors(start=10)
    raw = result.raw_errors(start=10)
    # Most of the GPS error is a slow bias no filter can average away: better, not much better.
    assert np.median(errors) < 0.9 * np.median(raw) and np.percentile(errors, 95) < np.percentile(raw, 95)
    assert np.percentile(errors, 95) < 2.5
    sigmas = np.array([s.sigma for s in result.samples if s.time >= 10])
    assert np.mean(errors < 3 * sigmas) > 0.95  # the covariance is honest
    assert np.all(sigmas < 1.5 * 1.5)  # and not hopelessly pessimistic either
    odom = result.robot.bus.latest(ODOM_FILTERED).message
    assert odom.frame_id == "map" and odom.position_sigma == pytest.approx(result.samples[-1].sigma, rel=0.05)
    assert all(s.mode == "gps" for s in result.samples)


def test_through_a_30_s_gps_outage_it_dead_reckons_says_so_and_recovers():
    result = drive_with_localization(seed=2, seconds=120, noise=SensorNoise(gps_outages=((50.0, 80.0),)))
    before = result.at(49.0)
    during = [s for s in result.samples if 53.0 <= s.time < 80.0]
    assert all(s.mode == "dead_reckoning" for s in during)
    sigmas = [s.sigma for s in during]
    assert all(b > a for a, b in zip(sigmas, sigmas[1:]))  # the uncertainty grows all along
    assert sigmas[-1] ** 2 - before.sigma**2 > 0.2  # by the dead reckoning over ~30 m
    assert max(s.error for s in during) < before.error + 1.0  # bounded drift over ~30 m driven
    assert all(s.error < 3 * s.sigma for s in during)
    assert any("no GPS fix fused" in m and "dead reckoning" in m for m in result.messages())
    after = [s for s in result.samples if s.time >= 90.0]
    assert all(s.mode == "gps" for s in after)
    assert all(s.error < 3 * s.sigma for s in after) and after[-1].sigma < 1.1 * before.sigma


def test_an_outlier_fix_is_rejected_reported_and_does_not_yank_the_pose():
    result = drive_with_localization(seed=3, seconds=40,
                                     noise=SensorNoise(gps_outlier_times=(30.0,), gps_outlier_offset=(25.0, -15.0)))
    rejected = [d for d in result.diagnostics if "rejected as an outlier" in d.message]
    assert [d.stamp for d in rejected if abs(d.stamp - 30.0) < 0.01] == [30.0]
    errors = {round(s.time): s.error for s in result.samples}
    assert abs(errors[31] - errors[29]) < 0.3  # no jump toward the 29 m-off fix


def test_without_a_compass_the_heading_comes_from_gps_motion():
    result = drive_with_localization(seed=4, seconds=60, noise=SensorNoise(compass_sigma=None))
    late = [s for s in result.samples if s.time >= 30.0]
    assert max(s.heading_error for s in late) < math.radians(10)
    assert all(s.error < 3 * s.sigma for s in late)
    assert result.localization.filter.heading_known


def test_request_set_origin_averages_the_current_position_and_confirms():
    """State (b) of the strategy: ask, wait for check_origin_received."""
    seen = {}

    def during(rt, t):
        loc = rt.module_named("localization")
        if 2.5 <= t < 2.55:
            seen["auto"] = loc.origin_received  # the automatic origin, from the first fixes
        if 5.0 <= t < 5.05:
            seen["started"] = loc.request_set_origin()
            seen["received_right_after"] = loc.origin_received
            seen["again"] = loc.request_set_origin()  # a repeat while averaging does not restart
        if 7.5 <= t < 7.55:
            seen["received_later"] = loc.origin_received
            seen["repeat_at_once"] = loc.request_set_origin()  # within the hold-off: ignored
            seen["origin"] = rt.bus.latest(ORIGIN).message
            seen["robot"] = SITE.to_lat_lon(rt.module_named("synthetic_robot").truth.x, rt.module_named("synthetic_robot").truth.y)
            seen["odom_ok"] = loc.odom_ok()

    drive_with_localization(seed=5, seconds=8.1, command=lambda t: (0.0, 0.0), during=during, origin_fixes=10)
    assert seen["auto"] is True
    assert seen["started"] is True and seen["received_right_after"] is False and seen["again"] is False
    assert seen["received_later"] is True and seen["repeat_at_once"] is False
    origin: NavSatFix = seen["origin"]
    assert 6.7 <= origin.stamp <= 7.0  # 10 fixes at 5 Hz after t = 5
    # The origin is where the robot stands, to GPS accuracy (1.5 m per axis, mostly bias: 3 sigma).
    assert geodesic_distance(origin.latitude, origin.longitude, *seen["robot"]) < 4.5
    assert seen["odom_ok"] is True


def test_a_reading_in_flight_across_the_origin_reset_is_counted_and_not_warned_about():
    """On the bench under load the compass reading stamped just before the requested origin arrived after it:
    dropped - the reset has no history to fuse it in - but "reading is 0.00 s late" was a warning, for a
    healthy robot doing what it was designed to."""
    seen = {}

    def during(rt, t):
        loc = rt.module_named("localization")
        if 5.0 <= t < 5.05:
            loc.request_set_origin()
        if loc.origin_received and t > 5.05 and "sent" not in seen:
            seen["sent"] = t
            rt.bus.publish(IMU, Imu(yaw=0.0, yaw_rate=0.0, stamp=t - 0.3))  # from before the origin's reset

    result = drive_with_localization(seed=5, seconds=8.1, command=lambda t: (0.0, 0.0), during=during,
                                     origin_fixes=10)
    assert "sent" in seen
    assert result.localization.counts["before_reset"] >= 1 and result.localization.counts["late"] == 0
    assert not [d for d in result.diagnostics if d.level != Level.OK and "late" in d.message]


def test_without_auto_origin_nothing_is_fused_from_gps_until_asked():
    seen = {}

    def during(rt, t):
        loc = rt.module_named("localization")
        if 2.0 <= t < 2.05:
            seen["before"] = (loc.origin_received, loc.odom_ok(), rt.bus.latest(ODOM_FILTERED).message.frame_id)
            loc.request_set_origin()
        if 5.0 <= t < 5.05:
            seen["after"] = (loc.origin_received, rt.bus.latest(ODOM_FILTERED).message.frame_id)

    drive_with_localization(seed=6, seconds=5.1, command=lambda t: (0.0, 0.0), during=during, auto_origin=False)
    assert seen["before"] == (False, False, "odom")
    assert seen["after"] == (True, "map")


def test_bad_readings_are_refused_with_a_diagnostic_and_the_module_keeps_running():
    def during(rt, t):
        if 20.0 <= t < 20.05:
            rt.bus.publish(ODOM, Odometry(linear=math.nan, angular=0.0, stamp=t))
            rt.bus.publish(IMU, Imu(yaw=math.inf, yaw_rate=math.nan, stamp=t))
            rt.bus.publish(GPS_FIX, NavSatFix(latitude=math.nan, longitude=10.0, stamp=t))
            rt.bus.publish(GPS_FIX, NavSatFix(latitude=95.0, longitude=10.0, stamp=t))

    result = drive_with_localization(seed=7, seconds=30, during=during)
    loc = result.localization
    messages = result.messages()
    assert any("odometry: refused a reading that is not a number" in m for m in messages)
    assert any("imu: refused" in m for m in messages)
    assert any("gps: refused a fix that is not a valid position" in m for m in messages)
    assert loc.enabled and not loc.failed and loc.counts["refused"] >= 4
    assert all(s.error < 3 * s.sigma for s in result.samples if s.time > 20)
    assert not [d for d in result.diagnostics if d.level == Level.ERROR]


def test_stale_inputs_are_reported_and_the_covariance_grows_without_an_exception():
    def silence(t):
        return (0.0, 0.0) if t < 3.0 else (0.8, 0.0)

    seen = {}

    def during(rt, t):
        robot = rt.module_named("synthetic_robot")
        if 20.0 <= t < 20.05:
            robot.muted |= {"odom", "imu", "gps"}  # every sensor goes quiet; the robot drives on
            seen["sigma_before"] = rt.module_named("localization").position_sigma
        if 29.9 <= t < 29.95:
            seen["sigma_after"] = rt.module_named("localization").position_sigma
            seen["published_age"] = rt.bus.latest(ODOM_FILTERED).age

    result = drive_with_localization(seed=8, seconds=30, command=silence, during=during)
    messages = result.messages()
    assert any(m.startswith("odom input stale") for m in messages)
    assert any(m.startswith("imu input stale") for m in messages)
    assert seen["sigma_after"] > 2 * seen["sigma_before"]
    assert seen["published_age"] < 0.1  # still publishing, with the growing covariance
    assert not result.localization.failed


def test_distance_from_route_is_the_cross_track_distance_and_nan_without_a_route():
    seen = {}

    def during(rt, t):
        loc = rt.module_named("localization")
        if 4.0 <= t < 4.05:
            seen["none"] = loc.distance_from_route()
            est = loc.estimate()
            # A route passing 3 m north of the robot, east-west.
            rt.bus.publish(ROUTE, Path(poses=(Pose2D(x=est.x - 50, y=est.y + 3), Pose2D(x=est.x + 50, y=est.y + 3))))
            seen["route"] = loc.distance_from_route()
            rt.bus.publish(ROUTE, Path(poses=()))
            seen["empty"] = loc.distance_from_route()
            rt.bus.publish(ROUTE, Path(poses=(Pose2D(x=est.x - 50, y=est.y + 3), Pose2D(x=est.x + 50, y=est.y + 3))))
            lat, lon = loc.frame.to_lat_lon(est.x + 1.0, est.y)
            loc.set_origin(lat, lon)  # the frame moves: the route was planned in the old one
            seen["after_new_origin"] = loc.distance_from_route()
            moved = loc.estimate()
            seen["moved"] = (moved.x, moved.y)  # the robot is 1 m west of the new origin

    result = drive_with_localization(seed=9, seconds=4.1, command=lambda t: (0.0, 0.0), during=during)
    assert math.isnan(seen["none"]) and math.isnan(seen["empty"]) and math.isnan(seen["after_new_origin"])
    assert seen["moved"] == pytest.approx((-1.0, 0.0), abs=1e-3)  # the estimate is carried into the new frame
    assert seen["route"] == pytest.approx(3.0, abs=1e-6)
    assert any("/route is empty" in m for m in result.messages())


def test_with_wheels_only_it_dead_reckons_from_the_start_pose_without_complaint():
    """A robot with no GPS and no IMU (the kinematic stand-in): plain odometry in the 'odom' frame."""
    seen = {}

    def during(rt, t):
        robot = rt.module_named("synthetic_robot")
        if 19.9 <= t < 19.95:
            est, truth = rt.module_named("localization").estimate(), robot.truth
            seen["error"] = math.hypot(est.x - truth.x, est.y - truth.y)
            seen["frame"] = rt.bus.latest(ODOM_FILTERED).message.frame_id

    result = drive_with_localization(seed=12, seconds=20.0, truth=UnicycleTruth(), during=during, muted=("gps", "imu"),
                                     noise=SensorNoise(odom_yaw_rate_gain=1.0, odom_scale_error=0.0))
    assert seen["frame"] == "odom"
    assert seen["error"] < 0.05 * 17.0  # 17 m driven
    assert result.messages() == []  # no GPS, no IMU on this robot: nothing to warn about
    assert result.localization.last_report["inputs_seen"] == ("odom",)


def test_a_compass_that_speaks_up_late_sets_the_absolute_heading():
    seen = {}

    def during(rt, t):
        robot = rt.module_named("synthetic_robot")
        if 2.5 <= t < 2.55:
            seen["known_before"] = rt.module_named("localization").filter.heading_known
        if 25.0 <= t < 25.05:
            robot.noise.compass_sigma = math.radians(2.0)
        if 26.0 <= t < 26.05:
            est = rt.module_named("localization").estimate()
            seen["heading_error"] = abs(math.remainder(est.theta - robot.truth.theta, 2 * math.pi))

    drive_with_localization(seed=13, seconds=26.1, during=during, truth=UnicycleTruth(theta=2.5),
                            noise=SensorNoise(compass_sigma=None),  # the IMU's yaw is NaN until 25 s
                            command=lambda t: (0.0, 0.0))  # standing still: GPS motion cannot tell
    assert seen["known_before"] is False  # the origin came, the start-relative heading was dropped
    assert seen["heading_error"] < math.radians(5)


def test_a_sideways_slide_the_wheels_do_not_see_is_followed():
    """Pushed 6 m to the left in 4 s: GPS alone tells, against wheels that say 'straight on'.

    The fixes then keep disagreeing the same way; the filter must move the
    position, not blame the receiver's wandering bias for it.
    """
    seen = {}

    def during(rt, t):
        robot, loc = rt.module_named("synthetic_robot"), rt.module_named("localization")
        if 30.0 <= t < 30.05:
            th = robot.truth.theta
            robot.push(-1.5 * math.sin(th), 1.5 * math.cos(th), 4.0)
            seen["before"] = (loc.estimate(), (robot.truth.x, robot.truth.y), th)
        if 40.0 <= t < 40.05:
            seen["after"] = (loc.estimate(), (robot.truth.x, robot.truth.y))

    drive_with_localization(seed=14, seconds=40.1, during=during, noise=SensorNoise(gps_sigma=2.12),
                            command=lambda t: (0.0, 0.0) if t < 3 else (1.0, 0.0))
    (est0, true0, th), (est1, true1) = seen["before"], seen["after"]
    left = (-math.sin(th), math.cos(th))
    true_slide = (true1[0] - true0[0]) * left[0] + (true1[1] - true0[1]) * left[1]
    seen_slide = (est1.x - est0.x) * left[0] + (est1.y - est0.y) * left[1]
    assert true_slide == pytest.approx(6.0, abs=0.1)
    assert seen_slide > 0.6 * true_slide  # (without the consistency check: 0.4)


def test_a_withdrawn_map_fix_gives_the_position_back_to_the_gps_and_says_so():
    # two wrong map matches that agree lock the estimate off (the bias takes the difference); the map-match
    # module then finds the echoes fitting the map only beyond its reach and withdraws them
    from robomagellan.executive.topics import MAP_MATCH
    from robomagellan.runtime.messages import MapMatch

    from ..helpers import truth_in_frame
    sent = []

    def during(rt, now):
        loc, robot = rt.module_named("localization"), rt.module_named("synthetic_robot")
        if loc.frame is None:
            return
        if not sent:
            sent.append(rt.bus.advertise(MAP_MATCH, MapMatch))
        tx, ty = truth_in_frame(loc, robot)
        if abs(now - 30.0) < 1e-6 or abs(now - 31.0) < 1e-6:
            sent[0].publish(MapMatch(x=tx + 2.0, y=ty - 1.5, covariance=(0.01, 0.0, 0.0, 0.01), stamp=now))
        if abs(now - 45.0) < 1e-6:
            sent[0].publish(MapMatch(x=tx, y=ty, covariance=(0.01, 0.0, 0.0, 0.01), stamp=now, withdraw=True))

    result = drive_with_localization(seed=5, seconds=60, during=during)
    locked, freed = result.at(44.0), result.at(46.0)
    assert locked.error > 2.0 and locked.sigma < 0.5
    assert freed.error < locked.error - 0.5 and freed.sigma > 1.0 and freed.error < 3 * freed.sigma
    assert result.localization.counts["withdrawn_map_fixes"] == 1
    assert any("map fixes are withdrawn" in m for m in result.messages())
