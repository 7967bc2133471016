"""The sonars' obstacle layer: a sonar frozen on no echo found by the others, people coming, blind speed limits."""

import math

import numpy as np
import pytest

from robomagellan.functional.trajectory.avoidance import stopping_speed
from robomagellan.functional.trajectory.obstacle_layer import LayerConfig, SonarObstacleLayer, blind_speed_limit
from robomagellan.robot import EchoKind, SonarEcho, default_robot
from robomagellan.runtime.messages import Pose2D

FAN = default_robot().sonars
US6 = 5  # index of the front sonar


def readings(ranges, stamp):
    """What each reading says (robot.sonar_echo's answer): an echo at a finite range, no echo at inf."""
    return [SonarEcho(EchoKind.ECHO if math.isfinite(r) else EchoKind.NO_ECHO, r, stamp) for r in ranges]


def test_a_sonar_frozen_on_no_echo_is_found_when_the_others_keep_seeing_things_in_its_cone():
    """The robot turns slowly among posts, creeping on: each post passes through every cone in turn, at one
    place after another. A healthy us6 echoes each; a dead one (inf) never does, while the posts the others
    just saw stand in its cone."""
    posts = [(1.5 * math.cos(a), 1.5 * math.sin(a)) for a in np.radians(np.arange(0, 360, 30))]

    def sweep(dead: bool) -> list[tuple[float, bool]]:
        layer = SonarObstacleLayer(FAN, LayerConfig())
        seen = []
        for tick in range(400):  # 40 s at 10 Hz, turning at 0.3 rad/s, creeping 2 m
            t = 0.1 * tick
            x, theta = 0.05 * t, 0.3 * t
            ranges = []
            for m in FAN:
                axis = theta + m.yaw
                sx, sy = x + m.x * math.cos(theta) - m.y * math.sin(theta), m.x * math.sin(theta) + m.y * math.cos(theta)
                hits = [math.hypot(px - sx, py - sy) - 0.2 for px, py in posts
                        if abs(math.remainder(math.atan2(py - sy, px - sx) - axis, math.tau)) < m.field_of_view / 2]
                ranges.append(min(hits, default=math.inf))
            if dead:
                ranges[US6] = math.inf
            layer.update(t, readings(ranges, t), "odom", t, Pose2D(x=x, theta=theta))
            seen.append((t, "us6" in layer.blind))
        return seen

    dead, alive = sweep(True), sweep(False)
    assert not any(b for _, b in alive)  # a healthy sonar among the same posts is never suspected
    found = next(t for t, b in dead if b)
    assert found < 30.0 and all(b for t, b in dead if t >= found)  # found, and not forgotten while it stays dead


def test_a_frozen_sonar_that_echoes_again_is_believed_again():
    layer = SonarObstacleLayer(FAN, LayerConfig())
    layer._frozen["us6"] = "stuck (no echo where the other sonars see something)"
    layer.update(0.0, readings([math.inf] * 11, 0.0), "odom", 0.0, Pose2D())
    assert "us6" in layer.blind
    ranges = [math.inf] * 11
    ranges[US6] = 2.0
    layer.update(0.1, readings(ranges, 0.1), "odom", 0.1, Pose2D())
    assert "us6" not in layer.blind


def _drive(layer_ranges, speed: float, seconds: float = 2.0):
    """The robot drives along x at ``speed``; ``layer_ranges(t, x)`` gives the front sonar's range."""
    layer = SonarObstacleLayer(FAN, LayerConfig())
    found = []
    for tick in range(int(seconds * 10)):
        t = 0.1 * tick
        x = speed * t
        ranges = [math.inf] * 11
        ranges[US6] = layer_ranges(t, x)
        layer.update(t, readings(ranges, t), "odom", t, Pose2D(x=x))
        found.append((t, layer.approaching))
    return layer, found


