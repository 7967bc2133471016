"""The simulated devices: one small class for each board and sensor the real robot carries.

Each device reads the world (the true state, never the robot's belief),
turns it into what the real device would report through its pure model
(:mod:`.sensors`, :mod:`.dynamics`, :mod:`.camera`) with its own seeded
generator, and publishes it on the executive topics through its failure
switch (:class:`DeviceOutputs`: off, stuck, dropouts). A device has a
``rate`` and a ``tick(now)``; :class:`robomagellan.sim.backend.SimBackend`
composes them and samples each on the physics ticks at its own rate.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from ..executive import topics
from ..executive.drive import CommandGate, DiffDrive
from ..executive.odometry import WheelOdometry
from ..geo.planar import body_to_world
from ..robot import RobotProfile
from ..runtime import Runtime
from ..runtime.messages import (
    Bool,
    Buttons,
    CovarianceType,
    FixStatus,
    Image,
    Imu,
    NavSatFix,
    Odometry,
    Pose2D,
    RfMode,
    RfState,
    WheelSpeeds,
)
from .camera import CameraModel, CameraRenderer
from .course import SENSORS, Course, Lighting
from .dynamics import Encoder, SideDrive, WheelSpeedController
from .sensors import GpsModel, ImuModel, SensorSwitch, sonar_ray_offsets, sonar_reading
from .truth import GroundTruth
from .world import World

#: Hz: bumper, buttons, RF and link, as the sensor board reports them
PANEL_RATE = 20.0
#: Hz: ground-truth samples kept for the report
TRAJECTORY_RATE = 10.0
#: the topics the simulated devices publish: the executive topics the real boards publish
PUBLISHED = (topics.ODOM, topics.WHEELS_MEASURED, topics.WHEELS_SETPOINT, topics.BUMPER, topics.BUTTONS, topics.RF,
             topics.GPS_FIX, topics.IMU, topics.CAMERA_IMAGE, topics.LINK,
             *(topics.sonar_topic(n) for n in topics.SONAR_NAMES))


class Device(Protocol):
    """A simulated device: sampled every ``1 / rate`` s of simulated time."""

    rate: float

    def tick(self, now: float) -> None: ...


class DeviceOutputs:
    """The devices' publishers, and each sensor's failure switch (``course.sensors``: off, stuck, dropouts)."""

    def __init__(self, runtime: Runtime, course: Course) -> None:
        bus = runtime.bus
        self._pub = {name: bus.advertise(name, typ) for name, typ in topics.TYPES.items() if name in PUBLISHED}
        self.switches = {name: SensorSwitch(name, runtime.rng(f"sim/{name}/faults")) for name in SENSORS}
        for fault in course.faults:
            self.switches[fault.sensor].set(fault.mode, fault.dropout, fault.start, fault.until)

    def silent(self, sensor: str, now: float) -> bool:
        """True when ``sensor`` publishes nothing now (off, or a dropout)."""
        return self.switches[sensor].silent(now)

    def publish(self, sensor: str, topic: str, message: Any) -> None:
        """``message`` as ``sensor``'s switch lets it out (the frozen one, restamped, when stuck)."""
        self._pub[topic].publish(self.switches[sensor].output(message.stamp, message))

    def publish_always(self, topic: str, message: Any) -> None:
        """What no failure switch governs (the wheel setpoints, the panel's buttons, RF and link)."""
        self._pub[topic].publish(message)


