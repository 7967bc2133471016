"""Reading a bag - this project's own or anyone's - as the bus messages a replay publishes.

Any bag ``rosbags`` reads: a ROS 1 ``.bag``, a ROS 2 bag folder (sqlite3 or
MCAP storage) or a bare ``.mcap`` / ``.db3`` file. The project's own bags
carry its topics in the types of :mod:`.convert` and are read as they were
written, to the bit; a foreign bag is read through a topic mapping
(:mod:`.mapping`), its times made relative to its first message.

A bag cut short - the robot lost power, the disk filled - is read up to
where it breaks: an MCAP file without its end is scanned record by record
(:func:`_salvage_mcap`), and the break is said (:attr:`BagFile.broken`).
Everything that is wrong with a bag is one :class:`BagError` line.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.typesys.store import Typestore

from ..executive import topics
from ..fileio import ConfigError, check_regular_file, read_yaml
from ..runtime.messages import Image, Imu, ModuleReport, Odometry, Pose2D, Twist
from . import convert
from .mapping import REPLAYABLE, TopicMap, TopicMapping
from .recorder import CAMERA_INFO_TOPIC, RUN_TOPIC
from .ros1_salvage import Ros1Salvage


class BagError(Exception):
    """A bag that cannot be read (or a topic of it that cannot be used); ``str()`` is one line to print."""


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: its ROS type and how many messages it holds (None: unknown, a salvaged bag)."""

    name: str
    ros_type: str
    count: int | None


@dataclass(frozen=True)
class Reading:
    """One message of a bag as the bus carries it: when it was logged (s from the bag's start), where, what."""

    time: float
    topic: str
    message: Any


def bus_type(topic: str) -> type | None:
    """The bus type of one of this project's topics (None: not one of ours)."""
    if topic in topics.TYPES:
        return topics.TYPES[topic]
    if topic.startswith("/cmd_vel/"):
        return Twist
    if topic.startswith("/modules/") and topic.endswith("/report"):
        return ModuleReport
    return None


# Opening -----------------------------------------------------------------------------------


@dataclass
class BagFile:
    """An opened bag. Iterate :meth:`raw` for its messages; :attr:`broken` says where it broke, if it did."""

    path: Path
    #: "ROS 1", "ROS 2 (mcap)", "ROS 2 (sqlite3)", or "ROS 2 (mcap, cut short)"
    kind: str
    topics: dict[str, BagTopic]
    #: the run's description when this project made the bag (behaviour, parameters, robot, course ...)
    metadata: dict[str, str]
    start_ns: int
    end_ns: int
    typestore: Typestore
    _source: Any = field(repr=False, default=None)
    #: set when reading stopped early: where and why
    broken: str | None = None

    @property
    def own(self) -> bool:
        """True when this project recorded the bag (its topics are read as they were written)."""
        return bool(self.metadata.get("robomagellan"))

    @property
    def clock_origin_ns(self) -> int:
        """The recording run's time zero as a Unix time, ns (0: a simulated run, or a bag from before it was kept)."""
        try:
            return int(self.metadata.get("clock_origin_ns", 0))
        except ValueError:
            return 0

    @property
    def duration(self) -> float:
        return max(0.0, (self.end_ns - self.start_ns) / 1e9)

    def raw(self, names: set[str] | None = None) -> Iterator[tuple[str, str, int, Any]]:
        """(topic, ROS type, log time in ns, ROS message) in log order, for the topics ``names`` (None: all)."""
        yield from self._source.messages(self, names)


