"""The bus's messages as standard ROS 2 messages, and back.

A recording must open in the ecosystem's tools (``ros2 bag``, Foxglove, any
MCAP reader), so every message is written as the ROS message a robotics user
expects: ``nav_msgs/Odometry``, ``sensor_msgs/Imu``, ``Range``, ``NavSatFix``,
``Image``, ``geometry_msgs/Twist``, ``std_msgs`` for the panel and the
remote, ``diagnostic_msgs`` for diagnostics. What has no standard shape (a
cone detection, a transition, a module's report) is a ``std_msgs/String``
holding JSON, readable as it is.

Lossless means that reading back gives the very message that was published,
to the bit, wherever the standard type can carry it:

* a heading becomes a quaternion, and ``2 atan2(z, w)`` is not always the
  heading again (one value in twelve is an ulp off): the quaternion is chosen
  among its neighbours, a few ulps away, so that it is
  (:func:`_exact_inverse`);
* ROS stamps are integer nanoseconds: a stamp survives exactly when it is a
  whole number of nanoseconds, as every time on the virtual clock is
  (``runtime/clock.py``), and is otherwise rounded to the nanosecond;
* ``sensor_msgs/Range`` is float32: the readings are float32 values where they
  are taken (:func:`robomagellan.runtime.messages.float32`), so nothing is lost;
* the types without a header (``geometry_msgs/Twist``, ``std_msgs/Bool``, the
  panel's and the remote's arrays) take their stamp from the time they were
  logged, which is when they were published - and their publishers stamp
  them with that time.

Time: a robot's bag carries the day's Unix time (header stamps and log times
are the runtime's seconds plus the wall time at the run's start, in integer
nanoseconds, so nothing is rounded); a simulated run's bag its simulated time
from zero, as ROS's ``use_sim_time`` bags do. The JSON payloads (cone
detections, transitions, reports) keep the runtime's seconds, as on the bus;
the origin is in the bag's metadata (``clock_origin_ns``).

The functions here are pure: they take a message (and the typestore that
builds ROS messages), give a message. :mod:`.recorder` writes them,
:mod:`.reader` reads them back.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from ..runtime.messages import (
    Bool,
    Buttons,
    ConeDetection,
    CovarianceType,
    Diagnostic,
    FixStatus,
    Image,
    Imu,
    Level,
    ModuleReport,
    NavSatFix,
    Odometry,
    Path,
    Pose2D,
    RadiationType,
    Range,
    RfMode,
    RfState,
    Transition,
    Twist,
    WheelSpeeds,
)

#: the ROS distribution whose message definitions the bags carry (the current long-term release)
STORE = Stores.ROS2_JAZZY


def typestore() -> Typestore:
    """The message definitions recordings are written with."""
    return get_typestore(STORE)


# Time ---------------------------------------------------------------------------------------


def to_nanoseconds(seconds: float) -> int:
    """Runtime seconds as integer nanoseconds (how ROS and MCAP keep time)."""
    return round(seconds * 1e9)


def from_nanoseconds(ns: int) -> float:
    """The runtime time a whole number of nanoseconds stands for (exact for the virtual clock's times)."""
    return ns / 1e9


def _stamp(ts: Typestore, seconds: float, origin_ns: int = 0) -> Any:
    ns = origin_ns + to_nanoseconds(seconds)
    sec, nanosec = divmod(ns, 1_000_000_000)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _header(ts: Typestore, seconds: float, frame_id: str, origin_ns: int = 0) -> Any:
    return ts.types["std_msgs/msg/Header"](stamp=_stamp(ts, seconds, origin_ns), frame_id=frame_id)


def header_seconds(header: Any) -> float:
    """A ROS header's stamp in seconds."""
    return from_nanoseconds(header.stamp.sec * 1_000_000_000 + header.stamp.nanosec)


# Exactly invertible encodings --------------------------------------------------------------


def _exact_inverse(value: float, encode: Callable[[float], tuple[float, ...]],
                   decode: Callable[..., float], reach: int = 4) -> tuple[float, ...]:
    """``encode(value)``, nudged by at most ``reach`` ulps per component so that ``decode`` gives ``value`` back.

    The nudge is far below the encoding's own rounding (a quaternion stays a
    unit one to 1e-15); when no neighbour works the plain encoding is kept.
    """
    plain = encode(value)
    if decode(*plain) == value or not math.isfinite(value):
        return plain
    for radius in range(1, reach + 1):
        for steps in _offsets(len(plain), radius):
            candidate = tuple(_ulps(c, k) for c, k in zip(plain, steps))
            if decode(*candidate) == value:
                return candidate
    return plain


def _offsets(n: int, radius: int) -> list[tuple[int, ...]]:
    """Every ulp offset of ``n`` components whose largest step is ``radius`` (smaller steps first)."""
    grid = [()]
    for _ in range(n):
        grid = [(*g, k) for g in grid for k in range(-radius, radius + 1)]
    return sorted((g for g in grid if max(map(abs, g)) == radius), key=lambda g: sum(map(abs, g)))


def _ulps(x: float, k: int) -> float:
    for _ in range(abs(k)):
        x = math.nextafter(x, math.inf if k > 0 else -math.inf)
    return x


def _half_angle(theta: float) -> tuple[float, float]:
    return math.sin(0.5 * theta), math.cos(0.5 * theta)


def yaw_of(z: float, w: float) -> float:
    """The heading of a rotation about the vertical axis, from its quaternion's ``z`` and ``w``."""
    return math.remainder(2.0 * math.atan2(z, w), 2.0 * math.pi)


def _quaternion(ts: Typestore, theta: float) -> Any:
    z, w = _exact_inverse(theta, _half_angle, yaw_of)
    return ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=z, w=w)


