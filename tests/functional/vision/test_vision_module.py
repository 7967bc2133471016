"""The vision module on the bus: /camera/image in, /cone out, and the controller's questions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robomagellan.executive import topics
from robomagellan.functional.vision.module import VisionModule
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import ConeDetection, Diagnostic, Image, Level, Odometry, Pose2D
from robomagellan.runtime.module import ModuleStatus
from tests.functional.vision.cone_scenes import Cone, Lighting, Scene, SceneCamera, SceneRenderer

CAM = SceneCamera(mount_height=0.2, pitch=math.radians(5.0))
FOV = CAM.horizontal_fov


@pytest.fixture(scope="module")
def frames():
    """A frame with a cone 4 m away, 0.2 rad to the left, and one with no cone."""
    renderer = SceneRenderer(seed=1)
    rng = np.random.default_rng(0)
    cone, truth = renderer.render(Scene(CAM, Lighting(), "grass", (Cone(0.2, 4.0),), ()), rng)
    empty, _ = renderer.render(Scene(CAM, Lighting(), "grass", (), ()), rng)
    return {"cone": cone, "empty": empty, "cone_box": truth[0].box}


def vision_runtime(*, on_demand: bool = False, **params):
    """A vision module on a bare runtime; unless ``on_demand``, someone listens to /cone from the start (as
    the approach or a viewer would), so it processes every frame."""
    rt = Runtime(seed=1)
    vision = rt.add_module(VisionModule, **{"camera_height": CAM.mount_height, "camera_pitch": 5.0, **params})
    if not on_demand:
        rt.bus.listen(topics.CONE, ConeDetection, lambda _: None)
    return rt, vision


async def play(rt, images, rate=15.0):
    """Publish ``images`` (arrays or Image messages) on /camera/image at ``rate``, stamped when sent."""
    camera = rt.bus.advertise(topics.CAMERA_IMAGE, Image)
    for item in images:
        now = rt.clock.now()
        msg = item if isinstance(item, Image) else Image(data=item, horizontal_fov=FOV, stamp=now)
        camera.publish(msg)
        await rt.clock.sleep(1.0 / rate)


def test_every_frame_gives_a_cone_message_stamped_with_the_frame_time(frames):
    rt, vision = vision_runtime(latency=0.05)

    async def main(rt):
        cones = rt.bus.subscribe(topics.CONE, ConeDetection, maxlen=100)
        await play(rt, [frames["cone"]] * 3 + [frames["empty"]] * 2)
        await rt.clock.sleep(0.2)
        latest = rt.bus.latest(topics.CONE)
        return cones.drain(), (latest.received, latest.age)

    cones, (received, age) = rt.run(main)
    assert [c.found for c in cones] == [True, True, True, False, False]
    assert [c.stamp for c in cones] == pytest.approx([k / 15.0 for k in range(5)])
    for c in cones[:3]:
        assert c.bearing == pytest.approx(0.2, abs=0.01)
        assert c.distance == pytest.approx(4.0, rel=0.06)
        assert 0.5 <= c.confidence <= 1.0
    # the detection is published the processing latency after the frame
    assert received == pytest.approx(4 / 15.0 + 0.05)
    # its age counts from its frame (at 4/15 s), not from its publication: asked at 5/15 + 0.2 s
    assert age == pytest.approx(5 / 15.0 + 0.2 - 4 / 15.0)
    # where the cone is in the frame, for drawing it: the rendered silhouette's box, to a pixel or two
    x0, y0, x1, y1 = frames["cone_box"]
    x, y, w, h = cones[0].box
    assert (x, y, x + w - 1, y + h - 1) == pytest.approx((x0, y0, x1, y1), abs=2.0)
    assert all(c.box is None for c in cones[3:])


def test_unreadable_frames_give_not_found_and_one_diagnostic_and_the_module_goes_on(frames):
    rt, vision = vision_runtime()
    bad = [
        np.zeros((240, 320), np.uint8),
        np.zeros((240, 320, 3), np.float32),
        Image(data=frames["cone"], horizontal_fov=math.nan),
        np.zeros((240, 320), np.uint8),
    ]

    async def main(rt):
        cones = rt.bus.subscribe(topics.CONE, ConeDetection, maxlen=100)
        diags = rt.bus.subscribe(topics.DIAGNOSTICS, Diagnostic, maxlen=100)
        await play(rt, bad + [frames["cone"]])
        await rt.clock.sleep(0.2)
        return cones.drain(), [d for d in diags.drain() if d.name == "vision"]

    cones, diags = rt.run(main)
    assert [c.found for c in cones] == [False, False, False, False, True]
    assert vision.status is ModuleStatus.ENABLED
    assert vision.frames_rejected == 4
    # one warning per 5 s, saying what was wrong with the first bad frame
    assert len(diags) == 1 and diags[0].level is Level.WARN
    assert "expected height x width x 3" in diags[0].message


def test_a_detector_crash_is_reported_with_its_traceback_and_the_next_frame_is_processed(frames):
    rt, vision = vision_runtime()
    real = vision.detector.detect
    calls = []

    def flaky(frame, fov, **kw):
        calls.append(1)
        if len(calls) == 1:
            raise ZeroDivisionError("bad maths")
        return real(frame, fov, **kw)

    vision.detector.detect = flaky

    async def main(rt):
        diags = rt.bus.subscribe(topics.DIAGNOSTICS, Diagnostic, maxlen=100)
        await play(rt, [frames["cone"]] * 2)
        await rt.clock.sleep(0.2)
        return [d for d in diags.drain() if d.name == "vision"]

    diags = rt.run(main)
    assert len(diags) == 1 and diags[0].level is Level.ERROR and "ZeroDivisionError" in diags[0].detail
    assert vision.last_detection.found and vision.status is ModuleStatus.ENABLED


def test_cone_found_needs_consecutive_confident_frames_and_reading_it_clears_nothing(frames):
    rt, vision = vision_runtime(latency=0.0)
    sequence = ["cone", "cone", "empty", "cone", "cone", "cone"]

    async def main(rt):
        answers = []
        camera = rt.bus.advertise(topics.CAMERA_IMAGE, Image)
        for name in sequence:
            camera.publish(Image(data=frames[name], horizontal_fov=FOV, stamp=rt.clock.now()))
            await rt.clock.sleep(1.0 / 15.0)
            answers.append((vision.cone_found(0.5, 3), vision.cone_found(0.5, 3), vision.cone_found(0.5, 1)))
        await rt.clock.sleep(0.3)
        still = vision.cone_found(0.5, 3)  # 0.37 s after the last frame: still fresh
        await rt.clock.sleep(0.3)
        stale = vision.cone_found(0.5, 3)  # the camera stopped: no longer
        return answers, still, stale, vision.cone_found(1.01, 1)

    answers, still, stale, impossible = rt.run(main)
    #            frames:  c      c      e      c      c      c
    assert [a[0] for a in answers] == [False, False, False, False, False, True]
    assert [a[2] for a in answers] == [True, True, False, True, True, True]
    assert all(a[0] == a[1] for a in answers)  # asked twice, same answer
    assert still and not stale and not impossible


def test_a_sighting_is_placed_in_the_map_from_the_pose_at_the_frame_time(frames):
    rt, vision = vision_runtime(latency=0.05, camera_forward=0.2)

    async def main(rt):
        odom = rt.bus.advertise(topics.ODOM_FILTERED, Odometry)
        camera = rt.bus.advertise(topics.CAMERA_IMAGE, Image)
        assert vision.insert_camera_reading() is None
        assert vision.last_insert_failure == "no cone in the latest camera frame"
        # the robot drives north at 1 m/s from (10, 5), heading 90 degrees; the frame is taken at t=0.5
        for k in range(15):
            t = rt.clock.now()
            odom.publish(Odometry(pose=Pose2D(x=10.0, y=5.0 + t, theta=math.pi / 2), frame_id="map",
                                  covariance=(0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.001), stamp=t))
            if k == 10:
                camera.publish(Image(data=frames["cone"], horizontal_fov=FOV, stamp=t))
            await rt.clock.sleep(0.05)
        sighting = vision.insert_camera_reading()
        return sighting, vision.last_report

    sighting, report = rt.run(main)
    # camera 0.2 m ahead of (10, 5.5) facing north; the cone 4 m away, 0.2 rad to the left (west of north)
    truth_x = 10.0 + 4.0 * math.cos(math.pi / 2 + 0.2)
    truth_y = 5.5 + 0.2 + 4.0 * math.sin(math.pi / 2 + 0.2)
    assert sighting.stamp == pytest.approx(0.5)
    assert math.hypot(sighting.x - truth_x, sighting.y - truth_y) < 0.25
    assert 0.1 < sighting.sigma < 1.0
    assert report["cone_x"] == sighting.x and report["cone_y"] == sighting.y
    assert vision.cone_near(truth_x, truth_y, 0.5)
    assert not vision.cone_near(truth_x + 3.0, truth_y, 2.0)


def test_no_sighting_without_a_localization_estimate_near_the_frame_time(frames):
    rt, vision = vision_runtime(latency=0.0)

    async def main(rt):
        odom = rt.bus.advertise(topics.ODOM_FILTERED, Odometry)
        odom.publish(Odometry(pose=Pose2D(x=1.0, y=2.0), frame_id="map", stamp=0.0))
        await rt.clock.sleep(1.0)  # localization went silent
        await play(rt, [frames["cone"]])
        return vision.insert_camera_reading(), vision.last_insert_failure

    sighting, failure = rt.run(main)
    assert sighting is None and "no localization estimate" in failure and "/odom/filtered" in failure


def test_a_disabled_vision_module_publishes_nothing(frames):
    rt, vision = vision_runtime()

    async def main(rt):
        vision.disable()
        await play(rt, [frames["cone"]] * 3)
        return rt.bus.latest(topics.CONE)

    assert rt.run(main) is None
    assert not vision.cone_found(0.5, 1)


def test_the_pose_at_a_frame_time_is_interpolated_across_the_heading_wrap():
    rt, vision = vision_runtime()

    async def main(rt):
        odom = rt.bus.advertise(topics.ODOM_FILTERED, Odometry)
        odom.publish(Odometry(pose=Pose2D(x=0.0, y=0.0, theta=math.pi - 0.1), stamp=0.0))
        await rt.clock.sleep(0.1)
        odom.publish(Odometry(pose=Pose2D(x=1.0, y=2.0, theta=-math.pi + 0.1), stamp=0.1))
        return vision.pose_at(0.025), vision.pose_at(0.3), vision.pose_at(0.5)

    quarter, near_end, too_late = rt.run(main)
    assert (quarter.x, quarter.y) == pytest.approx((0.25, 0.5))
    assert quarter.theta == pytest.approx(math.pi - 0.05)  # through pi, not through 0
    assert (near_end.x, near_end.y) == (1.0, 2.0)  # within 0.25 s: the nearest estimate
    assert too_late is None


def test_a_wrong_camera_pitch_is_suspected_and_said(frames):
    # the frames come from a camera 5 degrees down; the module is told it is level and 0.5 m high
    rt, vision = vision_runtime(camera_height=0.5, camera_pitch=-10.0)

    async def main(rt):
        diags = rt.bus.subscribe(topics.DIAGNOSTICS, Diagnostic, maxlen=100)
        await play(rt, [frames["cone"]] * 35)
        assert not vision.cone_found(0.5, 1)
        await rt.clock.sleep(0.2)
        return [d for d in diags.drain() if d.name == "vision"]

    diags = rt.run(main)
    assert len(diags) == 1 and "is the camera mount right?" in diags[0].message
    assert "camera_height 0.50 m, camera_pitch -10.0 deg" in diags[0].message


@pytest.mark.parametrize(("robot", "height", "pitch", "forward", "top_speed"),
                         [("bruce", 0.2, 5.0, 0.2, 1.2), ("pioneer3at", 0.4, 8.0, 0.18, 0.7)])
def test_a_run_gives_vision_and_approach_the_camera_mount_of_its_robot_profile(robot, height, pitch, forward,
                                                                               top_speed):
    from robomagellan.app import robot_parameters
    from robomagellan.executive.kinematic import KinematicBackend
    from robomagellan.sim import SimBackend

    params = robot_parameters(SimBackend("fine_approach", robot).robot)
    assert params["vision"] == pytest.approx({"camera_height": height, "camera_pitch": pitch, "camera_forward": forward})
    # and the approach no faster than the robot's top speed (the profiles' wheels.max_speed)
    assert params["approach"] == pytest.approx({"camera_forward": forward, "max_speed": top_speed})
    assert robot_parameters(KinematicBackend().robot) == {}  # no robot profile: the defaults (Bruce's) hold


def test_on_demand_it_looks_only_while_asked_about_the_cone_or_listened_to(frames):
    rt, vision = vision_runtime(on_demand=True, idle_after=1.0, latency=0.0)
    seen = {}

    async def main(rt):
        await play(rt, [frames["cone"]] * 15)  # 1 s of frames, nobody asking: none processed
        seen["idle"] = (vision.frames_processed, rt.bus.has_subscribers(topics.CAMERA_IMAGE))
        seen["first answer"] = vision.cone_found(0.5, 3)  # asked: it starts looking; no frames yet
        await play(rt, [frames["cone"]] * 6)
        seen["asked"] = (vision.cone_found(0.5, 3), rt.bus.has_subscribers(topics.CAMERA_IMAGE))
        await play(rt, [frames["cone"]] * 30)  # 2 s without a question: it stops after 1 s
        seen["lapsed"] = (vision.frames_processed, rt.bus.has_subscribers(topics.CAMERA_IMAGE))
        unlisten = rt.bus.listen(topics.CONE, ConeDetection, lambda _: None)  # a listener (a viewer, say)
        await rt.clock.sleep(0.3)  # noticed within the poll period
        before = vision.frames_processed
        await play(rt, [frames["cone"]] * 5)
        seen["listened"] = vision.frames_processed - before
        unlisten()

    rt.run(main)
    assert seen["idle"] == (0, False)
    assert seen["first answer"] is False
    assert seen["asked"] == (True, True)
    processed, subscribed = seen["lapsed"]
    assert not subscribed and 6 + 13 <= processed <= 6 + 17  # ~1 s of 15 Hz frames after the last question
    assert seen["listened"] == 5