class MotorBoard:
    """The motor board: the gated ``/cmd_vel`` as wheel setpoints, a PI loop per side on the encoders,
    dead-reckoned ``/odom``; and the tyres' ground speeds for the physics (true radius, wandering slip)."""

    def __init__(self, robot: RobotProfile, gate: CommandGate, outputs: DeviceOutputs,
                 rng: np.random.Generator) -> None:
        self.robot, self.gate, self.outputs, self.rng = robot, gate, outputs, rng
        self.rate = robot.controller_rate
        self.drive = DiffDrive(robot.track_width, robot.max_wheel_speed)
        self.sides = [self._side(), self._side()]  # left, right
        self.slip = [robot.slip, robot.slip]
        self._radius_scale = robot.true_wheel_radius / robot.wheel_radius
        self.odometry = WheelOdometry(robot.track_width)

    def _side(self) -> SideDrive:
        p = self.robot
        return SideDrive(WheelSpeedController(p.kp, p.ki, p.motor_no_load_speed),
                         Encoder(p.encoder_counts_per_rev, p.wheel_radius), p.motor_time_constant,
                         p.motor_no_load_speed)

    def tick(self, now: float) -> None:
        """The board's period: read the encoders, publish odometry, obey the gate, update the duties."""
        dt = 1.0 / self.rate
        p = self.robot
        # Longitudinal slip of each side wanders slowly around the profile's mean (never negative).
        noise = self.rng.standard_normal(2).tolist()
        slip = self.slip
        for k in range(2):
            slip[k] = max(0.0, slip[k] + 0.04 * (p.slip - slip[k]) + 0.0007 * noise[k])
        linear, angular = self.gate.command(now)
        left_sp, right_sp, _ = self.drive.wheel_speeds(linear, angular)
        left, right = self.sides
        ml, tl = left.control(left_sp, dt)
        mr, tr = right.control(right_sp, dt)
        enc = left.encoder
        self.odometry.integrate(enc.counts_to_metres(tl), enc.counts_to_metres(tr))
        out = self.outputs
        if not out.silent("encoders", now):
            out.publish("encoders", topics.WHEELS_MEASURED, WheelSpeeds(left=ml, right=mr, stamp=now))
            o = self.odometry
            v, w = self.drive.twist(ml, mr)
            out.publish("encoders", topics.ODOM, Odometry(pose=Pose2D(x=o.x, y=o.y, theta=o.theta), linear=v,
                                                           angular=w, covariance=o.covariance(), stamp=now))
        out.publish_always(topics.WHEELS_SETPOINT, WheelSpeeds(left=left_sp, right=right_sp, stamp=now))

    def advance(self, dt: float) -> tuple[float, float]:
        """Let the motors answer their duties for ``dt``; the tyres' true ground speeds (left, right), m/s."""
        scale = self._radius_scale
        left, right = self.sides
        left.advance(dt)
        right.advance(dt)
        return left.speed * scale * (1.0 - self.slip[0]), right.speed * scale * (1.0 - self.slip[1])

    def stop(self) -> None:
        """Zero the duties (the run is over)."""
        for side in self.sides:
            side.duty = 0.0
            side.controller.integral = 0.0


class SonarArray:
    """The sensor board's sonars: each ray-cast over its cone from its mount, through its sensor model."""

    def __init__(self, robot: RobotProfile, world: World, outputs: DeviceOutputs, runtime: Runtime) -> None:
        self.robot, self.world, self.outputs = robot, world, outputs
        self.rate = robot.sonar_rate
        self._ray_offsets = [float(a) for a in sonar_ray_offsets(robot.sonar)]
        #: (sonar, its topic, its noise) of every sonar, in firing order
        self._fan = [(s, topics.sonar_topic(s.name), runtime.rng(f"sim/{s.name}")) for s in robot.sonars]
        self._fan_radius = max(math.hypot(s.x, s.y) for s in robot.sonars)

    def tick(self, now: float) -> None:
        model = self.robot.sonar
        world = self.world
        x, y, th = world.pose()
        c, s = math.cos(th), math.sin(th)
        reach = model.max_range + 0.5
        # One query first: with nothing within reach of the whole fan, every sonar hears no echo.
        clear = world.clearance((x, y), reach + self._fan_radius) == math.inf
        for sonar, topic, rng in self._fan:
            name = sonar.name
            if self.outputs.silent(name, now):
                continue
            hits = None
            if not clear:
                origin = body_to_world(x, y, c, s, sonar.x, sonar.y)
                axis = th + sonar.yaw
                hits = world.raycast_hits(origin, [axis + a for a in self._ray_offsets], reach)
            # Nothing in the beam is no echo (sonar_reading draws no noise for it either).
            measured = math.inf if hits is None else sonar_reading(model, hits[0], hits[1], rng).range
            self.outputs.publish(name, topic, sonar.reading(measured, now))