def open_bag(path: str | Path) -> BagFile:
    """Open any bag (raises BagError: one line that says what is wrong and what to do)."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such bag (a ROS 2 bag is a folder, a ROS 1 bag a .bag file)")
    ts = convert.typestore()
    target = p
    if p.is_dir() and not (p / "metadata.yaml").exists():
        files = sorted(p.glob("*.mcap")) or sorted(p.glob("*.db3"))
        if not files:
            raise BagError(f"{p}: not a bag folder (no metadata.yaml, no .mcap or .db3 file in it)")
        target = files[0]
    elif p.is_file() and p.suffix not in (".bag", ".mcap", ".db3"):
        raise BagError(f"{p}: not a bag (expected a ROS 2 bag folder, a .mcap, .db3 or ROS 1 .bag file)")
    try:
        if not target.is_dir():  # a folder bag's files are rosbags' to open; a FIFO named run.mcap would block
            check_regular_file(target, "bag file")
    except ConfigError as exc:
        raise BagError(str(exc)) from None
    if target.is_file() and target.stat().st_size == 0:
        raise BagError(f"{target}: is empty (0 bytes): nothing was recorded in it")
    try:
        return _RosbagsSource.open(p, target, ts)
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags' errors are of many kinds; each becomes one line
        mcap = target if target.suffix == ".mcap" else next(iter(sorted(p.glob("*.mcap"))), None) if p.is_dir() else None
        if mcap is not None:
            return _McapSalvage.open(p, mcap, ts, str(exc))
        if target.suffix == ".bag":
            return _Ros1Salvaged.open(p, ts, str(exc))
        raise BagError(f"{p}: cannot be read: {_reason(exc)}") from None


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().rstrip(".") or type(exc).__name__
    return text.splitlines()[0]


def _metadata_yaml(folder: Path) -> dict[str, str]:
    meta = folder / "metadata.yaml"
    if not meta.exists():
        return {}
    try:
        info = read_yaml(meta, "bag metadata").data
        return {str(k): str(v) for k, v in (info["rosbag2_bagfile_information"].get("custom_data") or {}).items()}
    except (ConfigError, KeyError, TypeError, AttributeError):
        return {}


class _RosbagsSource:
    """A bag ``rosbags`` reads whole (its index and summary intact)."""

    def __init__(self, reader: AnyReader) -> None:
        self.reader = reader

    @classmethod
    def open(cls, shown: Path, target: Path, ts: Typestore) -> BagFile:
        reader = AnyReader([target], default_typestore=ts)
        reader.open()
        kind = "ROS 1" if not reader.is2 else f"ROS 2 ({'mcap' if _is_mcap(target) else 'sqlite3'})"
        bag_topics = {}
        for c in reader.connections:
            known = bag_topics.get(c.topic)
            count = c.msgcount + (known.count if known is not None and known.count else 0)
            bag_topics[c.topic] = BagTopic(c.topic, c.msgtype, count)
        metadata = _metadata_yaml(target if target.is_dir() else target.parent)
        source = cls(reader)
        bag = BagFile(shown, kind, bag_topics, metadata, reader.start_time, reader.end_time, ts, source)
        if RUN_TOPIC in bag_topics and not metadata:
            bag.metadata = _run_topic(bag)
        return bag

    def messages(self, bag: BagFile, names: set[str] | None) -> Iterator[tuple[str, str, int, Any]]:
        conns = [c for c in self.reader.connections if names is None or c.topic in names]
        if not conns:
            return
        last = bag.start_ns
        try:
            for conn, ns, raw in self.reader.messages(connections=conns):
                last = ns
                yield conn.topic, conn.msgtype, ns, self._deserialize(conn, raw)
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - a damaged bag: what came before is still replayed
            bag.broken = f"the bag breaks after {_seconds(bag, last):.2f} s: {_reason(exc)}"

    def _deserialize(self, conn: Connection, raw: bytes) -> Any:
        try:
            return self.reader.deserialize(raw, conn.msgtype)
        except Exception as exc:  # noqa: BLE001 - any decoding error: one line naming the topic
            raise BagError(f"topic {conn.topic} ({conn.msgtype}): a message cannot be decoded: {_reason(exc)}") from None


def _is_mcap(target: Path) -> bool:
    if target.is_dir():
        return any(target.glob("*.mcap"))
    return target.suffix == ".mcap"


def _seconds(bag: BagFile, ns: int) -> float:
    return (ns - bag.start_ns) / 1e9


def _run_topic(bag: BagFile) -> dict[str, str]:
    for _, _, _, msg in bag.raw({RUN_TOPIC}):
        try:
            return {str(k): str(v) for k, v in json.loads(msg.data).items()}
        except (ValueError, AttributeError):
            return {}
    return {}


# Salvaging an MCAP file cut short ----------------------------------------------------------

_MAGIC = b"\x89MCAP0\r\n"
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _FOOTER, _DATA_END = 0x03, 0x04, 0x05, 0x06, 0x02, 0x0F


class _Truncated(Exception):
    pass


def _string(buf: memoryview, at: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, at)
    end = at + 4 + n
    if end > len(buf):
        raise _Truncated
    return bytes(buf[at + 4:end]).decode("utf-8"), end


class _McapSalvage:
    """An MCAP file read record by record from its start, as far as it is whole."""

    def __init__(self, mcap: Path, why: str) -> None:
        self.mcap = mcap
        self.why = why
        self.channels: dict[int, tuple[str, str]] = {}
        self.schemas: dict[int, str] = {}

    @classmethod
    def open(cls, shown: Path, mcap: Path, ts: Typestore, why: str) -> BagFile:
        source = cls(mcap, why)
        try:
            data = mcap.read_bytes()
        except OSError as exc:
            raise BagError(f"{shown}: cannot be read: {exc.strerror}") from None
        if not data.startswith(_MAGIC):
            raise BagError(f"{shown}: cannot be read: not an MCAP file (it does not begin as one)")
        source.data = memoryview(data)
        counts: dict[str, int] = {}
        first = last = None
        for topic, _, ns, _raw in source._records():
            counts[topic] = counts.get(topic, 0) + 1
            first = ns if first is None else min(first, ns)
            last = ns if last is None else max(last, ns)
        bag_topics = {topic: BagTopic(topic, ros_type, counts.get(topic, 0))
                      for topic, ros_type in source.channels.values()}
        bag = BagFile(shown, "ROS 2 (mcap, cut short)", bag_topics, {}, first or 0, last or 0, ts, source)
        bag.metadata = _run_topic(bag) if RUN_TOPIC in bag_topics else {}
        return bag

    def _records(self) -> Iterator[tuple[str, str, int, memoryview]]:
        """(topic, ROS type, log ns, CDR bytes) of every whole message; sets ``self.end`` where reading stopped."""
        buf = self.data
        at = len(_MAGIC)
        self.complete = False
        self.end = at
        while at + 9 <= len(buf):
            op, length = struct.unpack_from("<BQ", buf, at)
            body = at + 9
            if body + length > len(buf):
                break
            record = buf[body:body + length]
            if op == _CHUNK:
                try:
                    inner = self._chunk_records(record)
                except _Truncated:
                    break
                yield from self._parse(inner)
            elif op in (_FOOTER, _DATA_END):
                self.complete = True
                yield from self._parse_one(op, record)
                break
            else:
                yield from self._parse_one(op, record)
            at = body + length
            self.end = at

    def _chunk_records(self, record: memoryview) -> memoryview:
        _start, _end, _size, _crc = struct.unpack_from("<QQQI", record, 0)
        compression, at = _string(record, 28)
        (n,) = struct.unpack_from("<Q", record, at)
        payload = record[at + 8:at + 8 + n]
        if len(payload) < n:
            raise _Truncated
        if compression == "":
            return payload
        if compression == "zstd":
            try:  # what rosbags itself reads zstd with (Python 3.14's compression.zstd, or its backport)
                from compression import zstd  # type: ignore[import-not-found]
            except ImportError:
                from backports import zstd  # type: ignore[import-not-found,no-redef]

            return memoryview(zstd.decompress(bytes(payload)))
        if compression == "lz4":
            import lz4.frame

            return memoryview(lz4.frame.decompress(bytes(payload)))
        raise BagError(f"{self.mcap}: chunk compression {compression!r} is not one this reader knows")

    def _parse(self, buf: memoryview) -> Iterator[tuple[str, str, int, memoryview]]:
        at = 0
        while at + 9 <= len(buf):
            op, length = struct.unpack_from("<BQ", buf, at)
            yield from self._parse_one(op, buf[at + 9:at + 9 + length])
            at += 9 + length

    def _parse_one(self, op: int, record: memoryview) -> Iterator[tuple[str, str, int, memoryview]]:
        if op == _SCHEMA:
            (sid,) = struct.unpack_from("<H", record, 0)
            name, _ = _string(record, 2)
            self.schemas[sid] = name
        elif op == _CHANNEL:
            cid, sid = struct.unpack_from("<HH", record, 0)
            topic, _ = _string(record, 4)
            self.channels[cid] = (topic, self.schemas.get(sid, ""))
        elif op == _MESSAGE:
            cid, _seq, log_ns, _pub = struct.unpack_from("<HIQQ", record, 0)
            if cid in self.channels:
                topic, ros_type = self.channels[cid]
                yield topic, ros_type, log_ns, record[22:]

    def messages(self, bag: BagFile, names: set[str] | None) -> Iterator[tuple[str, str, int, Any]]:
        ts = bag.typestore
        last = bag.start_ns
        for topic, ros_type, ns, raw in self._records():
            last = ns
            if names is not None and topic not in names:
                continue
            if ros_type not in ts.fielddefs:
                raise BagError(f"topic {topic}: message type {ros_type} is not a standard one this reader knows")
            yield topic, ros_type, ns, ts.deserialize_cdr(bytes(raw), ros_type)
        if not self.complete:
            bag.broken = (f"the bag is cut short (byte {self.end} of {len(self.data)}, no index: {self.why.rstrip('.')}): "
                          f"replayed up to {_seconds(bag, last):.2f} s, where it breaks")


class _Ros1Salvaged:
    """A ROS 1 bag without its index (a recording killed, a file cut): :mod:`.ros1_salvage` reads it in order."""

    def __init__(self, salvage: Ros1Salvage, why: str) -> None:
        self.salvage = salvage
        self.why = why

    @classmethod
    def open(cls, shown: Path, ts: Typestore, why: str) -> BagFile:
        try:
            salvage = Ros1Salvage(shown.read_bytes())
        except (OSError, ValueError) as exc:
            raise BagError(f"{shown}: cannot be read: {_reason(exc)}") from None
        counts: dict[str, int] = {}
        first = last = None
        try:
            for conn, ns, _ in salvage.messages():
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
                first = ns if first is None else min(first, ns)
                last = ns if last is None else max(last, ns)
        except Exception as exc:  # noqa: BLE001 - a definition rosbags cannot parse, a chunk it cannot open
            raise BagError(f"{shown}: cannot be read: {_reason(exc)}") from None
        bag_topics = {c.topic: BagTopic(c.topic, c.ros_type, counts.get(c.topic, 0))
                      for c in salvage.connections.values()}
        return BagFile(shown, "ROS 1 (no index, cut short)", bag_topics, {}, first or 0, last or 0, ts,
                       cls(salvage, why))

    def messages(self, bag: BagFile, names: set[str] | None) -> Iterator[tuple[str, str, int, Any]]:
        ts = self.salvage.typestore
        last = bag.start_ns
        for conn, ns, raw in self.salvage.messages():
            last = ns
            if names is None or conn.topic in names:
                yield conn.topic, conn.ros_type, ns, ts.deserialize_ros1(raw, conn.ros_type)
        if not self.salvage.complete:
            bag.broken = (f"the bag is cut short (byte {self.salvage.end} of {len(self.salvage.data)}, no index: "
                          f"{self.why.rstrip('.')}): replayed up to {_seconds(bag, last):.2f} s, where it breaks")


# As bus messages ---------------------------------------------------------------------------


class _Converter:
    """Turns one topic's ROS messages into bus messages with the standard conversion (:mod:`.convert`)."""

    def __init__(self, target: str, decode: Any) -> None:
        self.target = target
        self._decode = decode
        #: the time zero (ns) stamps are made relative to: a foreign bag's start, this robot's run's start
        self.origin_ns = 0

    def __call__(self, ros: Any, logged: float, tilts: _Tilts) -> Any:
        message = self._decode(ros, logged)
        if self.origin_ns and hasattr(ros, "header"):
            message = replace(message, stamp=_stamp(ros.header, self.origin_ns))
        return message


