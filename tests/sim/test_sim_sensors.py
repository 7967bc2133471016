"""Each simulated sensor reports what is there, with its noise, at its rate, and fails as configured."""

import math

import numpy as np
import pytest
from .simkit import age, at, message, start, write_course

from robomagellan.executive import topics
from robomagellan.runtime.messages import FixStatus, Range
from robomagellan.robot import SONAR_MODELS, load_robot
from robomagellan.sim.sensors import CEP_PER_SIGMA, GpsModel, SensorSwitch

WALL_FACE = 10.0


def wall_course(tmp_path, sensor_to_wall: float, robot: str = "pioneer3at", extra: str = ""):
    """The robot faces a wall, its front sonar (us6) ``sensor_to_wall`` metres from the face."""
    mount_x = load_robot(robot).sonar_named("us6").x
    x = WALL_FACE - sensor_to_wall - mount_x
    return write_course(tmp_path / "wall", f"start: {{x: {x}, y: 10.0, heading: 90}}\n"
                        "cones:\n  - {name: final, x: 30.0, y: 18.0, final: true}\n" + extra,
                        walls=((WALL_FACE, 0.0, WALL_FACE + 1.0, 20.0),))


def test_a_sonar_facing_a_wall_at_1_5_m_reads_1_5_m(tmp_path):
    drive = start(wall_course(tmp_path, 1.5))
    sub = drive.runtime.bus.subscribe(topics.sonar_topic("us6"), Range, maxlen=100)
    side = drive.runtime.bus.subscribe(topics.sonar_topic("us1"), Range, maxlen=100)
    drive.run(5.0, lambda t: None)
    readings = [r.range for r in sub.drain()]
    model = SONAR_MODELS["hc_sr04"]
    assert len(readings) == 51  # 10 Hz for 5 s, t = 0 included
    sigma = model.noise + model.noise_fraction * 1.5
    # each reading within 4 sigma of the truth, plus the centimetre the board reports in
    assert all(abs(r - 1.5) <= 4 * sigma + model.resolution for r in readings), readings
    assert abs(np.mean(readings) - 1.5) < 0.01
    assert np.std(readings) > 0.003  # it is noisy, not a ground-truth copy
    # us1 looks to the right, along the wall: nothing within 4 m -> no echo.
    assert all(r.range == math.inf for r in side.drain())


def test_a_wall_beyond_the_sonar_range_gives_no_echo(tmp_path):
    drive = start(wall_course(tmp_path, 4.6))
    drive.run(1.0, lambda t: None)
    assert message(drive.runtime.bus, topics.sonar_topic("us6")).range == math.inf


def test_the_bumper_fires_on_touching_a_cone(tmp_path):
    course = write_course(tmp_path / "cone", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 8.0, y: 10.0, final: true}\n")
    drive = start(course)
    drive.run(13.0, lambda t: (0.3, 0.0) if t < 12.0 else None,
              probes={"bumper": lambda d, t: message(d.runtime.bus, topics.BUMPER)})
    pressed = [t for t, b in drive.samples["bumper"] if b is not None and b.data]
    assert pressed, "the bumper never fired"
    cone = drive.backend.world.cones[0]
    # The robot's front reaches the cone's base (8 - 0.14 m) after driving ~2.6 m at 0.3 m/s.
    front = load_robot("pioneer3at").length / 2
    assert cone.touched_at is not None and cone.touched_by == "bumper"
    assert abs(cone.touched_at - (8.0 - 0.14 - front - 5.0) / 0.3) < 0.3  # plus ~0.1 s of start-up lag
    assert pressed[0] >= cone.touched_at
    # It kept pushing until t = 12 s: the light cone slid ahead of the robot, upright.
    assert cone.moved and not cone.knocked_over
    assert drive.backend.summary()["final_cone_touched"] is True
    assert not drive.backend.truth.collisions  # a cone is not a collision


