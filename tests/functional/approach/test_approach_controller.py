"""The approach controller on a kinematic robot: centres, slows, touches, creeps, searches, stops.

Every assertion is on the world's ground truth (the robot's true pose and
speed, the moment the bumper met the cone), not on what the controller
believes.
"""

from __future__ import annotations

import math

import pytest

from robomagellan.executive import topics
from robomagellan.functional.approach.controller import ApproachConfig, ApproachController, ApproachMode
from robomagellan.functional.approach.module import ApproachModule
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import ConeDetection, Pose2D, Twist
from tests.functional.approach.kinematic_world import CameraModel, KinematicWorld

TOUCH = ApproachConfig().touch_speed  # the default the module drives the last stretch at


def approach_runtime(world: KinematicWorld, **params) -> tuple[Runtime, ApproachModule]:
    rt = Runtime(seed=world.seed)
    return rt, rt.add_module(ApproachModule, **params)


async def start(rt: Runtime, world: KinematicWorld, approach: ApproachModule, after: float = 0.3) -> None:
    """Put the world in motion, and enable the approach ``after`` seconds later (the camera has seen the cone)."""
    world.install(rt)
    await rt.clock.sleep(after)
    approach.enable()


def run_approach(world: KinematicWorld, *, until: float = 30.0, **params):
    """Run the approach module in ``world`` until it touches the cone (or ``until``); return (module, modes)."""
    rt, approach = approach_runtime(world, **params)
    modes: list[tuple[float, ApproachMode, str]] = []

    async def main(rt):
        await start(rt, world, approach)
        while rt.clock.now() < until and world.touched_at is None:
            await rt.clock.sleep(0.05)
            cmd = approach.last_command
            if cmd is not None and (not modes or modes[-1][1] is not cmd.mode):
                modes.append((rt.clock.now(), cmd.mode, cmd.reason))
        await rt.clock.sleep(0.3)

    rt.run(main)
    return approach, modes


def speed_at_distance(world: KinematicWorld, distance: float) -> float:
    """The robot's true speed when the camera was ``distance`` m from the cone."""
    for _, pose, v, _ in world.trace:
        if world.seen_from_camera(pose)[0] <= distance:
            return v
    raise AssertionError(f"never came within {distance} m")


@pytest.mark.parametrize("angle", [25.0, -25.0, 0.0])
def test_from_6_m_at_an_angle_it_centres_the_cone_slows_and_touches_it_at_touch_speed(angle):
    # the robot looks `angle` degrees away from a cone 6 m ahead: the cone is at bearing -angle, in view
    world = KinematicWorld(start=(0.0, 0.0, math.radians(angle)), cone=(6.0, 0.0), seed=3)
    approach, modes = run_approach(world)
    assert world.touched_at is not None and world.touched_at < 16.0
    assert TOUCH - 0.05 <= world.speed_at_touch <= TOUCH + 0.05
    # centred: within 3 s the bearing is under 3 degrees, and the bumper met the cone near its middle
    after_3s = next(pose for t, pose, _, _ in world.trace if t >= 3.3)
    assert abs(world.seen_from_camera(after_3s)[1]) < math.radians(3.0)
    assert abs(world.cone_in_body()[1]) < 0.05
    # slowed with distance, and never stopped short
    speeds = [speed_at_distance(world, d) for d in (4.0, 2.0, 1.5, 1.0, 0.6)]
    assert all(closer <= farther + 1e-3 for farther, closer in zip(speeds, speeds[1:])) and speeds[0] >= 0.7
    assert speeds[-1] < 0.6 * speeds[0]
    assert min(v for t, pose, v, _ in world.trace if t > 2.0 and world.touched_at and t < world.touched_at) > 0.2
    # at the touch the approach still asked to move: stopping is the controller's job (check_touch_sensor)
    assert world.command_at_touch.linear >= 0.2
    # the camera lost the cone in the last half metre: the robot crept on its estimate
    assert [m for _, m, _ in modes] == [ApproachMode.WAITING, ApproachMode.TRACKING, ApproachMode.CREEPING]


