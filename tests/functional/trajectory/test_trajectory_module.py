"""The trajectory module on a runtime: avoidance against ground truth, modes, and bad inputs."""

import math

import numpy as np
import pytest

from robomagellan.executive.topics import ODOM_FILTERED, ORIGIN, ROUTE, cmd_vel_source, sonar_topic
from robomagellan.functional.trajectory import TrajectoryModule
from robomagellan.functional.trajectory.module import limit_rates
from robomagellan.robot import Mount, Sonar, default_robot
from robomagellan.sim.synthetic import Box, SensorNoise, UnicycleTruth
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import NavSatFix, Odometry, Path, Pose2D, Twist

from ..helpers import follow_route

STRAIGHT = [(0.0, 0.0), (13.0, 0.0)]


def box_on_the_route(seed: int) -> Box:
    """A box of random size and angle, across the route 5 to 8 m ahead."""
    rng = np.random.default_rng(1000 + seed)
    return Box(x=rng.uniform(5.0, 8.0), y=rng.uniform(-0.4, 0.4), half_length=rng.uniform(0.15, 0.7),
               half_width=rng.uniform(0.15, 0.9), angle=rng.uniform(0.0, math.pi))


@pytest.mark.parametrize("seed", range(20))
def test_a_box_on_the_route_is_never_touched_and_the_goal_is_reached(seed):
    box = box_on_the_route(seed)
    start = UnicycleTruth(theta=np.random.default_rng(seed).uniform(-0.3, 0.3))
    result = follow_route(seed, STRAIGHT, boxes=[box], truth=start)
    assert result.robot.min_clearance > 0.05, f"came within {result.robot.min_clearance:.3f} m of {box}"
    assert result.trajectory.goal_reached, f"goal not reached in {result.ended:.0f} s past {box}"


def test_progress_is_reported():
    result = follow_route(0, [(0, 0), (10, 0), (10, 5)], truth=UnicycleTruth(y=0.3))
    report = result.trajectory.last_report
    assert report["goal_reached"] is True and report["mode"] == "follow"
    assert report["along"] == pytest.approx(15.0, abs=0.5) and report["remaining"] < 0.5
    assert abs(report["cross_track"]) < 0.3


def test_a_wall_that_appears_ahead_is_never_touched():
    """At cruise speed a wall appears 1 m ahead: no room to plan; slow, turn, never touch."""
    seen = {"x_speeds": []}

    def during(rt, t):
        robot = rt.module_named("synthetic_robot")
        if 4.0 <= t < 4.05:
            seen["speed"] = robot.truth.linear
            seen["wall"] = robot.truth.x + 0.215 + 1.0
            robot.boxes = (Box(x=seen["wall"] + 0.1, y=0.0, half_length=0.1, half_width=8.0),)
        if t >= 6.0:
            seen["x_speeds"].append(robot.truth.linear * math.cos(robot.truth.theta))

    result = follow_route(1, [(0, 0), (30, 0)], seconds=14.0, during=during, stop_at_goal=False)
    robot = result.robot
    assert seen["speed"] > 0.9
    assert robot.min_clearance > 0.05
    assert max(seen["x_speeds"]) < 0.1  # two seconds on, it no longer drives at the wall (it follows it)
    assert robot.truth.x < seen["wall"]


def test_stale_sonar_stops_forward_motion_with_a_diagnostic():
    def during(rt, t):
        if 5.0 <= t < 5.05:
            rt.module_named("synthetic_robot").muted.add("sonar")
        if 6.5 <= t < 6.55:
            during.speed = rt.module_named("synthetic_robot").truth.linear

    result = follow_route(2, [(0, 0), (30, 0)], seconds=7.0, during=during, stop_at_goal=False)
    assert during.speed == pytest.approx(0.0, abs=0.02)
    assert any("sonar blind" in m and "every sonar blind: stopped" in m for m in result.messages())
    assert [c for c in result.commands if c[0] > 6.0 and c[1] != 0.0] == []


