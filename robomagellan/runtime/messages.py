"""The typed messages that travel on the bus.

Shaped after the ROS messages robotics users know (``Odometry.pose``,
``Range.range``, ``NavSatFix.latitude``), reduced to the planar robot this
project drives: poses are ``Pose2D`` (x, y, heading) and twists carry the
forward and yaw-rate components. Every message is an immutable dataclass with
a ``stamp``: the runtime-clock time, in seconds, at which the reading was
taken or the command issued.

Frames: ``odom`` is the wheel-odometry frame, ``map`` the local east-north
frame fixed at the localization origin (x east, y north, heading
counter-clockwise from east), ``base_link`` the robot body (x forward, y left).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

class _FromFactory:
    """The default of a field whose default comes from a factory (shown as dataclasses show it)."""

    def __repr__(self) -> str:
        return "<factory>"


_FROM_FACTORY = _FromFactory()


def _direct_init(cls: type) -> type:
    """Give a frozen, slotted message class an ``__init__`` that stores its fields straight into their slots.

    The dataclass's own ``__init__`` goes through ``object.__setattr__`` for
    each field (the class itself forbids setting them); hundreds of messages
    are made per simulated second, and calling each slot's own setter is
    about a third cheaper. Same signature, same defaults, still immutable:
    tests/runtime/test_messages.py checks it against the dataclass's.
    """
    if hasattr(cls, "__post_init__"):
        return cls  # the dataclass's own __init__ calls it; this one would not
    params, body = [], []
    env: dict[str, Any] = {"_FROM_FACTORY": _FROM_FACTORY}
    for f in dataclasses.fields(cls):
        setter = f"_set_{f.name}"
        env[setter] = cls.__dict__[f.name].__set__
        value = f.name
        if f.default is not dataclasses.MISSING:
            env[f"_default_{f.name}"] = f.default
            params.append(f"{f.name}=_default_{f.name}")
        elif f.default_factory is not dataclasses.MISSING:
            env[f"_factory_{f.name}"] = f.default_factory
            params.append(f"{f.name}=_FROM_FACTORY")
            value = f"_factory_{f.name}() if {f.name} is _FROM_FACTORY else {f.name}"
        else:
            params.append(f.name)
        body.append(f"    {setter}(self, {value})\n")
    source = f"def __init__(self, *, {', '.join(params)}):\n" + "".join(body)
    namespace: dict[str, Any] = {}
    exec(source, env, namespace)  # noqa: S102 - the source is built above from the class's own fields
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__module__ = cls.__module__
    init.__annotations__ = dict(cls.__init__.__annotations__)
    init.__dataclass_init__ = cls.__init__  # the general path, kept for the tests
    cls.__init__ = init
    return cls


def _msg(cls: type) -> type:
    return _direct_init(dataclass(frozen=True, slots=True, kw_only=True)(cls))


@_msg
class Pose2D:
    """A planar pose: position in metres, heading in radians (CCW from x)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0


@_msg
class Twist:
    """A velocity command or measurement in the body frame.

    ``linear`` is the forward speed (m/s), ``lateral`` the sideways speed
    (always 0 for a differential drive), ``angular`` the yaw rate (rad/s,
    positive = turning left).
    """

    linear: float = 0.0
    angular: float = 0.0
    lateral: float = 0.0
    stamp: float = 0.0


@_msg
class Odometry:
    """Estimated pose and velocity, with covariance over (x, y, theta)."""

    pose: Pose2D = field(default_factory=Pose2D)
    linear: float = 0.0
    angular: float = 0.0
    #: 3x3 row-major covariance of (x, y, theta); zeros when unknown.
    covariance: tuple[float, ...] = (0.0,) * 9
    frame_id: str = "odom"
    child_frame_id: str = "base_link"
    stamp: float = 0.0

    @property
    def position_sigma(self) -> float:
        """Radius (m) of the 1-sigma position uncertainty (sqrt of the larger eigenvalue)."""
        c = self.covariance
        a, b, d = c[0], c[1], c[4]
        half_trace = 0.5 * (a + d)
        disc = math.sqrt(max(0.0, 0.25 * (a - d) ** 2 + b * b))
        return math.sqrt(max(0.0, half_trace + disc))


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32, as a Python float.

    ROS's ``sensor_msgs/Range`` carries its numbers as float32: a range
    reading is made one where it is taken, so a recording holds exactly what
    the modules saw (a float32 is still a tenth of a micrometre at 4 m).
    """
    return float(np.float32(value))


class RadiationType(IntEnum):
    ULTRASOUND = 0
    INFRARED = 1


@_msg
class Range:
    """One range sensor reading (ROS ``sensor_msgs/Range``).

    ``range`` is ``math.inf`` when nothing was within ``max_range`` (no echo).
    The limits and the beam are the sensor's, as its description gives them
    (``robomagellan.robot.Sonar.reading`` fills them in); what a reading
    means is ``robomagellan.robot.sonar_echo``. ``variance`` is the
    reading's, m^2 (ROS 2 Jazzy's field; 0 = unknown). Its numbers are
    float32 values (:func:`float32`, as ROS carries them), made so where the reading is taken.
    """

    range: float
    min_range: float
    max_range: float
    field_of_view: float
    radiation_type: RadiationType = RadiationType.ULTRASOUND
    variance: float = 0.0
    frame_id: str = ""
    stamp: float = 0.0


class FixStatus(IntEnum):
    NO_FIX = -1
    FIX = 0
    SBAS_FIX = 1
    GBAS_FIX = 2


class CovarianceType(IntEnum):
    """How a fix's ``position_covariance`` was obtained (ROS ``NavSatFix.COVARIANCE_TYPE_*``)."""

    UNKNOWN = 0  # no estimate: the receiver gave nothing to make one from
    APPROXIMATED = 1  # from the receiver's HDOP and an assumed error per unit of it
    DIAGONAL_KNOWN = 2  # the variances are known (the simulator's noise model)
    KNOWN = 3


