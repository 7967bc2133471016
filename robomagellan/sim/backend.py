"""The simulated executive level: a pymunk world behind the conversion layer's topics.

:class:`SimBackend` implements :class:`robomagellan.executive.backend.Backend`.
It talks to the rest of the system only through the executive topics of
:mod:`robomagellan.executive.topics` - exactly what the real boards offer -
and is composed of one small class per simulated device
(:mod:`.devices`): the motor board (``/cmd_vel`` through the shared
:class:`~robomagellan.executive.drive.CommandGate` and
:class:`~robomagellan.executive.drive.DiffDrive`, a PI wheel-speed loop on
the simulated encoders, ``/odom`` and ``/wheels/*``), the sonar array, the
GPS receiver, the IMU, the camera and the panel (``/bumper``,
``/buttons``, ``/rf``, ``/link``), each at its own rate, each reading
stamped when it was taken.

Time: one clock, the runtime's. Physics steps at a fixed rate (100 Hz by
default) on it, the devices are sampled on its ticks, and the world is told
the time of each step; so a headless run goes as fast as the CPU allows and
the same seed gives the same run. Noise comes from ``runtime.rng("sim/<sensor>")``.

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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..executive import topics
from ..executive.backend import SiteMap
from ..executive.drive import CommandGate
from ..robot.profile import DEFAULT_ROBOT, RobotProfile, load_robot
from ..runtime import Module, Runtime
from ..runtime.messages import Twist
from .camera import CameraRenderer
from .course import DEFAULT_COURSE, MAPS_ROOT, SENSORS, Course, load_course
from .devices import Camera, Device, DeviceOutputs, GpsReceiver, ImuUnit, MotorBoard, Panel, SonarArray, TruthRecorder
from .sensors import SensorSwitch
from .truth import GroundTruth
from .world import Contact, World


class SimulatorModule(Module):
    """Hosts the simulator's loops in the runtime (the executive level is not switched off)."""

    name = "simulator"
    description = "the simulated robot and world (executive level)"
    enabled_at_start = True

    def attach(self, backend: SimBackend) -> None:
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
        self.gate = CommandGate(command_timeout)
        self.truth = GroundTruth(self.world, self.course)
        self.panel = Panel(self.world, self.gate, self.truth)
        #: pushes under way: (until, east velocity, north velocity), world frame
        self._pushes: list[tuple[float, float, float]] = []
        self.pushes: list[dict[str, float]] = []
        self.runtime: Runtime | None = None
        self.outputs: DeviceOutputs | None = None
        self.motors: MotorBoard | None = None
        self.camera_device: Camera | None = None
        self._devices: list[Device] = []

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
        """Build the devices on ``runtime`` (their topics, their seeded noise) and add the simulator's loops."""
        if self.runtime is not None:
            raise RuntimeError("a SimBackend drives one run; create a new one for another run")
        self.runtime = runtime
        course, robot, world = self.course, self.robot, self.world
        outputs = self.outputs = DeviceOutputs(runtime, course)
        runtime.on_cleanup(runtime.bus.listen(topics.CMD_VEL, Twist, self._on_cmd_vel))
        self.panel.outputs = outputs
        self.motors = MotorBoard(robot, self.gate, outputs, runtime.rng("sim/wheels"))
        self.camera_device = Camera(course, robot, world, outputs, runtime, self.truth, self.camera)
        # Sampled in this order on a physics tick: the motor board first (it uses the encoders of the last period).
        self._devices = [self.motors, TruthRecorder(world, self.truth),
                         SonarArray(robot, world, outputs, runtime),
                         GpsReceiver(course, robot, world, outputs, runtime.rng("sim/gps")),
                         ImuUnit(course, robot, world, outputs, runtime.rng("sim/imu")),
                         self.camera_device, self.panel]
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
        switches = {} if self.outputs is None else self.outputs.switches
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
            "sensor_dropouts": {n: s.dropped for n, s in switches.items() if s.dropped},
            **({"pushes": list(self.pushes)} if self.pushes else {}),
        }

    # Controls for tests and the course script -----------------------------------

    def sensor(self, name: str) -> SensorSwitch:
        """The failure switches of one sensor (``gps``, ``camera``, ``us3`` ...); after ``install``."""
        if self.outputs is None:
            raise RuntimeError("install() the backend on a runtime first: the failure switches are seeded by it")
        try:
            return self.outputs.switches[name]
        except KeyError:
            raise KeyError(f"no sensor {name!r} (sensors: {', '.join(SENSORS)})") from None

    def set_rf(self, *, trigger: bool | None = None, manual: bool | None = None) -> None:
        """Press or release the dead-man trigger, or switch the remote's mode."""
        self.panel.set_rf(self._now(), trigger=trigger, manual=manual)

    def press(self, button: str, duration: float = 0.5) -> None:
        """Press the ``green`` or ``black`` panel button for ``duration`` seconds."""
        self.panel.press(self._now(), button, duration)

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
        renderer = self.renderer
        renderer.set_lighting(dataclasses.replace(renderer.lighting, **changes))

    @property
    def renderer(self) -> CameraRenderer:
        """The camera's renderer, built on first use (a run without the camera never pays for it)."""
        if self.camera_device is None:
            raise RuntimeError("install() the backend on a runtime first: the camera's noise is seeded by it")
        return self.camera_device.renderer

    # Internals ---------------------------------------------------------------

    def _now(self) -> float:
        try:
            return self.runtime.clock.now() if self.runtime is not None else 0.0
        except RuntimeError:  # no loop running yet
            return 0.0

    def _on_cmd_vel(self, twist: Twist) -> None:
        self.gate.accept(twist, self.runtime.clock.now())  # type: ignore[union-attr]

    def _stop_wheels(self) -> None:
        if self.motors is not None:
            self.motors.stop()

    def _start_tasks(self, runtime: Runtime) -> None:
        for press in self.course.buttons:
            runtime.spawn(self._scripted(press.at, lambda b=press: self.press(b.button, b.duration)), "sim/script")
        for at, lighting in self.course.lighting_changes:
            runtime.spawn(self._scripted(at, lambda li=lighting: self.renderer.set_lighting(li)), "sim/script")
        for event in self.course.rf_events:
            runtime.spawn(self._scripted(event.at, lambda e=event: self.set_rf(trigger=e.trigger, manual=e.manual)),
                          "sim/script")
        jobs = [_Periodic(device.rate, device.tick) for device in self._devices]
        runtime.spawn(self._physics(jobs), "sim/physics", critical=True)

    async def _scripted(self, at: float, action: Callable[[], None]) -> None:
        await self.runtime.clock.sleep_until(at)  # type: ignore[union-attr]
        action()

    async def _physics(self, jobs: list[_Periodic]) -> None:
        """The simulator's one loop: at each physics tick, the readings that are due, then a step.

        Devices keep their own rates but are sampled on physics ticks, in a
        fixed order: one wake-up per step instead of one per reading, and a
        reading whose rate does not divide the physics rate jitters by at
        most one step.
        """
        dt = 1.0 / self.physics_rate
        motors = self.motors
        assert motors is not None  # installed
        async for now in self.runtime.clock.rate(self.physics_rate):  # type: ignore[union-attr]
            for job in jobs:
                if now >= job.due:
                    job.run(now)
            left, right = motors.advance(dt)
            self.world.step(now, dt, left, right, self._drift(now))

    def _drift(self, now: float) -> tuple[float, float]:
        """The pushes under way at ``now``, summed (m/s, world frame)."""
        if not self._pushes:
            return 0.0, 0.0
        self._pushes = [p for p in self._pushes if p[0] > now + 1e-9]
        return sum(p[1] for p in self._pushes), sum(p[2] for p in self._pushes)


@dataclass
class _Periodic:
    """A device's reading (or control step) taken every ``1 / rate`` seconds, on absolute deadlines."""

    rate: float
    tick: Callable[[float], None]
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


def _contact_dict(c: Contact) -> dict[str, Any]:
    return {"time": round(c.time, 3), "x": round(c.x, 3), "y": round(c.y, 3), "what": c.what, "part": c.part,
            "speed": round(c.speed, 3)}


__all__ = ["GroundTruth", "SimBackend", "SimulatorModule"]