def test_someone_walking_at_the_robot_is_told_from_a_wall_it_drives_at():
    # a wall 4 m ahead of the sonar, the robot at 1 m/s: the range falls at the robot's own speed
    _, wall = _drive(lambda t, x: 4.0 - x, speed=1.0)
    assert all(not a for _, a in wall)
    # a wall nearly along the path, heard on the cone's edge at a grazing angle: its range falls 1.6x faster
    _, grazing = _drive(lambda t, x: 4.0 - 1.6 * x, speed=1.0)
    assert all(not a for _, a in grazing)
    # someone walking at 1.2 m/s at the robot standing still, and at the robot driving at 0.5 m/s
    for speed in (0.0, 0.5):
        layer, person = _drive(lambda t, x: 3.9 - (1.2 + speed) * t, speed=speed, seconds=1.5)
        coming = [a for _, a in person if a]
        assert coming, f"not seen coming at robot speed {speed}"
        (echo,) = coming[-1]
        assert echo.sonar == "us6" and echo.speed == pytest.approx(1.2, abs=0.1)
        # coming along the sonar's axis, at the robot: one mover (the tracker's, which has them too - an echo
        # where the sonars saw nothing before - with their centre a person's radius behind the echo)
        (mover,) = layer.movers()
        radius = LayerConfig().people.radius
        assert mover.x == pytest.approx(FAN[US6].x + echo.range + radius, abs=0.05) and mover.y == pytest.approx(0.0)
        assert mover.vx == pytest.approx(-echo.speed, abs=0.1) and mover.vy == pytest.approx(0.0)


def test_a_turning_cone_sweeping_along_a_wall_is_not_someone_coming():
    layer = SonarObstacleLayer(FAN, LayerConfig())
    for tick in range(20):  # turning in place at 0.5 rad/s toward a wall at 45 degrees: the range shrinks fast
        t = 0.1 * tick
        ranges = [math.inf] * 11
        ranges[US6] = 3.0 - 1.0 * t
        layer.update(t, readings(ranges, t), "odom", t, Pose2D(theta=0.5 * t))
        assert not layer.approaching


def test_the_speed_with_blind_sonars_lets_the_robot_stop_short_of_what_they_hide():
    assert blind_speed_limit(FAN, [], 1.2) == 1.2
    assert blind_speed_limit(FAN, [m.name for m in FAN], 1.2) == 0.0
    # us6 blind: its neighbours' cones (18 degrees away, 20 wide) leave 16 degrees ahead unwatched
    reach = 0.1 / math.tan(math.radians(8.0))
    assert blind_speed_limit(FAN, ["us6"], 1.2) == pytest.approx(stopping_speed(reach - 0.15, 0.3, 0.8))
    # three front sonars blind leave more unwatched (slower); a side one (90 degrees) does not limit
    assert blind_speed_limit(FAN, ["us5", "us6", "us7"], 1.2) < blind_speed_limit(FAN, ["us6"], 1.2) < 0.8
    assert blind_speed_limit(FAN, ["us11"], 1.2) == 1.2


def test_the_dodge_steers_round_a_walker_s_own_echoes_as_them_walking_not_as_a_wall():
    """Someone walks at the standing robot beside a wall: the memory keeps the trail of their echoes for
    seconds, and those are no wall to keep clear of (the dodge takes them as walking on: kept, the way out of
    their path looked blocked by the person being avoided). The wall's echoes stay."""
    from .test_people import sonar_ranges

    wall = [((-1.0, -1.0), (8.0, -1.0))]
    layer = SonarObstacleLayer(FAN, LayerConfig())
    walked = []
    for tick in range(16):  # 1.5 s: from 3.6 m to 1.8 m ahead, 0.3 m left of the robot's axis, at 1.2 m/s
        t = 0.1 * tick
        walker = (3.6 - 1.2 * t, 0.3)
        walked.append(walker)
        layer.update(t, readings(sonar_ranges((0.0, 0.0, 0.0), wall, [(*walker, 0.25)]), t), "odom", t, Pose2D())
    assert len(layer.movers()) == 1
    points = layer.points()

    def near_walker(p):
        return min(math.dist(p, w) for w in walked) < 0.5

    assert sum(near_walker(p) for p in points) >= 5  # the trail of their echoes is remembered ...
    kept = layer.without_people(points)
    assert not any(near_walker(p) for p in kept)  # ... and left out of what the dodge steers round
    assert sum(abs(y + 1.0) < 0.1 for _, y in kept) == sum(abs(y + 1.0) < 0.1 for _, y in points) > 0  # the wall's


