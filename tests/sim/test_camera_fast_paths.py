"""The camera renderer's vectorised sprites paint the very pixels the corner-by-corner code painted.

``ReferenceRenderer`` keeps the first versions of the cone's strips and the
shadows (one corner, one ``np.round`` at a time); frames from many poses
around the courses' cones - near and far, standing, knocked over, collared,
in and out of the light - must be equal to the byte.
"""

import dataclasses
import math

import cv2
import numpy as np
import pytest

from robomagellan.sim.camera import CONE_ORANGE, NEAR, CameraRenderer
from robomagellan.sim.course import CONE_HEIGHT, load_course
from robomagellan.robot import load_robot
from robomagellan.sim.world import World


class ReferenceRenderer(CameraRenderer):
    """The renderer with its sprites drawn as first written."""

    @staticmethod
    def _fx(points) -> np.ndarray:
        return np.round(np.asarray(points, np.float64) * 16).astype(np.int32)

    def _shadow(self, img, x, y, half_width, height, cam, depth, wall_depth) -> None:
        if not self.lighting.shadows:
            return
        length = height / math.tan(self._sun_elev)
        ax, ay = -self._sun
        px, py = -ay, ax
        corners = [(x + px * half_width, y + py * half_width), (x - px * half_width, y - py * half_width),
                   (x - px * half_width * 0.2 + ax * length, y - py * half_width * 0.2 + ay * length),
                   (x + px * half_width * 0.2 + ax * length, y + py * half_width * 0.2 + ay * length)]
        pts = []
        for wx, wy in corners:
            fwd, left = self._to_camera(cam, wx, wy)
            if fwd < NEAR:
                return
            pts.append(self.model.project(fwd, left, 0.0))
        pts_arr = self._fx(pts)
        row = int(np.clip(np.mean([p[1] for p in pts]), 0, self.model.height - 1))
        col = int(np.clip(np.mean([p[0] for p in pts]), 0, self.model.width - 1))
        ground = img[row, col].astype(float) * 0.55
        colour = (int(ground[0]), int(ground[1]), int(ground[2]))
        _, _, a_c, b_c, visible = self._columns_visible(min(p[0] for p in pts), max(p[0] for p in pts), depth,
                                                        wall_depth)
        if len(visible):
            self._paint(img, [(pts_arr, colour)], a_c, b_c, visible)

    def _cone_polygons(self, uc, fwd, profile, collar, cam, strips):
        m = self.model
        f = m.f
        _, _, yaw = cam
        c, s = math.cos(yaw), math.sin(yaw)
        sun_left = -s * self._sun[0] + c * self._sun[1]
        sun_fwd = c * self._sun[0] + s * self._sun[1]
        polys = []
        for k in range(strips):
            a0, a1 = -1.0 + 2.0 * k / strips, -1.0 + 2.0 * (k + 1) / strips
            mid = 0.5 * (a0 + a1)
            normal_left = -mid
            normal_fwd = -math.sqrt(max(0.0, 1.0 - mid * mid))
            lit = max(0.0, normal_left * sun_left + normal_fwd * sun_fwd)
            factor = 0.5 + 0.55 * lit
            for (h0, r0), (h1, r1) in zip(profile, profile[1:]):
                pts = [(uc + f * r0 * a0 / fwd, m.cy + f * (m.cam_height - h0) / fwd),
                       (uc + f * r0 * a1 / fwd, m.cy + f * (m.cam_height - h0) / fwd),
                       (uc + f * r1 * a1 / fwd, m.cy + f * (m.cam_height - h1) / fwd),
                       (uc + f * r1 * a0 / fwd, m.cy + f * (m.cam_height - h1) / fwd)]
                polys.append((self._fx(pts), self._shade(CONE_ORANGE, factor)))
            if collar:
                lo, hi = 0.22, 0.33
                r_lo = 0.125 + (0.022 - 0.125) * (lo - 0.03) / (CONE_HEIGHT - 0.03)
                r_hi = 0.125 + (0.022 - 0.125) * (hi - 0.03) / (CONE_HEIGHT - 0.03)
                pts = [(uc + f * r_lo * a0 / fwd, m.cy + f * (m.cam_height - lo) / fwd),
                       (uc + f * r_lo * a1 / fwd, m.cy + f * (m.cam_height - lo) / fwd),
                       (uc + f * r_hi * a1 / fwd, m.cy + f * (m.cam_height - hi) / fwd),
                       (uc + f * r_hi * a0 / fwd, m.cy + f * (m.cam_height - hi) / fwd)]
                polys.append((self._fx(pts), self._shade((235, 235, 230), factor)))
        return polys


@pytest.mark.parametrize("course_name", ["fine_approach", "distractors", "three_cones"])
@pytest.mark.parametrize("shadows", [True, False])
def test_frames_around_the_cones_equal_the_reference_renderers(course_name, shadows):
    course = load_course(course_name)
    profile = load_robot("bruce")
    world = World(course, profile)
    lighting = dataclasses.replace(course.lighting, shadows=shadows)
    fast = CameraRenderer(course, profile.camera, lighting=lighting, rng=np.random.default_rng(3))
    reference = ReferenceRenderer(course, profile.camera, lighting=lighting, rng=np.random.default_rng(3))
    rng = np.random.default_rng(len(course_name) + shadows)
    cones = list(world.cones)
    drawn = 0
    for i in range(60):
        cone = cones[i % len(cones)]
        cone.knocked_over = i % 7 == 3
        cone.spec = dataclasses.replace(cone.spec, collar=i % 3 == 0)
        cx, cy = cone.position
        d, around = rng.uniform(0.4, 14.0), rng.uniform(-math.pi, math.pi)
        x, y = cx + d * math.cos(around), cy + d * math.sin(around)
        yaw = math.atan2(cy - y, cx - x) + rng.normal(0.0, 0.4)
        a, truth_a = fast.render((x, y, yaw), world.cones, world.movers)
        b, truth_b = reference.render((x, y, yaw), world.cones, world.movers)
        np.testing.assert_array_equal(a, b)
        assert truth_a == truth_b
        drawn += any(c.visible for c in truth_a.cones)
    assert drawn > 20  # the cones were in view, drawn by both


@pytest.mark.parametrize("course_name", ["fine_approach", "distractors", "odometry_route"])
def test_the_sample_codes_are_the_three_masks_as_first_built(course_name):
    course = load_course(course_name)
    renderer = CameraRenderer(course, load_robot("bruce").camera, rng=np.random.default_rng(0))
    lethal = renderer._lethal
    blocked8 = lethal.astype(np.uint8)
    code = np.zeros(lethal.shape, np.uint8)
    code[cv2.dilate(blocked8, np.ones((5, 5), np.uint8)).astype(bool)] = 1
    code[cv2.dilate(blocked8, np.ones((3, 3), np.uint8)).astype(bool)] = 2
    code[lethal] = 3
    np.testing.assert_array_equal(renderer._code, code)
    assert (code == 3).sum() == lethal.sum() > 0
