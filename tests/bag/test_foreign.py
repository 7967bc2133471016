"""Other robots' bags - ROS 1, ROS 2 sqlite3 and MCAP - replayed through a topic mapping.

The bags are made here with rosbags' writers: a robot drives 10 s straight
at 1 m/s on a heading of 30 degrees, up a 20-degree slope, its IMU mounted
rolled 90 degrees and turned -90 degrees (as robot_localization's Husky),
its wheel odometry giving speeds only (a pose in a frame of its own). The
truth is known by construction: the localization must end 10 m along the
slope, so 10 cos(20 deg) m along the level ground, in the 30-degree direction.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

from robomagellan.bag.mapping import rotation
from robomagellan.cli import main

HEADING, SLOPE, SPEED, SECONDS = math.radians(30.0), math.radians(20.0), 1.0, 10.0
MOUNT = rotation(math.radians(90.0), 0.0, math.radians(-90.0))
START_NS = 1_432_235_498_000_000_000  # an epoch time, as a real robot stamps

MAPPING = """\
topics:
  /imu/data:
    to: /imu
    mount: {roll: 90, pitch: 0, yaw: -90}
  /wheel/odom:
    to: /odom
    twist_only: true
    level_with: /imu/data
"""


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    return ((R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w)


def _header(ts, ns: int, frame_id: str):
    T = ts.types
    extra = {"seq": 0} if "seq" in T["std_msgs/msg/Header"].__dataclass_fields__ else {}
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                    frame_id=frame_id, **extra)


def _messages(ts):
    """(topic, type, ns, message): IMU at 50 Hz, odometry at 20 Hz, both stamped in epoch time."""
    T = ts.types
    body = rotation(0.0, -SLOPE, HEADING)  # nose up the slope (pitch is negative up in ROS's convention)
    q_imu = _quaternion(body @ MOUNT)  # what the mounted IMU reports: its own frame's orientation
    out = []
    for k in range(int(SECONDS * 50) + 1):
        ns = START_NS + k * 20_000_000
        header = _header(ts, ns, "imu_link")
        cov = np.zeros(9)
        cov[[0, 4, 8]] = 1e-4
        imu = T["sensor_msgs/msg/Imu"](
            header=header, orientation=T["geometry_msgs/msg/Quaternion"](x=q_imu[0], y=q_imu[1], z=q_imu[2], w=q_imu[3]),
            orientation_covariance=cov, angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=cov, linear_acceleration=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.8),
            linear_acceleration_covariance=cov)
        out.append(("/imu/data", "sensor_msgs/msg/Imu", ns, imu))
        if k % 5 == 2:
            header = _header(ts, ns, "odom")
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=99.0, y=-5.0, z=0.0),
                                               orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=SPEED, y=0.0, z=0.0),
                                                 angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
            odom = T["nav_msgs/msg/Odometry"](
                header=header, child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
            out.append(("/wheel/odom", "nav_msgs/msg/Odometry", ns, odom))
    return out


def write_ros1(path: Path, *, small_bz2_chunks: bool = False) -> Path:
    ts = get_typestore(Stores.ROS1_NOETIC)
    writer = Ros1Writer(path)
    if small_bz2_chunks:
        writer.set_compression(Ros1Writer.CompressionFormat.BZ2)
        writer.chunk_threshold = 16 * 1024
    with writer:
        conns = {}
        for topic, kind, ns, msg in _messages(ts):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, kind, typestore=ts)
            writer.write(conns[topic], ns, ts.serialize_ros1(msg, kind))
    return path


def write_ros2(path: Path, storage: StoragePlugin, extra: tuple[str, str] | None = None, *,
               zstd_chunks_ending_at: int | None = None) -> Path:
    """The drive as a ROS 2 bag; ``zstd_chunks_ending_at``: compressed chunks, one ending at that ns."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    writer = Ros2Writer(path, version=8, storage_plugin=storage)
    if zstd_chunks_ending_at is not None:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    conns = {}
    for topic, kind, ns, msg in _messages(ts):
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, kind, typestore=ts)
        writer.write(conns[topic], ns, ts.serialize_cdr(msg, kind))
        if ns == zstd_chunks_ending_at:
            writer.storage.close_chunk()  # as the recorder's flush leaves it
    if extra is not None:
        topic, kind = extra
        conn = writer.add_connection(topic, kind, typestore=ts)
        msg = ts.types[kind](header=_header(ts, START_NS, "x"), temperature=20.0, variance=0.0)
        writer.write(conn, START_NS, ts.serialize_cdr(msg, kind))
    writer.close()
    return path


