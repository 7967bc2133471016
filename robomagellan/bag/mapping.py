"""The topic mapping file: how a foreign bag's topics become this robot's executive topics.

Another robot's bag names its topics its own way (``/imu/data``,
``/husky_velocity_controller/odom``), mounts its IMU its own way, and its
odometry's pose lives in a frame of its own. ``replay LOG --map-topics
MAP.yaml`` says, per topic of the bag, what it is here::

    topics:
      /imu/data:
        to: /imu
        # the IMU's frame in the robot's body, as a static transform would give it (degrees)
        mount: {roll: 90, pitch: 0, yaw: -90}
      /husky_velocity_controller/odom:
        to: /odom
        twist_only: true        # its pose is not used: /odom's is dead-reckoned from the twist
        level_with: /imu/data   # its speed projected on the level ground with that IMU's tilt
      /fix:
        to: /gps/fix

Topics the file does not name are not replayed. An IMU's quaternion becomes
the planar yaw (its heading, whatever the roll and pitch) and its rates the
yaw rate about the vertical; ``compass: false`` replays only its rates (a
gyro without an absolute heading). The project's own bags need no mapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..executive import topics
from ..fileio import ConfigError, YamlDoc, read_yaml

#: the executive topics a bag can give the robot's software (what a backend publishes), with /cmd_vel
#: to compare the commands with
REPLAYABLE: dict[str, type] = {name: kind for name, kind in topics.TYPES.items()
                               if name in (topics.ODOM, topics.WHEELS_MEASURED, topics.WHEELS_SETPOINT, topics.BUMPER,
                                           topics.BUTTONS, topics.RF, topics.GPS_FIX, topics.IMU,
                                           topics.CAMERA_IMAGE, topics.LINK, topics.CMD_VEL)
                               or name.startswith("/sonar/")}

_KEYS = {"to", "mount", "twist_only", "level_with", "compass"}


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The rotation matrix of roll, pitch, yaw (radians; applied x, then y, then z: ROS's static transform)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True)
class TopicMapping:
    """What one topic of a bag becomes on this robot's bus."""

    source: str
    target: str
    #: the sensor's frame in the body frame (an IMU's mounting); identity when it is aligned
    mount: np.ndarray = field(default_factory=lambda: np.eye(3))
    #: an odometry's pose is ignored; the pose is dead-reckoned from its twist
    twist_only: bool = False
    #: an odometry's speed is levelled with the tilt of this IMU topic (its source name)
    level_with: str | None = None
    #: an IMU's orientation is used as an absolute heading
    compass: bool = True
    #: the line of the mapping file that says so (for messages about it)
    line: int | None = None


@dataclass(frozen=True)
class TopicMap:
    """A whole mapping file: source topic -> :class:`TopicMapping`."""

    path: Path
    topics: dict[str, TopicMapping]

    def error(self, source: str, message: str) -> ConfigError:
        return ConfigError(self.path, message, line=self.topics[source].line if source in self.topics else None)


def read_topic_map(path: str | Path) -> TopicMap:
    """Read and check a mapping file (raises ConfigError: file, line and what to do)."""
    doc = read_yaml(path, "topic mapping file")
    entries = doc.get("topics")
    if not isinstance(entries, dict) or not entries:
        raise doc.error("topics", "must map each bag topic to what it is here, e.g. "
                                  "'topics: {/imu/data: {to: /imu}}'")
    unknown = set(doc.data) - {"topics"}
    if unknown:
        raise doc.error(sorted(unknown)[0], "is not a mapping file key (only 'topics')")
    mappings = {source: _entry(doc, source, value) for source, value in entries.items()}
    targets: dict[str, str] = {}
    for m in mappings.values():
        if m.target in targets:
            raise doc.error(f"topics.{m.source}.to", f"{m.target} is already given by {targets[m.target]}")
        targets[m.target] = m.source
        if m.level_with is not None and (m.level_with not in mappings or mappings[m.level_with].target != topics.IMU):
            raise doc.error(f"topics.{m.source}.level_with",
                            f"{m.level_with} must be a topic of this file mapped to {topics.IMU}")
    return TopicMap(doc.path, mappings)


def _entry(doc: YamlDoc, source: str, value: object) -> TopicMapping:
    key = f"topics.{source}"
    if not isinstance(source, str) or not source.startswith("/"):
        raise doc.error(key, f"a bag topic starts with '/', got {source!r}")
    if isinstance(value, str):
        value = {"to": value}
        doc.data["topics"][source] = value
    if not isinstance(value, dict):
        raise doc.error(key, "must be the topic it becomes ('to: /imu') and its options")
    unknown = set(value) - _KEYS
    if unknown:
        raise doc.error(f"{key}.{sorted(unknown)[0]}", f"is not an option (options: {', '.join(sorted(_KEYS))})")
    target = doc.text(f"{key}.to")
    if target not in REPLAYABLE:
        raise doc.error(f"{key}.to", f"{target} is not a topic a replay can give the robot "
                                     f"(one of {', '.join(sorted(REPLAYABLE, key=_topic_order))})")
    kind = REPLAYABLE[target]
    mount = np.eye(3)
    if "mount" in value:
        if kind is not topics.TYPES[topics.IMU]:
            raise doc.error(f"{key}.mount", f"only an IMU has a mount here, not {target}")
        angles = [doc.number(f"{key}.mount.{axis}", 0.0) for axis in ("roll", "pitch", "yaw")]
        extra = set(doc.require(f"{key}.mount")) - {"roll", "pitch", "yaw"}
        if extra:
            raise doc.error(f"{key}.mount", f"takes roll, pitch and yaw (degrees), not {sorted(extra)[0]}")
        mount = rotation(*(math.radians(a) for a in angles))
    for option, needs in (("twist_only", topics.ODOM), ("level_with", topics.ODOM), ("compass", topics.IMU)):
        if option in value and target != needs:
            raise doc.error(f"{key}.{option}", f"applies to a topic mapped to {needs}, not {target}")
    level_with = value.get("level_with")
    if level_with is not None and not isinstance(level_with, str):
        raise doc.error(f"{key}.level_with", f"must be the IMU's topic in the bag, got {level_with!r}")
    return TopicMapping(source=source, target=target, mount=mount,
                        twist_only=doc.boolean(f"{key}.twist_only", False), level_with=level_with,
                        compass=doc.boolean(f"{key}.compass", True), line=doc.line_of(key))


def _topic_order(name: str) -> tuple[int, str]:
    return (name.startswith("/sonar/"), name)