def _stamp(header: Any, origin_ns: int) -> float:
    """A header's stamp in seconds from ``origin_ns`` (a foreign bag's start: the replay's time zero)."""
    return convert.from_nanoseconds(header.stamp.sec * 1_000_000_000 + header.stamp.nanosec - origin_ns)


def readings(bag: BagFile, mapping: TopicMap | None = None, *, wanted: set[str] | None = None) -> Iterator[Reading]:
    """The bag's messages as bus messages, in log order (raises BagError for what cannot be used).

    The project's own bags are read topic for topic; a foreign one through
    ``mapping`` (required unless its topics already carry this robot's names).
    ``wanted``: only these bus topics.
    """
    plan = plan_topics(bag, mapping)
    if wanted is not None:
        plan = {src: conv for src, conv in plan.items() if conv.target in wanted}
    names = set(plan)
    if CAMERA_INFO_TOPIC in bag.topics:
        names.add(CAMERA_INFO_TOPIC)
    own = bag.own
    # the runtime's time zero: this robot's bags say what it was (a robot's is the day's Unix time at its
    # start, a simulation's 0); a foreign bag starts at its first message
    origin = bag.clock_origin_ns if own else bag.start_ns
    fov: float | None = None
    tilts = _Tilts()
    for conv in plan.values():
        conv.origin_ns = origin
    for topic, ros_type, ns, ros in bag.raw(names):
        if topic == CAMERA_INFO_TOPIC and topic not in plan:
            fov = convert.horizontal_fov(ros)
            continue
        logged = convert.from_nanoseconds(ns - origin)
        conv = plan[topic]
        try:
            message = conv(ros, logged, tilts)
        except BagError:
            raise
        except (ValueError, TypeError, AttributeError, IndexError) as exc:
            raise BagError(f"topic {topic} ({ros_type}) at {logged:.2f} s: cannot be read as {conv.target}: "
                           f"{_reason(exc)}") from None
        if message is None:
            continue
        if fov is not None and isinstance(message, Image):
            message = Image(data=message.data, encoding=message.encoding, horizontal_fov=fov,
                            frame_id=message.frame_id, stamp=message.stamp)
        yield Reading(logged, conv.target, message)