def test_a_cone_at_the_edge_of_the_view_is_turned_toward_before_driving_fast():
    world = KinematicWorld(start=(0.0, 0.0, math.radians(-28.0)), cone=(4.0, 0.0), seed=1)
    run_approach(world)
    assert world.touched_at is not None
    # while the bearing was above 20 degrees the robot stayed slow
    for _, pose, v, _ in world.trace:
        if abs(world.seen_from_camera(pose)[1]) > math.radians(20.0):
            assert v < 0.35


def test_lost_far_away_it_slows_turns_toward_the_last_bearing_then_stops():
    # the cone sits 20 degrees to the left; at t = 1.5 s the camera goes blind for good
    world = KinematicWorld(start=(0.0, 0.0, math.radians(-20.0)), cone=(6.0, 0.0), seed=2,
                           camera=CameraModel(blind=[(1.5, 99.0)], bearing_noise=0.0))
    approach, modes = run_approach(world, until=15.0, search_angle=60.0, search_time=5.0)
    assert world.touched_at is None
    lost = next(t for t, m, _ in modes if m is ApproachMode.SEARCHING)
    stopped = next(t for t, m, _ in modes if m is ApproachMode.STOPPED)
    assert 1.5 < lost < 2.2 and stopped - lost <= 5.1
    at_loss = next((pose, v) for t, pose, v, _ in world.trace if t >= lost)
    end_pose, end_v, end_w = world.trace[-1][1], world.trace[-1][2], world.trace[-1][3]
    # slowed: within 1 s of the loss the forward speed is nearly 0, and it drove less than a metre blind
    assert next(v for t, _, v, _ in world.trace if t >= lost + 1.0) < 0.1
    assert math.hypot(end_pose.x - at_loss[0].x, end_pose.y - at_loss[0].y) < 1.0
    # turned toward where the cone was (left), by the search angle at most, then stopped
    turned = math.remainder(end_pose.theta - at_loss[0].theta, math.tau)
    assert 0.0 < turned <= math.radians(66.0)  # the search angle, plus the lag of a turning robot
    assert abs(end_v) < 0.01 and abs(end_w) < 0.01
    assert "not found again" in approach.last_command.reason


def test_a_cone_seen_again_during_the_search_is_tracked_again_and_touched():
    world = KinematicWorld(start=(0.0, 0.0, math.radians(15.0)), cone=(5.0, 0.0), seed=4,
                           camera=CameraModel(blind=[(1.5, 2.5)]))
    approach, modes = run_approach(world)
    assert [m for _, m, _ in modes][:4] == [ApproachMode.WAITING, ApproachMode.TRACKING, ApproachMode.SEARCHING,
                                            ApproachMode.TRACKING]
    assert world.touched_at is not None and TOUCH - 0.05 <= world.speed_at_touch <= TOUCH + 0.05


def test_the_last_stretch_is_crept_blind_but_bounded():
    """The cone vanishes 1 m out (a tall blind zone); the creep covers the gap and touches it."""
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(5.0, 0.0), seed=5, camera=CameraModel(min_distance=0.95))
    approach, modes = run_approach(world)
    assert ApproachMode.CREEPING in [m for _, m, _ in modes]
    assert world.touched_at is not None and TOUCH - 0.05 <= world.speed_at_touch <= TOUCH + 0.05


