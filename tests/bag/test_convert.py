"""Every bus message written as its ROS message and read back is the same message, to the bit."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robomagellan.bag import convert
from robomagellan.runtime.messages import (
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
    Range,
    RfMode,
    RfState,
    Transition,
    Twist,
    WheelSpeeds,
    float32,
)

TS = convert.typestore()


def round_trip(message, logged: float = 0.0):
    conversion = convert.CONVERSIONS[type(message)]
    raw = TS.serialize_cdr(conversion.encode(TS, message), conversion.ros_type)
    return conversion.decode(TS.deserialize_cdr(raw, conversion.ros_type), logged)


def same(a, b) -> bool:
    return a == b or repr(a) == repr(b)  # a NaN is not equal to itself, but prints the same


# every type the bus carries, with awkward values: headings past pi, NaNs, infinities, negative zero
MESSAGES = [
    Odometry(pose=Pose2D(x=1.1, y=-2.3, theta=0.30000000000000004), linear=0.5, angular=-0.1,
             covariance=(0.01, 1e-9, 0.0, 1e-9, 0.02, 0.0, 0.0, 0.0, 0.003), frame_id="map", stamp=0.15),
    Twist(linear=1.0, angular=-0.0, lateral=0.25, stamp=5.0),  # geometry_msgs/Twist: stamped when logged
    Range(range=float32(1.234), min_range=float32(0.02), max_range=4.0, field_of_view=float32(math.radians(20)),
          variance=float32(4e-4), frame_id="us3", stamp=1.0),
    Range(range=math.inf, min_range=float32(0.15), max_range=float32(6.45), field_of_view=float32(math.radians(30)),
          frame_id="us11", stamp=1.0),
    NavSatFix(latitude=42.375812, longitude=-71.14739466666667, altitude=7.3,
              position_covariance=(0.81, 0, 0, 0, 0.81, 0, 0, 0, 3.24),
              position_covariance_type=CovarianceType.APPROXIMATED, stamp=2.0),
    NavSatFix(latitude=math.nan, longitude=math.nan, status=FixStatus.NO_FIX, stamp=2.2),
    Imu(yaw=-3.14159, yaw_rate=0.1, linear_acceleration=0.2, yaw_variance=0.01, yaw_rate_variance=4e-4, stamp=0.5),
    Imu(yaw_rate=0.1, stamp=0.52),  # no heading (NaN): sensor_msgs/Imu's "orientation unknown"
    Path(poses=(Pose2D(x=1, y=2, theta=0.7), Pose2D(x=3.5, y=-1, theta=-2.9)), stamp=4.0),
    Path(stamp=4.1),
    Bool(data=True, stamp=5.0),
    Buttons(green=True, black=False, stamp=5.0),
    RfState(mode=RfMode.MANUAL, trigger=True, stamp=5.0),
    WheelSpeeds(left=0.1, right=-0.2, stamp=5.0),
    Diagnostic(name="localization", level=Level.STALE, message="imu input stale", detail="line 1\nline 2",
               stamp=5.0),
    ConeDetection(found=True, bearing=0.1, distance=3.0, confidence=0.9, box=(1, 2, 3, 4), stamp=5.0),
    ConeDetection(found=False, stamp=5.0),
    Transition(source="a", target="b", line=3, stamp=5.0),
    ModuleReport(module="localization", values=(("mode", "gps"), ("stale", ("imu",)), ("sigma", 0.1 + 0.2)),
                 stamp=5.0),
]


def test_every_bus_message_reads_back_as_it_was_written() -> None:
    # the types without a header take their stamp from when they were logged (5.0 here, as published)
    for message in MESSAGES:
        assert same(round_trip(message, logged=5.0), message), type(message).__name__
    assert {type(m) for m in MESSAGES} | {Image} == set(convert.CONVERSIONS)  # frames: the next test


def test_a_robots_stamps_are_the_days_unix_time_to_the_nanosecond() -> None:
    origin = 1_766_599_200_123_456_789  # 2025-12-24 18:00:00.123456789 UTC: the wall time at the run's start
    odom = MESSAGES[0]
    ros = convert.CONVERSIONS[Odometry].encode(TS, odom, origin)
    assert (ros.header.stamp.sec, ros.header.stamp.nanosec) == divmod(origin + 150_000_000, 1_000_000_000)
    path = convert.CONVERSIONS[Path].encode(TS, MESSAGES[8], origin)
    assert {p.header.stamp.sec for p in path.poses} == {path.header.stamp.sec} == {(origin + 4 * 10**9) // 10**9}
    # and back: the header's stamp less the origin is the runtime's stamp, exactly
    assert convert.header_seconds(ros.header) != odom.stamp
    back = (ros.header.stamp.sec * 10**9 + ros.header.stamp.nanosec - origin) / 1e9
    assert back == odom.stamp


def test_cmd_vel_is_an_unstamped_twist_and_a_stamped_one_still_reads() -> None:
    assert convert.CONVERSIONS[Twist].ros_type == "geometry_msgs/msg/Twist"
    stamped = TS.types["geometry_msgs/msg/TwistStamped"](
        header=TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=3, nanosec=50_000_000),
                                               frame_id="base_link"),
        twist=TS.types["geometry_msgs/msg/Twist"](linear=TS.types["geometry_msgs/msg/Vector3"](x=0.5, y=0.0, z=0.0),
                                                  angular=TS.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=-0.2)))
    assert convert.CONVERSIONS[Twist].decode(stamped, 9.0) == Twist(linear=0.5, angular=-0.2, stamp=3.05)


def test_a_camera_frame_and_its_field_of_view() -> None:
    frame = Image(data=np.random.default_rng(0).integers(0, 256, (24, 32, 3), dtype=np.uint8),
                  horizontal_fov=math.radians(62.0), stamp=1.0)
    back = round_trip(frame)
    assert np.array_equal(back.data, frame.data) and back.stamp == 1.0
    info = TS.deserialize_cdr(TS.serialize_cdr(convert.camera_info(TS, frame), "sensor_msgs/msg/CameraInfo"),
                              "sensor_msgs/msg/CameraInfo")
    assert convert.horizontal_fov(info) == frame.horizontal_fov
    assert info.k[2] == 16.0 and info.k[5] == 12.0  # the principal point in the middle


# Subnormal headings excepted: their half angle underflows (0.5 * 5e-324 is 0), so no quaternion gives them
# back - a heading of 5e-324 rad reads back as 0 (hypothesis found it).
@settings(max_examples=300, deadline=None)
@given(st.floats(-math.pi, math.pi, allow_subnormal=False), st.floats(-1e4, 1e4))
def test_any_heading_survives_its_quaternion(theta: float, x: float) -> None:
    odom = Odometry(pose=Pose2D(x=x, y=0.0, theta=theta), stamp=0.0)
    assert round_trip(odom).pose.theta == theta
    q = convert.CONVERSIONS[Odometry].encode(TS, odom).pose.pose.orientation
    assert abs(q.z * q.z + q.w * q.w - 1.0) < 1e-15  # still a unit quaternion


@given(st.integers(0, 10**13))
def test_a_time_on_the_nanosecond_grid_is_kept_exactly(ns: int) -> None:
    t = ns / 1e9
    assert convert.from_nanoseconds(convert.to_nanoseconds(t)) == t


def test_a_tilted_quaternion_gives_its_planar_heading() -> None:
    # a robot pitched 20 degrees up a slope, heading 30 degrees: roll and pitch do not change the heading
    yaw, pitch = math.radians(30), math.radians(20)
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    q = TS.types["geometry_msgs/msg/Quaternion"](x=-sy * sp, y=cy * sp, z=sy * cp, w=cy * cp)
    assert abs(convert.quaternion_yaw(q) - yaw) < 1e-12
