"""ConeDetector against the synthetic renderer's ground truth.

The renderer (``cone_scenes.py``) projects 3D cones and distractors; the
detector back-projects pixels. Bounds stated here are what the issues ask
(recall >= 0.95 within 10 m, no false cone on distractors) and what the
geometry allows (the distance error grows with the square of the distance).
Each failure mode the real photographs showed (issue 17) is a case: orange
behind the cone, collars, slender and squat cones, cones in a row, small
cones, a colour cast, a wrong camera mount, frames of unknown geometry.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from robomagellan.functional.vision.camera import CameraMount, PinholeCamera
from robomagellan.functional.vision.detector import ConeDetector, ConeDetectorConfig, FrameError
from robomagellan.functional.vision.training import iou_matrix
from tests.functional.vision.cone_scenes import (
    LIGHTINGS,
    RED_ORANGE,
    Cone,
    Distractor,
    Lighting,
    Scene,
    SceneCamera,
    SceneRenderer,
    random_scene,
)

FOUND = 0.5  # the vision module's default confidence for "found"
MOUNTS = (SceneCamera(mount_height=0.2, pitch=0.0), SceneCamera(mount_height=0.4, pitch=math.radians(8.0)))


def detector_for(cam: SceneCamera, **config) -> ConeDetector:
    return ConeDetector(CameraMount(height=cam.mount_height, pitch=cam.pitch), ConeDetectorConfig(**config))


def box_of(detection) -> np.ndarray:
    x, y, w, h = detection.box
    return np.array([[x, y, x + w, y + h]], np.float64)


def overlap(detection, truth) -> float:
    """Intersection over union of a detection's box with a cone's true box."""
    return float(iou_matrix(box_of(detection), np.array([truth.box]))[0, 0])


def found_cones(result):
    return [d for d in result.detections if d.confidence >= FOUND]


@pytest.fixture(scope="module")
def renderer() -> SceneRenderer:
    return SceneRenderer(seed=3)


@pytest.fixture(scope="module")
def labelled_frames(renderer):
    """Cones fully in view between 0.8 and 10 m, every lighting, both mounts, with distractors."""
    rng = np.random.default_rng(2024)
    frames = []
    for cam in MOUNTS:
        for lighting in LIGHTINGS:
            for low, high in ((0.8, 3.0), (3.0, 6.0), (6.0, 10.0)):
                for _ in range(4):
                    scene = random_scene(rng, camera=cam, lighting=lighting, distance=float(rng.uniform(low, high)),
                                         n_distractors=int(rng.integers(0, 3)))
                    frame, truth = renderer.render(scene, rng)
                    frames.append((cam, frame, truth[0]))
    return frames


def test_recall_bearing_and_distance_within_10_m(labelled_frames):
    detectors = {cam: detector_for(cam) for cam in MOUNTS}
    hits, bearing_errors, distance_errors = 0, [], {}
    for cam, frame, truth in labelled_frames:
        best = detectors[cam].detect(frame, cam.horizontal_fov).best
        if best is None or best.confidence < FOUND:
            continue
        bearing_error = abs(best.bearing - truth.bearing)
        relative = abs(best.distance - truth.distance) / truth.distance
        assert bearing_error < math.radians(2.0), "a confident detection that is not the cone"
        hits += 1
        bearing_errors.append(bearing_error)
        distance_errors.setdefault(truth.distance <= 6.0, []).append(relative)
    assert hits / len(labelled_frames) >= 0.95
    assert np.percentile(bearing_errors, 95) < math.radians(0.5)
    near, far = np.array(distance_errors[True]), np.array(distance_errors[False])
    assert np.median(near) < 0.05 and np.percentile(near, 95) < 0.12  # within 6 m
    assert np.median(far) < 0.08 and np.percentile(far, 95) < 0.30  # 6-10 m: a 12-pixel cone


def test_false_cones_on_frames_of_orange_distractors_are_as_rare_as_the_goal_on_real_photos(renderer):
    """Issue 17's bar for cone-free photos: at most 0.05 false cones a frame. (One of these 70 frames, a pole
    standing in front of a ball, cut by the top of the frame, reads as a cone.)"""
    rng = np.random.default_rng(99)
    false_cones, frames = [], 0
    for cam in MOUNTS:
        detector = detector_for(cam)
        for lighting in LIGHTINGS:
            for _ in range(5):
                scene = random_scene(rng, camera=cam, lighting=lighting, distance=None, n_distractors=3)
                frame, _ = renderer.render(scene, rng)
                frames += 1
                false_cones += [(lighting.name, [d.kind for d in scene.distractors], d)
                                for d in detector.detect(frame, cam.horizontal_fov).detections if d.confidence >= FOUND]
    assert len(false_cones) <= 0.05 * frames, false_cones


@pytest.mark.parametrize("kind", ["box", "ball", "inverted_cone", "pole", "bar", "patch", "sign"])
def test_each_distractor_shape_alone_is_rejected_up_close_and_far(renderer, kind):
    cam = MOUNTS[0]
    detector = detector_for(cam)
    rng = np.random.default_rng(5)
    for distance in (2.0, 5.0, 9.0):
        scene = Scene(cam, Lighting(), "grass", (), (Distractor(kind, 0.1, distance, size=0.45, lift=0.8),))
        frame, _ = renderer.render(scene, rng)
        result = detector.detect(frame, cam.horizontal_fov, trace=True)
        assert all(d.confidence < FOUND for d in result.detections), (kind, distance, result.trace.candidates)


def test_a_cone_shaped_sign_on_a_pole_is_rejected_because_it_stands_on_nothing(renderer):
    cam = MOUNTS[0]
    scene = Scene(cam, Lighting(), "grass", (), (Distractor("sign", 0.0, 4.0, size=0.45, lift=0.8),))
    frame, _ = renderer.render(scene, np.random.default_rng(0))
    result = detector_for(cam).detect(frame, cam.horizontal_fov, trace=True)
    assert result.detections == ()
    sign = max(result.trace.candidates, key=lambda c: c.score)
    assert sign.score > 0.5  # its silhouette is a cone's ...
    assert "not on the ground" in sign.verdict  # ... its place is not
    # with no mount to say where the ground is, the same frame shows a cone, and says the geometry is unknown
    unknown = ConeDetector(None).detect(frame, cam.horizontal_fov)
    assert unknown.geometry == "unknown" and unknown.best is not None and unknown.best.distance is None


def test_a_red_orange_cone_across_the_hue_wrap_is_found(renderer):
    """RED_ORANGE has a hue of about 356 degrees: OpenCV's 178, on the far side of 0."""
    cam = MOUNTS[0]
    rng = np.random.default_rng(1)
    scene = Scene(cam, Lighting(noise_sigma=1.0), "grass", (Cone(0.15, 4.0, colour=RED_ORANGE),), ())
    frame, truth = renderer.render(scene, rng)
    best = detector_for(cam).detect(frame, cam.horizontal_fov).best
    assert best is not None and best.confidence >= FOUND
    assert best.bearing == pytest.approx(truth[0].bearing, abs=math.radians(0.5))
    assert best.distance == pytest.approx(4.0, rel=0.05)


