"""ConeDetector on the simulator's camera frames, against the simulator's ground truth.

Frames of the ``fine_approach`` and ``distractors`` courses (an orange bin, a
construction fence, a sign on a pole, a person in an orange shirt) for both
robot profiles' cameras, under six lights. Bounds: recall >= 0.95 within
10 m, no false cone on frames of the orange things, and the bearing and
distance errors below. The distance bound is looser than on the synthetic
frames: the simulator draws its cones about a pixel taller than its own
geometry (OpenCV fills both boundary pixel centres and anti-aliases around
them), which reads as a cone up to 10 % nearer at 10 m.

Known limit, measured and not hidden: a cone that overlaps an orange thing
in the image is one blob of neither shape and is often missed - but never
reported elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robomagellan.functional.vision.camera import CameraMount
from robomagellan.functional.vision.detector import ConeDetector
from robomagellan.sim.camera import CameraRenderer
from robomagellan.sim.course import load_course
from robomagellan.robot import load_robot
from robomagellan.sim.world import World
from tests.functional.vision.sim_frames import LIGHTS, SimFrames
from tests.sim.simkit import write_course

FOUND = 0.5


def detector_for(frames: SimFrames) -> ConeDetector:
    cam = frames.camera
    return ConeDetector(CameraMount(height=cam.height, pitch=cam.pitch, forward=cam.mount.x))


def found(detector: ConeDetector, view):
    best = detector.detect(view.frame, view.horizontal_fov).best
    return best if best is not None and best.confidence >= FOUND else None


@pytest.fixture(scope="module")
def cone_views():
    rng = np.random.default_rng(11)
    views = []
    for course, robot in (("fine_approach", "bruce"), ("fine_approach", "pioneer3at"), ("distractors", "bruce")):
        frames = SimFrames(course, robot)
        detector = detector_for(frames)
        for light in LIGHTS:
            views += [(detector, v) for v in frames.cone_views(8, rng, (0.8, 10.0), light)]
    return views


def test_recall_bearing_and_distance_on_simulator_frames_within_10_m(cone_views):
    clear = [(d, v) for d, v in cone_views if v.cone_fully_visible and not v.cone_overlaps_orange]
    assert len(clear) >= 100
    hits, bearing_errors, distance_errors = 0, [], []
    for detector, view in clear:
        best = found(detector, view)
        if best is None:
            continue
        assert abs(best.bearing - view.cone.bearing) < math.radians(2.0), "a confident detection that is not the cone"
        hits += 1
        bearing_errors.append(abs(best.bearing - view.cone.bearing))
        distance_errors.append(abs(best.distance - view.cone.distance) / view.cone.distance)
    assert hits / len(clear) >= 0.95
    assert np.percentile(bearing_errors, 95) < math.radians(0.5)
    assert np.median(distance_errors) < 0.08 and np.percentile(distance_errors, 95) < 0.16


def test_a_cone_overlapping_an_orange_thing_may_be_missed_but_nothing_else_is_reported(cone_views):
    overlapping = [(d, v) for d, v in cone_views if v.cone_fully_visible and v.cone_overlaps_orange]
    assert overlapping  # the distractors course puts the cone near the bin and the fence
    for detector, view in overlapping:
        best = found(detector, view)
        assert best is None or abs(best.bearing - view.cone.bearing) < math.radians(2.0)


def test_no_false_cone_on_simulator_frames_of_orange_things():
    rng = np.random.default_rng(12)
    frames = SimFrames("distractors", "bruce")
    detector = detector_for(frames)
    false_cones = []
    kinds = set()
    for light in LIGHTS:
        for view in frames.distractor_views(8, rng, light):
            kinds.update(o.kind for o in view.orange_things)
            if found(detector, view) is not None:
                false_cones.append((light, [o.name for o in view.orange_things]))
    assert kinds == {"obstacle", "person", "banner"}
    assert false_cones == []


@pytest.mark.parametrize("distance", [0.8, 1.5, 3.0, 4.0, 5.0])
def test_a_cone_with_a_white_collar_is_one_cone_up_to_5_m(tmp_path, distance):
    """The collar cuts the silhouette in two: a tip that stands on nothing, and a body with a wide top.

    From 5.5 to 7.5 m it is found in about half the frames, farther not at all: the tip is then a
    few pixels whose shape cannot be told from noise.
    """
    course = write_course(tmp_path, "start: {x: 5.0, y: 10.0, heading: 90}\n"
                                    "cones:\n  - {name: final, x: 30.0, y: 10.0, final: true, collar: true}\n")
    profile = load_robot("bruce")
    world = World(load_course(course), profile)
    renderer = CameraRenderer(load_course(course), profile.camera, rng=np.random.default_rng(0))
    cam = profile.camera
    detector = ConeDetector(CameraMount(height=cam.height, pitch=cam.pitch, forward=cam.mount.x))
    for bearing in (-0.3, 0.0, 0.3):
        robot = (30.0 - distance * math.cos(bearing) - cam.mount.x, 10.0 - distance * math.sin(bearing), bearing)
        frame, truth = renderer.render(robot, world.cones, world.movers)
        result = detector.detect(frame, cam.hfov, trace=True)
        assert any(c.box[3] < 0.6 * result.best.box[3] for c in result.trace.candidates)  # the pieces were there
        assert result.best.confidence >= FOUND
        assert result.best.distance == pytest.approx(truth.cones[0].distance, rel=0.12)
        assert result.best.bearing == pytest.approx(truth.cones[0].bearing, abs=math.radians(0.5))


def test_a_cone_too_near_to_be_seen_whole_is_never_read_as_farther_than_it_is():
    """In the last half metre of an approach the cone fills the frame, cut off at its top and bottom: its
    distance can only come from the frame's bottom row (0.5 m: the ground seen there, and the half base
    behind it), never from its height. A box refined from the cut-off cone a few rows under the frame's
    top said the cone ended there, and read 0.76 m at 0.38 m: the camera approach sped back up to 0.47 m/s
    and pushed the cone 0.15 m (the crate test of tests/mission/test_unseen_courses.py)."""
    frames = SimFrames("fine_approach", "bruce")
    detector = detector_for(frames)
    target = frames.world.cones[0].position
    readings = []
    for light in ("noon", "warm", "dusk"):
        for distance in np.arange(0.28, 0.44, 0.02):
            for bearing in (-0.1, 0.0, 0.1):
                view = frames.view(target, float(distance), bearing, 0.3, frames.light(light))
                assert view.cone is not None and not view.cone_fully_visible
                readings += [(d.distance, view.cone.distance) for d in
                             detector.detect(view.frame, view.horizontal_fov).detections if d.confidence >= FOUND]
    assert len(readings) >= 30  # mostly seen
    assert max(read - truth for read, truth in readings) < 0.25