def test_a_fast_hit_knocks_a_cone_over(tmp_path):
    course = write_course(tmp_path / "cone", "start: {x: 3.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 8.0, y: 10.0, final: true}\n")
    drive = start(course, "bruce")
    drive.run(6.0, lambda t: (1.2, 0.0))
    cone = drive.backend.world.cones[0]
    assert cone.knocked_over and cone.moved


def gps_errors(drive, samples):
    site = drive.backend.course.site
    out = []
    for (t, fix), (_, truth) in zip(samples["fix"], samples["truth"]):
        if fix is None or fix.status is not FixStatus.FIX:
            continue
        e, n = site.frame.to_xy(fix.latitude, fix.longitude)
        te, tn = truth
        out.append(math.hypot(e - te, n - tn))
    return out


def test_gps_fixes_scatter_with_the_configured_cep_model():
    # Fixes far apart compared with the bias's correlation time are independent: exactly half
    # should fall within the CEP. 4000 of them: the share's standard deviation is 0.8 %.
    model = GpsModel(cep=2.5, bias_fraction=0.8, bias_time=60.0, rng=np.random.default_rng(5))
    errors = [math.hypot(*model.measure(k * 600.0, 0.0, 0.0)) for k in range(4000)]
    inside = np.mean(np.array(errors) <= 2.5)
    assert abs(inside - 0.5) < 0.03
    assert model.sigma == pytest.approx(2.5 / CEP_PER_SIGMA)


def test_gps_fixes_on_the_bus_scatter_with_the_course_cep(tmp_path):
    course = write_course(tmp_path / "gps", "start: {x: 20.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 38.0, y: 18.0, final: true}\n"
                          "gps: {cep: 4.0, bias_time: 1.0}\n")
    drive = start(course, camera=False)
    site = drive.backend.course.site
    mount = drive.backend.robot.gps.mount

    def truth(d, t):
        return tuple(float(v) for v in site.enu_of(*d.backend.world.to_world(mount.x, mount.y)))

    drive.run(240.0, lambda t: None, rate=5.0,
              probes={"fix": lambda d, t: message(d.runtime.bus, topics.GPS_FIX), "truth": truth})
    errors = gps_errors(drive, drive.samples)
    assert len(errors) > 1100
    # ~1200 fixes, correlated over ~1 s (5 fixes): effectively ~250 independent ones, so the
    # share inside the CEP has a standard deviation of ~3 %.
    assert abs(np.mean(np.array(errors) <= 4.0) - 0.5) < 0.1
    assert np.median(errors) == pytest.approx(4.0, rel=0.2)


def test_gps_outage_publishes_no_fix_then_recovers(tmp_path):
    course = write_course(tmp_path / "gps", "start: {x: 20.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 38.0, y: 18.0, final: true}\n"
                          "gps: {outages: [[1.0, 2.0]]}\n")
    drive = start(course, camera=False)
    drive.run(3.0, lambda t: None, probes={"fix": lambda d, t: message(d.runtime.bus, topics.GPS_FIX)})
    fixes = drive.samples["fix"]
    assert at(fixes, 0.5).status is FixStatus.FIX
    during = at(fixes, 1.5)
    assert during.status is FixStatus.NO_FIX and math.isnan(during.latitude)
    assert at(fixes, 2.5).status is FixStatus.FIX


def test_a_sensor_switched_off_goes_stale_and_a_stuck_one_repeats_itself(open_field):
    drive = start(open_field, camera=False)
    bus = drive.runtime.bus

    def command(t):
        if abs(t - 1.0) < 1e-9:
            drive.backend.sensor("gps").set("off")
            drive.backend.sensor("us6").set("stuck")
        return 0.5, 0.0

    drive.run(3.0, command, probes={"gps_age": lambda d, t: age(bus, topics.GPS_FIX),
                                    "imu_age": lambda d, t: age(bus, topics.IMU)})
    assert at(drive.samples["gps_age"], 0.9) <= 0.2 + 1e-9
    assert at(drive.samples["gps_age"], 3.0) > 1.8  # nothing since t = 1
    assert max(a for t, a in drive.samples["imu_age"] if t > 0.1) <= 0.02 + 1e-9  # the others keep going
    us6 = message(bus, topics.sonar_topic("us6"))
    assert us6.stamp > 2.8  # a stuck sonar still reports, with fresh stamps
    assert drive.backend.summary()["sensor_dropouts"] == {}