def test_a_creep_that_finds_nothing_stops_within_its_budget():
    """The detections were wrong (the cone is not there): the blind creep ends after distance + margin."""
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(4.0, 0.0), seed=6, camera=CameraModel(min_distance=0.95))
    rt, approach = approach_runtime(world)

    async def main(rt):
        await start(rt, world, approach)
        while approach.controller.mode is not ApproachMode.CREEPING:
            assert rt.clock.now() < 20.0, "never started creeping"
            await rt.clock.sleep(0.05)
        world.cone = (40.0, 0.0)  # the cone "disappears": nothing to touch
        creep_start = world.pose
        estimate = approach.last_command.target_distance
        while approach.controller.mode is ApproachMode.CREEPING and rt.clock.now() < 30.0:
            await rt.clock.sleep(0.05)
        await rt.clock.sleep(0.5)
        return creep_start, estimate, world.pose, approach.last_command

    creep_start, estimate, end, last = rt.run(main)
    travelled = math.hypot(end.x - creep_start.x, end.y - creep_start.y)
    assert estimate + 0.3 <= travelled <= estimate + 0.4 + 0.1
    assert last.mode is ApproachMode.STOPPED and last.linear == 0.0 and "without touching" in last.reason


def test_when_cone_messages_stop_altogether_it_stops_at_once():
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(6.0, 0.0), seed=7, camera=CameraModel(dies_at=2.0))
    approach, _ = run_approach(world, until=6.0)
    cmds = [(t, v) for t, _, v, _ in world.trace]
    moving_at_2_3 = next(v for t, v in cmds if t >= 2.3)
    assert moving_at_2_3 > 0.5
    # the last /cone arrived at about 1.93 + 0.05 s: the command is zero from 0.5 s later,
    # and with the robot's 0.1 s lag it is nearly still by 3 s
    assert next(v for t, v in cmds if t >= 3.0) < 0.05
    assert approach.last_command.mode is ApproachMode.STOPPED
    assert "no /cone message" in approach.last_command.reason


def test_without_odometry_it_dead_reckons_and_still_touches():
    world = KinematicWorld(start=(0.0, 0.0, math.radians(10.0)), cone=(5.0, 0.0), seed=8, publish_odom=False)
    run_approach(world)
    assert world.touched_at is not None and TOUCH - 0.05 <= world.speed_at_touch <= TOUCH + 0.05


def test_if_nobody_disables_it_it_stops_pushing_after_the_push_timeout():
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(3.0, 0.0), seed=9)
    rt, approach = approach_runtime(world)

    async def main(rt):
        await start(rt, world, approach)
        while world.touched_at is None:
            assert rt.clock.now() < 20.0, "never touched"
            await rt.clock.sleep(0.05)
        touched = rt.clock.now()
        await rt.clock.sleep(2.0)
        pushing = approach.last_command.linear
        await rt.clock.sleep(1.5)
        return touched, pushing, approach.last_command

    touched, pushing, last = rt.run(main)
    assert pushing >= 0.2  # still pushing 2 s after the touch (the behaviour should have stopped it)
    assert last.linear == 0.0 and "bumper pressed" in last.reason


def test_disabling_publishes_one_zero_and_then_nothing():
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(6.0, 0.0), seed=10)
    rt, approach = approach_runtime(world)

    async def main(rt):
        await start(rt, world, approach, after=0.0)
        await rt.clock.sleep(1.0)
        commands = rt.bus.subscribe(topics.cmd_vel_source("approach"), Twist, maxlen=100)
        approach.disable()
        await rt.clock.sleep(1.0)
        return commands.drain(), world.linear

    commands, speed = rt.run(main)
    assert [(c.linear, c.angular) for c in commands] == [(0.0, 0.0)]
    assert speed < 0.05


# The pure controller ------------------------------------------------------------


def test_the_speed_profile_falls_with_distance_to_touch_speed_and_respects_the_braking_limit():
    config = ApproachConfig(max_speed=1.0, touch_speed=0.25, slow_distance=3.0, touch_distance=0.8, deceleration=0.3)
    ctl = ApproachController(config)
    distances = [0.0, 0.4, 0.8, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0]
    speeds = [ctl.speed_for(d) for d in distances]
    assert speeds == sorted(speeds)
    assert speeds[0] == speeds[2] == pytest.approx(0.25)
    assert speeds[-1] == pytest.approx(1.0)
    for d, v in zip(distances, speeds):  # from any point it can brake to touch speed at <= 0.3 m/s^2
        assert v * v - 0.25 ** 2 <= 2 * 0.3 * max(0.0, d - 0.8) + 1e-9


