"""The simulated robot drives like a robot: distance, walls, the watchdog, the dead-man, both profiles.

Every assertion is on ground truth (the backend's world), not on what the
robot's own sensors believe.
"""

import math

import pytest
from .simkit import at, heading_error, message, speed, start, write_course

from robomagellan.executive import topics
from robomagellan.robot import load_robot


@pytest.mark.parametrize("robot", ["pioneer3at", "bruce"])
def test_half_a_metre_per_second_for_ten_seconds_is_five_metres(open_field, robot):
    drive = start(open_field, robot)
    x0, y0, th0 = drive.backend.world.pose()
    drive.run(10.0, lambda t: (0.5, 0.0) if t < 10.0 else None)
    x1, y1, th1 = drive.backend.world.pose()
    travelled = math.hypot(x1 - x0, y1 - y0)
    # Tolerance: the motors' first-order lag and the PI loop lose ~0.5 m/s x 0.2 s = 0.1 m at
    # the start; the true wheel radius is 0.5-1 % larger than nominal and the tyres slip ~1 %,
    # so 2 % of 5 m either way. Nothing else may be missing.
    assert abs(travelled - 5.0) < 0.1 + 0.1, travelled
    assert heading_error(th1, th0) < math.radians(3)  # straight, give or take the slip's wander
    # Odometry (from encoder ticks, with the robot's nominal geometry) agrees within the same budget.
    odom = message(drive.runtime.bus, topics.ODOM)
    assert abs(odom.pose.x - travelled) < 0.15 and abs(odom.pose.y) < 0.05


@pytest.mark.parametrize("robot", ["pioneer3at", "bruce"])
def test_a_wall_stops_the_robot_and_it_stays_stopped(tmp_path, robot):
    # A 1 m thick wall whose face is at x = 10 m; the robot starts at x = 5 facing it.
    course = write_course(tmp_path / "wall", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 30.0, y: 18.0, final: true}\n",
                          walls=((10.0, 0.0, 11.0, 20.0),))
    drive = start(course, robot)
    front = load_robot(robot).length / 2
    drive.run(20.0, lambda t: (0.6, 0.0), probes={"x": lambda d, t: d.backend.world.pose()[0]})
    xs = [x for _, x in drive.samples["x"]]
    # Never through the wall: the front (bumper) stays at or before its face.
    assert max(xs) + front < 10.0 + 0.01
    # It got there, the board's bumper reflex held it against the wall, and it stayed put for the last 10 s
    # while still commanded forward (executive/drive.py's CommandGate).
    assert 10.0 - 0.03 < xs[-1] + front < 10.0 + 0.01
    last = xs[len(xs) // 2:]
    assert max(last) - min(last) < 0.01
    hits = drive.backend.truth.collisions
    assert hits and hits[0].what == "map" and hits[0].part == "bumper"
    assert 9.9 < hits[0].x < 10.1  # the contact is on the wall's face
    assert message(drive.runtime.bus, topics.BUMPER).data is True  # still touching: the behaviour sees it
    assert drive.backend.gate.reason == "bumper pressed: holding still"


def test_the_watchdog_stops_the_wheels_when_cmd_vel_stops(open_field):
    drive = start(open_field)
    drive.run(4.0, lambda t: (0.5, 0.0) if t < 2.0 else None, probes={"v": lambda d, t: speed(d)})
    v = drive.samples["v"]
    assert at(v, 1.5) > 0.45  # driving
    # The last command came at t = 1.95; 0.5 s later the gate zeroes the setpoints and the
    # wheels brake with the motors' time constant.
    assert at(v, 2.4) > 0.3
    assert at(v, 3.5) < 0.01 and at(v, 4.0) < 0.01
    assert message(drive.runtime.bus, topics.WHEELS_SETPOINT).left == 0.0
    assert "no velocity command" in drive.backend.gate.reason


def test_the_watchdog_timeout_is_configurable(open_field):
    drive = start(open_field, command_timeout=1.5)
    drive.run(3.2, lambda t: (0.5, 0.0) if t < 2.0 else None, probes={"v": lambda d, t: speed(d)})
    v = drive.samples["v"]
    assert at(v, 3.2) > 0.4  # 1.25 s after the last command: still within the 1.5 s timeout


def test_releasing_the_rf_trigger_stops_the_robot_though_commands_keep_coming(open_field):
    drive = start(open_field)
    backend = drive.backend

    def command(t):
        if abs(t - 2.0) < 1e-9:
            backend.set_rf(trigger=False)
        if abs(t - 4.0) < 1e-9:
            backend.set_rf(trigger=True)
        return 0.5, 0.0

    drive.run(6.0, command, probes={"v": lambda d, t: speed(d)})
    v = drive.samples["v"]
    assert at(v, 1.9) > 0.45
    assert at(v, 3.0) < 0.01 and at(v, 3.9) < 0.01
    assert at(v, 5.5) > 0.45  # held again: it drives again
    rf = message(drive.runtime.bus, topics.RF)
    assert rf.trigger is True


def test_manual_mode_ignores_velocity_commands(open_field):
    drive = start(open_field)
    drive.backend.set_rf(manual=True)
    drive.run(2.0, lambda t: (0.5, 0.0), probes={"v": lambda d, t: speed(d)})
    assert max(v for _, v in drive.samples["v"]) < 1e-3
    assert drive.backend.gate.reason == "RF remote in manual mode"


def test_scripted_rf_release_from_the_course(tmp_path):
    course = write_course(tmp_path / "rf", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 38.0, y: 18.0, final: true}\n"
                          "rf:\n  - {at: 1.0, trigger: false}\n")
    drive = start(course)
    drive.run(2.5, lambda t: (0.5, 0.0), probes={"v": lambda d, t: speed(d)})
    assert at(drive.samples["v"], 2.5) < 0.01