def quaternion_yaw(q: Any) -> float:
    """The heading (rad, CCW from x) of any orientation quaternion: planar yaw, whatever its roll and pitch."""
    x, y, z, w = q.x, q.y, q.z, q.w
    if x == 0.0 and y == 0.0:
        return yaw_of(z, w)  # a planar rotation: read back exactly as written
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _vector(ts: Typestore, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return ts.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _pose(ts: Typestore, p: Pose2D) -> Any:
    return ts.types["geometry_msgs/msg/Pose"](position=ts.types["geometry_msgs/msg/Point"](x=p.x, y=p.y, z=0.0),
                                              orientation=_quaternion(ts, p.theta))


def _pose2d(pose: Any) -> Pose2D:
    return Pose2D(x=pose.position.x, y=pose.position.y, theta=quaternion_yaw(pose.orientation))


#: (x, y, theta) in a ROS 6x6 pose covariance (x, y, z, roll, pitch, yaw)
_PLANAR = (0, 1, 5)


def _covariance6(c3: tuple[float, ...]) -> np.ndarray:
    out = np.zeros(36)
    for i, r in enumerate(_PLANAR):
        for j, c in enumerate(_PLANAR):
            out[6 * r + c] = c3[3 * i + j]
    return out


def _covariance3(c6: np.ndarray) -> tuple[float, ...]:
    return tuple(float(c6[6 * r + c]) for r in _PLANAR for c in _PLANAR)


# One conversion per message type ------------------------------------------------------------


@dataclass(frozen=True)
class Conversion:
    """How one bus message type is written as a ROS message and read back.

    ``encode(ts, msg, origin_ns)`` gives the ROS message, its header stamps
    ``origin_ns`` + the message's runtime stamp (the runtime clock's zero as a
    Unix time: :attr:`~robomagellan.runtime.clock.Clock.epoch_origin_ns`);
    ``decode(ros, logged)`` the bus message (``logged`` is the time it was
    logged, for types without a header), its stamps as written (the reader
    takes the origin off again).
    """

    type: type
    ros_type: str
    encode: Callable[..., Any]
    decode: Callable[[Any, float], Any]


def _encode_odometry(ts: Typestore, m: Odometry, origin_ns: int = 0) -> Any:
    t = ts.types
    twist = t["geometry_msgs/msg/Twist"](linear=_vector(ts, m.linear), angular=_vector(ts, z=m.angular))
    return t["nav_msgs/msg/Odometry"](
        header=_header(ts, m.stamp, m.frame_id, origin_ns), child_frame_id=m.child_frame_id,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(ts, m.pose), covariance=_covariance6(m.covariance)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def _decode_odometry(r: Any, logged: float) -> Odometry:
    return Odometry(pose=_pose2d(r.pose.pose), linear=r.twist.twist.linear.x, angular=r.twist.twist.angular.z,
                    covariance=_covariance3(r.pose.covariance), frame_id=r.header.frame_id,
                    child_frame_id=r.child_frame_id, stamp=header_seconds(r.header))


def _encode_twist(ts: Typestore, m: Twist, origin_ns: int = 0) -> Any:
    # Unstamped, as the issue and ROS 2's convention for /cmd_vel have it (Nav2 through Jazzy publishes
    # geometry_msgs/Twist unless enable_stamped_cmd_vel, teleop_twist_keyboard too, Foxglove's teleop
    # panel): every publisher here stamps a command when it publishes it, so the log time carries the stamp.
    return _plain_twist(ts, m)


def _plain_twist(ts: Typestore, m: Twist) -> Any:
    return ts.types["geometry_msgs/msg/Twist"](linear=_vector(ts, m.linear, m.lateral), angular=_vector(ts, z=m.angular))


def _decode_twist(r: Any, logged: float) -> Twist:
    """A ``geometry_msgs/Twist`` stamped when it was logged, or a ``TwistStamped`` (earlier bags, Kilted's Nav2,
    ros2_control) with its own stamp."""
    if hasattr(r, "header"):
        tw = r.twist
        return Twist(linear=tw.linear.x, angular=tw.angular.z, lateral=tw.linear.y, stamp=header_seconds(r.header))
    return Twist(linear=r.linear.x, angular=r.angular.z, lateral=r.linear.y, stamp=logged)


def _encode_range(ts: Typestore, m: Range, origin_ns: int = 0) -> Any:
    return ts.types["sensor_msgs/msg/Range"](
        header=_header(ts, m.stamp, m.frame_id, origin_ns), radiation_type=int(m.radiation_type), field_of_view=m.field_of_view,
        min_range=m.min_range, max_range=m.max_range, range=m.range, variance=m.variance)


def _decode_range(r: Any, logged: float) -> Range:
    return Range(range=float(r.range), min_range=float(r.min_range), max_range=float(r.max_range),
                 field_of_view=float(r.field_of_view), radiation_type=RadiationType(r.radiation_type),
                 variance=float(getattr(r, "variance", 0.0)),  # ROS 2 before Jazzy has none
                 frame_id=r.header.frame_id, stamp=header_seconds(r.header))


def _encode_fix(ts: Typestore, m: NavSatFix, origin_ns: int = 0) -> Any:
    t = ts.types
    return t["sensor_msgs/msg/NavSatFix"](
        header=_header(ts, m.stamp, m.frame_id, origin_ns),
        status=t["sensor_msgs/msg/NavSatStatus"](status=int(m.status), service=1),
        latitude=m.latitude, longitude=m.longitude, altitude=m.altitude,
        position_covariance=np.array(m.position_covariance, dtype=float),
        position_covariance_type=int(m.position_covariance_type))


def _decode_fix(r: Any, logged: float) -> NavSatFix:
    status = int(r.status.status)
    kind = int(r.position_covariance_type)
    return NavSatFix(latitude=r.latitude, longitude=r.longitude, altitude=r.altitude,
                     status=FixStatus(status) if status in FixStatus._value2member_map_ else FixStatus.FIX,
                     position_covariance=tuple(float(v) for v in r.position_covariance),
                     position_covariance_type=CovarianceType(kind) if kind in CovarianceType._value2member_map_
                     else CovarianceType.UNKNOWN,
                     frame_id=r.header.frame_id, stamp=header_seconds(r.header))


def _encode_imu(ts: Typestore, m: Imu, origin_ns: int = 0) -> Any:
    t = ts.types
    orientation_cov = np.zeros(9)
    orientation_cov[8] = m.yaw_variance
    if math.isnan(m.yaw):
        orientation = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        orientation_cov[0] = -1.0  # sensor_msgs/Imu: "no orientation estimate"
    else:
        orientation = _quaternion(ts, m.yaw)
    rate_cov = np.zeros(9)
    rate_cov[8] = m.yaw_rate_variance
    return t["sensor_msgs/msg/Imu"](
        header=_header(ts, m.stamp, m.frame_id, origin_ns), orientation=orientation, orientation_covariance=orientation_cov,
        angular_velocity=_vector(ts, z=m.yaw_rate), angular_velocity_covariance=rate_cov,
        linear_acceleration=_vector(ts, m.linear_acceleration), linear_acceleration_covariance=np.zeros(9))


def _decode_imu(r: Any, logged: float) -> Imu:
    cov = r.orientation_covariance
    yaw = math.nan if cov[0] == -1.0 else quaternion_yaw(r.orientation)
    return Imu(yaw=yaw, yaw_rate=r.angular_velocity.z, linear_acceleration=r.linear_acceleration.x,
               yaw_variance=float(cov[8]), yaw_rate_variance=float(r.angular_velocity_covariance[8]),
               frame_id=r.header.frame_id, stamp=header_seconds(r.header))


def _encode_image(ts: Typestore, m: Image, origin_ns: int = 0) -> Any:
    data = np.ascontiguousarray(m.data, dtype=np.uint8)
    return ts.types["sensor_msgs/msg/Image"](
        header=_header(ts, m.stamp, m.frame_id, origin_ns), height=m.height, width=m.width, encoding=m.encoding,
        is_bigendian=0, step=m.width * 3, data=data.reshape(-1))


def _decode_image(r: Any, logged: float) -> Image:
    """A camera frame (``horizontal_fov`` is the default here: :mod:`.reader` sets it from the camera info)."""
    if r.encoding not in ("rgb8", "bgr8"):
        raise ValueError(f"image encoding {r.encoding!r}: only rgb8 and bgr8 frames can be replayed")
    rows = np.asarray(r.data, dtype=np.uint8).reshape(r.height, r.step)[:, :r.width * 3]
    data = np.array(rows.reshape(r.height, r.width, 3))
    if r.encoding == "bgr8":
        data = np.ascontiguousarray(data[:, :, ::-1])
    return Image(data=data, frame_id=r.header.frame_id, stamp=header_seconds(r.header))


def camera_info(ts: Typestore, m: Image, origin_ns: int = 0) -> Any:
    """The ``sensor_msgs/CameraInfo`` beside a frame: a pinhole whose focal length gives the frame's field of view.

    Written so that :func:`horizontal_fov` reads back the very ``horizontal_fov`` the frame had.
    """
    half_width = 0.5 * m.width
    (fx,) = _exact_inverse(m.horizontal_fov, lambda fov: (half_width / math.tan(0.5 * fov),),
                           lambda f: 2.0 * math.atan(half_width / f))
    cx, cy = half_width, 0.5 * m.height
    k = np.array([fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0])
    p = np.array([fx, 0.0, cx, 0.0, 0.0, fx, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    t = ts.types
    return t["sensor_msgs/msg/CameraInfo"](
        header=_header(ts, m.stamp, m.frame_id, origin_ns), height=m.height, width=m.width, distortion_model="plumb_bob",
        d=np.zeros(5), k=k, r=np.eye(3).reshape(-1), p=p, binning_x=0, binning_y=0,
        roi=t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))


def horizontal_fov(info: Any) -> float:
    """The horizontal field of view (rad) of a ``sensor_msgs/CameraInfo``."""
    return 2.0 * math.atan(0.5 * info.width / info.k[0])


def _encode_path(ts: Typestore, m: Path, origin_ns: int = 0) -> Any:
    t = ts.types
    poses = [t["geometry_msgs/msg/PoseStamped"](header=_header(ts, m.stamp, m.frame_id, origin_ns), pose=_pose(ts, p))
             for p in m.poses]
    return t["nav_msgs/msg/Path"](header=_header(ts, m.stamp, m.frame_id, origin_ns), poses=poses)


def _decode_path(r: Any, logged: float) -> Path:
    return Path(poses=tuple(_pose2d(p.pose) for p in r.poses), frame_id=r.header.frame_id,
                stamp=header_seconds(r.header))


def _encode_bool(ts: Typestore, m: Bool, origin_ns: int = 0) -> Any:
    return ts.types["std_msgs/msg/Bool"](data=bool(m.data))


def _decode_bool(r: Any, logged: float) -> Bool:
    return Bool(data=bool(r.data), stamp=logged)


def _flags(ts: Typestore, label: str, values: tuple[int, ...]) -> Any:
    t = ts.types
    dim = t["std_msgs/msg/MultiArrayDimension"](label=label, size=len(values), stride=len(values))
    return t["std_msgs/msg/UInt8MultiArray"](layout=t["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0),
                                            data=np.array(values, dtype=np.uint8))


#: the labels that say what each array element is (in the bag, for whoever opens it)
BUTTONS_LABEL = "green,black"
RF_LABEL = "mode(0 manual 1 autonomous),trigger"


def _encode_buttons(ts: Typestore, m: Buttons, origin_ns: int = 0) -> Any:
    return _flags(ts, BUTTONS_LABEL, (int(m.green), int(m.black)))


def _decode_buttons(r: Any, logged: float) -> Buttons:
    green, black = (bool(v) for v in r.data[:2])
    return Buttons(green=green, black=black, stamp=logged)


def _encode_rf(ts: Typestore, m: RfState, origin_ns: int = 0) -> Any:
    return _flags(ts, RF_LABEL, (int(m.mode), int(m.trigger)))


def _decode_rf(r: Any, logged: float) -> RfState:
    mode, trigger = (int(v) for v in r.data[:2])
    return RfState(mode=RfMode(mode), trigger=bool(trigger), stamp=logged)


def _encode_wheels(ts: Typestore, m: WheelSpeeds, origin_ns: int = 0) -> Any:
    t = ts.types
    dim = t["std_msgs/msg/MultiArrayDimension"](label="left,right (m/s)", size=2, stride=2)
    return t["std_msgs/msg/Float64MultiArray"](
        layout=t["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0), data=np.array([m.left, m.right]))


def _decode_wheels(r: Any, logged: float) -> WheelSpeeds:
    left, right = (float(v) for v in r.data[:2])
    return WheelSpeeds(left=left, right=right, stamp=logged)


def _encode_diagnostic(ts: Typestore, m: Diagnostic, origin_ns: int = 0) -> Any:
    t = ts.types
    values = [t["diagnostic_msgs/msg/KeyValue"](key="detail", value=m.detail)] if m.detail else []
    status = t["diagnostic_msgs/msg/DiagnosticStatus"](level=int(m.level), name=m.name, message=m.message,
                                                       hardware_id="", values=values)
    return t["diagnostic_msgs/msg/DiagnosticArray"](header=_header(ts, m.stamp, "", origin_ns), status=[status])


def _decode_diagnostic(r: Any, logged: float) -> Diagnostic:
    s = r.status[0]
    detail = next((kv.value for kv in s.values if kv.key == "detail"), "")
    level = s.level if isinstance(s.level, int) else int.from_bytes(bytes(s.level), "little")
    return Diagnostic(name=s.name, level=Level(level), message=s.message, detail=detail,
                      stamp=header_seconds(r.header))


def _json_conversion(cls: type, to_fields: Callable[[Any], dict[str, Any]],
                     from_fields: Callable[[dict[str, Any]], Any]) -> Conversion:
    """A message with no standard shape, as a ``std_msgs/String`` of JSON (floats exact: JSON writes repr)."""

    def encode(ts: Typestore, m: Any, origin_ns: int = 0) -> Any:
        return ts.types["std_msgs/msg/String"](data=json.dumps(to_fields(m), allow_nan=True))

    def decode(r: Any, logged: float) -> Any:
        return from_fields(json.loads(r.data))

    return Conversion(cls, "std_msgs/msg/String", encode, decode)


def _cone_fields(m: ConeDetection) -> dict[str, Any]:
    return {"found": m.found, "bearing": m.bearing, "distance": m.distance, "confidence": m.confidence,
            "box": None if m.box is None else list(m.box), "stamp": m.stamp}


def _cone(d: dict[str, Any]) -> ConeDetection:
    box = d.get("box")
    return ConeDetection(found=d["found"], bearing=d["bearing"], distance=d["distance"], confidence=d["confidence"],
                         box=None if box is None else tuple(box), stamp=d["stamp"])


def _transition_fields(m: Transition) -> dict[str, Any]:
    return {"source": m.source, "target": m.target, "line": m.line, "stamp": m.stamp}


def _report_fields(m: ModuleReport) -> dict[str, Any]:
    return {"module": m.module, "values": [[k, _plain(v)] for k, v in m.values], "stamp": m.stamp}


def _plain(value: Any) -> Any:
    """A report value JSON can hold (a tuple becomes a list, and reads back as a tuple)."""
    if isinstance(value, tuple):
        return {"tuple": [_plain(v) for v in value]}
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def _unplain(value: Any) -> Any:
    if isinstance(value, dict) and set(value) == {"tuple"}:
        return tuple(_unplain(v) for v in value["tuple"])
    return value


def _report(d: dict[str, Any]) -> ModuleReport:
    return ModuleReport(module=d["module"], values=tuple((k, _unplain(v)) for k, v in d["values"]), stamp=d["stamp"])


CONVERSIONS: dict[type, Conversion] = {c.type: c for c in (
    Conversion(Odometry, "nav_msgs/msg/Odometry", _encode_odometry, _decode_odometry),
    Conversion(Twist, "geometry_msgs/msg/Twist", _encode_twist, _decode_twist),
    Conversion(Range, "sensor_msgs/msg/Range", _encode_range, _decode_range),
    Conversion(NavSatFix, "sensor_msgs/msg/NavSatFix", _encode_fix, _decode_fix),
    Conversion(Imu, "sensor_msgs/msg/Imu", _encode_imu, _decode_imu),
    Conversion(Image, "sensor_msgs/msg/Image", _encode_image, _decode_image),
    Conversion(Path, "nav_msgs/msg/Path", _encode_path, _decode_path),
    Conversion(Bool, "std_msgs/msg/Bool", _encode_bool, _decode_bool),
    Conversion(Buttons, "std_msgs/msg/UInt8MultiArray", _encode_buttons, _decode_buttons),
    Conversion(RfState, "std_msgs/msg/UInt8MultiArray", _encode_rf, _decode_rf),
    Conversion(WheelSpeeds, "std_msgs/msg/Float64MultiArray", _encode_wheels, _decode_wheels),
    Conversion(Diagnostic, "diagnostic_msgs/msg/DiagnosticArray", _encode_diagnostic, _decode_diagnostic),
    _json_conversion(ConeDetection, _cone_fields, _cone),
    _json_conversion(Transition, _transition_fields, lambda d: Transition(**d)),
    _json_conversion(ModuleReport, _report_fields, _report),
)}

#: the standard ROS types a foreign bag's topic can be read from, and the bus type each becomes
#: (the project's own bags are read by the topic's bus type: see ``reader``)
FOREIGN: dict[str, type] = {
    "nav_msgs/msg/Odometry": Odometry,
    "sensor_msgs/msg/Imu": Imu,
    "sensor_msgs/msg/NavSatFix": NavSatFix,
    "sensor_msgs/msg/Range": Range,
    "sensor_msgs/msg/Image": Image,
    "geometry_msgs/msg/Twist": Twist,
    "geometry_msgs/msg/TwistStamped": Twist,
}


#: a stamped twist (a foreign /cmd_vel, or this project's bags before 2026-12-24) reads as a command too
TWIST_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