def test_nan_readings_on_the_front_sonars_mean_blind_ahead():
    def during(rt, t):
        if t >= 5.0:
            for name in ("us5", "us6", "us7"):
                rt.bus.publish(sonar_topic(name), default_robot().sonar_named(name).reading(math.nan, t))

    speeds = []
    result = follow_route(3, [(0, 0), (30, 0)], seconds=8.0, stop_at_goal=False,
                          during=lambda rt, t: (during(rt, t), t > 6.0 and speeds.append(rt.module_named(
                              "synthetic_robot").truth.linear)))
    # Three neighbours blind leave 52 degrees ahead unwatched (us4's and us8's cones' edges at -26 and 26):
    # a thing 0.2 m wide is seen 0.2 m away, so it creeps at the speed it stops from in 5 cm.
    assert 0.05 < max(speeds) < 0.16
    assert any("us5" in m and "us6" in m and "us7" in m and "at most 0.14 m/s" in m for m in result.messages())


def test_a_stale_pose_stops_the_robot():
    def during(rt, t):
        if 5.0 <= t < 5.05:
            rt.module_named("perfect_localization").disable()

    result = follow_route(4, [(0, 0), (30, 0)], seconds=7.0, during=during, stop_at_goal=False)
    assert result.robot.truth.linear == pytest.approx(0.0, abs=0.02)
    assert any("holding still: the pose estimate is 0.5 s old" in m for m in result.messages())


@pytest.mark.parametrize("route, message", [
    (None, "holding still: no route received yet"),
    ([], "holding still: the route is empty"),
])
def test_no_route_or_an_empty_one_holds_still_with_a_diagnostic(route, message):
    result = follow_route(5, route, seconds=3.0, stop_at_goal=False)
    assert any(m.startswith(message) for m in result.messages())
    assert result.robot.truth.x == pytest.approx(0.0, abs=1e-9)
    assert result.commands and all(c[1] == 0.0 and c[2] == 0.0 for c in result.commands)


def test_a_pose_without_an_origin_is_not_mixed_with_a_map_route():
    rt = Runtime(seed=6)
    traj = rt.add_module(TrajectoryModule)
    out = []
    rt.bus.listen(cmd_vel_source("path"), Twist, out.append)

    async def main(rt):
        rt.bus.publish(ROUTE, Path(poses=(Pose2D(), Pose2D(x=5.0)), frame_id="map"))
        traj.set_mode(1)
        async for now in rt.clock.rate(20):
            rt.bus.publish(ODOM_FILTERED, Odometry(frame_id="odom", stamp=now))
            for sonar in default_robot().sonars:
                rt.bus.publish(sonar_topic(sonar.name), sonar.reading(math.inf, now))
            if now > 1.0:
                return traj.last_report

    rt.run(main)
    assert out and all(t.linear == 0.0 for t in out)


def test_modes_follow_stop_and_hand_over():
    rt = Runtime(seed=7)
    traj = rt.add_module(TrajectoryModule)
    out: list[tuple[float, Twist]] = []
    rt.bus.listen(cmd_vel_source("path"), Twist, lambda m: out.append((rt.clock.now(), m)))

    async def main(rt):
        rt.bus.publish(ROUTE, Path(poses=(Pose2D(), Pose2D(x=5.0)), frame_id="map"))

        async def feed():
            async for now in rt.clock.rate(20):
                rt.bus.publish(ODOM_FILTERED, Odometry(frame_id="map", stamp=now))
                for sonar in default_robot().sonars:
                    rt.bus.publish(sonar_topic(sonar.name), sonar.reading(math.inf, now))

        rt.spawn(feed(), "feed")
        counts = {}
        for mode in (1, 0, 3, 4, 2, 0):
            before = len(out)
            traj.set_mode(mode)
            await rt.clock.sleep(1.0)
            counts[mode if mode not in counts else f"{mode} again"] = (len(out) - before, out[-1][1])
        with pytest.raises(ValueError, match="trajectory mode must be one of 0 \\(stop\\), 1 \\(follow\\)"):
            traj.set_mode(7)
        return counts

    counts = rt.run(main)
    assert counts[1][0] >= 19 and counts[1][1].linear > 0.0  # following: 20 Hz requests, driving
    assert counts[0][0] == 1 and counts[0][1].linear == 0.0  # stop: one zero request, then silent
    assert counts[3][0] == 0 and counts[4][0] == 0  # the approach / set_velocity drive
    assert counts[2][0] >= 19  # following to the camera goal
    assert counts["0 again"][0] == 1