def test_dropouts_lose_about_the_configured_share_of_readings():
    switch = SensorSwitch("imu", np.random.default_rng(3))
    switch.set(dropout=0.25)
    lost = sum(switch.silent(t * 0.02) for t in range(4000))
    assert abs(lost / 4000 - 0.25) < 0.03 and switch.dropped == lost


def test_course_faults_apply_in_their_time_window(tmp_path):
    course = write_course(tmp_path / "faults", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 38.0, y: 18.0, final: true}\n"
                          "sensors:\n  camera: {mode: off}\n  imu: {mode: off, from: 1.0, until: 2.0}\n")
    drive = start(course)
    bus = drive.runtime.bus
    drive.run(3.0, lambda t: None, probes={"imu_age": lambda d, t: age(bus, topics.IMU)})
    assert bus.latest(topics.CAMERA_IMAGE) is None
    assert at(drive.samples["imu_age"], 1.9) > 0.8
    assert at(drive.samples["imu_age"], 2.5) <= 0.02 + 1e-9


def test_imu_heading_is_the_true_east_north_heading_with_noise(open_field):
    drive = start(open_field, camera=False)
    drive.run(2.0, lambda t: (0.0, 0.5))
    imu = message(drive.runtime.bus, topics.IMU)
    _, _, th = drive.backend.world.pose()
    true_yaw = drive.backend.course.site.world_to_enu_yaw(th)
    assert abs((imu.yaw - true_yaw + math.pi) % (2 * math.pi) - math.pi) < 4 * math.radians(1.0)
    assert imu.yaw_rate == pytest.approx(drive.backend.world.body_twist()[2], abs=0.06)


def test_panel_buttons_from_the_course_script_and_from_a_test(tmp_path):
    course = write_course(tmp_path / "buttons", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 38.0, y: 18.0, final: true}\n"
                          "buttons:\n  - {at: 1.0, press: green, duration: 0.5}\n")
    drive = start(course, camera=False)

    def command(t):
        if abs(t - 2.0) < 1e-9:
            drive.backend.press("black", 0.3)
        return None

    drive.run(3.0, command, probes={"b": lambda d, t: message(d.runtime.bus, topics.BUTTONS)})
    b = drive.samples["b"]
    assert not at(b, 0.9).green and at(b, 1.2).green and not at(b, 1.7).green
    assert at(b, 2.2).black and not at(b, 2.5).black and not at(b, 2.2).green
    assert message(drive.runtime.bus, topics.LINK).data is True


def _every_ray(world, origin, angles, max_range):
    """The rays cast one by one, with no bounding-box shortcut (the general path)."""
    from robomagellan.sim.world import RAY_FILTER

    ox, oy = origin
    dist, incidence = np.full(len(angles), math.inf), np.zeros(len(angles))
    for k, a in enumerate(angles):
        dx, dy = math.cos(a), math.sin(a)
        hit = world.space.segment_query_first((ox, oy), (ox + dx * max_range, oy + dy * max_range), 0.0, RAY_FILTER)
        if hit is not None:
            dist[k] = hit.alpha * max_range
            incidence[k] = math.acos(max(-1.0, min(1.0, -(hit.normal.x * dx + hit.normal.y * dy))))
    return dist, incidence


