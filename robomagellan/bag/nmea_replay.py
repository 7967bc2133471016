"""Replaying a GPS receiver's NMEA log: the robot's own GPS module reads it as the serial stream it was.

``replay RECEIVER.log`` is a replay whose only sensor is a GPS receiver: the
log's bytes reach the GPS module line by line at the baud rate, on the
virtual clock (``hardware.gps_check.LogReplay``, the player of the ``gps``
command), the module assembles its epochs and publishes ``/gps/fix`` as on
the robot, and the localization and the behaviour run on those fixes. What
a real receiver's multipath and outages do to the localization - fixes
fused, rejected as outliers, position resets - is in the replay's report.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..executive import topics
from ..executive.backend import SiteMap
from ..hardware.gps import GpsReceiverModule
from ..hardware.gps_check import DEFAULT_BAUD, DRAIN, LogReplay
from ..runtime import Runtime
from ..runtime.messages import NavSatFix
from ..runtime.module import Module
from .reader import BagError
from .replay import END_OF_BAG, Recorded, ReplayComparison

#: how a log of NMEA begins (after any bytes a receiver sends before its first sentence)
_LOOKS_LIKE_NMEA = (b"$GP", b"$GN", b"$GL", b"$GA", b"$GB", b"$BD", b"$GQ", b"$PM", b"$PU", b"$PG")


def is_nmea_log(path: str | Path) -> bool:
    """Whether ``path`` is a file of NMEA sentences (its first 4 kB hold one)."""
    p = Path(path)
    if not p.is_file() or p.suffix in (".bag", ".mcap", ".db3"):
        return False
    try:
        with open(p, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return any(tag in head for tag in _LOOKS_LIKE_NMEA)


class NmeaFeed(Module):
    """Ends the replay once the log has been played (and the GPS module has published its last epoch)."""

    name = "replay"
    description = "plays a GPS receiver's NMEA log into the GPS module as its serial stream"
    enabled_at_start = True

    def __init__(self, runtime: Runtime, *, log: LogReplay, **params: Any) -> None:
        super().__init__(runtime, **params)
        self.log = log
        self.published: dict[str, int] = {}
        self.last_time = 0.0
        self.error: str | None = None
        self._unlisten = self.bus.listen(topics.GPS_FIX, NavSatFix, self._count, passive=True)

    def _count(self, fix: NavSatFix) -> None:
        self.published[topics.GPS_FIX] = self.published.get(topics.GPS_FIX, 0) + 1
        self.last_time = self.clock.now()

    async def run(self) -> None:
        await self.log.finished.wait()
        await self.clock.sleep(DRAIN)  # the last epoch waits for its RMC at most this long
        self.runtime.stop(END_OF_BAG)

    def on_stop(self) -> None:
        self._unlisten()


class NmeaReplayBackend:
    """The :class:`~robomagellan.executive.backend.Backend` of a replayed NMEA log (virtual clock)."""

    name = "replay"
    simulated = True
    #: a receiver's log describes no robot, no course, no camera
    robot = None
    camera = False
    course_name = None
    course_file = None

    def __init__(self, path: str | Path, baudrate: int = DEFAULT_BAUD) -> None:
        self.path = Path(path)
        try:
            self.data = self.path.read_bytes()
        except OSError as exc:
            raise BagError(f"{self.path}: cannot be read: {exc.strerror}") from None
        self.baudrate = baudrate
        self.recorded = Recorded()  # a receiver's log holds no commands to compare
        self.module: NmeaFeed | None = None
        self.comparison: ReplayComparison | None = None
        self.gps: GpsReceiverModule | None = None

    @property
    def duration(self) -> float:
        """How long the log takes at its baud rate (8N1: ten bits a byte), s."""
        return len(self.data) * 10.0 / self.baudrate

    def install(self, runtime: Runtime) -> None:
        log = LogReplay(self.data)
        self.gps = runtime.add_module(GpsReceiverModule, port=str(self.path), baudrate=self.baudrate, opener=log.open)
        self.module = runtime.add_module(NmeaFeed, log=log)
        self.comparison = ReplayComparison(runtime)

    def course_variables(self) -> dict[str, Any]:
        return {}

    def site(self) -> SiteMap:
        return SiteMap()

    def ground_truth(self) -> None:
        return None

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"bag": str(self.path), "bag_kind": f"NMEA log at {self.baudrate} baud",
                               "bag_duration_s": self.duration}
        if self.module is not None:
            out["replayed"] = dict(self.module.published)
            out["replayed_until_s"] = self.module.last_time
        if self.gps is not None:
            out["gps"] = dict(self.gps.summary())
        return out
