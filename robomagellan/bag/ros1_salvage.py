"""A ROS 1 bag cut short, read record by record from its start as far as it is whole.

``rosbag record`` writes its index at the end: a bag whose recording was
killed (or whose file was cut) has none, and readers refuse it (``rosbag
reindex`` repairs it). The records before the break are all there: the bag
format 2.0 is a sequence of ``header length, header, data length, data``
records - connections (with their message definitions) and chunks of
messages - so they are read here in order, each message decoded with the
definition its connection carries, up to the first record that is not whole.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MAGIC = b"#ROSBAG V2.0\n"
_MSG_DATA, _CHUNK, _CONNECTION = 0x02, 0x05, 0x07


class Cut(Exception):
    """The bytes end inside a record."""


@dataclass(frozen=True)
class Ros1Connection:
    topic: str
    ros_type: str  # normalised, as ROS 2 names it: sensor_msgs/msg/Imu


def _fields(buf: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    at = 0
    while at + 4 <= len(buf):
        (n,) = struct.unpack_from("<I", buf, at)
        name, _, value = buf[at + 4:at + 4 + n].partition(b"=")
        out[name.decode("ascii", "replace")] = value
        at += 4 + n
    return out


def _records(buf: memoryview | bytes, at: int = 0) -> Iterator[tuple[dict[str, bytes], bytes, int]]:
    """(header fields, data, the offset after it) of each whole record from ``at``; raises Cut at a partial one."""
    size = len(buf)
    while at < size:
        if at + 4 > size:
            raise Cut
        (hlen,) = struct.unpack_from("<I", buf, at)
        if at + 8 + hlen > size:
            raise Cut
        header = bytes(buf[at + 4:at + 4 + hlen])
        (dlen,) = struct.unpack_from("<I", buf, at + 4 + hlen)
        start = at + 8 + hlen
        if start + dlen > size:
            raise Cut
        at = start + dlen
        yield _fields(header), bytes(buf[start:at]), at


def _normalised(ros1_type: str) -> str:
    package, _, name = ros1_type.partition("/")
    return f"{package}/msg/{name}"


def _chunk(header: dict[str, bytes], data: bytes) -> bytes:
    compression = header.get("compression", b"none")
    if compression == b"none":
        return data
    if compression == b"bz2":
        return bz2.decompress(data)
    if compression == b"lz4":
        import lz4.frame  # rosbags' own dependency

        return lz4.frame.decompress(data)
    raise ValueError(f"chunk compression {compression.decode(errors='replace')!r} is not one this reader knows")


class Ros1Salvage:
    """Every whole message of a ROS 1 bag's bytes; ``end`` and ``complete`` say where reading stopped."""

    def __init__(self, data: bytes) -> None:
        if not data.startswith(MAGIC):
            raise ValueError("not a ROS 1 bag (it does not begin with '#ROSBAG V2.0')")
        self.data = memoryview(data)
        self.connections: dict[int, Ros1Connection] = {}
        self.typestore: Typestore = get_typestore(Stores.EMPTY)
        self.end = len(MAGIC)
        self.complete = False

    def _connection(self, header: dict[str, bytes], data: bytes) -> None:
        (conn,) = struct.unpack("<I", header["conn"])
        info = _fields(data)
        ros_type = _normalised(info["type"].decode())
        if ros_type not in self.typestore.fielddefs:
            self.typestore.register(get_types_from_msg(info.get("message_definition", b"").decode(), ros_type))
        self.connections[conn] = Ros1Connection(header["topic"].decode(), ros_type)

    def messages(self) -> Iterator[tuple[Ros1Connection, int, bytes]]:
        """(connection, log time ns, serialised message) in file order, up to the first record cut short."""
        self.complete = False
        try:
            for header, data, after in _records(self.data, len(MAGIC)):
                op = header.get("op", b"\x00")[0]
                if op == _CONNECTION:
                    self._connection(header, data)
                elif op == _CHUNK:
                    for inner, payload, _ in _records(_chunk(header, data)):
                        kind = inner.get("op", b"\x00")[0]
                        if kind == _CONNECTION:
                            self._connection(inner, payload)
                        elif kind == _MSG_DATA:
                            (conn,) = struct.unpack("<I", inner["conn"])
                            sec, nsec = struct.unpack("<II", inner["time"])
                            if conn in self.connections:
                                yield self.connections[conn], sec * 1_000_000_000 + nsec, payload
                self.end = after
            self.complete = True
        except Cut:
            return
