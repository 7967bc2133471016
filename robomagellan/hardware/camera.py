"""The robot's camera, read by the Pi itself (SPEC §7): ``/camera/image``, as the simulator publishes it.

The vision module cannot tell the two apart: RGB frames of the configured
size, the camera's horizontal field of view, the runtime clock's stamp.
OpenCV's ``VideoCapture`` reads the source: a V4L2 device (``/dev/video0``,
or its index ``0``) - the Pi camera through its V4L2 driver, or a USB
webcam - or a recording (a video file, an image sequence such as
``frames/%04d.png``), to try the vision on real footage with the rest of
the robot.

A device is read continuously on a thread of its own and only the newest
frame is kept: a read blocks until the camera's next frame, and frames
left queued in the driver would reach the detector late. A recording is
read one frame per period instead, so it plays at the camera's rate.

Frames are converted and published only while someone subscribes (the
vision module asks for them on demand). A device that cannot be opened, or
that stops giving frames (a pulled cable), is a diagnostic and is opened
again every ``reopen_after`` seconds; the run goes on without frames, and
the vision module says the cone is not seen.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import cv2
import numpy as np

from ..executive import topics
from ..robot.profile import CAMERA_MAX_SIDE, CAMERA_MIN_SIDE
from ..runtime.messages import Image, Level
from ..runtime.module import Module
from ..runtime.params import Param, ParamType

#: reads that fail in a row before a device counts as gone
FAILED_READS = 5
#: the same problem is reported again at most this often (s)
DIAGNOSTIC_INTERVAL = 10.0


class FrameSource(Protocol):
    """What the module needs of ``cv2.VideoCapture`` (tests give it their own)."""

    def isOpened(self) -> bool: ...  # noqa: N802, E704 - OpenCV's names
    def read(self) -> tuple[bool, np.ndarray | None]: ...  # noqa: E704
    def release(self) -> None: ...  # noqa: E704


def open_capture(device: str) -> FrameSource:
    """A ``cv2.VideoCapture`` on ``device``: an index ("0"), a device path, a file or an image sequence."""
    if device.isdigit():
        return cv2.VideoCapture(int(device))
    return cv2.VideoCapture(device)


def is_recording(device: str) -> bool:
    """A file or an image sequence (played at the module's rate), not a live camera."""
    return "%" in device or (os.path.isfile(device) and not device.startswith("/dev/"))


def to_rgb(frame: np.ndarray, width: int, height: int) -> np.ndarray:
    """OpenCV's BGR (or grey, or BGRA) frame as ``height x width x 3`` RGB, resized if it is another size."""
    if frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 1):
        rgb = cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB)
    elif frame.shape[2] == 4:
        rgb = cv2.cvtColor(frame, cv2.COLOR_BGRA2RGB)
    else:
        rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    if rgb.shape[:2] != (height, width):
        rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
    return rgb


@dataclass
class CameraCounters:
    """What the camera did during the run (in the run report)."""

    frames_read: int = 0
    frames_published: int = 0
    failed_reads: int = 0
    opens: int = 0
    failed_opens: int = 0


