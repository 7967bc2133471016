"""Recording a run: every topic of the bus, as it is published, into a ROS 2 bag in MCAP storage.

``run --record DAY1`` writes the folder ``DAY1/`` as ``ros2 bag record -o
DAY1`` would: ``DAY1/DAY1.mcap`` and ``DAY1/metadata.yaml``, the messages in
the standard ROS types of :mod:`.convert`, so ``ros2 bag info``, Foxglove
and any MCAP reader open it. The bag is written by ``rosbags`` (pure Python,
no ROS needed on the robot).

The recorder is a *passive* listener: it takes every message but asks for
none (``Bus.listen(passive=True)``), so a recorded run is the same run as an
unrecorded one. What the run was - behaviour file, parameters, robot
profile, course, seed - goes into the bag's metadata (``custom_data``) and,
first thing, onto the topic ``/robomagellan/run`` (JSON), so that even a bag
cut short by a power failure still says what it holds.

A field day must never be lost: with ``flush_period`` (1 s on the robot) the
pending messages are written out, to the disk itself, every that many
seconds, so a power cut loses at most the last one. Writing never stops the
run: a full disk is one diagnostic, and the run goes on unrecorded.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.writer import Connection

from ..runtime import Runtime
from ..runtime.messages import Image, Level
from . import convert

#: where the run's description is written first (std_msgs/String, JSON), so a bag cut short still carries it
RUN_TOPIC = "/robomagellan/run"
#: the camera's pinhole model beside every frame (its field of view)
CAMERA_INFO_TOPIC = "/camera/camera_info"
#: the rosbag2 metadata version written (the current long-term release, Jazzy, reads it)
BAG_VERSION = 9


class RecordError(Exception):
    """The bag cannot be created where asked; ``str()`` says what to do."""


def bag_folder(path: str | os.PathLike[str]) -> Path:
    """The bag's folder for ``--record PATH`` (``PATH.mcap`` is taken to mean the folder ``PATH``)."""
    p = Path(path)
    return p.with_suffix("") if p.suffix == ".mcap" else p