def plan_topics(bag: BagFile, mapping: TopicMap | None) -> dict[str, Any]:
    """Source topic -> its converter (raises BagError naming the topic, the type, and what to do)."""
    if mapping is None:
        return _own_plan(bag)
    plan: dict[str, Any] = {}
    for source, m in mapping.topics.items():
        if source not in bag.topics:
            there = ", ".join(sorted(bag.topics)) or "no topics"
            raise BagError(f"{mapping.path}:{m.line}: topic {source} is not in {bag.path} (it has {there})")
        plan[source] = _foreign_converter(bag.topics[source], m, mapping)
    return plan


def _own_plan(bag: BagFile) -> dict[str, Any]:
    plan: dict[str, Any] = {}
    for name, t in bag.topics.items():
        kind = bus_type(name)
        if kind is None:
            continue
        conversion = convert.CONVERSIONS[kind]
        if t.ros_type != conversion.ros_type and not (kind is Twist and t.ros_type in convert.TWIST_TYPES):
            if name in topics.TYPES and not bag.own:
                plan[name] = _foreign_converter(t, TopicMapping(source=name, target=name), None)
            continue
        plan[name] = _Converter(name, conversion.decode)
    if not any(c.target in INPUT_TOPICS for c in plan.values()):
        listed = ", ".join(f"{n} ({t.ros_type})" for n, t in sorted(bag.topics.items())) or "none"
        raise BagError(f"{bag.path}: none of its topics is one of this robot's sensor topics (it has {listed}); "
                       "give --map-topics MAP.yaml to say what they are")
    return plan


