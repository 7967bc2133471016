"""The simulated executive level: a pymunk world behind the conversion layer's topics.

:class:`SimBackend` implements :class:`robomagellan.executive.backend.Backend`.
It talks to the rest of the system only through the executive topics of
:mod:`robomagellan.executive.topics` - exactly what the real boards offer:

- it accepts ``/cmd_vel`` (Twist) and turns it into wheel setpoints with the
  shared :class:`~robomagellan.executive.drive.DiffDrive` and
  :class:`~robomagellan.executive.drive.CommandGate` (stale command,
  dead-man released, manual mode -> zero); a PI wheel-speed loop on the
  simulated encoders drives the motors;
- it publishes ``/odom`` (dead reckoning from encoder ticks), ``/wheels/*``,
  ``/sonar/us1..us11``, ``/gps/fix``, ``/imu``, ``/camera/image``,
  ``/bumper``, ``/buttons``, ``/rf`` and ``/link``, each at its own rate, each
  reading stamped when it was taken.

Time: physics steps at a fixed rate (100 Hz by default) on the runtime clock,
so a headless run goes as fast as the CPU allows and the same seed gives the
same run. Noise comes from ``runtime.rng("sim/<sensor>")``.

Ground truth (true pose, trajectory, contacts, cones, distance) stays on this
object (:attr:`SimBackend.truth`, :meth:`SimBackend.ground_truth`): the run
report, the viewer and the progress line get it from the run, never a
module of the robot.

Frames on the bus: ``/odom`` starts at (0, 0, 0) where the robot starts, x
forward (the ROS odom convention); ``/imu`` yaw is the heading in the local
east-north frame (radians counter-clockwise from east); ``/gps/fix`` is WGS84.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


from ..executive import topics
from ..executive.backend import SiteMap
from ..executive.drive import CommandGate, DiffDrive
from ..executive.odometry import WheelOdometry
from ..geo.planar import body_to_world
from ..robot.profile import DEFAULT_ROBOT, RobotProfile, load_robot
from ..runtime import Module, Runtime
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
    Twist,
    WheelSpeeds,
)
from .camera import CameraModel, CameraRenderer, FrameTruth
from .course import DEFAULT_COURSE, MAPS_ROOT, SENSORS, Course, load_course
from .dynamics import Encoder, SideDrive, WheelSpeedController
from .sensors import GpsModel, ImuModel, SensorSwitch, sonar_ray_offsets, sonar_reading
from .world import Contact, World

PANEL_RATE = 20.0  # Hz: bumper, buttons, RF and link, as the sensor board reports them
TRAJECTORY_RATE = 10.0  # Hz: ground-truth samples kept for the report
_MOVED, _TURNED = 0.05, math.radians(5.0)  # from the start pose: the robot has started its run


@dataclass
class GroundTruth:
    """What really happened in the simulated world (for tests, the report and the viewer only)."""

    backend: "SimBackend"
    #: (time, x, y, theta) in the world (map) frame, sampled at TRAJECTORY_RATE
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    #: the last camera frames' truth (what was in view), newest last
    frames: deque = field(default_factory=lambda: deque(maxlen=64))
    #: when the green (start) button was pressed, in order
    green_presses: list[float] = field(default_factory=list)

    def start_time(self) -> float:
        """When the run's clock started: the green (start) button's first press, as at the competition.

        The robot may stand at the start line before that (its GPS fixing, the
        origin being set); a behaviour that does not wait for the button gets
        no free time: the clock starts when the robot first moves (5 cm) or
        turns (5 degrees), if earlier.
        Neither: 0, the simulation's start.
        """
        pressed = self.green_presses[0] if self.green_presses else math.inf
        moved = math.inf
        if self.trajectory:
            _, x0, y0, th0 = self.trajectory[0]
            moved = next((t for t, x, y, th in self.trajectory
                          if math.hypot(x - x0, y - y0) > _MOVED or abs(math.remainder(th - th0, math.tau)) > _TURNED),
                         math.inf)
        start = min(pressed, moved)
        return 0.0 if start == math.inf else start

    @property
    def world(self) -> World:
        return self.backend.world

    def pose(self) -> Pose2D:
        """True pose of the robot in the world (map) frame."""
        x, y, th = self.world.pose()
        return Pose2D(x=x, y=y, theta=th)

    def lat_lon(self) -> tuple[float, float]:
        x, y, _ = self.world.pose()
        lat, lon = self.backend.course.site.to_lat_lon(x, y)
        return float(lat), float(lon)

    @property
    def contacts(self) -> list[Contact]:
        return list(self.world.contacts)

    @property
    def collisions(self) -> list[Contact]:
        """Contacts with anything but a cone."""
        return [c for c in self.world.contacts if c.is_collision]

    @property
    def distance(self) -> float:
        """Distance driven (m) along the true path."""
        return self.world.distance

    def cone_states(self) -> list[dict[str, Any]]:
        out = []
        for c in self.world.cones:
            x, y = c.position
            out.append({"name": c.name, "final": c.spec.final, "bonus": c.spec.bonus, "x": x, "y": y,
                        "touched_at": c.touched_at, "touched_by": c.touched_by,
                        "moved": round(c.max_displacement, 3), "was_moved": c.moved,
                        "knocked_over": c.knocked_over})
        return out

    def frame_at(self, stamp: float) -> FrameTruth | None:
        """The truth of the frame with that stamp (recent frames only)."""
        for f in reversed(self.frames):
            if abs(f.stamp - stamp) < 1e-9:
                return f
        return None


class SimulatorModule(Module):
    """Hosts the simulator's loops in the runtime (the executive level is not switched off)."""

    name = "simulator"
    description = "the simulated robot and world (executive level)"
    enabled_at_start = True

    def attach(self, backend: "SimBackend") -> None:
        self.backend = backend

    async def run(self) -> None:
        self.backend._start_tasks(self.runtime)

    def on_stop(self) -> None:
        self.backend._stop_wheels()