def test_detections_below_the_confidence_threshold_are_ignored():
    ctl = ApproachController(ApproachConfig(min_confidence=0.6, reacquire_frames=1))
    pose = Pose2D()
    weak = ConeDetection(found=True, bearing=0.1, distance=3.0, confidence=0.55, stamp=0.0)
    cmd = ctl.update(0.05, weak, 0.05, pose)
    assert cmd.mode is ApproachMode.WAITING and cmd.linear == 0.0
    strong = ConeDetection(found=True, bearing=0.1, distance=3.0, confidence=0.7, stamp=0.1)
    cmd = ctl.update(0.15, strong, 0.15, pose)
    assert cmd.mode is ApproachMode.TRACKING and cmd.angular > 0.0
    assert cmd.target_distance == pytest.approx(3.0, abs=0.01)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_cone_glimpsed_once_as_the_approach_starts_and_then_out_of_view_is_turned_back_to(side):
    # seed 7 of fine_approach: the route follower was still turning when the cone was seen; one frame with the
    # cone (not enough to confirm it), then frames without it: the approach turns toward it, and tracks it
    ctl = ApproachController(ApproachConfig(reacquire_frames=2))
    glimpse = ConeDetection(found=True, bearing=side * 0.4, distance=5.5, confidence=1.0, stamp=0.0)
    cmd = ctl.update(0.05, glimpse, 0.05, Pose2D())
    assert cmd.mode is ApproachMode.WAITING
    t, theta = 0.05, -side * 0.6  # the robot turned on: the cone left the frame
    for _ in range(10):
        t += 0.05
        cmd = ctl.update(t, ConeDetection(found=False, stamp=t - 0.05), t, Pose2D(theta=theta))
    assert cmd.mode is ApproachMode.SEARCHING and cmd.angular * side > 0.0 and cmd.linear == 0.0
    t += 0.05  # turned back toward it: the frames below are taken from here
    cmd = ctl.update(t, ConeDetection(found=False, stamp=t - 0.05), t, Pose2D(theta=side * 0.3))
    for k in range(2):  # back in view, twice
        t += 0.05
        seen = ConeDetection(found=True, bearing=side * 0.1, distance=5.4, confidence=1.0, stamp=t - 0.05)
        cmd = ctl.update(t, seen, t, Pose2D(theta=side * 0.3))
    assert cmd.mode is ApproachMode.TRACKING


def test_no_cone_at_all_after_enabling_stops_after_the_search_time_instead_of_waiting_for_ever():
    config = ApproachConfig(search_time=6.0)
    ctl = ApproachController(config)
    t = 10.0  # enabled late in a run: the wait is counted from the first update
    while t < 15.9:
        cmd = ctl.update(t, ConeDetection(found=False, stamp=t - 0.05), t, Pose2D())
        assert cmd.mode is ApproachMode.WAITING and cmd.linear == cmd.angular == 0.0
        t += 0.1
    t += 0.2
    cmd = ctl.update(t, ConeDetection(found=False, stamp=t - 0.05), t, Pose2D())
    assert cmd.mode is ApproachMode.STOPPED and "no cone seen in 6 s" in cmd.reason