def _foreign_converter(t: BagTopic, m: TopicMapping, mapping: TopicMap | None) -> Any:
    want = REPLAYABLE[m.target]
    where = f"{mapping.path}:{m.line}: " if mapping is not None else ""
    if want is Odometry and t.ros_type == "nav_msgs/msg/Odometry":
        return _ForeignOdometry(m)
    if want is Imu and t.ros_type == "sensor_msgs/msg/Imu":
        return _ForeignImu(m)
    if want is Twist and t.ros_type in convert.TWIST_TYPES:
        return _Converter(m.target, convert.CONVERSIONS[Twist].decode)
    conversion = convert.CONVERSIONS[want]
    if t.ros_type == conversion.ros_type:
        return _Converter(m.target, conversion.decode)
    raise BagError(f"{where}topic {t.name} is a {t.ros_type}: it cannot become {m.target} "
                   f"(which takes a {conversion.ros_type})")


#: the topics a replay publishes: what a backend publishes (the sensors' and the boards' readings); /cmd_vel
#: and the modules' outputs in a bag are compared with the replay's own, not published
INPUT_TOPICS = frozenset(name for name in REPLAYABLE if name != topics.CMD_VEL)


class _Tilts:
    """The latest body orientation of each IMU topic (for levelling an odometry's speed), by source topic."""

    def __init__(self) -> None:
        #: rows of the rotation body -> world (3 tuples of 3 floats)
        self.body: dict[str, tuple[tuple[float, float, float], ...]] = {}


# The foreign readings are converted on Python floats, not numpy: on 3x3 matrices a numpy call costs more
# than its arithmetic, and a bag holds tens of thousands of readings (the replay's speed is the goal).

Rows = tuple[tuple[float, float, float], ...]


def _rotation_rows(q: Any) -> Rows:
    """The rotation matrix of the quaternion ``q``, as rows."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def _times(a: Rows, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``a @ v``."""
    return (a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
            a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
            a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2])


def _times_transposed(a: Rows, m: Rows) -> Rows:
    """``a @ m.T``."""
    return tuple(tuple(r[0] * n[0] + r[1] * n[1] + r[2] * n[2] for n in m) for r in a)  # type: ignore[return-value]