class SimBackend:
    """The simulated executive level for one course and one robot.

    Everything a user can get wrong (course, map, robot, start pose) is
    checked here, in the constructor, before anything runs.
    """

    name = "sim"
    simulated = True

    def __init__(self, course: str | Path = DEFAULT_COURSE, robot: str | Path = DEFAULT_ROBOT, *,
                 physics_rate: float = 100.0, command_timeout: float = 0.5, camera: bool = True,
                 maps_root: Path = MAPS_ROOT) -> None:
        if not 10.0 <= physics_rate <= 2000.0:
            raise ValueError(f"physics_rate must be within 10..2000 Hz, got {physics_rate!r}")
        self.course: Course = load_course(course, maps_root)
        self.robot: RobotProfile = load_robot(robot)
        self.physics_rate = physics_rate
        self.command_timeout = command_timeout
        self.camera = camera
        self.world = World(self.course, self.robot)
        self._check_start()
        self.drive = DiffDrive(self.robot.track_width, self.robot.max_wheel_speed)
        self.gate = CommandGate(command_timeout)
        self.truth = GroundTruth(self)
        self.camera_model = CameraModel.from_spec(self.robot.camera)
        self._renderer: CameraRenderer | None = None
        self.rf = RfState(mode=RfMode.AUTONOMOUS, trigger=True)
        self.buttons = Buttons()
        self._button_release: dict[str, float] = {}
        #: pushes under way: (until, east velocity, north velocity), world frame
        self._pushes: list[tuple[float, float, float]] = []
        self.pushes: list[dict[str, float]] = []
        self.runtime: Runtime | None = None
        self.switches: dict[str, SensorSwitch] = {}
        self._imu_last: tuple[float, float] | None = None
        p = self.robot
        self._sides = [self._side(), self._side()]  # left, right
        self._slip = [p.slip, p.slip]
        self._radius_scale = p.true_wheel_radius / p.wheel_radius
        self._odometry = WheelOdometry(p.track_width)
        self._ray_offsets = [float(a) for a in sonar_ray_offsets(p.sonar)]
        #: (sonar, topic) of every sonar, in firing order
        self._sonar_fan = [(sonar, topics.sonar_topic(sonar.name)) for sonar in p.sonars]
        self._fan_radius = max(math.hypot(s.x, s.y) for s in p.sonars)

    def _check_start(self) -> None:
        """The robot must fit where it starts: not in an obstacle, on a cone or off the map."""
        c, p = self.course, self.robot
        s = c.start
        if c.site.footprint_blocked(s.place.x, s.place.y, s.theta, p.length, p.width):
            raise c.error("start", f"the {p.name} ({p.length} x {p.width} m) does not fit at the start pose: it "
                                   f"overlaps an obstacle of the map or its edge ({s.place.x:.1f}, {s.place.y:.1f} m)")
        overlap = self.world.overlapping_robot()
        if overlap:
            what = overlap[0].replace(":", " '", 1) + "'" if ":" in overlap[0] else overlap[0]
            raise c.error("start", f"the {p.name} would start touching {what}")

    # Backend protocol ---------------------------------------------------------

    def install(self, runtime: Runtime) -> None:
        """Advertise the executive topics and add the simulator's loops to ``runtime``."""
        if self.runtime is not None:
            raise RuntimeError("a SimBackend drives one run; create a new one for another run")
        self.runtime = runtime
        bus = runtime.bus
        self._pub = {name: bus.advertise(name, typ) for name, typ in topics.TYPES.items()
                     if name in _PUBLISHED}
        bus.listen(topics.CMD_VEL, Twist, self._on_cmd_vel)
        for name in SENSORS:
            self.switches[name] = SensorSwitch(name, runtime.rng(f"sim/{name}/faults"))
        for fault in self.course.faults:
            self.switches[fault.sensor].set(fault.mode, fault.dropout, fault.start, fault.until)
        p = self.robot
        self._sonar_rng = {s.name: runtime.rng(f"sim/{s.name}") for s in p.sonars}
        gps = self.course.gps
        self._gps = GpsModel(gps.cep or p.gps.cep, gps.bias_fraction, gps.bias_time, runtime.rng("sim/gps"))
        self._imu = ImuModel(p.imu.yaw_noise, p.imu.yaw_rate_noise, p.imu.yaw_rate_bias, runtime.rng("sim/imu"))
        self._wheel_rng = runtime.rng("sim/wheels")
        self._camera_rng = runtime.rng("sim/camera")
        runtime.add_module(SimulatorModule).attach(self)

    def course_variables(self) -> dict[str, Any]:
        """What the course announces to the team (see ``Course.announced_variables``)."""
        return self.course.announced_variables()

    @property
    def course_name(self) -> str:
        return self.course.name

    @property
    def course_file(self) -> Path:
        return self.course.path

    def site(self) -> SiteMap:
        """The course's site: its map.yaml and the map, already read (the planner and the viewer share it)."""
        return SiteMap(self.course.site.map_path, self.course.site.costmap)

    def ground_truth(self) -> GroundTruth:
        return self.truth

    def summary(self) -> dict[str, Any]:
        """Ground-truth figures for the run report."""
        x, y, th = self.world.pose()
        lat, lon = self.truth.lat_lon()
        final = next(c for c in self.world.cones if c.spec.final)
        fx, fy = final.position
        return {
            "backend": self.name,
            "course": self.course.name,
            "robot": self.robot.name,
            "sim_time": round(self.world.time, 3),
            "distance_driven": round(self.world.distance, 3),
            "final_pose": {"x": round(x, 3), "y": round(y, 3), "theta": round(th, 4),
                           "latitude": lat, "longitude": lon},
            "distance_to_final_cone": round(math.hypot(fx - x, fy - y), 3),
            "final_cone_touched": final.touched_at is not None,
            "start_time": round(self.truth.start_time(), 3),
            "cones": self.truth.cone_states(),
            "collisions": [_contact_dict(c) for c in self.truth.collisions],
            "contacts": len(self.world.contacts),
            "sensor_dropouts": {n: s.dropped for n, s in self.switches.items() if s.dropped},
            **({"pushes": list(self.pushes)} if self.pushes else {}),
        }

    # Controls for tests and the course script -----------------------------------

    def sensor(self, name: str) -> SensorSwitch:
        """The failure switches of one sensor (``gps``, ``camera``, ``us3`` ...)."""
        try:
            return self.switches[name]
        except KeyError:
            raise KeyError(f"no sensor {name!r} (sensors: {', '.join(SENSORS)})") from None

    def set_rf(self, *, trigger: bool | None = None, manual: bool | None = None) -> None:
        """Press or release the dead-man trigger, or switch the remote's mode."""
        mode = self.rf.mode if manual is None else (RfMode.MANUAL if manual else RfMode.AUTONOMOUS)
        self.rf = RfState(mode=mode, trigger=self.rf.trigger if trigger is None else trigger, stamp=self._now())
        self.gate.rf = self.rf

    def press(self, button: str, duration: float = 0.5) -> None:
        """Press the ``green`` or ``black`` panel button for ``duration`` seconds."""
        if button not in ("green", "black"):
            raise ValueError(f"no button {button!r}: the panel has green and black")
        now = self._now()
        if button == "green":
            self.truth.green_presses.append(now)
        self._button_release[button] = now + duration
        self.buttons = Buttons(green=self.buttons.green or button == "green",
                               black=self.buttons.black or button == "black", stamp=now)

    def push(self, vx: float, vy: float, seconds: float) -> None:
        """Drift the robot at (vx, vy) m/s in the world frame for ``seconds``, on top of its wheels' motion.

        A disturbance for tests (thesis test 2: the robot is carried off its
        route): the ground under the tyres moves, as on a slope or a slippery
        patch - the wheels and their encoders do not see it, the GPS and the
        collisions do; the tyres' friction still bounds how hard it pulls.
        Pushes add up while they overlap.
        """
        if not (math.isfinite(vx) and math.isfinite(vy) and seconds > 0):
            raise ValueError(f"push needs finite velocities and a positive duration, got {vx!r}, {vy!r}, {seconds!r}")
        now = self._now()
        self._pushes.append((now + seconds, float(vx), float(vy)))
        self.pushes.append({"t": round(now, 3), "vx": float(vx), "vy": float(vy), "seconds": float(seconds)})

    def set_lighting(self, **changes: Any) -> None:
        """Change the light from the next frame (``brightness=0.5``, ``color_temperature=3500`` ...)."""
        self.renderer.set_lighting(dataclasses.replace(self.renderer.lighting, **changes))

    @property
    def renderer(self) -> CameraRenderer:
        """The camera's renderer, built on first use (a run without the camera never pays for it)."""
        if self._renderer is None:
            if self.runtime is None:
                raise RuntimeError("install() the backend on a runtime first: the camera's noise is seeded by it")
            self._renderer = CameraRenderer(self.course, self.robot.camera, rng=self._camera_rng)
        return self._renderer

    # Internals ---------------------------------------------------------------

    def _now(self) -> float:
        try:
            return self.runtime.clock.now() if self.runtime is not None else 0.0
        except RuntimeError:  # no loop running yet
            return 0.0

    def _side(self) -> SideDrive:
        p = self.robot
        return SideDrive(WheelSpeedController(p.kp, p.ki, p.motor_no_load_speed),
                         Encoder(p.encoder_counts_per_rev, p.wheel_radius), p.motor_time_constant,
                         p.motor_no_load_speed)

    def _on_cmd_vel(self, twist: Twist) -> None:
        self.gate.accept(twist, self.runtime.clock.now())  # type: ignore[union-attr]

    def _stop_wheels(self) -> None:
        for side in self._sides:
            side.duty = 0.0
            side.controller.integral = 0.0

    def _start_tasks(self, runtime: Runtime) -> None:
        p = self.robot
        self.gate.rf = self.rf
        for press in self.course.buttons:
            runtime.spawn(self._scripted(press.at, lambda b=press: self.press(b.button, b.duration)), "sim/script")
        for at, lighting in self.course.lighting_changes:
            runtime.spawn(self._scripted(at, lambda li=lighting: self.renderer.set_lighting(li)), "sim/script")
        for event in self.course.rf_events:
            runtime.spawn(self._scripted(event.at, lambda e=event: self.set_rf(trigger=e.trigger, manual=e.manual)),
                          "sim/script")
        jobs = [
            _Periodic(p.controller_rate, self._control),  # first: it uses the encoders of the last period
            _Periodic(TRAJECTORY_RATE, self._record),
            _Periodic(p.sonar_rate, self._sonars),
            _Periodic(p.gps.rate, self._gps_fix),
            _Periodic(p.imu.rate, self._imu_reading),
            _Periodic(p.camera.rate, self._camera_frame),
            _Periodic(PANEL_RATE, self._panel),
        ]
        runtime.spawn(self._physics(jobs), "sim/physics", critical=True)

    async def _scripted(self, at: float, action) -> None:
        await self.runtime.clock.sleep_until(at)  # type: ignore[union-attr]
        action()

    async def _physics(self, jobs: list["_Periodic"]) -> None:
        """The simulator's one loop: at each physics tick, the readings that are due, then a step.

        Sensors keep their own rates but are sampled on physics ticks, in a
        fixed order: one wake-up per step instead of one per reading, and a
        reading whose rate does not divide the physics rate jitters by at
        most one step.
        """
        dt = 1.0 / self.physics_rate
        async for now in self.runtime.clock.rate(self.physics_rate):  # type: ignore[union-attr]
            for job in jobs:
                if now >= job.due:
                    job.run(now)
            self._step(dt)

    def _record(self, now: float) -> None:
        x, y, th = self.world.pose()
        self.truth.trajectory.append((now, x, y, th))

    def _control(self, now: float) -> None:
        """The motor board's period: read encoders, publish odometry, obey the gate, update duties."""
        dt = 1.0 / self.robot.controller_rate
        p = self.robot
        # Longitudinal slip of each side wanders slowly around the profile's mean (never negative).
        noise = self._wheel_rng.standard_normal(2).tolist()
        slip = self._slip
        for k in range(2):
            slip[k] = max(0.0, slip[k] + 0.04 * (p.slip - slip[k]) + 0.0007 * noise[k])
        linear, angular = self.gate.command(now)
        left_sp, right_sp, _ = self.drive.wheel_speeds(linear, angular)
        left, right = self._sides
        ml, tl = left.control(left_sp, dt)
        mr, tr = right.control(right_sp, dt)
        enc = left.encoder
        self._odometry.integrate(enc.counts_to_metres(tl), enc.counts_to_metres(tr))
        if not self._silent("encoders", now):
            self._publish("encoders", topics.WHEELS_MEASURED, WheelSpeeds(left=ml, right=mr, stamp=now))
            o = self._odometry
            v, w = self.drive.twist(ml, mr)
            self._publish("encoders", topics.ODOM, Odometry(pose=Pose2D(x=o.x, y=o.y, theta=o.theta), linear=v,
                                                            angular=w, covariance=o.covariance(), stamp=now))
        self._pub[topics.WHEELS_SETPOINT].publish(WheelSpeeds(left=left_sp, right=right_sp, stamp=now))

    def _step(self, dt: float) -> None:
        scale = self._radius_scale
        left, right = self._sides
        left.advance(dt)
        right.advance(dt)
        drift = (0.0, 0.0)
        if self._pushes:
            now = self.world.time
            self._pushes = [p for p in self._pushes if p[0] > now + 1e-9]
            drift = (sum(p[1] for p in self._pushes), sum(p[2] for p in self._pushes))
        self.world.step(dt, left.speed * scale * (1.0 - self._slip[0]), right.speed * scale * (1.0 - self._slip[1]),
                        drift)

    def _silent(self, sensor: str, now: float) -> bool:
        return self.switches[sensor].silent(now)

    def _publish(self, sensor: str, topic: str, message: Any) -> None:
        self._pub[topic].publish(self.switches[sensor].output(message.stamp, message))

    # Sensors -------------------------------------------------------------------

    def _sonars(self, now: float) -> None:
        p = self.robot
        model = p.sonar
        x, y, th = self.world.pose()
        c, s = math.cos(th), math.sin(th)
        reach = model.max_range + 0.5
        # One query first: with nothing within reach of the whole fan, every sonar hears no echo.
        clear = self.world.clearance((x, y), reach + self._fan_radius) == math.inf
        for sonar, topic in self._sonar_fan:
            name = sonar.name
            if self._silent(name, now):
                continue
            hits = None
            if not clear:
                origin = body_to_world(x, y, c, s, sonar.x, sonar.y)
                axis = th + sonar.yaw
                hits = self.world.raycast_hits(origin, [axis + a for a in self._ray_offsets], reach)
            # Nothing in the beam is no echo (sonar_reading draws no noise for it either).
            measured = math.inf if hits is None else sonar_reading(model, hits[0], hits[1], self._sonar_rng[name]).range
            self._publish(name, topic, sonar.reading(measured, now))

    def _gps_fix(self, now: float) -> None:
        if self._silent("gps", now):
            return
        site = self.course.site
        mount = self.robot.gps.mount
        ax, ay = self.world.to_world(mount.x, mount.y)
        east, north = (float(v) for v in site.enu_of(ax, ay))
        e, n = self._gps.measure(now, east, north)  # the receiver's error runs on during outages
        var = self._gps.sigma**2
        if any(a <= now < b for a, b in self.course.gps.outages):
            fix = NavSatFix(latitude=math.nan, longitude=math.nan, status=FixStatus.NO_FIX,
                            position_covariance=(math.inf, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0, math.inf),
                            stamp=now)
        else:
            lat, lon = site.frame.to_lat_lon(e, n)
            fix = NavSatFix(latitude=float(lat), longitude=float(lon), altitude=0.0, status=FixStatus.FIX,
                            position_covariance=(var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var),
                            position_covariance_type=CovarianceType.DIAGONAL_KNOWN, stamp=now)
        self._publish("gps", topics.GPS_FIX, fix)

    def _imu_reading(self, now: float) -> None:
        forward, _, yaw_rate = self.world.body_twist()
        last = self._imu_last
        accel = 0.0 if last is None else (forward - last[1]) / max(now - last[0], 1e-9)
        self._imu_last = (now, forward)
        if self._silent("imu", now):
            return
        yaw, rate, acc = self._imu.measure(self.course.site.world_to_enu_yaw(self.world.heading()), yaw_rate, accel)
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        p = self.robot.imu
        self._publish("imu", topics.IMU, Imu(yaw=yaw, yaw_rate=rate, linear_acceleration=acc,
                                             yaw_variance=p.yaw_noise**2, yaw_rate_variance=p.yaw_rate_noise**2,
                                             stamp=now))

    def _camera_frame(self, now: float) -> None:
        # A frame nobody receives is not rendered (a camera driver without subscribers
        # grabs nothing either): the vision module subscribes while it is asked for the cone.
        if not self.camera or not self.runtime.bus.has_subscribers(topics.CAMERA_IMAGE):  # type: ignore[union-attr]
            return
        if self._silent("camera", now):
            return
        img, frame_truth = self.renderer.render(self.world.pose(), self.world.cones, self.world.movers, stamp=now)
        self.truth.frames.append(frame_truth)
        self._publish("camera", topics.CAMERA_IMAGE, Image(data=img, horizontal_fov=self.camera_model.hfov,
                                                           stamp=now))

    def _panel(self, now: float) -> None:
        for button, until in list(self._button_release.items()):
            if now >= until:
                del self._button_release[button]
                self.buttons = Buttons(green=self.buttons.green and button != "green",
                                       black=self.buttons.black and button != "black", stamp=now)
        if not self._silent("bumper", now):
            self._publish("bumper", topics.BUMPER, Bool(data=self.world.bumper_pressed, stamp=now))
        self._pub[topics.BUTTONS].publish(Buttons(green=self.buttons.green, black=self.buttons.black, stamp=now))
        self._pub[topics.RF].publish(RfState(mode=self.rf.mode, trigger=self.rf.trigger, stamp=now))
        self._pub[topics.LINK].publish(Bool(data=True, stamp=now))


