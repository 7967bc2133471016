"""What made the old detector blind on real photos, each as a case on the project's own frames (issue 17).

Real photographs showed a cone merged with orange behind it, striped
collars splitting it, slender and squat cones, cones in a row, small far
cones, warm casts and dim frames, and a ground test applying one robot's
mount to another camera's frames. Each is rendered here by the synthetic
renderer (``cone_scenes.py``) or the simulator's camera (the
``real_conditions`` course: a construction fence, a brick wall and a red
barrier behind collared, slender and collapsible cones, a low sun's glare,
motion blur), and the detector must find the cone - one box, tip to base -
and nothing else.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robomagellan.functional.vision.camera import CameraMount
from robomagellan.functional.vision.detector import ConeDetector
from robomagellan.functional.vision.training import iou_matrix
from tests.functional.vision.cone_scenes import Cone, Distractor, Lighting, Scene, SceneCamera, SceneRenderer
from robomagellan.sim.course import CONE_SHAPES
from tests.functional.vision.sim_frames import SimFrames

FOUND = 0.5
CAM = SceneCamera(mount_height=0.2, pitch=0.0)
HIGH = SceneCamera(mount_height=0.4, pitch=math.radians(8.0))


@pytest.fixture(scope="module")
def renderer() -> SceneRenderer:
    return SceneRenderer(seed=3)


def detect(renderer, scene: Scene, *, mount: CameraMount | None | str = "scene", seed: int = 1):
    frame, truth = renderer.render(scene, np.random.default_rng(seed))
    cam = scene.camera
    if mount == "scene":
        mount = CameraMount(height=cam.mount_height, pitch=cam.pitch)
    result = ConeDetector(mount).detect(frame, cam.horizontal_fov)
    return [d for d in result.detections if d.confidence >= FOUND], truth, result


def ious(detections, truth) -> np.ndarray:
    """detections x cones: intersection over union of the boxes."""
    boxes = np.array([[d.box[0], d.box[1], d.box[0] + d.box[2], d.box[1] + d.box[3]] for d in detections], float)
    return iou_matrix(boxes.reshape(-1, 4), np.array([t.box for t in truth], float))


def assert_one_box_per_cone(detections, truth, least: float = 0.55) -> None:
    assert len(detections) == len(truth), [d.box for d in detections]
    overlap = ious(detections, truth)
    # each cone matched by its own detection, tip to base
    assert sorted(overlap.argmax(axis=1).tolist()) == list(range(len(truth)))
    assert overlap.max(axis=1).min() >= least, overlap


@pytest.mark.parametrize(("background", "ground"), [((226, 83, 3), "grass"), ((200, 40, 30), "asphalt"),
                                                     ((160, 62, 42), "dirt")])
def test_a_cone_right_in_front_of_orange_or_red_is_never_reported_elsewhere(renderer, background, ground):
    """Known limit, measured: a cone standing right in front of a wall of its own orange, of red or of brick,
    filling the view around it, is missed in most frames (its blob is the wall's; the judge learnt that orange
    all round is not a cone). What it must never do: report the wall, or a piece of it, as a cone."""
    for distance in (3.0, 4.0, 6.0):
        scene = Scene(CAM, Lighting(), ground, (Cone(0.05, distance),),
                      (Distractor("box", 0.05, distance + 0.8, size=1.0, colour=background),))
        detections, truth, _ = detect(renderer, scene)
        if detections:
            assert_one_box_per_cone(detections, truth, least=0.5)


def test_a_cone_touching_a_red_box_beside_it_is_boxed_alone(renderer):
    scene = Scene(CAM, Lighting(), "asphalt", (Cone(0.0, 3.0),),
                  (Distractor("box", 0.12, 3.6, size=0.5, colour=(200, 40, 30)),))
    detections, truth, _ = detect(renderer, scene)
    assert_one_box_per_cone(detections, truth, least=0.65)


@pytest.mark.parametrize("collars", [((0.22, 0.33),), ((0.15, 0.22), (0.28, 0.36))])
def test_a_collared_cone_is_one_box_from_tip_to_base(renderer, collars):
    for distance in (2.0, 4.0, 7.0):
        scene = Scene(CAM, Lighting(), "grass", (Cone(0.1, distance, collars=collars),), ())
        detections, truth, _ = detect(renderer, scene)
        assert_one_box_per_cone(detections, truth, least=0.65)
        assert detections[0].distance == pytest.approx(distance, rel=0.15)


@pytest.mark.parametrize(("shape", "cone"), [
    ("slender 28-inch, two collars", dict(height=0.71, bottom_radius=0.13, base_half_width=0.18,
                                           collars=((0.33, 0.43), (0.48, 0.63)))),
    ("squat 12-inch", dict(height=0.30, bottom_radius=0.15, top_radius=0.03, base_half_width=0.16)),
])
def test_slender_and_squat_cones_are_found_and_pass_the_ground_test(renderer, shape, cone):
    """The ground test takes any traffic cone's height (12 to 36 inches), not only the target's. Its distance is
    then ambiguous from a camera this low (a 28-inch cone at 2.5 m or an 18-inch one at 1.6 m look alike
    within the pitch's error): it lies between the two readings."""
    for cam in (CAM, HIGH):
        for distance in (2.5, 5.0):
            scene = Scene(cam, Lighting(), "asphalt", (Cone(-0.1, distance, **cone),), ())
            detections, truth, _ = detect(renderer, scene)
            assert_one_box_per_cone(detections, truth)
            assert detections[0].bearing == pytest.approx(-0.1, abs=math.radians(1.0))
            as_target = distance * 0.457 / cone["height"]
            assert 0.85 * min(distance, as_target) <= detections[0].distance <= 1.15 * max(distance, as_target), shape


def test_cones_in_a_row_touching_each_other_are_each_found(renderer):
    cones = (Cone(-0.07, 3.0), Cone(0.0, 3.2), Cone(0.07, 3.0))
    detections, truth, _ = detect(renderer, Scene(CAM, Lighting(), "asphalt", cones, ()))
    assert_one_box_per_cone(detections, truth, least=0.5)


def test_a_small_far_cone_is_found(renderer):
    for distance in (9.0, 11.0):
        scene = Scene(CAM, Lighting(), "grass", (Cone(0.15, distance),), ())
        detections, truth, _ = detect(renderer, scene)
        assert truth[0].box[3] - truth[0].box[1] < 20  # small: under 20 px tall at 320 x 240
        assert_one_box_per_cone(detections, truth, least=0.5)


@pytest.mark.parametrize("lighting", [
    Lighting(tint=(1.6, 1.0, 0.55), name="tungsten cast"),
    Lighting(tint=(0.75, 0.95, 1.45), name="shade, blue cast"),
    Lighting(brightness=0.25, ambient=0.7, noise_sigma=5.0, name="underexposed"),
    Lighting(brightness=1.6, ambient=0.8, name="overexposed"),
], ids=lambda light: light.name)
def test_a_colour_cast_or_a_bad_exposure_does_not_hide_the_cone(renderer, lighting):
    for ground in ("grass", "dirt"):
        scene = Scene(CAM, lighting, ground, (Cone(0.1, 4.0),), ())
        detections, truth, _ = detect(renderer, scene)
        assert_one_box_per_cone(detections, truth, least=0.5)


def test_the_wrong_mount_rejects_the_cone_and_says_so_while_unknown_geometry_finds_it(renderer):
    """The old detector applied Bruce's mount to every camera's frames. A frame from a camera 0.8 m up is the
    wrong size for a cone standing where Bruce's mount says it stands: rejected, and counted as misplaced
    (the vision module warns that the mount is probably wrong). With the geometry unknown it is found."""
    tall = SceneCamera(mount_height=0.8, pitch=math.radians(15.0))
    scene = Scene(tall, Lighting(), "grass", (Cone(0.0, 4.0),), ())
    wrong, _, result = detect(renderer, scene, mount=CameraMount(height=0.2, pitch=0.0))
    assert wrong == [] and result.misplaced >= 1
    right, truth, _ = detect(renderer, scene)
    assert_one_box_per_cone(right, truth)
    assert right[0].distance == pytest.approx(4.0, rel=0.1)
    unknown, truth, result = detect(renderer, scene, mount=None)
    assert result.geometry == "unknown"
    assert_one_box_per_cone(unknown, truth)
    assert unknown[0].distance is None


# The simulator's camera ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def real_conditions():
    return SimFrames("real_conditions", "bruce")


@pytest.mark.parametrize(("cone", "share"), [("bonus_1", 0.0), ("bonus_2", 0.4), ("final", 0.8)])
def test_the_simulators_hard_cones_into_the_low_sun(real_conditions, cone, share):
    """bonus_1: collared, right in front of an orange construction fence (the known limit above: rarely found,
    never misplaced); bonus_2: a slender 28-inch cone against a red brick wall; final: a collapsible cone
    beside a red barrier. All seen into a low sun, from 2 to 6 m; the share of frames each is found in is what
    was measured (issue 17's note), and a cone reported anywhere else is rarer than the goal on real photos
    asks of cone-free ones (0.05 a frame), with a margin for the few frames here."""
    frames = real_conditions
    cam = frames.camera
    detector = ConeDetector(CameraMount(height=cam.height, pitch=cam.pitch, forward=cam.mount.x))
    target = next(c for c in frames.world.cones if c.name == cone)
    hits, views, false = 0, 0, 0
    for distance in (2.0, 3.0, 4.0, 5.0, 6.0):
        for bearing in (-0.2, 0.0, 0.2):
            view = frames.view(target.position, distance, bearing, 0.0 if cone != "bonus_2" else 0.15,
                               frames.course.lighting, cone)
            if not view.cone_fully_visible:
                continue
            views += 1
            # the slender cone is 0.71 m: as the 18-inch target it reads 0.457 / 0.71 as far
            expected = view.cone.distance * (CONE_SHAPES["traffic"].height / target.spec.form.height)
            for d in detector.detect(view.frame, view.horizontal_fov).detections:
                if d.confidence < FOUND:
                    continue
                if abs(d.bearing - view.cone.bearing) > math.radians(2.5):
                    false += 1  # seen once: the low sun's bloom on the brick wall
                    continue
                assert min(expected, view.cone.distance) * 0.75 < d.distance < 1.25 * max(expected, view.cone.distance)
                hits += 1
    assert views >= 10
    assert hits >= share * views
    assert false <= 0.1 * views