class GpsReceiver:
    """The GPS receiver at its antenna's mount: fixes with the course's error model and outages."""

    def __init__(self, course: Course, robot: RobotProfile, world: World, outputs: DeviceOutputs,
                 rng: np.random.Generator) -> None:
        self.course, self.robot, self.world, self.outputs = course, robot, world, outputs
        self.rate = robot.gps.rate
        gps = course.gps
        self.model = GpsModel(gps.cep or robot.gps.cep, gps.bias_fraction, gps.bias_time, rng)

    def tick(self, now: float) -> None:
        if self.outputs.silent("gps", now):
            return
        site = self.course.site
        mount = self.robot.gps.mount
        ax, ay = self.world.to_world(mount.x, mount.y)
        east, north = (float(v) for v in site.enu_of(ax, ay))
        e, n = self.model.measure(now, east, north)  # the receiver's error runs on during outages
        var = self.model.sigma**2
        if any(a <= now < b for a, b in self.course.gps.outages):
            fix = NavSatFix(latitude=math.nan, longitude=math.nan, status=FixStatus.NO_FIX,
                            position_covariance=(math.inf, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0, math.inf),
                            stamp=now)
        else:
            lat, lon = site.frame.to_lat_lon(e, n)
            fix = NavSatFix(latitude=float(lat), longitude=float(lon), altitude=0.0, status=FixStatus.FIX,
                            position_covariance=(var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var),
                            position_covariance_type=CovarianceType.DIAGONAL_KNOWN, stamp=now)
        self.outputs.publish("gps", topics.GPS_FIX, fix)


class ImuUnit:
    """The IMU: absolute heading in the site's east-north frame, yaw rate with its bias, forward acceleration."""

    def __init__(self, course: Course, robot: RobotProfile, world: World, outputs: DeviceOutputs,
                 rng: np.random.Generator) -> None:
        self.course, self.robot, self.world, self.outputs = course, robot, world, outputs
        self.rate = robot.imu.rate
        spec = robot.imu
        self.model = ImuModel(spec.yaw_noise, spec.yaw_rate_noise, spec.yaw_rate_bias, rng)
        self._last: tuple[float, float] | None = None  # (time, forward speed) of the last sample

    def tick(self, now: float) -> None:
        forward, _, yaw_rate = self.world.body_twist()
        last = self._last
        accel = 0.0 if last is None else (forward - last[1]) / max(now - last[0], 1e-9)
        self._last = (now, forward)
        if self.outputs.silent("imu", now):
            return
        yaw, rate, acc = self.model.measure(self.course.site.world_to_enu_yaw(self.world.heading()), yaw_rate, accel)
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        spec = self.robot.imu
        self.outputs.publish("imu", topics.IMU, Imu(yaw=yaw, yaw_rate=rate, linear_acceleration=acc,
                                                     yaw_variance=spec.yaw_noise**2,
                                                     yaw_rate_variance=spec.yaw_rate_noise**2, stamp=now))