def test_a_flat_red_triangle_with_opencv_hue_179_is_found():
    cam = PinholeCamera(320, 240, math.radians(62.0), CameraMount(height=0.2))
    frame = np.full((240, 320, 3), (90, 110, 70), np.uint8)
    frame[:120] = (150, 180, 220)
    # a 4 m cone seen from 0.2 m: base row 14 px below the horizon, 31 px tall
    base_y, tip_y = 120 + 13, 120 + 13 - 31
    cv2.fillConvexPoly(frame, np.array([[160, tip_y], [151, base_y], [169, base_y]], np.int32), (255, 0, 6))
    hsv = cv2.cvtColor(frame[base_y - 3:base_y - 2, 160:161], cv2.COLOR_RGB2HSV)
    assert hsv[0, 0, 0] == 179
    best = ConeDetector(cam.mount).detect(frame, cam.horizontal_fov).best
    assert best is not None and best.confidence >= FOUND
    assert abs(best.bearing) < math.radians(1.0)


def test_a_cone_too_close_to_fit_the_frame_is_reported_truncated_and_near(renderer):
    cam = MOUNTS[0]
    detector = detector_for(cam)
    rng = np.random.default_rng(0)
    for distance in (0.3, 0.45):
        frame, truth = renderer.render(Scene(cam, Lighting(), "grass", (Cone(0.05, distance),), ()), rng)
        assert not truth[0].fully_visible
        best = detector.detect(frame, cam.horizontal_fov).best
        assert best is not None and best.truncated
        # the bound the frame's edges give: nearer than a whole cone would fit
        assert distance < best.distance < 0.7
        assert best.bearing == pytest.approx(0.05, abs=math.radians(2.0))


def test_a_cone_half_below_the_frame_uses_its_tip(renderer):
    cam = MOUNTS[1]  # 0.4 m high, looking 8 degrees down: the base leaves the frame first
    rng = np.random.default_rng(0)
    frame, truth = renderer.render(Scene(cam, Lighting(), "dirt", (Cone(-0.1, 0.5),), ()), rng)
    assert not truth[0].fully_visible
    best = detector_for(cam).detect(frame, cam.horizontal_fov).best
    assert best is not None and best.truncated
    assert best.distance == pytest.approx(0.5, rel=0.15)