def test_a_new_origin_voids_the_route_and_max_range_means_no_echo():
    def during(rt, t):
        if 1.0 <= t < 1.05:
            rt.bus.publish(ORIGIN, NavSatFix(latitude=-15.0, longitude=-47.0, stamp=t))
        if t >= 1.0:  # the front sonar reports "nothing" as its maximum range
            rt.bus.publish(sonar_topic("us6"), default_robot().sonar_named("us6").reading(4.0, t))
        if 3.0 <= t < 3.05:
            during.speed = rt.module_named("synthetic_robot").truth.linear
            rt.bus.publish(ORIGIN, NavSatFix(latitude=-15.001, longitude=-47.0, stamp=t))

    result = follow_route(8, [(0, 0), (30, 0)], seconds=5.0, during=during, stop_at_goal=False)
    assert during.speed > 0.9  # us6 at max range did not read as a wall 4 m ahead
    assert result.robot.truth.linear == pytest.approx(0.0, abs=0.02)
    assert any("origin changed" in m for m in result.messages())


def test_a_route_in_another_frame_is_refused():
    result = follow_route(9, None, seconds=2.0, stop_at_goal=False,
                          during=lambda rt, t: t < 0.2 and rt.bus.publish(
                              ROUTE, Path(poses=(Pose2D(), Pose2D(x=5.0)), frame_id="odom")))
    assert any("routes must be in 'map'" in m for m in result.messages())
    assert result.robot.truth.x == pytest.approx(0.0, abs=1e-9)


def test_the_echo_points_kept_while_the_ranges_repeat_are_the_ones_the_ranges_give():
    from robomagellan.functional.sonar import echo_points

    layer = Runtime().add_module(TrajectoryModule).layer
    rng = np.random.default_rng(8)
    ranges: list[float] = []
    for tick in range(200):
        if tick % 2 == 0 or rng.random() < 0.2:  # the sonars' half rate, and now and then a change between
            ranges = list(rng.uniform(0.1, 5.0, size=len(layer.mounts)))
            for k in rng.choice(len(ranges), size=int(rng.integers(0, 4)), replace=False):
                ranges[k] = [math.nan, math.inf][int(rng.integers(2))]
        layer.ranges = list(ranges)
        got = layer.echoes()
        assert got.tobytes() == echo_points(layer.mounts, ranges).tobytes() and got.shape[1] == 2
        assert not got.flags.writeable  # shared between ticks: nobody may change it


def test_each_sonar_reading_is_remembered_where_the_robot_was_when_it_was_taken():
    """The sonars read at 10 Hz, the module ticks at 20 Hz: a reading is placed with the pose at its stamp,
    once, not again a tick later from 5 cm further on (at 1 m/s; a real board at 5 Hz would smear it 20 cm)."""
    front = (Sonar("us1", Mount(0.215, 0.0, 0.0), default_robot().sonar),)
    wall = Box(x=6.5, y=0.0, half_length=0.5, half_width=3.0, angle=0.0)  # its face across the route at x = 6
    exact = SensorNoise(odom_scale_error=0.0, odom_speed_sigma=0.0, odom_yaw_rate_sigma=0.0, odom_yaw_rate_gain=1.0,
                        sonar_sigma=0.0)
    remembered = []

    def during(rt, t):
        truth, memory = rt.module_named("synthetic_robot").truth, rt.module_named("trajectory").memory
        if abs(truth.theta) < 1e-9 and len(memory):  # driving straight at the wall at speed (it bends away later)
            remembered.append(memory.body_points((0.0, 0.0, 0.0))[:, 0].copy())  # odom = world: x along the route

    result = follow_route(3, STRAIGHT, boxes=[wall], noise=exact, seconds=8.0, sonars=front, stop_at_goal=False,
                          during=during)
    xs = np.concatenate(remembered)
    assert result.robot.truth.x < 6.0 - 0.215 and len(remembered) > 20  # it saw the wall from afar, stopped short
    # each echo is an arc across the 20-degree cone at the range: on the axis it touches the face, off it
    # falls short by at most 4 m x (1 - cos 10 deg); a point from a pose after the reading would lie beyond
    assert 6.0 - 4.0 * (1 - math.cos(math.radians(10))) - 0.005 < xs.min() and xs.max() < 6.005
    assert (xs > 5.995).any()