class CameraModule(Module):
    """Publishes the camera's frames on ``/camera/image``."""

    name: ClassVar[str] = "camera"
    description: ClassVar[str] = "the robot's camera (V4L2 device or a recording) on /camera/image"
    enabled_at_start: ClassVar[bool] = True
    PARAMETERS: ClassVar[tuple[Param, ...]] = (
        Param("device", ParamType.TEXT, "/dev/video0",
              "V4L2 device or its index, or a video file or image sequence (frames/%04d.png)"),
        Param("width", ParamType.INTEGER, 320, "published frame width, px (frames are resized to it)",
              minimum=CAMERA_MIN_SIDE, maximum=CAMERA_MAX_SIDE),
        Param("height", ParamType.INTEGER, 240, "published frame height, px", minimum=CAMERA_MIN_SIDE,
              maximum=CAMERA_MAX_SIDE),
        Param("rate", ParamType.NUMBER, 15.0, "frames published per second, at most", minimum=0.5, maximum=120.0),
        Param("hfov", ParamType.NUMBER, 62.2, "horizontal field of view, degrees (Pi camera v2: 62.2)",
              minimum=10.0, maximum=170.0),
        Param("reopen_after", ParamType.NUMBER, 2.0, "a device that cannot be read is opened again after this, s",
              minimum=0.05, maximum=60.0),
    )

    def __init__(self, runtime: Any, *, opener: Callable[[str], FrameSource] = open_capture,
                 **params: Any) -> None:
        super().__init__(runtime, **params)
        self._open = opener
        self.counters = CameraCounters()
        self._publisher = self.bus.advertise(topics.CAMERA_IMAGE, Image)
        self._lock = threading.Lock()
        self._newest: np.ndarray | None = None  # the reader thread's newest frame, not yet taken
        self._last_diagnostic: dict[str, float] = {}

    def summary(self) -> dict[str, Any]:
        """The counters, for the run report."""
        return dict(vars(self.counters))

    async def run(self) -> None:
        device = str(self.params["device"])
        while True:
            source = await self.clock.offload(self._open, device)
            if not source.isOpened():
                source.release()
                self.counters.failed_opens += 1
                self._diagnose(Level.WARN, "open", f"cannot open the camera {device!r} (plugged in? `v4l2-ctl "
                               f"--list-devices` lists the cameras); trying again every "
                               f"{self.params['reopen_after']:g} s")
                await self.clock.sleep(self.params["reopen_after"])
                continue
            self.counters.opens += 1
            if self.counters.opens > 1:
                self._diagnose(Level.OK, "reopened", f"camera {device!r} open again")
            try:
                if is_recording(device):
                    ended = await self._play(source)
                else:
                    ended = await self._stream(source)
            finally:
                source.release()
            if ended:
                self._diagnose(Level.OK, "ended", f"the recording {device!r} has ended: no more frames")
                return
            self._diagnose(Level.WARN, "stopped", f"the camera {device!r} stopped giving frames: opening it again "
                           f"in {self.params['reopen_after']:g} s")
            await self.clock.sleep(self.params["reopen_after"])

    async def _play(self, source: FrameSource) -> bool:
        """A recording, one frame per period; True when it ends."""
        async for now in self.clock.rate(self.params["rate"]):
            ok, frame = await self.clock.offload(source.read)
            if not ok or frame is None:
                return True
            self.counters.frames_read += 1
            self._publish(frame, now)
        return True  # pragma: no cover - the rate never ends

    async def _stream(self, source: FrameSource) -> bool:
        """A live device, read on its own thread; returns (False) when it stops giving frames."""
        stop = threading.Event()
        reader = threading.Thread(target=self._read_continuously, args=(source, stop), name="camera-reader",
                                  daemon=True)
        reader.start()
        patience = max(self.params["reopen_after"], 5.0 / self.params["rate"])
        last_frame = self.clock.now()
        try:
            async for now in self.clock.rate(self.params["rate"]):
                with self._lock:
                    frame, self._newest = self._newest, None
                if frame is not None:
                    last_frame = now
                    self._publish(frame, now)
                elif not reader.is_alive() or now - last_frame > patience:
                    return False  # failed reads in a row, or a read that never returns (a hung device)
        finally:
            stop.set()
            await self.clock.offload(reader.join, 1.0)
        return False  # pragma: no cover - the rate never ends

    def _read_continuously(self, source: FrameSource, stop: threading.Event) -> None:
        failed = 0
        while not stop.is_set() and failed < FAILED_READS:
            ok, frame = source.read()
            if ok and frame is not None:
                failed = 0
                with self._lock:
                    self._newest = frame
                    self.counters.frames_read += 1
            else:
                failed += 1
                self.counters.failed_reads += 1

    def _publish(self, frame: np.ndarray, now: float) -> None:
        if not self.enabled or not self.bus.has_subscribers(topics.CAMERA_IMAGE):
            return
        p = self.params
        if frame.dtype != np.uint8 or frame.ndim not in (2, 3) or (frame.ndim == 3 and frame.shape[2] not in (1, 3, 4)):
            self._diagnose(Level.WARN, "frame", f"camera frame of shape {frame.shape} and type {frame.dtype} is not an "
                           f"8-bit image: dropped")
            return
        rgb = to_rgb(frame, int(p["width"]), int(p["height"]))
        self._publisher.publish(Image(data=rgb, horizontal_fov=math.radians(p["hfov"]), stamp=now))
        self.counters.frames_published += 1

    def _diagnose(self, level: Level, key: str, message: str) -> None:
        """Report ``message``; a warning of the same ``key`` at most every DIAGNOSTIC_INTERVAL."""
        now = self.clock.now()
        if level is not Level.WARN or now - self._last_diagnostic.get(key, -math.inf) >= DIAGNOSTIC_INTERVAL:
            self._last_diagnostic[key] = now
            self.runtime.diagnose(self.name, level, message)


__all__ = ["CameraModule", "CameraCounters", "FrameSource", "open_capture", "is_recording", "to_rgb"]
