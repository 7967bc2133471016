"""The simulator's camera shows what real photos show: other cone shapes, collars, motion blur, the low sun's glare.

Measured on the renderer's own frames: a slender cone is as much taller
than the 18-inch one as its height says, its collars are two white bands,
turning during a long exposure smears vertical edges and not horizontal
ones, the sun low in the field of view washes the frame out near it and
not when it is behind the camera or high.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robomagellan.fileio import ConfigError
from robomagellan.robot import load_robot
from robomagellan.sim.camera import CameraRenderer
from robomagellan.sim.camera_effects import glare, motion_blur
from robomagellan.sim.course import CONE_SHAPES, Lighting, load_course
from robomagellan.sim.world import World
from tests.sim.simkit import write_course

CONES = """start: {x: 2, y: 10, heading: 90}
cones:
  - {name: final, x: 8, y: 10, final: true, collar: true, shape: slender}
  - {name: short, x: 8, y: 8.5, bonus: 0.5}
"""


def frame_of(tmp_path, body: str = CONES, lighting: str = "", pose=(2.0, 10.0, 0.0), yaw_rate: float = 0.0):
    course = load_course(write_course(tmp_path, body + lighting))
    profile = load_robot("bruce")
    world = World(course, profile)
    renderer = CameraRenderer(course, profile.camera, rng=np.random.default_rng(0), noise=0.0)
    return renderer.render(pose, world.cones, world.movers, yaw_rate=yaw_rate)


def box_of(truth, name):
    cone = next(c for c in truth.cones if c.name == name)
    u0, v0, u1, v1 = cone.bbox
    return u0, v0, u1 + 1, v1 + 1


def test_a_slender_cone_is_drawn_as_tall_as_its_shape_and_with_two_white_bands(tmp_path):
    frame, truth = frame_of(tmp_path)
    tall, short = box_of(truth, "final"), box_of(truth, "short")
    ratio = (tall[3] - tall[1]) / (short[3] - short[1])
    distance_ratio = math.hypot(6.0, 1.5) / 6.0  # the short one is a little farther
    assert ratio == pytest.approx(CONE_SHAPES["slender"].height / CONE_SHAPES["traffic"].height * distance_ratio,
                                  rel=0.12)
    axis = frame[tall[1]:tall[3], (tall[0] + tall[2]) // 2].astype(int)
    white = (axis.min(axis=1) > 150) & (axis.max(axis=1) - axis.min(axis=1) < 50)
    bands = int(np.count_nonzero(np.diff(white.astype(int)) == 1)) + int(white[0])
    assert bands == 2


def test_an_unknown_cone_shape_names_the_field_and_the_shapes(tmp_path):
    with pytest.raises(ConfigError, match="shape.*slender"):
        load_course(write_course(tmp_path, CONES.replace("shape: slender", "shape: slendr")))


def test_turning_during_a_long_exposure_smears_vertical_edges_only():
    frame = np.zeros((60, 80, 3), np.uint8)
    frame[:, 40:] = 200  # a vertical edge
    frame[30:, :20] = 120  # a horizontal edge, far from it
    still = motion_blur(frame, 0.0, 1 / 30, 266.0)
    assert still is frame
    smeared = motion_blur(frame, 1.0, 1 / 30, 266.0)  # 1 rad/s x 1/30 s x 266 px = 9 px
    row = smeared[10, :, 0].astype(int)
    ramp = np.flatnonzero((row > 10) & (row < 190))
    assert 6 <= len(ramp) <= 10
    np.testing.assert_array_equal(smeared[:, 5], frame[:, 5])  # the horizontal edge keeps its rows


def sun_frame():
    frame = np.full((240, 320, 3), (60, 110, 50), np.uint8)
    frame[:100] = (120, 160, 220)
    return frame


def saturation(rgb: np.ndarray) -> float:
    rgb = rgb.astype(float)
    return float(((rgb.max(axis=-1) - rgb.min(axis=-1)) / np.maximum(rgb.max(axis=-1), 1)).mean())


def test_the_low_sun_in_view_washes_the_frame_out_near_it():
    frame = sun_frame()
    gain = np.array([1.0, 0.9, 0.8])
    out = glare(frame, math.radians(10.0), math.radians(8.0), 266.0, (160.0, 100.0), gain)
    sun_u = int(160 - 266 * math.tan(math.radians(10.0)))
    sun_v = int(100 - 266 * math.tan(math.radians(8.0)) / math.cos(math.radians(10.0)))
    around = (slice(sun_v - 20, sun_v + 20), slice(sun_u - 20, sun_u + 20))
    near, far = out[around], out[200:, 300:]
    assert near.mean() > frame[around].mean() + 40
    assert saturation(near) < 0.5 * saturation(frame[around])
    assert far.mean() >= frame[200:, 300:].mean()  # the veil reaches everywhere, less


@pytest.mark.parametrize(("bearing", "elevation"), [(180.0, 8.0), (70.0, 8.0), (0.0, 60.0)])
def test_no_glare_from_a_sun_behind_beside_or_high(bearing, elevation):
    frame = sun_frame()
    out = glare(frame, math.radians(bearing), math.radians(elevation), 266.0, (160.0, 100.0), np.ones(3))
    assert np.abs(out.astype(int) - frame).max() <= 1


def test_the_course_light_turns_the_effects_on(tmp_path):
    light = "lighting: {sun_azimuth: 90, sun_elevation: 8, glare: true, exposure: 0.033}\n"
    plain, _ = frame_of(tmp_path / "a")
    lit, _ = frame_of(tmp_path / "b", lighting=light)
    assert lit.astype(float).mean() > plain.astype(float).mean() + 10  # the robot looks east, into the sun
    turning, _ = frame_of(tmp_path / "c", lighting=light, yaw_rate=1.5)
    assert np.abs(np.diff(turning.astype(float), axis=1)).mean() < np.abs(np.diff(lit.astype(float), axis=1)).mean()
    assert Lighting().exposure == 0.0 and not Lighting().glare  # off unless a course asks


def test_the_shipped_real_conditions_course_uses_them():
    course = load_course("competition_field/real_conditions")
    shapes = {c.name: (c.shape, c.collar) for c in course.cones}
    assert shapes == {"bonus_1": ("traffic", True), "bonus_2": ("slender", True), "final": ("collapsible", True)}
    assert course.lighting.glare and course.lighting.exposure > 0.0 and course.lighting.sun_elevation < 15
    orange_or_red = [o for o in course.obstacles if o.color[0] > 1.5 * max(o.color[1], o.color[2])]
    assert len(orange_or_red) == 2 and len(course.banners) == 1
