"""Robot profiles: a robot's geometry, drive and sensors, from a data file.

Profiles live in ``robomagellan/data/robots/<name>.yaml`` and are selected by
name (``bruce``, ``pioneer3at``) or given as a path to another ``.yaml``. The
file is the single description of a robot: its body and wheels, the motor and
wheel-speed controller, how wrong its own odometry geometry is, where its
sonars, bumper, camera and GPS antenna are mounted, and its sensors' limits
and noise. The simulator builds its robot from it, the functional modules
take their footprint and sensor mounts from it, the hardware conversion
layer its sensors' limits, the viewer its shape.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

from ..fields import Fields
from ..fileio import ConfigError, read_yaml
from ..runtime.params import STALE_LIMIT, did_you_mean
from .mount import Mount
from .sonar import DEFAULT_TIMEOUT, SONAR_MODELS, SONAR_NAMES, Sonar, SonarModel

ROBOTS_DIR = Path(__file__).resolve().parent.parent / "data" / "robots"
DRIVES = ("skid_steer", "differential")
#: the thesis's competition robot: what a run without ``--robot`` drives
DEFAULT_ROBOT = "bruce"


#: the frames the cone detector takes (pixels a side): a smaller one holds no cone worth finding, a larger
#: one costs the Pi more than a frame period (the Pi camera v2's largest is 3280 x 2464)
CAMERA_MIN_SIDE, CAMERA_MAX_SIDE = 16, 4096
#: a GPS receiver worse than this (m, CEP) is no GPS; 1e300 would poison the filter with NaNs
MAX_CEP = 50.0
#: a sensor read faster than this (Hz) is no sensor this robot has, and its events would never let a run end
MAX_SENSOR_RATE = {"sonars": 100.0, "camera": 120.0, "gps": 50.0, "imu": 1000.0}
#: how far from base_link a sensor may be mounted (m): a robot is a few metres at most
MAX_MOUNT = 5.0


@dataclass(frozen=True)
class CameraSpec:
    mount: Mount
    height: float  # m above the ground
    pitch: float  # radians, positive = looking down
    hfov: float  # radians
    width: int
    height_px: int
    rate: float


@dataclass(frozen=True)
class GpsSpec:
    mount: Mount
    rate: float
    cep: float  # m, radius holding 50 % of fixes


@dataclass(frozen=True)
class ImuSpec:
    rate: float
    yaw_noise: float  # radians
    yaw_rate_noise: float  # rad/s
    yaw_rate_bias: float  # rad/s
    #: how the real chip is mounted (the simulator's IMU is ideal): the robot's heading minus the chip's,
    #: degrees counter-clockwise, and whether it is turned over (z down)
    yaw_offset: float = 0.0
    upside_down: bool = False


@dataclass(frozen=True)
class RobotProfile:
    """Everything the levels need to know about one robot (the simulator all of it)."""

    name: str
    description: str
    drive: str
    length: float
    width: float
    mass: float
    inertia: float
    wheel_radius: float
    wheels_per_side: int
    track_width: float  # nominal effective track, what the robot believes
    encoder_counts_per_rev: float
    max_wheel_speed: float
    motor_no_load_speed: float
    motor_time_constant: float
    traction: float
    controller_rate: float
    kp: float
    ki: float
    wheel_radius_error: float
    track_width_error: float
    slip: float
    bumper_depth: float
    bumper_height: float
    sonar: SonarModel
    sonar_rate: float
    #: us1 (right) .. us11 (left), in firing order
    sonars: tuple[Sonar, ...]
    #: a reading of the robot's own sensors (sonars, bumper, buttons, wheel odometry) older than this (s)
    #: says nothing about now: a condition on it is false, a variable has no value
    reading_timeout: float
    camera: CameraSpec
    gps: GpsSpec
    imu: ImuSpec
    source: Path

    @property
    def true_track_width(self) -> float:
        return self.track_width * (1.0 + self.track_width_error)

    @property
    def true_wheel_radius(self) -> float:
        return self.wheel_radius * (1.0 + self.wheel_radius_error)

    def sonar_named(self, name: str) -> Sonar:
        """The sonar called ``name`` (``us1``..); KeyError names the robot's sonars."""
        for sonar in self.sonars:
            if sonar.name == name:
                return sonar
        raise KeyError(f"robot {self.name} has no sonar {name!r} (sonars: {', '.join(s.name for s in self.sonars)})")