def test_the_same_detector_serves_two_resolutions(renderer):
    rng = np.random.default_rng(4)
    detector = ConeDetector(CameraMount(height=0.2))
    for width, height in ((320, 240), (640, 480), (320, 240)):
        cam = SceneCamera(width=width, height=height)
        frame, truth = renderer.render(Scene(cam, Lighting(), "grass", (Cone(-0.2, 5.0),), ()), rng)
        best = detector.detect(frame, cam.horizontal_fov).best
        assert best is not None and best.distance == pytest.approx(5.0, rel=0.08)
        assert best.bearing == pytest.approx(-0.2, abs=math.radians(0.5))


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (np.zeros((240, 320), np.uint8), "expected height x width x 3"),
        (np.zeros((240, 320, 4), np.uint8), "expected height x width x 3"),
        (np.zeros((240, 320, 3), np.float32), "dtype float32, expected uint8"),
        (np.zeros((8, 8, 3), np.uint8), "8x8 pixels"),
        ([[1, 2, 3]], "is a list"),
    ],
)
def test_frames_it_cannot_read_raise_a_clear_error(frame, message):
    with pytest.raises(FrameError, match=message):
        ConeDetector().detect(frame, math.radians(62.0))


@pytest.mark.parametrize("fov", [math.nan, 0.0, -1.0, math.radians(179.0)])
def test_a_bad_field_of_view_raises_a_clear_error(fov):
    with pytest.raises(FrameError, match="field of view"):
        ConeDetector().detect(np.zeros((240, 320, 3), np.uint8), fov)


@pytest.mark.parametrize(
    "fill",
    ["black", "white", "orange", "noise", "orange noise"],
)
def test_degenerate_frames_give_no_cone_and_no_crash(fill):
    rng = np.random.default_rng(0)
    frame = {
        "black": lambda: np.zeros((240, 320, 3), np.uint8),
        "white": lambda: np.full((240, 320, 3), 255, np.uint8),
        "orange": lambda: np.full((240, 320, 3), (226, 83, 3), np.uint8),
        "noise": lambda: rng.integers(0, 256, (240, 320, 3), dtype=np.uint8),
        "orange noise": lambda: np.clip(rng.normal((226, 83, 3), 40.0, (240, 320, 3)), 0, 255).astype(np.uint8),
    }[fill]()
    result = ConeDetector().detect(frame, math.radians(62.0), trace=True)
    assert all(d.confidence < FOUND for d in result.detections)


def test_a_non_contiguous_view_is_read_like_a_copy(renderer):
    cam = MOUNTS[0]
    frame, _ = renderer.render(Scene(cam, Lighting(), "grass", (Cone(0.1, 3.0),), ()), np.random.default_rng(0))
    wide = np.zeros((240, 640, 3), np.uint8)
    wide[:, ::2] = frame
    view = wide[:, ::2]
    assert not view.flags.c_contiguous
    a = detector_for(cam).detect(view, cam.horizontal_fov).best
    b = detector_for(cam).detect(frame.copy(), cam.horizontal_fov).best
    assert a == b and a is not None


def test_the_trace_says_what_happened_to_each_candidate(renderer):
    cam = MOUNTS[0]
    scene = Scene(cam, Lighting(), "grass", (Cone(-0.3, 3.0),),
                  (Distractor("box", 0.25, 3.0, size=0.4), Distractor("inverted_cone", 0.05, 4.0, size=0.5)))
    frame, truth = renderer.render(scene, np.random.default_rng(0))
    result = detector_for(cam).detect(frame, cam.horizontal_fov, trace=True)
    assert len(result.detections) == 1 and result.best.bearing == pytest.approx(-0.3, abs=0.01)
    verdicts = {c.verdict for c in result.trace.candidates}
    assert "cone" in verdicts and "not a cone" in verdicts
    kept = [c for c in result.trace.candidates if c.verdict == "cone"]
    assert [c.box for c in kept] == [result.best.box]
    # the box and the other candidates of the cone itself are said to be that cone; the box and the
    # inverted cone are not cones
    x, y, w, h = result.best.box
    others = [c for c in result.trace.candidates if c.verdict != "cone"]
    assert all(c.confidence < FOUND or iou_matrix(np.array([[*c.box[:2], c.box[0] + c.box[2], c.box[1] + c.box[3]]]),
                                                    np.array([[x, y, x + w, y + h]]))[0, 0] > 0.3 for c in others)
    assert result.trace.colour.shape == (240, 320) and result.trace.colour.max() > 200