def _variance_along(row: tuple[float, float, float], covariance: Any) -> float:
    """``row' C row`` for a 3x3 covariance given flat (ROS's 9 values): the variance about ``row``'s axis."""
    c = covariance
    return (row[0] * (c[0] * row[0] + c[1] * row[1] + c[2] * row[2])
            + row[1] * (c[3] * row[0] + c[4] * row[1] + c[5] * row[2])
            + row[2] * (c[6] * row[0] + c[7] * row[1] + c[8] * row[2]))


def _vector3(v: Any) -> tuple[float, float, float]:
    return (v.x, v.y, v.z)


class _ForeignImu:
    """A foreign ``sensor_msgs/Imu``: its quaternion becomes the planar yaw, its rates the vertical yaw rate."""

    def __init__(self, m: TopicMapping) -> None:
        self.target = m.target
        self.m = m
        self.origin_ns = 0
        self._mount: Rows = tuple(tuple(float(v) for v in row) for row in m.mount)  # type: ignore[assignment]

    def __call__(self, ros: Any, logged: float, tilts: _Tilts) -> Imu:
        M = self._mount
        rate_body = _times(M, _vector3(ros.angular_velocity))
        # the yaw rate's variance: the body z row of M C M'
        rate_var = _variance_along(M[2], ros.angular_velocity_covariance.tolist())
        orientation_cov = ros.orientation_covariance
        yaw, yaw_var = math.nan, 0.0
        if orientation_cov[0] != -1.0:
            body = _times_transposed(_rotation_rows(ros.orientation), M)
            tilts.body[self.m.source] = body
            z = body[2]
            yaw_rate = z[0] * rate_body[0] + z[1] * rate_body[1] + z[2] * rate_body[2]  # about the vertical
            if self.m.compass:
                yaw = math.atan2(body[1][0], body[0][0])
                yaw_var = _variance_along(M[2], orientation_cov.tolist())
        else:
            yaw_rate = rate_body[2]
        a = ros.linear_acceleration
        M0 = M[0]
        accel_x = M0[0] * a.x + M0[1] * a.y + M0[2] * a.z
        return Imu(yaw=yaw, yaw_rate=yaw_rate, linear_acceleration=accel_x, yaw_variance=max(0.0, yaw_var),
                   yaw_rate_variance=max(0.0, rate_var), frame_id=ros.header.frame_id,
                   stamp=_stamp(ros.header, self.origin_ns))


class _ForeignOdometry:
    """A foreign ``nav_msgs/Odometry``: speeds in the body frame; the pose its own or dead-reckoned from the twist."""

    def __init__(self, m: TopicMapping) -> None:
        self.target = m.target
        self.m = m
        self.origin_ns = 0
        self._pose = Pose2D()
        self._last: float | None = None

    def __call__(self, ros: Any, logged: float, tilts: _Tilts) -> Odometry:
        tw = ros.twist.twist
        linear, angular = tw.linear.x, tw.angular.z
        body = tilts.body.get(self.m.level_with) if self.m.level_with else None
        if body is not None:
            # the body's velocity in the world, on the level ground along the heading
            v = _times(body, _vector3(tw.linear))
            heading = math.atan2(body[1][0], body[0][0])
            linear = v[0] * math.cos(heading) + v[1] * math.sin(heading)
        stamp = _stamp(ros.header, self.origin_ns)
        if self.m.twist_only:
            if self._last is not None and stamp > self._last:
                dt = stamp - self._last
                p = self._pose
                mid = p.theta + 0.5 * angular * dt
                self._pose = Pose2D(x=p.x + linear * dt * math.cos(mid), y=p.y + linear * dt * math.sin(mid),
                                    theta=math.remainder(p.theta + angular * dt, 2 * math.pi))
            self._last = stamp
            pose, covariance = self._pose, (0.0,) * 9
        else:
            pose = Pose2D(x=ros.pose.pose.position.x, y=ros.pose.pose.position.y,
                          theta=convert.quaternion_yaw(ros.pose.pose.orientation))
            c6 = ros.pose.covariance.tolist()
            covariance = tuple(c6[6 * r + c] for r in (0, 1, 5) for c in (0, 1, 5))
        return Odometry(pose=pose, linear=linear, angular=angular, covariance=covariance,
                        frame_id=ros.header.frame_id or "odom", child_frame_id=ros.child_frame_id or "base_link",
                        stamp=stamp)