def _replay(bag: Path, tmp_path: Path, mapping: str = MAPPING) -> tuple[int, dict]:
    map_file = tmp_path / "map.yaml"
    map_file.write_text(mapping)
    report = tmp_path / "report.json"
    code = main(["replay", str(bag), "--map-topics", str(map_file), "--quiet", "--report", str(report)])
    return code, json.loads(report.read_text()) if code == 0 else {}


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_a_foreign_bag_replays_through_the_localization(tmp_path: Path, kind: str) -> None:
    if kind == "ros1":
        bag = write_ros1(tmp_path / "drive.bag")
    else:
        bag = write_ros2(tmp_path / "drive", StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP)
    code, report = _replay(bag, tmp_path)
    assert code == 0
    rep = report["replay"]
    assert rep["bag_kind"].startswith("ROS 1" if kind == "ros1" else f"ROS 2 ({kind})")
    assert rep["replayed"] == {"/imu": 501, "/odom": 100}
    final = rep["localization"]["final"]
    along = SPEED * (final["t"] - 0.04) * math.cos(SLOPE)  # from the first odometry, at 0.04 s
    assert math.hypot(final["x"] - along * math.cos(HEADING), final["y"] - along * math.sin(HEADING)) < 0.1
    assert abs(final["theta_deg"] - 30.0) < 0.5 and final["frame"] == "odom"
    assert "commands" not in rep  # a foreign bag recorded no commands to compare


def test_without_levelling_the_slope_is_driven_as_if_level(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "drive.bag")
    code, report = _replay(bag, tmp_path, MAPPING.replace("    level_with: /imu/data\n", ""))
    final = report["replay"]["localization"]["final"]
    assert code == 0 and abs(math.hypot(final["x"], final["y"]) - SPEED * (final["t"] - 0.04)) < 0.05


@pytest.mark.parametrize("mapping, expected", [
    (MAPPING.replace("/wheel/odom:", "/wheels/odom:"), "topic /wheels/odom is not in"),
    (MAPPING.replace("to: /odom", "to: /odometry"), "/odometry is not a topic a replay can give the robot"),
    ("topics:\n  /imu/data: /imu\n  /wheel/odom: /imu\n", "/imu is already given by /imu/data"),
    (MAPPING.replace("twist_only: true", "twist_only: yes please"), "must be true or false"),
    (MAPPING.replace("mount: {roll: 90", "mount: {rol: 90"), "takes roll, pitch and yaw"),
    ("topics: []\n", "must map each bag topic"),
])
def test_a_mistake_in_the_mapping_is_one_line_with_the_file_and_line(tmp_path: Path, capsys, mapping: str,
                                                                     expected: str) -> None:
    bag = write_ros1(tmp_path / "drive.bag")
    code, _ = _replay(bag, tmp_path, mapping)
    err = capsys.readouterr().err.strip()
    assert code == 2 and expected in err and len(err.splitlines()) == 1 and "map.yaml" in err


def test_a_topic_of_a_type_that_cannot_be_read_is_named(tmp_path: Path, capsys) -> None:
    bag = write_ros2(tmp_path / "drive", StoragePlugin.MCAP, extra=("/temperature", "sensor_msgs/msg/Temperature"))
    code, _ = _replay(bag, tmp_path, MAPPING + "  /temperature:\n    to: /gps/fix\n")
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "/temperature is a sensor_msgs/msg/Temperature: it cannot become /gps/fix" in err


def test_a_foreign_bag_without_a_mapping_is_told_to_give_one(tmp_path: Path, capsys) -> None:
    bag = write_ros1(tmp_path / "drive.bag")
    assert main(["replay", str(bag), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--map-topics" in err and "/imu/data (sensor_msgs/msg/Imu)" in err and len(err.splitlines()) == 1


def test_a_compressed_mcap_cut_short_replays_up_to_where_it_breaks(tmp_path: Path) -> None:
    write_ros2(tmp_path / "whole", StoragePlugin.MCAP, zstd_chunks_ending_at=START_NS + 5_000_000_000)
    whole = tmp_path / "whole" / "whole.mcap"
    with open(whole, "rb") as f:
        _, second = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[:second.chunk_start_offset + second.chunk_length // 2])  # in the second chunk
    code, report = _replay(cut, tmp_path)
    rep = report["replay"]
    assert code == 0 and "cut short" in rep["broken"] and rep["bag_kind"] == "ROS 2 (mcap, cut short)"
    assert 4.9 < rep["replayed_until_s"] <= 5.0  # the whole first chunk, nothing of the broken one


def test_a_ros1_bag_without_its_index_replays_up_to_where_it_breaks(tmp_path: Path) -> None:
    whole = write_ros1(tmp_path / "whole.bag", small_bz2_chunks=True)
    cut = tmp_path / "killed.bag"
    cut.write_bytes(whole.read_bytes()[:whole.stat().st_size * 6 // 10])  # rosbag record killed: no index
    code, report = _replay(cut, tmp_path)
    rep = report["replay"]
    assert code == 0 and rep["bag_kind"] == "ROS 1 (no index, cut short)" and "cut short" in rep["broken"]
    until = rep["replayed_until_s"]
    assert 2.0 < until < 8.0
    final = rep["localization"]["final"]  # it drove on as far as the bag goes
    assert abs(math.hypot(final["x"], final["y"]) - SPEED * (final["t"] - 0.04) * math.cos(SLOPE)) < 0.1
