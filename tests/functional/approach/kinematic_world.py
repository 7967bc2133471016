"""A small kinematic world for the approach controller: a unicycle robot, one cone, a camera.

It stands in for the simulator until it merges: the robot follows
``/cmd_vel/approach`` with a first-order lag, publishes its (perfect) wheel
odometry on ``/odom`` and the bumper on ``/bumper``; a camera model turns
the true relative position of the cone into ``/cone`` detections - with
noise, latency, a field of view, and a blind zone close in where the cone
leaves the bottom of the frame - or, given a frame renderer, renders frames
on ``/camera/image`` for the real vision module.

Ground truth (the robot's pose, the first touch) stays on the world object.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from robomagellan.executive import topics
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Bool, ConeDetection, Image, Odometry, Pose2D, Twist


@dataclass
class CameraModel:
    rate: float = 15.0
    latency: float = 0.05
    half_fov: float = math.radians(31.0)
    #: closer than this (from the camera) the cone is out of the frame (below its bottom edge)
    min_distance: float = 0.5
    max_distance: float = 12.0
    distance_noise: float = 0.03  # relative, 1 sigma
    bearing_noise: float = math.radians(0.5)
    #: (start, end) times during which the camera sees nothing (found=False)
    blind: list[tuple[float, float]] = field(default_factory=list)
    #: after this time the camera publishes nothing at all (the vision module died)
    dies_at: float = math.inf
    #: (x, y, start, end): a false cone at (x, y) in the world, seen instead of the cone from start to end (s)
    phantoms: list[tuple[float, float, float, float]] = field(default_factory=list)


@dataclass
class KinematicWorld:
    """Robot at ``start`` (x, y, heading); cone at ``cone`` (x, y)."""

    start: tuple[float, float, float]
    cone: tuple[float, float] = (0.0, 0.0)
    camera: CameraModel = field(default_factory=CameraModel)
    camera_forward: float = 0.2
    bumper_forward: float = 0.25  # the bumper's front, ahead of the robot's centre
    bumper_half_width: float = 0.15
    cone_radius: float = 0.12  # at the bumper's height
    lag: float = 0.1  # s, first-order response of the robot to its command
    physics_rate: float = 100.0
    publish_odom: bool = True
    #: render frames for the vision module instead of publishing /cone
    render: Callable[[tuple[float, float], np.random.Generator], tuple[np.ndarray, float]] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        self.pose = Pose2D(x=self.start[0], y=self.start[1], theta=self.start[2])
        self.linear = 0.0
        self.angular = 0.0
        self.touched_at: float | None = None
        self.speed_at_touch: float | None = None
        self.command_at_touch: Twist | None = None
        self.trace: list[tuple[float, Pose2D, float, float]] = []  # (t, pose, v, w)
        self.rng = np.random.default_rng(self.seed)

    # Geometry -------------------------------------------------------------

    def cone_in_body(self, pose: Pose2D | None = None, at: tuple[float, float] | None = None) -> tuple[float, float]:
        """The cone (or the point ``at``) in the robot's body frame."""
        p = pose or self.pose
        cx, cy = at or self.cone
        dx, dy = cx - p.x, cy - p.y
        c, s = math.cos(p.theta), math.sin(p.theta)
        return c * dx + s * dy, -s * dx + c * dy

    def seen_from_camera(self, pose: Pose2D | None = None, at: tuple[float, float] | None = None) -> tuple[float, float]:
        """(distance, bearing) of the cone's axis (or of the point ``at``) from the camera."""
        fwd, left = self.cone_in_body(pose, at)
        fwd -= self.camera_forward
        return math.hypot(fwd, left), math.atan2(left, fwd)

    def touching(self) -> bool:
        fwd, left = self.cone_in_body()
        return fwd - self.bumper_forward <= self.cone_radius and abs(left) <= self.bumper_half_width + self.cone_radius \
            and fwd > 0.0

    # Tasks ----------------------------------------------------------------

    def install(self, rt: Runtime) -> None:
        rt.spawn(self._physics(rt), "kinematic/physics", critical=True)
        rt.spawn(self._camera(rt), "kinematic/camera", critical=True)

    async def _physics(self, rt: Runtime) -> None:
        odom = rt.bus.advertise(topics.ODOM, Odometry)
        bumper = rt.bus.advertise(topics.BUMPER, Bool)
        dt = 1.0 / self.physics_rate
        k = dt / (self.lag + dt)
        async for _ in rt.clock.rate(self.physics_rate):
            now = rt.clock.now()
            latest = rt.bus.latest(topics.cmd_vel_source("approach"))
            cmd = None if latest is None else latest.fresh(0.5)
            v_cmd, w_cmd = (cmd.linear, cmd.angular) if cmd is not None else (0.0, 0.0)
            if self.touched_at is not None:
                v_cmd = min(v_cmd, 0.0)  # the cone is in the way: the robot cannot push through it here
            self.linear += k * (v_cmd - self.linear)
            self.angular += k * (w_cmd - self.angular)
            p = self.pose
            heading = p.theta + 0.5 * self.angular * dt
            self.pose = Pose2D(x=p.x + self.linear * dt * math.cos(heading),
                               y=p.y + self.linear * dt * math.sin(heading),
                               theta=math.remainder(p.theta + self.angular * dt, math.tau))
            self.trace.append((now, self.pose, self.linear, self.angular))
            if self.touched_at is None and self.touching():
                self.touched_at = now
                self.speed_at_touch = self.linear
                self.command_at_touch = cmd
                self.linear = 0.0
            if self.publish_odom:
                odom.publish(Odometry(pose=self.pose, linear=self.linear, angular=self.angular, stamp=now))
            bumper.publish(Bool(data=self.touched_at is not None and self.touching(), stamp=now))

    async def _camera(self, rt: Runtime) -> None:
        cam = self.camera
        cone_pub = rt.bus.advertise(topics.CONE, ConeDetection)
        image_pub = rt.bus.advertise(topics.CAMERA_IMAGE, Image)
        async for _ in rt.clock.rate(cam.rate):
            stamp = rt.clock.now()
            if stamp >= cam.dies_at:
                continue
            pose = self.pose
            if self.render is not None:
                frame, fov = self.render(self.seen_from_camera(pose), self.rng)
                image_pub.publish(Image(data=frame, horizontal_fov=fov, stamp=stamp))
                continue
            distance, bearing = self.seen_from_camera(pose)
            for x, y, start, end in cam.phantoms:
                if start <= stamp < end:
                    distance, bearing = self.seen_from_camera(pose, (x, y))
            visible = (abs(bearing) <= cam.half_fov and cam.min_distance <= distance <= cam.max_distance
                       and not any(a <= stamp < b for a, b in cam.blind))
            if visible:
                msg = ConeDetection(found=True,
                                    bearing=bearing + float(self.rng.normal(0.0, cam.bearing_noise)),
                                    distance=distance * (1.0 + float(self.rng.normal(0.0, cam.distance_noise))),
                                    confidence=0.9, stamp=stamp)
            else:
                msg = ConeDetection(found=False, stamp=stamp)
            await rt.clock.sleep(cam.latency)
            cone_pub.publish(msg)