def test_turning_in_place_turns_and_odometry_follows(open_field):
    drive = start(open_field, "bruce")
    _, _, th0 = drive.backend.world.pose()
    drive.run(3.0, lambda t: (0.0, 1.0) if t < 3.0 else None)
    _, _, th1 = drive.backend.world.pose()
    turned = (th1 - th0) % (2 * math.pi)
    assert 2.6 < turned < 3.1  # ~1 rad/s for 3 s, minus the start-up lag
    odom = message(drive.runtime.bus, topics.ODOM)
    # The robot believes a track width 5 % narrower than its true effective one: it over-counts turning.
    assert odom.pose.theta % (2 * math.pi) == pytest.approx(turned * 1.05, abs=0.1)


def test_thesis_test_1_course_an_oracle_driver_touches_the_cone_and_the_bumper_tells():
    """fine_approach, driven by a test-only controller that steers on the true cone bearing.

    It shows the course and the robot work together: the cone is reachable, the bumper fires
    on touching it, and stopping on the bumper leaves the cone upright where it was.
    """
    drive = start("fine_approach", "pioneer3at")
    world = drive.backend.world
    bus = drive.runtime.bus
    stopped_at = []

    def oracle(t):
        bumper = message(bus, topics.BUMPER)
        if stopped_at or (bumper is not None and bumper.data):
            stopped_at.append(t)
            return 0.0, 0.0
        x, y, th = world.pose()
        cx, cy = world.cones[0].position
        bearing = (math.atan2(cy - y, cx - x) - th + math.pi) % (2 * math.pi) - math.pi
        return 0.4, 1.5 * bearing

    drive.run(20.0, oracle, probes={"v": lambda d, t: speed(d)})
    cone = world.cones[0]
    assert stopped_at and stopped_at[0] < 18.0  # ~5.6 m at 0.4 m/s
    assert cone.touched_at is not None and cone.touched_by == "bumper"
    assert cone.max_displacement < 0.1 and not cone.knocked_over
    assert at(drive.samples["v"], 20.0) < 0.01
    assert not drive.backend.truth.collisions
    summary = drive.backend.summary()
    assert summary["final_cone_touched"] and summary["distance_to_final_cone"] < 0.6


def test_a_push_carries_the_robot_sideways_and_the_wheels_do_not_see_it(open_field):
    # The robot (facing east at (5, 10)) drives at 0.5 m/s; from t = 2 s a push carries it north
    # at 0.5 m/s for 2 s: 1 m off its line. The encoders count only the wheels' turning.
    drive = start(open_field, "bruce")

    def command(t):
        if 2.0 <= t < 2.05 and not drive.backend.pushes:
            drive.backend.push(0.0, 0.5, 2.0)
        return (0.5, 0.0)

    drive.run(6.0, command)
    x, y, _ = drive.backend.world.pose()
    assert 0.9 < y - 10.0 < 1.1  # the motors' lag does not apply to the ground's motion
    odom = message(drive.runtime.bus, topics.ODOM)
    assert abs(odom.pose.y) < 0.1  # dead reckoning thinks it went straight
    assert drive.backend.summary()["pushes"] == [{"t": 2.0, "vx": 0.0, "vy": 0.5, "seconds": 2.0}]
    with pytest.raises(ValueError, match="positive duration"):
        drive.backend.push(1.0, 0.0, 0.0)



def test_a_push_lasting_many_steps_is_one_collision(tmp_path):
    """Collisions are contact events, not physics steps: a person walking into the robot from behind and
    pushing it along is ONE collision, however often the shapes' contact flickers meanwhile."""
    course = write_course(tmp_path / "walker", "start: {x: 20.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 38.0, y: 18.0, final: true}\n"
                          "movers:\n  - {name: walker, path: [[10.0, 10.0], [30.0, 10.0]], speed: 1.3}\n")
    drive = start(course, "bruce")
    drive.run(12.0, lambda t: (0.2, 0.0))
    assert drive.backend.world.pose()[0] > 20.0 + 0.2 * 12.0 + 1.0  # pushed along: the contact lasted
    hits = drive.backend.truth.collisions
    assert len(hits) == 1 and hits[0].what == "mover:walker" and 8.0 < hits[0].time < 9.5


def test_two_hits_of_the_same_wall_are_two_collisions(tmp_path):
    course = write_course(tmp_path / "wall", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                          "cones:\n  - {name: final, x: 30.0, y: 18.0, final: true}\n",
                          walls=((10.0, 0.0, 11.0, 20.0),))
    drive = start(course, "bruce")
    drive.run(24.0, lambda t: (0.5, 0.0) if t < 13.0 or t > 16.0 else (-0.4, 0.0))
    hits = drive.backend.truth.collisions
    assert [h.what for h in hits] == ["map", "map"]
    assert hits[0].time < 13.0 and hits[1].time > 16.0  # one hit before the back-off, one after