def robot_names(directory: Path = ROBOTS_DIR) -> list[str]:
    """The profiles shipped in ``robomagellan/data/robots``."""
    return sorted(p.stem for p in directory.glob("*.yaml"))


@functools.cache
def default_robot() -> RobotProfile:
    """The default robot's profile (Bruce's): what a module describes when no robot is given."""
    return load_robot(DEFAULT_ROBOT)


def load_robot(name_or_path: str | Path, directory: Path = ROBOTS_DIR) -> RobotProfile:
    """A profile by name (``pioneer3at``) or by path; unknown names get the closest suggestion."""
    text = str(name_or_path)
    path = Path(text)
    if not (text.endswith((".yaml", ".yml")) or path.is_file()):
        path = directory / f"{text}.yaml"
        if not path.is_file():
            known = robot_names(directory)
            raise ConfigError(f"robot '{text}'", f"is not a known robot{did_you_mean(text, known)} "
                                                 f"(known: {', '.join(known)}; or give the path of a profile .yaml)")
    return _parse(path)


def _mount(f: Fields, key: str) -> Mount:
    x, y, yaw = f.numbers(key, 3)
    if max(abs(x), abs(y)) > MAX_MOUNT or abs(yaw) > 360.0:
        raise f.error(key, f"must be [x, y, yaw] with x and y within {MAX_MOUNT:g} m of base_link and the yaw "
                           f"within 360 degrees, got {[x, y, yaw]}")
    return Mount(x, y, math.radians(yaw))