def test_the_echoes_a_walker_left_beside_the_robot_are_theirs_after_their_track_is_lost():
    """Someone walks past the standing robot's side, 0.55 m off its axis, beside a wall, and on behind it, out
    of the sonars' sight: their track is forgotten 3 s later, the echoes they left beside the robot are
    remembered for 5 s. Those are still theirs - no wall for the dodge, nor for the avoider to steer by: taken
    for one, the robot stood "blocked" in the walker's beat and was walked into by the next (fenced_campus
    generated-hard-1 seed 1). The wall's echoes stay."""
    from .test_people import sonar_ranges

    wall = [((-1.0, -1.0), (8.0, -1.0))]
    layer = SonarObstacleLayer(FAN, LayerConfig())
    walked = []
    for tick in range(66):  # 6.5 s at 1.2 m/s from 3.6 m ahead
        t = 0.1 * tick
        walker = (3.6 - 1.2 * t, 0.55)
        walked.append(walker)
        layer.update(t, readings(sonar_ranges((0.0, 0.0, 0.0), wall, [(*walker, 0.25)]), t), "odom", t, Pose2D())
    assert layer.people == ()  # forgotten
    points = layer.points()

    def beside(p):  # their echoes by the robot's side
        return p[0] < 1.0 and min(math.dist(p, w) for w in walked) < 0.5

    theirs = [p for p in points if beside(p)]
    assert len(theirs) >= 10  # still remembered
    assert len(layer.without_people(np.array(theirs))) == 0  # on 75d664b: all kept, the track being forgotten
    steered_by = layer.points(leave_trails=True)
    assert not any(beside(p) for p in steered_by)
    assert sum(abs(y + 1.0) < 0.1 for _, y in steered_by) == sum(abs(y + 1.0) < 0.1 for _, y in points) > 0


def test_the_dodge_keeps_clear_of_every_walk_the_tracker_gives_for_someone():
    """Heard at one cone's edge while the robot turns, someone's echoes are explained as well by walking past
    ahead of the robot as by walking into its side (brasilia_block generated-hard-1 seed 2, 69.7 s, body frame:
    the track at (0.1, 1.6) m walking (1.28, -0.27) m/s, the walker at (-0.58, 0.83) walking (0.90, -0.73)).
    Steering by the first alone, the dodge said "clear" and the robot drove on into their side; every walk the
    tracker gives is someone to keep clear of."""
    from robomagellan.functional.trajectory.avoidance import Footprint, dodge
    from robomagellan.functional.trajectory.people import Person

    layer = SonarObstacleLayer(FAN, LayerConfig())
    layer.pose = (2.0, 1.0, math.pi / 2)  # the robot at (2, 1) facing +y
    ahead, side = ((0.1, 1.6), (1.28, -0.27)), ((-0.58, 0.83), (0.90, -0.73))

    def ground(place, velocity):  # body frame to ground frame, for that pose
        return (2.0 - place[1], 1.0 + place[0], -velocity[1], velocity[0])

    layer.people = (Person(*ground(*ahead), seen=0.0),)
    assert dodge((0.5, 0.0), layer.movers(), np.zeros((0, 2)), Footprint(), 0.05) is None  # as it was: "clear"
    layer.people = (Person(*ground(*ahead), seen=0.0, others=(ground(*side),)),)
    movers = layer.movers()
    assert [(round(m.x, 2), round(m.y, 2), round(m.vx, 2), round(m.vy, 2)) for m in movers] == [
        (0.1, 1.6, 1.28, -0.27), (-0.58, 0.83, 0.9, -0.73)]
    assert dodge((0.5, 0.0), movers, np.zeros((0, 2)), Footprint(), 0.05).action == "dodging"