def test_raycasting_skips_empty_beams_without_changing_any_reading():
    from robomagellan.sim.course import MAPS_ROOT, load_course
    from robomagellan.sim.sensors import sonar_ray_offsets
    from robomagellan.sim.world import World

    robot = load_robot("bruce")
    world = World(load_course("default", MAPS_ROOT), robot)
    offsets = sonar_ray_offsets(robot.sonar)
    x0, y0, _ = world.pose()
    rng = np.random.default_rng(3)
    hit_beams = empty_beams = 0
    for _ in range(1500):
        origin = (x0 + rng.uniform(-40, 40), y0 + rng.uniform(-40, 40))
        angles = rng.uniform(-math.pi, math.pi) + offsets
        expected = _every_ray(world, origin, angles, 4.5)
        dist, incidence = world.raycast(origin, angles, 4.5)
        np.testing.assert_array_equal(dist, expected[0])
        np.testing.assert_array_equal(incidence, expected[1])
        hits = world.raycast_hits(origin, angles, 4.5)
        assert (hits is None) == (not np.isfinite(expected[0]).any())
        hit_beams += hits is not None
        empty_beams += hits is None
    assert hit_beams > 50 and empty_beams > 50  # both paths were exercised


def _reference_silent(switch, now):
    """SensorSwitch.silent written out in full, without its shortcut for healthy sensors."""
    if not switch.start <= now < switch.until:
        return False
    if switch.mode == "off":
        return True
    if switch.dropout > 0.0 and switch.rng.random() < switch.dropout:
        switch.dropped += 1
        return True
    return False


@pytest.mark.parametrize("mode, dropout", [("ok", 0.0), ("ok", 0.4), ("off", 0.0), ("stuck", 0.0), ("stuck", 0.3)])
def test_the_sensor_switch_shortcuts_agree_with_the_full_rules(mode, dropout):
    fast = SensorSwitch("us1", np.random.default_rng(9))
    full = SensorSwitch("us1", np.random.default_rng(9))
    for switch in (fast, full):
        switch.set(mode, dropout, start=1.0, until=3.0)
    frozen = None
    for k in range(80):
        now = 0.05 * k
        assert fast.silent(now) == _reference_silent(full, now)
        message = Range(range=float(k), min_range=0.02, max_range=4.0, field_of_view=0.35, stamp=now)
        out = fast.output(now, message)
        if mode == "stuck" and 1.0 <= now < 3.0:
            frozen = frozen or message
            assert (out.range, out.stamp) == (frozen.range, now)
        else:
            frozen = None
            assert out is message
    assert fast.dropped == full.dropped


def _reference_step(world, now, dt, left, right):
    """World.step as first written: the drive body set through pymunk's attributes."""
    world.time = now
    body, drive = world.robot.body, world.robot.drive
    v = 0.5 * (left + right)
    w = (right - left) / (2.0 * world.robot.half_track)
    before, angle = body.position, body.angle
    drive.position = before
    drive.angle = angle
    drive.velocity = (v * math.cos(angle), v * math.sin(angle))
    drive.angular_velocity = w
    world.space.step(dt)
    world.time = now + dt
    after = body.position
    world.distance += math.hypot(after.x - before.x, after.y - before.y)


def test_the_worlds_shortcut_readings_and_step_agree_with_pymunks_own():
    from robomagellan.sim.course import MAPS_ROOT, load_course
    from robomagellan.sim.world import World

    course, robot = load_course("default", MAPS_ROOT), load_robot("bruce")
    fast, reference = World(course, robot), World(course, robot)
    rng = np.random.default_rng(4)
    for k in range(400):
        left, right = rng.uniform(-1.0, 1.5, 2)
        fast.step(k * 0.01, 0.01, left, right)
        _reference_step(reference, k * 0.01, 0.01, left, right)
        assert fast.pose() == reference.pose() and fast.distance == reference.distance
        b = fast.robot.body
        local = b.velocity.rotated(-b.angle)
        assert fast.body_twist() == (float(local.x), float(local.y), float(b.angular_velocity))
        assert fast.heading() == fast.pose()[2]
    assert fast.distance > 1.0 and abs(fast.body_twist()[2]) > 0.0  # it really drove and turned