@dataclass
class _Periodic:
    """A reading (or control step) taken every ``1 / rate`` seconds, on absolute deadlines."""

    rate: float
    tick: Any  # Callable[[float], None]
    count: int = 0
    #: the physics tick from which the next reading is due: its deadline, less a nanosecond of rounding
    #: (kept as a number, not worked out again on every physics tick for every reading)
    due: float = field(init=False)

    def __post_init__(self) -> None:
        self.due = self.next_time - 1e-9

    @property
    def next_time(self) -> float:
        return self.count / self.rate

    def run(self, now: float) -> None:
        self.tick(now)
        self.count = max(self.count + 1, int(now * self.rate + 1e-9) + 1)  # skip deadlines already passed
        self.due = self.next_time - 1e-9


_PUBLISHED = {topics.ODOM, topics.WHEELS_MEASURED, topics.WHEELS_SETPOINT, topics.BUMPER, topics.BUTTONS, topics.RF,
              topics.GPS_FIX, topics.IMU, topics.CAMERA_IMAGE, topics.LINK,
              *(topics.sonar_topic(n) for n in topics.SONAR_NAMES)}


def _contact_dict(c: Contact) -> dict[str, Any]:
    return {"time": round(c.time, 3), "x": round(c.x, 3), "y": round(c.y, 3), "what": c.what, "part": c.part,
            "speed": round(c.speed, 3)}


__all__ = ["GroundTruth", "SimBackend", "SimulatorModule"]