class Camera:
    """The camera: a rendered frame while someone receives them (a driver without subscribers grabs nothing)."""

    def __init__(self, course: Course, robot: RobotProfile, world: World, outputs: DeviceOutputs,
                 runtime: Runtime, truth: GroundTruth, enabled: bool) -> None:
        self.course, self.robot, self.world, self.outputs = course, robot, world, outputs
        self.runtime, self.truth, self.enabled = runtime, truth, enabled
        self.rate = robot.camera.rate
        self.model = CameraModel.from_spec(robot.camera)
        self._rng = runtime.rng("sim/camera")
        self._renderer: CameraRenderer | None = None

    @property
    def renderer(self) -> CameraRenderer:
        """The renderer, built on first use (a run without the camera never pays for it)."""
        if self._renderer is None:
            self._renderer = CameraRenderer(self.course, self.robot.camera, rng=self._rng)
        return self._renderer

    def set_lighting(self, lighting: Lighting) -> None:
        self.renderer.set_lighting(lighting)

    def tick(self, now: float) -> None:
        # The vision module subscribes while it is asked for the cone.
        if not self.enabled or not self.runtime.bus.has_subscribers(topics.CAMERA_IMAGE):
            return
        if self.outputs.silent("camera", now):
            return
        world = self.world
        img, frame_truth = self.renderer.render(world.pose(), world.cones, world.movers, stamp=now,
                                                yaw_rate=world.body_twist()[2])
        self.truth.frames.append(frame_truth)
        self.outputs.publish("camera", topics.CAMERA_IMAGE, Image(data=img, horizontal_fov=self.model.hfov, stamp=now))


class Panel:
    """The sensor board's panel: the bumper, the green and black buttons, the RF remote and the link."""

    rate = PANEL_RATE

    def __init__(self, world: World, gate: CommandGate, truth: GroundTruth) -> None:
        self.world, self.gate, self.truth = world, gate, truth
        #: where it publishes: the backend's outputs, once installed on a runtime
        self.outputs: DeviceOutputs | None = None
        self.rf = RfState(mode=RfMode.AUTONOMOUS, trigger=True)
        self.buttons = Buttons()
        self._release: dict[str, float] = {}
        gate.rf = self.rf

    def set_rf(self, now: float, *, trigger: bool | None = None, manual: bool | None = None) -> None:
        """Press or release the dead-man trigger, or switch the remote's mode."""
        mode = self.rf.mode if manual is None else (RfMode.MANUAL if manual else RfMode.AUTONOMOUS)
        self.rf = RfState(mode=mode, trigger=self.rf.trigger if trigger is None else trigger, stamp=now)
        self.gate.rf = self.rf

    def press(self, now: float, button: str, duration: float = 0.5) -> None:
        """Press the ``green`` or ``black`` button for ``duration`` seconds."""
        if button not in ("green", "black"):
            raise ValueError(f"no button {button!r}: the panel has green and black")
        if button == "green":
            self.truth.green_presses.append(now)
        self._release[button] = now + duration
        self.buttons = Buttons(green=self.buttons.green or button == "green",
                               black=self.buttons.black or button == "black", stamp=now)

    def tick(self, now: float) -> None:
        for button, until in list(self._release.items()):
            if now >= until:
                del self._release[button]
                self.buttons = Buttons(green=self.buttons.green and button != "green",
                                       black=self.buttons.black and button != "black", stamp=now)
        out = self.outputs
        assert out is not None  # installed
        if not out.silent("bumper", now):
            out.publish("bumper", topics.BUMPER, Bool(data=self.world.bumper_pressed, stamp=now))
        out.publish_always(topics.BUTTONS, Buttons(green=self.buttons.green, black=self.buttons.black, stamp=now))
        out.publish_always(topics.RF, RfState(mode=self.rf.mode, trigger=self.rf.trigger, stamp=now))
        out.publish_always(topics.LINK, Bool(data=True, stamp=now))


class TruthRecorder:
    """Not a device of the robot's: the true trajectory, sampled for the report."""

    rate = TRAJECTORY_RATE

    def __init__(self, world: World, truth: GroundTruth) -> None:
        self.world, self.truth = world, truth

    def tick(self, now: float) -> None:
        x, y, th = self.world.pose()
        self.truth.trajectory.append((now, x, y, th))


__all__ = ["Camera", "Device", "DeviceOutputs", "GpsReceiver", "ImuUnit", "MotorBoard", "Panel", "SonarArray",
           "TruthRecorder"]
