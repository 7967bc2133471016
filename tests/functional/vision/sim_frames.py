"""Labelled camera frames from the simulator's renderer, for measuring the cone detector.

The camera is placed where it sees a course's cone at a chosen distance and
bearing (``cone_views``), or aimed at one of the course's orange things - a
bin, a fence, a sign, a person's shirt - with the cone out of view
(``distractor_views``), under one of a few lights (``LIGHTS``:
brightness, colour temperature, shadows). The simulator's own truth says what is in each
frame. Used by the vision tests and ``benchmarks/vision.py``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from robomagellan.sim.camera import CameraRenderer, ConeInView, DistractorInView
from robomagellan.sim.course import Lighting, load_course
from robomagellan.robot import CameraSpec, load_robot
from robomagellan.sim.world import World


#: lighting conditions, as changes to a course's light (its sun stays where the course puts it)
LIGHTS: dict[str, dict] = {
    "noon": {"brightness": 1.0, "color_temperature": 6500.0, "shadows": True},
    "bright": {"brightness": 1.3, "color_temperature": 6000.0, "shadows": True},
    "dusk": {"brightness": 0.45, "color_temperature": 3800.0, "shadows": False},
    "dark": {"brightness": 0.3, "color_temperature": 6500.0, "shadows": False},
    "warm": {"brightness": 0.85, "color_temperature": 3000.0, "shadows": True},
    "cold": {"brightness": 0.9, "color_temperature": 9000.0, "shadows": False},
}


@dataclass(frozen=True)
class SimFrame:
    frame: np.ndarray
    horizontal_fov: float
    #: the course's cone, as the simulator saw it in this frame (None: not in the frame's truth)
    cone: ConeInView | None
    orange_things: tuple[DistractorInView, ...]
    lighting: Lighting
    course: str

    @property
    def cone_fully_visible(self) -> bool:
        c = self.cone
        return bool(c is not None and c.visible and c.visible_fraction >= 0.999 and c.bbox is not None
                    and c.bbox[1] > 0 and c.bbox[3] < self.frame.shape[0] - 1)

    @property
    def cone_overlaps_orange(self) -> bool:
        """The cone's box touches an orange thing's box: in the image they are one orange blob."""
        if self.cone is None or self.cone.bbox is None:
            return False
        a = self.cone.bbox
        return any(not (a[2] + 2 < b[0] or b[2] + 2 < a[0] or a[3] + 2 < b[1] or b[3] + 2 < a[1])
                   for b in (o.bbox for o in self.orange_things))


class SimFrames:
    """Renders labelled frames of one course for one robot's camera."""

    def __init__(self, course: str, robot: str = "bruce") -> None:
        self.course = load_course(course)
        self.profile = load_robot(robot)
        self.world = World(self.course, self.profile)
        self.renderer = CameraRenderer(self.course, self.profile.camera, rng=np.random.default_rng(0))
        self.name = course

    @property
    def camera(self) -> CameraSpec:
        return self.profile.camera

    def light(self, name: str) -> Lighting:
        """One of LIGHTS, with the course's sun."""
        return dataclasses.replace(self.course.lighting, **LIGHTS[name])

    def view(self, target: tuple[float, float], distance: float, bearing: float, heading: float,
             lighting: Lighting, cone: str | None = None) -> SimFrame:
        """The frame of a camera that sees ``target`` at (distance, bearing), the robot facing ``heading``;
        its truth is about the cone named ``cone`` (the course's first by default)."""
        m = self.renderer.model
        cam_x = target[0] - distance * math.cos(heading + bearing)
        cam_y = target[1] - distance * math.sin(heading + bearing)
        c, s = math.cos(heading), math.sin(heading)
        robot = (cam_x - c * m.mount_x + s * m.mount_y, cam_y - s * m.mount_x - c * m.mount_y, heading)
        if self.renderer.lighting != lighting:  # a change of light costs tens of milliseconds
            self.renderer.set_lighting(lighting)
        img, truth = self.renderer.render(robot, self.world.cones, self.world.movers)
        cones = {c.name: c for c in truth.cones}
        return SimFrame(img, m.hfov, cones.get(cone or self.world.cones[0].name), truth.orange_things, lighting,
                        self.name)

    def cone_views(self, n: int, rng: np.random.Generator, distances: tuple[float, float],
                   light: str = "noon") -> list[SimFrame]:
        """``n`` frames of the first cone at a distance in ``distances``, anywhere in the field of view."""
        target = self.world.cones[0].position
        half = 0.5 * self.camera.hfov
        lighting = self.light(light)
        frames = []
        for _ in range(n):
            distance = float(rng.uniform(*distances))
            margin = math.atan2(0.25, distance) + math.radians(1.0)
            bearing = float(rng.uniform(-(half - margin), half - margin))
            frames.append(self.view(target, distance, bearing, float(rng.uniform(-math.pi, math.pi)), lighting))
        return frames

    def orange_places(self) -> list[tuple[float, float]]:
        """Where the course's orange things stand (obstacles, banners, people)."""
        places = [(o.place.x, o.place.y) for o in self.renderer.orange_obstacles]
        places += [(0.5 * (b.a[0] + b.b[0]), 0.5 * (b.a[1] + b.b[1])) for b in self.course.banners]
        places += [m.position for m in self.world.movers]
        return places

    def distractor_views(self, n: int, rng: np.random.Generator, light: str = "noon") -> list[SimFrame]:
        """``n`` frames aimed at the course's orange things, with the cone outside the field of view."""
        places = self.orange_places()
        lighting = self.light(light)
        frames: list[SimFrame] = []
        cone = self.world.cones[0].position
        half = 0.5 * self.camera.hfov
        while len(frames) < n:
            target = places[int(rng.integers(len(places)))]
            distance, bearing = float(rng.uniform(2.0, 12.0)), float(rng.uniform(-0.4, 0.4))
            heading = float(rng.uniform(-math.pi, math.pi))
            # no cone in the field of view at all, even hidden (the renderer's occlusion truth is
            # by columns: a person's legs may leave a cone visible that it calls hidden)
            cam_x = target[0] - distance * math.cos(heading + bearing)
            cam_y = target[1] - distance * math.sin(heading + bearing)
            cone_bearing = math.remainder(math.atan2(cone[1] - cam_y, cone[0] - cam_x) - heading, math.tau)
            if abs(cone_bearing) < half + math.radians(5.0):
                continue
            frame = self.view(target, distance, bearing, heading, lighting)
            if frame.orange_things:
                frames.append(frame)
        return frames
