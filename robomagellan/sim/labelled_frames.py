"""Labelled camera frames from the simulator: the shipped courses seen from many places, under many lights.

The cone detector learns from real photographs, but it drives the robot in
the simulator too: its classifier is also shown what the simulator's
camera draws (its flat-shaded cones, its orange bins, fences, signs and
shirts, its dusk and its glare), labelled by the simulator's own truth.
Frames aim at a cone from 0.8 to 15 m anywhere in the field of view, or at
one of the course's orange things with no cone in view; the light is drawn
from the range the courses use.

The set is *pinned*, because the shipped weights must be reproducible from
it (issue 17: "a script in the project trains it reproducibly"):

- it is planned first (:func:`plan_frames`: where the camera stands, the
  light, the turn rate, the sensor-noise pattern of every frame, from the
  seed alone, drawn in the same order whatever the renderer does), then
  rendered (:func:`render_frames`); each frame is rendered from its own
  plan, so any one of them can be rendered alone;
- it is made on a fixed list of courses (``TRAINING_COURSES``), not on
  whatever ships: a new course does not change it;
- it has a version (``VERSION``) and a digest (:func:`frames_digest`,
  :func:`frame_digest`): the weights file records them, with the digests of
  a sample of its frames, so a change of the simulator's camera or of a
  training course that changes the frames is *seen* (a test renders the
  sample; ``train-detector --check`` compares the whole set) rather than
  found later as weights nobody can remake. When that happens: bump
  ``VERSION``, retrain, re-validate (``benchmarks/vision.py``,
  ``benchmarks/vision_real.py``), and ship the new file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ..functional.vision.training import LabelledFrame
from ..robot.profile import load_robot
from .camera import NOISE_PATTERNS, CameraModel, CameraRenderer, is_orange
from .course import load_course
from .world import World

#: bumped whenever the frames of a plan change on purpose (a new camera effect, a course edited): weights made
#: from another version cannot be reproduced from this one. 1: the generator before it was pinned (one noise
#: stream per course, every shipped course); 2: pinned
VERSION = 2
#: the courses the frames are made on (a fixed list: a course added later does not change the set)
TRAINING_COURSES = ("brasilia_block/odometry_route", "competition_field/default", "competition_field/distractors",
                    "competition_field/fine_approach", "competition_field/real_conditions",
                    "competition_field/three_cones")
#: the robots whose cameras are simulated
ROBOTS = ("bruce", "pioneer3at")
#: share of frames aimed at a cone (the rest at the course's orange things, or anywhere)
AT_CONE = 0.7
#: the seed's stream the plan is drawn from (the training's own generator is seeded with the seed alone)
PLAN_STREAM = 1
#: every how many frames one is in the sample whose digests a weights file records
SAMPLE_EVERY = 50


@dataclass(frozen=True)
class PlannedFrame:
    """Everything a training frame is rendered from (no renderer state: each is rendered on its own)."""

    index: int
    course: str
    robot: str
    brightness: float
    color_temperature: float
    shadows: bool
    #: the robot's pose (x, y, heading) in the course's frame
    pose: tuple[float, float, float]
    yaw_rate: float
    noise_pattern: int


def _orange_places(course) -> list[tuple[float, float]]:
    places = [(o.place.x, o.place.y) for o in course.obstacles if is_orange(o.color)]
    return places + [(0.5 * (b.a[0] + b.b[0]), 0.5 * (b.a[1] + b.b[1])) for b in course.banners]


def plan_frames(count: int, seed: int, courses: Sequence[str] = TRAINING_COURSES) -> list[PlannedFrame]:
    """``count`` frames spread over ``courses`` and both robots, planned from ``seed`` alone (cheap: nothing is
    rendered)."""
    rng = np.random.default_rng([seed, PLAN_STREAM])
    jobs = [(c, r) for c in courses for r in ROBOTS]
    per_job = [count // len(jobs) + (k < count % len(jobs)) for k in range(len(jobs))]
    plan: list[PlannedFrame] = []
    for (course_name, robot_name), n in zip(jobs, per_job):
        if n == 0:
            continue
        course = load_course(course_name)
        profile = load_robot(robot_name)
        cones = [c.position for c in World(course, profile).cones]
        model = CameraModel.from_spec(profile.camera)
        orange = _orange_places(course)
        half = 0.5 * model.hfov
        for _ in range(n):
            brightness, temperature = float(rng.uniform(0.3, 1.35)), float(rng.uniform(3000.0, 9000.0))
            shadows = bool(rng.random() < 0.6)
            if rng.random() < AT_CONE or not orange:
                target = cones[int(rng.integers(len(cones)))]
                distance = float(rng.uniform(0.8, 15.0))
            else:
                target = orange[int(rng.integers(len(orange)))]
                distance = float(rng.uniform(2.0, 12.0))
            bearing = float(rng.uniform(-half, half))
            heading = float(rng.uniform(-math.pi, math.pi))
            cam_x = target[0] - distance * math.cos(heading + bearing)
            cam_y = target[1] - distance * math.sin(heading + bearing)
            c, s = math.cos(heading), math.sin(heading)
            pose = (cam_x - c * model.mount_x + s * model.mount_y, cam_y - s * model.mount_x - c * model.mount_y,
                    heading)
            plan.append(PlannedFrame(len(plan), course_name, robot_name, brightness, temperature, shadows, pose,
                                     float(rng.normal(0.0, 0.6)), int(rng.integers(NOISE_PATTERNS))))
    return plan


def render_frames(plan: Iterable[PlannedFrame]) -> Iterator[LabelledFrame]:
    """The planned frames, labelled by the simulator's truth (a renderer per course and robot, kept while
    consecutive frames share them)."""
    job, renderer, world = None, None, None
    for p in plan:
        if (p.course, p.robot) != job:
            job = (p.course, p.robot)
            course, profile = load_course(p.course), load_robot(p.robot)
            world = World(course, profile)
            renderer = CameraRenderer(course, profile.camera)
        renderer.set_lighting(dataclasses.replace(renderer.course.lighting, brightness=p.brightness,
                                                  color_temperature=p.color_temperature, shadows=p.shadows))
        frame, truth = renderer.render(p.pose, world.cones, world.movers, yaw_rate=p.yaw_rate,
                                       noise_pattern=p.noise_pattern)
        height = renderer.model.height
        cones, ignore = [], []
        for cone in truth.cones:
            if not cone.visible or cone.bbox is None:
                continue
            u0, v0, u1, v1 = cone.bbox
            box = (float(u0), float(v0), float(u1 + 1), float(v1 + 1))
            whole = cone.visible_fraction >= 0.999 and v0 > 0 and v1 < height - 1 and not cone.knocked_over
            (cones if whole else ignore).append(box)
        yield LabelledFrame(frame, tuple(cones), tuple(ignore), (), None, f"simulator {p.course}")


def simulated_frames(count: int, seed: int) -> list[LabelledFrame]:
    """The pinned training set: ``count`` frames planned from ``seed``, rendered."""
    return list(render_frames(plan_frames(count, seed)))


def frame_digest(f: LabelledFrame) -> str:
    """A short digest of one labelled frame: its pixels, its labels and its group."""
    h = hashlib.sha256(f.frame.tobytes())
    h.update(repr((f.frame.shape, f.cones, f.ignore, f.others, f.picture, f.group)).encode())
    return h.hexdigest()[:16]


def frames_digest(frames: Iterable[LabelledFrame]) -> str:
    """The digest of a whole set of frames, in order."""
    h = hashlib.sha256()
    for f in frames:
        h.update(frame_digest(f).encode())
    return h.hexdigest()


def description(frames: Sequence[LabelledFrame], seed: int) -> dict:
    """What a weights file records about the simulated frames it learnt from."""
    return {"version": VERSION, "seed": seed, "count": len(frames), "courses": list(TRAINING_COURSES),
            "robots": list(ROBOTS), "sha256": frames_digest(frames), "sample_every": SAMPLE_EVERY,
            "sample": [frame_digest(f) for f in frames[::SAMPLE_EVERY]]}