def _parse(path: Path) -> RobotProfile:
    doc = read_yaml(path, "robot profile")
    top = Fields(doc)
    top.only("name", "description", "drive", "body", "wheels", "motors", "speed_controller", "odometry",
             "bumper", "sonars", "camera", "gps", "imu", "reading_timeout")
    body, wheels, motors = top.node("body"), top.node("wheels"), top.node("motors")
    ctl, odo, bumper = top.node("speed_controller"), top.node("odometry", {}), top.node("bumper")
    sonars, cam, gps, imu = top.node("sonars"), top.node("camera"), top.node("gps"), top.node("imu")
    body.only("length", "width", "mass", "inertia")
    wheels.only("radius", "per_side", "track_width", "encoder_counts_per_rev", "max_speed")
    motors.only("no_load_speed", "time_constant", "traction")
    ctl.only("rate", "kp", "ki")
    odo.only("wheel_radius_error", "track_width_error", "slip")
    bumper.only("depth", "height")
    sonars.only("model", "rate", "mounts")
    cam.only("x", "y", "height", "pitch", "hfov", "width", "height_px", "rate")
    gps.only("x", "y", "rate", "cep")
    imu.only("rate", "yaw_noise", "yaw_rate_noise", "yaw_rate_bias", "yaw_offset", "upside_down")

    # Physically sensible ranges: what a RoboMagellan robot (a few kg, under a metre, a few m/s) can be,
    # wide enough for any real one; beyond them the simulation's physics breaks (a NaN pose).
    length = body.number("length", minimum=0.05, maximum=5.0)
    width = body.number("width", minimum=0.05, maximum=5.0)
    mass = body.number("mass", minimum=0.1, maximum=500.0)
    box = mass * (length**2 + width**2) / 12.0  # a uniform box of the body's size and mass
    inertia = body.number("inertia", box, positive=True)
    if not box / 10.0 <= inertia <= box * 10.0:
        raise body.error("inertia", f"must be within 10x of {box:.3g} kg m^2, a uniform box of the body's size and "
                                    f"mass (got {inertia:g})")
    max_speed = wheels.number("max_speed", positive=True, maximum=20.0)
    no_load = motors.number("no_load_speed", positive=True, maximum=50.0)
    if no_load < max_speed:
        raise motors.error("no_load_speed", f"must be at least wheels.max_speed ({max_speed} m/s), "
                                            f"or the motors could never reach the commanded speed")
    if not bumper.number("depth", positive=True, maximum=1.0) < length / 2:
        raise bumper.error("depth", f"must be less than half the body's length ({length} m)")
    model_name = sonars.text("model", choices=tuple(SONAR_MODELS))
    mounts_node = sonars.node("mounts")
    missing = [n for n in SONAR_NAMES if n not in mounts_node.data]
    if missing:
        raise mounts_node.error("", f"needs a mount for every sonar {SONAR_NAMES[0]}..{SONAR_NAMES[-1]}; "
                                    f"missing {', '.join(missing)}")
    mounts_node.only(*SONAR_NAMES)
    model = SONAR_MODELS[model_name]
    timeout = top.number("reading_timeout", DEFAULT_TIMEOUT, minimum=0.01, maximum=STALE_LIMIT)
    fan = tuple(Sonar(n, _mount(mounts_node, n), model, timeout) for n in SONAR_NAMES)
    camera = CameraSpec(
        Mount(cam.number("x", minimum=-MAX_MOUNT, maximum=MAX_MOUNT),
              cam.number("y", 0.0, minimum=-MAX_MOUNT, maximum=MAX_MOUNT)),
        cam.number("height", positive=True, maximum=MAX_MOUNT),
        math.radians(cam.number("pitch", 0.0, minimum=-30.0, maximum=45.0)),
        math.radians(cam.number("hfov", minimum=10.0, maximum=170.0)),
        cam.integer("width", minimum=CAMERA_MIN_SIDE, maximum=CAMERA_MAX_SIDE),
        cam.integer("height_px", minimum=CAMERA_MIN_SIDE, maximum=CAMERA_MAX_SIDE),
        cam.number("rate", positive=True, maximum=MAX_SENSOR_RATE["camera"]),
    )
    return RobotProfile(
        name=top.text("name"),
        description=top.text("description", ""),
        drive=top.text("drive", choices=DRIVES),
        length=length, width=width, mass=mass, inertia=inertia,
        wheel_radius=wheels.number("radius", minimum=0.01, maximum=1.0),
        wheels_per_side=wheels.integer("per_side", 2, minimum=1, maximum=10),
        track_width=wheels.number("track_width", minimum=0.05, maximum=5.0),
        encoder_counts_per_rev=wheels.number("encoder_counts_per_rev", positive=True, maximum=1e6),
        max_wheel_speed=max_speed,
        motor_no_load_speed=no_load,
        motor_time_constant=motors.number("time_constant", minimum=0.001, maximum=10.0),
        traction=motors.number("traction", positive=True, maximum=2.0),
        controller_rate=ctl.number("rate", positive=True, maximum=1000.0),
        kp=ctl.number("kp", minimum=0.0, maximum=1000.0), ki=ctl.number("ki", minimum=0.0, maximum=1000.0),
        wheel_radius_error=odo.number("wheel_radius_error", 0.0, minimum=-0.5, maximum=0.5),
        track_width_error=odo.number("track_width_error", 0.0, minimum=-0.5, maximum=0.5),
        slip=odo.number("slip", 0.0, minimum=0.0, maximum=0.5),
        bumper_depth=bumper.number("depth", positive=True),
        bumper_height=bumper.number("height", positive=True, maximum=2.0),
        sonar=model,
        sonar_rate=sonars.number("rate", positive=True, maximum=MAX_SENSOR_RATE["sonars"]),
        sonars=fan,
        reading_timeout=timeout,
        camera=camera,
        gps=GpsSpec(Mount(gps.number("x", 0.0, minimum=-MAX_MOUNT, maximum=MAX_MOUNT),
                          gps.number("y", 0.0, minimum=-MAX_MOUNT, maximum=MAX_MOUNT)),
                    gps.number("rate", positive=True, maximum=MAX_SENSOR_RATE["gps"]),
                    gps.number("cep", positive=True, maximum=MAX_CEP)),
        imu=ImuSpec(imu.number("rate", positive=True, maximum=MAX_SENSOR_RATE["imu"]),
                    math.radians(imu.number("yaw_noise", minimum=0.0, maximum=45.0)),
                    imu.number("yaw_rate_noise", minimum=0.0, maximum=10.0),
                    imu.number("yaw_rate_bias", minimum=0.0, maximum=10.0),
                    imu.number("yaw_offset", 0.0, minimum=-360.0, maximum=360.0), imu.boolean("upside_down", False)),
        source=path,
    )
