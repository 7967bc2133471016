"""Labelled camera frames from the simulator: the shipped courses seen from many places, under many lights.

The cone detector learns from real photographs, but it drives the robot in
the simulator too: its classifier is also shown what the simulator's
camera draws (its flat-shaded cones, its orange bins, fences, signs and
shirts, its dusk and its glare), labelled by the simulator's own truth.
Frames aim at a cone from 0.8 to 15 m anywhere in the field of view, or at
one of the course's orange things with no cone in view; the light is drawn
from the range the courses use. Seeded: the same generator gives the same
frames.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np

from ..functional.vision.training import LabelledFrame
from ..robot.profile import load_robot
from .camera import CameraRenderer
from .course import list_courses, load_course
from .world import World

#: the robots whose cameras are simulated
ROBOTS = ("bruce", "pioneer3at")
#: share of frames aimed at a cone (the rest at the course's orange things, or anywhere)
AT_CONE = 0.7


def _light(base, rng: np.random.Generator):
    return dataclasses.replace(base, brightness=float(rng.uniform(0.3, 1.35)),
                               color_temperature=float(rng.uniform(3000.0, 9000.0)),
                               shadows=bool(rng.random() < 0.6))


def simulated_frames(count: int, rng: np.random.Generator) -> Iterator[LabelledFrame]:
    """``count`` labelled frames, spread over the shipped courses and both robots."""
    jobs = [(c, r) for c in list_courses() for r in ROBOTS]
    per_job = [count // len(jobs) + (k < count % len(jobs)) for k in range(len(jobs))]
    for (course_name, robot_name), n in zip(jobs, per_job):
        if n == 0:
            continue
        course = load_course(course_name)
        profile = load_robot(robot_name)
        world = World(course, profile)
        renderer = CameraRenderer(course, profile.camera, rng=np.random.default_rng(int(rng.integers(1 << 30))))
        model = renderer.model
        orange = [(o.place.x, o.place.y) for o in renderer.orange_obstacles]
        orange += [(0.5 * (b.a[0] + b.b[0]), 0.5 * (b.a[1] + b.b[1])) for b in course.banners]
        half = 0.5 * model.hfov
        for _ in range(n):
            renderer.set_lighting(_light(course.lighting, rng))
            if rng.random() < AT_CONE or not orange:
                target = world.cones[int(rng.integers(len(world.cones)))].position
                distance = float(rng.uniform(0.8, 15.0))
            else:
                target = orange[int(rng.integers(len(orange)))]
                distance = float(rng.uniform(2.0, 12.0))
            bearing = float(rng.uniform(-half, half))
            heading = float(rng.uniform(-math.pi, math.pi))
            cam_x = target[0] - distance * math.cos(heading + bearing)
            cam_y = target[1] - distance * math.sin(heading + bearing)
            c, s = math.cos(heading), math.sin(heading)
            robot = (cam_x - c * model.mount_x + s * model.mount_y, cam_y - s * model.mount_x - c * model.mount_y,
                     heading)
            frame, truth = renderer.render(robot, world.cones, world.movers,
                                           yaw_rate=float(rng.normal(0.0, 0.6)))
            cones, ignore = [], []
            for cone in truth.cones:
                if not cone.visible or cone.bbox is None:
                    continue
                u0, v0, u1, v1 = cone.bbox
                box = (float(u0), float(v0), float(u1 + 1), float(v1 + 1))
                whole = cone.visible_fraction >= 0.999 and v0 > 0 and v1 < model.height - 1 and not cone.knocked_over
                (cones if whole else ignore).append(box)
            yield LabelledFrame(frame, tuple(cones), tuple(ignore), (), None, f"simulator {course_name}")