def test_what_the_sonars_saw_is_forgotten_after_its_lifetime_when_they_fall_silent():
    wall = Box(x=6.5, y=0.0, half_length=0.5, half_width=3.0, angle=0.0)
    counts = {}

    def during(rt, t):
        if 5.0 <= t < 5.05:
            rt.module_named("synthetic_robot").muted.add("sonar")
        counts[round(t, 2)] = len(rt.module_named("trajectory").memory)

    follow_route(4, STRAIGHT, boxes=[wall], seconds=11.0, stop_at_goal=False, during=during, memory_time=3.0)
    assert counts[5.0] > 0  # the wall, seen
    assert counts[7.5] > 0 and counts[8.5] == 0  # the last reading (4.9-5.0 s) lives 3 s, then goes


def test_speed_up_is_gentle_and_slowing_down_immediate():
    accel, dt = 0.8, 0.05
    assert limit_rates((1.2, 0.0), (0.5, 0.0), accel, 4.0, dt) == pytest.approx((0.5 + accel * dt, 0.0))
    assert limit_rates((0.2, 0.1), (1.0, 0.1), accel, 4.0, dt) == (0.2, 0.1)
    v, w = limit_rates((1.2, 0.6), (0.0, 0.0), accel, 4.0, dt)
    assert v == pytest.approx(accel * dt) and w / v == pytest.approx(0.6 / 1.2)


@pytest.mark.parametrize("wanted", [(0.0, 0.0), (0.0, 0.5), (0.0, -0.5), (0.6, 0.4), (0.6, -0.4), (0.01, 0.3)])
def test_coming_out_of_a_reverse_speeds_up_from_a_standstill(wanted):
    """After the avoider backed away (a negative last speed): a turn in place, a stop, a forward arc
    (parking_plaza generated-hard-7 stopped the trajectory module on 'float division by zero')."""
    accel, dt = 0.8, 0.05
    v, w = limit_rates(wanted, (-0.3, 0.2), accel, 4.0, dt)
    assert 0.0 <= v <= min(wanted[0], accel * dt) + 1e-12
    assert w * wanted[1] >= 0.0 and abs(w) <= abs(wanted[1]) + 1e-12  # the turn keeps its sense
    if wanted[0] > 0.0:
        assert w / v == pytest.approx(wanted[1] / wanted[0])  # and the arc its curvature


def test_stopped_the_robot_steps_out_of_the_way_of_someone_walking_into_it_and_stands_still_once_they_passed():
    # stopped (mode 0) after a second; someone (a 0.5 m box) walks straight at it from 4 m at 0.8 m/s and on past
    # where it stood
    seen = {"clearance": math.inf, "moved_while_coming": 0.0}

    def person(t):
        return Box(x=4.5 - 0.8 * max(0.0, t - 1.0), y=0.05, half_length=0.25, half_width=0.25)

    def during(rt, t):
        robot = rt.module_named("synthetic_robot")
        if 1.0 <= t < 1.05:
            rt.module_named("trajectory").set_mode(0)
            seen["start"] = (robot.truth.x, robot.truth.y)
        if t >= 1.0:
            box = person(t)
            robot.boxes = (box,)
            if box.x > -3.0:  # still coming, or passing
                seen["clearance"] = min(seen["clearance"], robot.min_clearance)
                seen["moved_while_coming"] = max(seen["moved_while_coming"], math.dist(seen["start"], (
                    robot.truth.x, robot.truth.y)))
            seen["last"] = (t, robot.truth.linear, robot.truth.angular)

    result = follow_route(3, [(0, 0), (0.2, 0)], seconds=14.0, during=during, stop_at_goal=False)
    assert seen["moved_while_coming"] > 0.3  # it did not wait to be walked into ...
    assert seen["clearance"] > 0.05  # ... and was not
    t, linear, angular = seen["last"]
    assert linear == pytest.approx(0.0, abs=0.02) and angular == pytest.approx(0.0, abs=0.05)  # still again
    late = [c for c in result.commands if c[0] > 12.0]
    assert late == []  # and silent, as a stop is