def check_record_path(path: str | os.PathLike[str]) -> Path:
    """The folder a bag will be written to, checked before the run starts (raises RecordError)."""
    folder = bag_folder(path)
    if folder.exists():
        raise RecordError(f"--record {path}: {folder} already exists; give a new name (a bag is a folder, "
                          "as with ros2 bag record -o)")
    parent = folder.absolute().parent
    if not parent.is_dir():
        raise RecordError(f"--record {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise RecordError(f"--record {path}: folder {parent} is not writable")
    return folder


class BagRecorder:
    """Writes the bus's topics to a ROS 2 bag (MCAP) as they are published; a passive listener.

    Created before the run (the bag's folder is made then, so a bad path is
    found before anything moves), :meth:`start` once the loop runs and every
    module is installed, :meth:`close` when the run is over.
    """

    def __init__(self, runtime: Runtime, path: str | os.PathLike[str], *, metadata: Mapping[str, str] | None = None,
                 flush_period: float = 0.0) -> None:
        self.runtime = runtime
        self.folder = check_record_path(path)
        self.flush_period = flush_period
        self.metadata = dict(metadata or {})
        self._ts = convert.typestore()
        self._writer: Writer | None = Writer(self.folder, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in self.metadata.items():
            self._writer.set_custom_data(key, value)
        try:
            self._writer.open()
        except OSError as exc:
            raise RecordError(f"--record {path}: cannot create {self.folder}: {exc.strerror or exc}") from None
        self._connections: dict[str, Connection] = {}
        self._unlisten: list[Callable[[], None]] = []
        #: messages written per topic
        self.counts: dict[str, int] = {}
        self.problem = ""
        self._connection(RUN_TOPIC, "std_msgs/msg/String")  # the first connection, so the first topic listed
        #: the runtime clock's zero as a Unix time (ns), known once the run's loop runs (:meth:`_begin`)
        self.origin_ns: int | None = None

    def _begin(self) -> int:
        """At the first message: the clock's origin (stamps and log times are shifted by it), and the run's
        description written first, at the run's start.

        A robot's bag thus carries the day's dates (Foxglove, ``ros2 bag info``
        show when the field day was); a simulation's starts at 0, as
        ``use_sim_time`` bags do (see ``Clock.epoch_origin_ns``).
        """
        origin = self.runtime.clock.epoch_origin_ns
        self.origin_ns = origin = 0 if origin is None else origin
        self.metadata["clock_origin_ns"] = str(origin)
        if self._writer is not None:
            self._writer.set_custom_data("clock_origin_ns", str(origin))
        text = json.dumps(self.metadata, ensure_ascii=False)
        self._write_raw(self._connections[RUN_TOPIC], origin, self._ts.types["std_msgs/msg/String"](data=text),
                        "std_msgs/msg/String")
        return origin

    # What is recorded ---------------------------------------------------------------------

    def _topics(self) -> dict[str, type]:
        """Every topic declared on the bus (each module's report topic included) whose type a bag can hold."""
        bus = self.runtime.bus
        kinds = {name: bus.topic_type(name) for name in bus.topics()}
        return {name: kind for name, kind in kinds.items() if kind in convert.CONVERSIONS}

    def _connection(self, topic: str, ros_type: str) -> Connection:
        conn = self._connections.get(topic)
        if conn is None:
            assert self._writer is not None
            conn = self._writer.add_connection(topic, ros_type, typestore=self._ts)
            self._connections[topic] = conn
        return conn

    def start(self) -> None:
        """Listen to every topic there is now: call it once the run's modules are all installed, before it runs."""
        for name, kind in sorted(self._topics().items()):
            conversion = convert.CONVERSIONS[kind]
            conn = self._connection(name, conversion.ros_type)
            self._unlisten.append(self.runtime.bus.listen(name, kind, self._writer_for(name, conn, conversion),
                                                          passive=True))

    def _writer_for(self, topic: str, conn: Connection, conversion: convert.Conversion) -> Callable[[Any], None]:
        camera = conversion.type is Image
        clock = self.runtime.clock

        def write(message: Any) -> None:
            if self._writer is None:
                return
            origin = self._begin() if self.origin_ns is None else self.origin_ns
            now = origin + convert.to_nanoseconds(clock.now())
            if camera:  # first, so that a reader knows the frame's field of view when the frame comes
                info = self._connection(CAMERA_INFO_TOPIC, "sensor_msgs/msg/CameraInfo")
                self._write_raw(info, now, convert.camera_info(self._ts, message, origin), "sensor_msgs/msg/CameraInfo")
            self._write_raw(conn, now, conversion.encode(self._ts, message, origin), conversion.ros_type)
            self.counts[topic] = self.counts.get(topic, 0) + 1

        return write

    def _write_raw(self, conn: Connection, ns: int, ros: Any, ros_type: str) -> None:
        try:
            assert self._writer is not None
            self._writer.write(conn, ns, self._ts.serialize_cdr(ros, ros_type))
        except OSError as exc:
            self._give_up(f"cannot write the bag {self.folder}: {exc.strerror or exc}; the run goes on unrecorded")

    def _give_up(self, problem: str) -> None:
        self.problem = problem
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.close()
            except Exception:  # noqa: BLE001 - already failing: what was flushed stays readable
                pass
        self.runtime.diagnose("recorder", Level.ERROR, problem)

    # Keeping it safe ------------------------------------------------------------------------

    def flush(self) -> int | None:
        """Hand every pending message to the operating system; the file's descriptor, to ``fsync`` (None: no bag).

        rosbags' MCAP writer keeps the open chunk in memory until it holds 1 MiB:
        the chunk is closed here, written, and the file flushed.
        """
        writer = self._writer
        if writer is None or writer.storage is None:
            return None
        storage = writer.storage
        try:
            if storage.chunk.bio.tell():  # type: ignore[attr-defined]  # rosbags' McapWriter: the open chunk
                storage.close_chunk()  # type: ignore[attr-defined]
            storage.bio.flush()  # type: ignore[attr-defined]
            return storage.bio.fileno()  # type: ignore[attr-defined]
        except OSError as exc:
            self._give_up(f"cannot write the bag {self.folder}: {exc.strerror or exc}; the run goes on unrecorded")
            return None

    async def keep_flushing(self) -> None:
        """Flush to the disk itself every ``flush_period`` seconds until the run ends (``runtime.spawn`` it).

        The ``fsync`` - waiting for an SD card, tens of milliseconds - runs off the
        loop (``clock.offload``), so the boards and the sensors keep being read.
        """
        if self.flush_period <= 0:
            return
        async for _ in self.runtime.clock.rate(1.0 / self.flush_period):
            fd = self.flush()
            if fd is None:
                continue
            try:
                await self.runtime.clock.offload(os.fsync, fd)
            except OSError as exc:
                self._give_up(f"cannot write the bag {self.folder}: {exc.strerror or exc}; "
                              "the run goes on unrecorded")

    def close(self) -> None:
        """Stop listening and finish the bag (its index and ``metadata.yaml``)."""
        for unlisten in self._unlisten:
            unlisten()
        self._unlisten.clear()
        if self.origin_ns is None and self._writer is not None:
            self._begin()  # nothing was published: the bag still says what the run was
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.close()
            except OSError as exc:
                self.problem = f"cannot finish the bag {self.folder}: {exc.strerror or exc}"

    def summary(self) -> dict[str, Any]:
        """For the run's report: where the bag is and what it holds."""
        out: dict[str, Any] = {"path": str(self.folder), "messages": sum(self.counts.values()),
                               "topics": len(self.counts)}
        if self.problem:
            out["problem"] = self.problem
        return out