@_msg
class NavSatFix:
    """A GNSS fix (ROS ``sensor_msgs/NavSatFix``), WGS84 degrees and metres."""

    latitude: float
    longitude: float
    altitude: float = 0.0
    status: FixStatus = FixStatus.FIX
    #: 3x3 row-major covariance in east-north-up metres^2.
    position_covariance: tuple[float, ...] = (0.0,) * 9
    position_covariance_type: CovarianceType = CovarianceType.UNKNOWN
    frame_id: str = "gps"
    stamp: float = 0.0


@_msg
class Imu:
    """A planar IMU reading: heading and yaw rate, with their variances.

    ``yaw`` is the absolute heading in the map frame (radians CCW from east),
    as a magnetometer-aided AHRS reports it; NaN when the device gives none.
    """

    yaw: float = math.nan
    yaw_rate: float = 0.0
    linear_acceleration: float = 0.0
    yaw_variance: float = 0.0
    yaw_rate_variance: float = 0.0
    frame_id: str = "imu"
    stamp: float = 0.0


@_direct_init
@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Image:
    """A camera frame: ``data`` is a ``height x width x 3`` uint8 RGB array."""

    data: np.ndarray
    encoding: str = "rgb8"
    #: horizontal field of view of the camera that took it, radians
    horizontal_fov: float = math.radians(62.0)
    frame_id: str = "camera"
    stamp: float = 0.0

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])


@_msg
class Path:
    """A route: poses in ``frame_id`` (``map`` unless said otherwise)."""

    poses: tuple[Pose2D, ...] = ()
    frame_id: str = "map"
    stamp: float = 0.0

    @property
    def points(self) -> np.ndarray:
        """The route's positions as an ``N x 2`` array."""
        return np.array([(p.x, p.y) for p in self.poses], dtype=float).reshape(-1, 2)


@_msg
class Bool:
    """A boolean reading, such as the bumper's contact."""

    data: bool
    stamp: float = 0.0


@_msg
class Buttons:
    """The robot's panel buttons."""

    green: bool = False
    black: bool = False
    stamp: float = 0.0


class RfMode(IntEnum):
    MANUAL = 0
    AUTONOMOUS = 1


@_msg
class RfState:
    """The RF remote: mode switch and the dead-man trigger."""

    mode: RfMode = RfMode.AUTONOMOUS
    trigger: bool = False
    stamp: float = 0.0


@_msg
class WheelSpeeds:
    """Left and right wheel (side) surface speeds in m/s."""

    left: float = 0.0
    right: float = 0.0
    stamp: float = 0.0


@_msg
class ConeDetection:
    """A cone seen by the camera, in the body frame.

    ``bearing`` is radians, positive to the left; ``distance`` metres along
    the ground from the camera; ``confidence`` in [0, 1]; ``box`` where the
    cone is in the frame (pixels: x, y, width, height), for drawing it.
    """

    found: bool
    bearing: float = 0.0
    distance: float = 0.0
    confidence: float = 0.0
    box: tuple[int, int, int, int] | None = None
    stamp: float = 0.0


@_msg
class MapMatch:
    """The robot's position found by matching the sonars' echoes to the site's map, in the ``map`` frame.

    ``covariance`` is (xx, xy, yx, yy); ``echoes`` how many were matched, ``inliers`` how many fell on the
    map's obstacles. ``withdraw``: the echoes since the matches before no longer fit the map where the
    estimate puts them, but clearly elsewhere (at ``x``, ``y``): what those matches said is to be forgotten.
    """

    x: float
    y: float
    covariance: tuple[float, float, float, float]
    echoes: int = 0
    inliers: int = 0
    stamp: float = 0.0
    withdraw: bool = False


@_msg
class SonarHealth:
    """Which sonars are not to be believed now, and why (``(name, reason)`` pairs; empty: all are fine)."""

    blind: tuple[tuple[str, str], ...] = ()
    stamp: float = 0.0

    def is_blind(self, name: str) -> bool:
        return any(n == name for n, _ in self.blind)


class Level(IntEnum):
    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@_msg
class Diagnostic:
    """Something the operator should know: a module failed, a reading went stale."""

    name: str
    level: Level
    message: str
    detail: str = ""
    stamp: float = 0.0


@_msg
class Transition:
    """The state machine changed state."""

    source: str
    target: str
    line: int = 0
    stamp: float = 0.0


@_msg
class ModuleReport:
    """A result or progress figure reported by a module (``Module.report``)."""

    module: str
    values: tuple[tuple[str, Any], ...] = ()
    stamp: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.values)