def test_someone_walking_near_slows_the_robot_and_it_cruises_again_once_they_have_gone():
    """Near someone walking, a cruise-speed pass leaves no time to answer what they do next (a simulated
    walker turning back at the end of its beat walked into the robot's side 1 s after the tracker lost sight
    of it): the robot keeps to people_speed while they are near and for people_hold after."""
    from robomagellan.functional.trajectory.avoidance import Mover

    speeds = []

    def during(rt, t):
        layer = rt.module_named("trajectory").layer
        # 2 m ahead-left, walking away to the left (no dodge needed) from 4 s to 5 s; nobody otherwise
        layer.movers = (lambda: [Mover(1.2, 1.6, 0.0, 1.0)]) if 4.0 <= t < 5.0 else (lambda: [])
        speeds.append((t, rt.module_named("synthetic_robot").truth.linear))

    follow_route(3, [(0, 0), (40, 0)], seconds=10.0, during=during, stop_at_goal=False)
    before = [v for t, v in speeds if 3.0 <= t < 4.0]
    near = [v for t, v in speeds if 4.8 <= t < 6.4]  # while near (the wheels slowing first), and people_hold (1.5 s) after
    after = [v for t, v in speeds if 8.5 <= t < 10.0]
    assert min(before) > 0.9  # cruising
    assert max(near) <= 0.5 + 0.02
    assert min(after) > 0.9  # and cruising again


def test_a_dodge_that_turns_first_drives_on_after_its_turn_and_does_not_circle():
    """The dodge's turn-then-straight motion, kept from tick to tick, is followed as it goes: its turn ends and
    the robot drives on out of the walker's way. Started again at every tick, its turn never ended: at 0.5 m/s
    and 1.2 rad/s the robot circled on the spot (its heading 2 rad off the route) while the walker came round it
    (fenced_campus generated-hard-1 seed 1, walked into from behind)."""
    from robomagellan.functional.trajectory.avoidance import Mover

    # following at people_speed; from 3 s someone 3.7 m ahead-right (48 deg) walks across at 1.14 m/s, 118 deg
    # to the route (the walker as the tracker would have them: the truth, in the body frame)
    b, h, speed = math.radians(-48.0), math.radians(118.0), 1.14
    seen = {"gap": math.inf, "off": 0.0}

    def during(rt, t):
        trajectory, robot = rt.module_named("trajectory"), rt.module_named("synthetic_robot").truth
        if t < 3.0:
            return
        seen.setdefault("start", (robot.x + 3.7 * math.cos(b), robot.y + 3.7 * math.sin(b), t))
        x0, y0, t0 = seen["start"]
        wx, wy = x0 + speed * math.cos(h) * (t - t0), y0 + speed * math.sin(h) * (t - t0)
        c, s = math.cos(robot.theta), math.sin(robot.theta)
        walker = Mover(c * (wx - robot.x) + s * (wy - robot.y), -s * (wx - robot.x) + c * (wy - robot.y),
                       speed * math.cos(h - robot.theta), speed * math.sin(h - robot.theta))
        trajectory.layer.movers = lambda: [walker]
        seen["gap"] = min(seen["gap"], float(trajectory.footprint.distance(np.array([[walker.x, walker.y]]))[0]) - 0.25)
        seen["off"] = max(seen["off"], abs(math.remainder(robot.theta, math.tau)))

    follow_route(3, [(0, 0), (60, 0)], seconds=8.0, during=during, stop_at_goal=False)
    assert seen["off"] < 1.2  # on 75d664b: 1.98 rad, circling
    assert seen["gap"] > 0.3