def test_it_takes_over_a_moving_robot_without_braking_while_the_first_sighting_is_confirmed():
    # the route follower brought the robot here at 1 m/s; one detection so far (two confirm it)
    ctl = ApproachController(ApproachConfig(reacquire_frames=2, acceleration=1.0))
    seen = ConeDetection(found=True, bearing=0.1, distance=5.0, confidence=1.0, stamp=0.0)
    cmd = ctl.update(0.05, seen, 0.05, Pose2D(), speed=1.0)
    assert cmd.mode is ApproachMode.WAITING
    assert cmd.linear == pytest.approx(1.0) and cmd.angular > 0.0  # toward it, at the speed it had, no faster
    cmd = ctl.update(0.1, ConeDetection(found=True, bearing=0.1, distance=4.95, confidence=1.0, stamp=0.05), 0.1,
                     Pose2D(x=0.05), speed=1.0)
    assert cmd.mode is ApproachMode.TRACKING
    assert cmd.linear == pytest.approx(1.0 + 1.0 * 0.05)  # speeding up from there, at the acceleration limit
    # nothing seen at all: it slows down at the search deceleration rather than stopping dead
    ctl = ApproachController(ApproachConfig(search_deceleration=1.5))
    cmd = ctl.update(0.05, ConeDetection(found=False, stamp=0.0), 0.05, Pose2D(), speed=1.0)
    assert cmd.mode is ApproachMode.WAITING and cmd.linear == pytest.approx(1.0)
    cmd = ctl.update(0.15, ConeDetection(found=False, stamp=0.1), 0.15, Pose2D(x=0.1), speed=0.9)
    assert cmd.linear == pytest.approx(1.0 - 1.5 * 0.1)


def test_the_sighting_that_started_the_approach_is_turned_toward_not_waited_for():
    # the behaviour's search saw the cone (26 degrees to the left) and enabled the approach 0.1 s later; the
    # camera sees nothing after that sighting: the approach turns toward it (real_conditions seed 0: reset on
    # enable, it forgot the sighting and stood still for its whole 6 s search time, five times)
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(4.0, 2.0), seed=3,
                           camera=CameraModel(blind=[(0.25, 99.0)], bearing_noise=0.0))
    rt, approach = approach_runtime(world, search_time=5.0)
    modes = []

    async def main(rt):
        await start(rt, world, approach, after=0.35)
        while rt.clock.now() < 3.0:
            await rt.clock.sleep(0.05)
            modes.append(approach.last_command.mode)

    rt.run(main)
    assert ApproachMode.SEARCHING in modes
    turned = next(pose.theta for t, pose, _, _ in world.trace if t >= 2.0)
    assert turned > 0.3  # toward the cone (left), not standing still


def test_a_false_cone_the_approach_started_from_gives_way_to_the_cone_seen_instead():
    # real_conditions seed 0: the behaviour switched to the approach on a false cone 1.4 m off at the frame's
    # right edge (a brick wall's end), seen for half a second; from then on the camera sees the real cone,
    # 3 m ahead. The false one, within 2.5 m, locked the target: every frame of the real cone was "another
    # cone, farther away", and the search turned toward the false one until the cone left the view
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(3.2, 0.0), seed=8,
                           camera=CameraModel(phantoms=[(1.45, -0.75, 0.0, 0.6)], bearing_noise=0.0))
    approach, modes = run_approach(world, until=12.0)
    assert world.touched_at is not None and world.touched_at < 8.0
    # it turned toward the false cone while it was seen there, not round past it looking for it
    assert min(pose.theta for _, pose, _, _ in world.trace) > math.radians(-30.0)


def test_a_far_cone_seen_while_creeping_onto_a_near_one_does_not_take_the_target():
    # the bonus cone left the bottom of the frame 0.9 m out; the camera then sees the next cone 6 m behind it:
    # the creep goes on to touch the near one
    world = KinematicWorld(start=(0.0, 0.0, 0.0), cone=(3.0, 0.0), seed=9,
                           camera=CameraModel(min_distance=0.9, phantoms=[(9.0, 0.3, 0.0, 99.0)]))
    world.camera.phantoms = []  # seen only once the cone itself has gone below the frame: set below

    rt, approach = approach_runtime(world)
    modes = []

    async def main(rt):
        await start(rt, world, approach)
        while rt.clock.now() < 12.0 and world.touched_at is None:
            await rt.clock.sleep(0.05)
            if approach.last_command.mode is ApproachMode.CREEPING and not world.camera.phantoms:
                world.camera.phantoms = [(9.0, 0.3, rt.clock.now(), 99.0)]
            modes.append(approach.last_command.mode)

    rt.run(main)
    assert ApproachMode.CREEPING in modes and world.touched_at is not None
