"""The GPS receiver, read by the Pi: NMEA 0183 on a serial port in, ``/gps/fix`` out.

On Bruce the GPS, IMU and camera are read by the Pi itself (SPEC §7). The
original robot's Mega read its receiver with TinyGPS++ at 4800 baud and
passed a fix on every 200 ms; here :class:`GpsReceiverModule` reads the
receiver on its own serial port and publishes what the simulator publishes,
so localization cannot tell them apart:

- one :class:`~robomagellan.runtime.messages.NavSatFix` per fix epoch on
  ``/gps/fix``, stamped with the runtime clock when the epoch's GGA arrived;
- a fix: ``status`` FIX (SBAS_FIX for a differential fix, GBAS_FIX for
  RTK), latitude and longitude in degrees, altitude above the WGS84
  ellipsoid, and the simulator's covariance shape: east and north
  ``(HDOP x uere)^2`` (``position_covariance_type`` APPROXIMATED, as ROS's
  nmea_navsat_driver marks its HDOP-based one), up four times that
  (``(2 x HDOP x uere)^2``, see :data:`UP_VARIANCE_FACTOR`); all zeros and
  UNKNOWN (localization then uses its ``gps_sigma``) when the receiver gives
  no HDOP;
- no fix - GGA quality 0 (or empty), a quality that is not a measurement (6
  estimated, 7 manual, 8 simulation), 0 satellites in use (unless the
  epoch's RMC is valid), or an RMC of the same epoch that is not valid
  (status V or empty, or mode N): ``status``
  NO_FIX, latitude and longitude NaN, covariance infinite and UNKNOWN, as
  the simulator publishes during an outage. Localization counts it and
  fuses nothing, and a behaviour waiting for the origin keeps waiting.

The port is kept open by :class:`~.serial_port.KeptPort`: a receiver not
plugged in at start, or unplugged mid-run, is a diagnostic and a retry, not
a failure. Problems an operator can act on go to ``/diagnostics`` (name
``gps``) when they start and when they end - the port missing or lost, the
receiver silent, talking at another baud rate, talking without a fix, bad
sentences (summed up at most every ten seconds) - and the counters to
``/modules/gps/report`` every second.

Time comes from the runtime clock only (on the robot, the wall clock).
"""

from __future__ import annotations

import asyncio
import enum
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, ClassVar, Protocol

from ..executive import topics
from ..runtime.messages import CovarianceType, FixStatus, Level, NavSatFix
from ..runtime.module import Module
from ..runtime.params import Param, ParamType
from .nmea import Gga, NmeaParser, Rejected, Rmc
from .serial_port import KeptPort, Opener, RefusalWindow, describe_error, open_serial_port

#: the fix quality of GGA -> the status of a fix; a quality not listed is no fix
FIX_STATUS = {1: FixStatus.FIX, 2: FixStatus.SBAS_FIX, 3: FixStatus.FIX, 4: FixStatus.GBAS_FIX,
              5: FixStatus.GBAS_FIX, 9: FixStatus.SBAS_FIX}
QUALITY_NAMES = {0: "no fix", 1: "GPS", 2: "differential", 3: "PPS", 4: "RTK fixed", 5: "RTK float",
                 6: "estimated", 7: "manual input", 8: "simulation", 9: "SBAS"}
#: what the simulator publishes for "no fix": no position, infinite uncertainty
NO_FIX_COVARIANCE = (math.inf, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0, math.inf)
#: the up variance over the horizontal one. A receiver's vertical error is 1.5 to 2 times its horizontal
#: (VDOP over HDOP), so 4 (twice the sigma) - the simulator's shape. ROS's nmea_navsat_driver publishes 16
#: (it doubles the error for altitude and then doubles HDOP again, a line it marks FIXME); nothing here
#: fuses altitude, so only a consumer of /gps/fix outside the robot would see the difference.
UP_VARIANCE_FACTOR = 4.0
#: a GGA waits this long at most for its epoch's RMC once the receiver is known to send RMC, s
RMC_TIMEOUT = 2.0
#: how often the receiver's state is checked, Hz
WATCH_RATE = 4


@dataclass(frozen=True, slots=True)
class Epoch:
    """One fix epoch: its GGA, the RMC of the same UTC time if the receiver sent one, and when the GGA arrived."""

    gga: Gga
    rmc: Rmc | None
    stamp: float

    @property
    def status(self) -> FixStatus:
        if self.rmc is not None and not self.rmc.valid:
            return FixStatus.NO_FIX
        if self.gga.latitude is None or self.gga.longitude is None or self._unvouched_zero_satellites:
            return FixStatus.NO_FIX
        return FIX_STATUS.get(self.gga.quality, FixStatus.NO_FIX)

    @property
    def _unvouched_zero_satellites(self) -> bool:
        """0 satellites in use, and no valid RMC of the epoch to say the receiver merely does not count them.

        Some receivers (a Garmin Foretrex in gpsd's logs) send 00 beside a
        valid RMC and a moving position: their fix is kept. Alone, 0
        satellites says nothing was measured.
        """
        return self.gga.no_satellites and not (self.rmc is not None and self.rmc.valid)

    def why_no_fix(self) -> str:
        """What says there is no fix ("fix quality 0 (no fix)", "RMC status V ...")."""
        quality = self.gga.quality
        if quality not in FIX_STATUS:
            return f"fix quality {quality} ({QUALITY_NAMES.get(quality, 'unknown')})"
        if self._unvouched_zero_satellites:
            return "0 satellites in use (and no valid RMC to vouch for the fix)"
        if self.rmc is not None and not self.rmc.valid:
            if self.rmc.mode == "N":
                return "RMC mode N (the receiver's word that the data are not valid)"
            return "RMC status V (the receiver's warning)"
        return "no position"


def fix_message(epoch: Epoch, uere: float) -> NavSatFix:
    """The ``/gps/fix`` of one epoch (see the module's docstring for what each field means)."""
    status = epoch.status
    if status is FixStatus.NO_FIX:
        return NavSatFix(latitude=math.nan, longitude=math.nan, status=FixStatus.NO_FIX,
                         position_covariance=NO_FIX_COVARIANCE, stamp=epoch.stamp)
    gga = epoch.gga
    assert gga.latitude is not None and gga.longitude is not None  # a fix has a position (Epoch.status)
    altitude = math.nan if gga.altitude is None else gga.altitude + (gga.geoid_separation or 0.0)
    if gga.hdop is None:
        covariance, kind = (0.0,) * 9, CovarianceType.UNKNOWN
    else:
        h = (gga.hdop * uere) ** 2
        covariance, kind = (h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, UP_VARIANCE_FACTOR * h), CovarianceType.APPROXIMATED
    return NavSatFix(latitude=gga.latitude, longitude=gga.longitude, altitude=altitude, status=status,
                     position_covariance=covariance, position_covariance_type=kind, stamp=epoch.stamp)


class EpochAssembler:
    """Pairs each GGA with the RMC of its epoch (the same UTC time), whichever the receiver sends first.

    A receiver sends one GGA and one RMC per epoch, in an order of its own
    (u-blox: RMC first; SiRF: GGA first). An RMC waits for its GGA; a GGA
    waits for its RMC only while the receiver is known to send RMC (one
    heard in the last ``rmc_timeout`` seconds), and the next GGA ends the
    wait: an epoch whose RMC was lost is published on its GGA alone.
    """

    def __init__(self, rmc_timeout: float = RMC_TIMEOUT) -> None:
        self.rmc_timeout = rmc_timeout
        self._gga: tuple[Gga, float] | None = None  # a GGA waiting for its RMC
        self._rmc: Rmc | None = None  # an RMC waiting for its GGA
        self._rmc_heard = -math.inf

    def add(self, sentence: Gga | Rmc, stamp: float) -> list[Epoch]:
        """The epochs ``sentence`` completes (none, one, or - after a lost RMC - two)."""
        out: list[Epoch] = []
        if isinstance(sentence, Rmc):
            self._rmc_heard = stamp
            if self._gga is not None:
                gga, at = self._gga
                self._gga = None
                if gga.utc == sentence.utc:
                    return [Epoch(gga, sentence, at)]
                out.append(Epoch(gga, None, at))  # its RMC never came; this one is the next epoch's
            self._rmc = sentence
            return out
        if self._gga is not None:  # its RMC never came
            gga, at = self._gga
            self._gga = None
            out.append(Epoch(gga, None, at))
        rmc, self._rmc = self._rmc, None
        if rmc is not None and rmc.utc == sentence.utc:
            out.append(Epoch(sentence, rmc, stamp))
        elif stamp - self._rmc_heard <= self.rmc_timeout:
            self._gga = (sentence, stamp)
        else:
            out.append(Epoch(sentence, None, stamp))
        return out

    def expire(self, now: float) -> list[Epoch]:
        """The waiting GGA, alone, once it has waited ``rmc_timeout`` (its RMC lost, and nothing sent since)."""
        if self._gga is None or now - self._gga[1] < self.rmc_timeout:
            return []
        gga, at = self._gga
        self._gga = None
        return [Epoch(gga, None, at)]


class GpsTap(Protocol):
    """What a tool sees of the module's work (the ``gps`` command): every epoch as published, every refusal."""

    def published(self, epoch: Epoch, fix: NavSatFix) -> None: ...

    def refused(self, rejected: Rejected) -> None: ...


class ReceiverState(enum.Enum):
    CLOSED = "closed"  # the port is not open (missing, vanished, or not tried yet)
    WAITING = "waiting"  # just opened: not silent for silence_timeout yet
    SILENT = "silent"  # open, no valid sentence for silence_timeout
    NO_FIX = "no_fix"  # sentences, but no fix for silence_timeout
    FIX = "fix"  # a fix within silence_timeout


@dataclass
class GpsCounters:
    """What the module has done since it started (with the parser's counters, on /modules/gps/report)."""

    epochs: int = 0
    fixes: int = 0
    no_fix_epochs: int = 0
    reconnects: int = 0
    open_failures: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


_KIND_NAMES = {"checksum_errors": "checksum", "framing_errors": "framing", "too_long": "too long",
               "field_errors": "bad field"}


class GpsReceiverModule(Module):
    """A GPS receiver's NMEA on a serial port, published as the simulator's ``/gps/fix``."""

    name: ClassVar[str] = "gps"
    description: ClassVar[str] = "the GPS receiver on a serial port: NMEA 0183 in, /gps/fix out"
    enabled_at_start: ClassVar[bool] = True
    PARAMETERS: ClassVar[tuple[Param, ...]] = (
        Param("port", ParamType.TEXT, "/dev/ttyUSB0", "the receiver's serial port"),
        Param("baudrate", ParamType.INTEGER, 9600, "the receiver's NMEA rate (most ship at 9600; the original "
              "robot's ran at 4800)", minimum=300, maximum=921600),
        Param("uere", ParamType.NUMBER, 2.1, "1-sigma error per horizontal axis at HDOP 1, m: a fix's covariance is "
              "(HDOP x uere)^2 (2.1: the simulator's Bruce, 2.5 m CEP)", minimum=0.01, maximum=50.0),
        Param("silence_timeout", ParamType.NUMBER, 3.0, "no sentence, or no fix, for this long is reported, s",
              minimum=0.2, maximum=60.0),
    )

    def __init__(self, runtime: Any, *, opener: Opener | None = None, tap: GpsTap | None = None,
                 **params: Any) -> None:
        super().__init__(runtime, **params)
        p = self.params
        self.tap = tap
        self.parser = NmeaParser()
        self.epochs = EpochAssembler()
        self.counters = GpsCounters()
        self.state = ReceiverState.CLOSED
        self.serial = KeptPort(p["port"], p["baudrate"], self.clock, on_data=self._received, on_event=self._event,
                               counters=self.counters, waiting_for=f"NMEA sentences at {p['baudrate']} baud",
                               opener=opener or open_serial_port)
        self._fix_pub = runtime.bus.advertise(topics.GPS_FIX, NavSatFix)
        self.latest: Epoch | None = None
        self.latest_fix: Epoch | None = None
        self.latest_rejected: Rejected | None = None
        self._opened_at = -math.inf
        self._heard = -math.inf  # the latest valid sentence
        self._bytes_at = -math.inf  # the latest bytes, valid or not
        self._gga_at = -math.inf  # the latest GGA read
        self._gga_refused_at = -math.inf  # the latest GGA refused (too long, a bad field ...)
        self._latest_gga_refused: Rejected | None = None
        self._fix_at = -math.inf
        self._refusals = RefusalWindow()

    # The module's work ---------------------------------------------------

    async def run(self) -> None:
        self._refusals.start(self.clock.now())
        await self.serial.run_watched(self._serve, self._tick, WATCH_RATE)

    def _tick(self, now: float, tick: int) -> None:
        for epoch in self.epochs.expire(now):
            self._publish(epoch)
        self._watch(now)
        if tick % WATCH_RATE == 0:
            self.report(**self.summary())

    async def _serve(self, lost: asyncio.Future[BaseException | None]) -> str:
        self.parser.restart()  # a new stream: the partial sentence of the old one is not a bad sentence
        self.epochs = EpochAssembler()
        self._opened_at = self.clock.now()
        self.state = ReceiverState.WAITING
        try:
            await lost
        finally:
            self.state = ReceiverState.CLOSED
        return describe_error(lost.result())

    def _received(self, data: bytes) -> None:
        now = self.clock.now()
        self._bytes_at = now
        before = self.parser.counters.sentences
        for item in self.parser.feed(data):
            if isinstance(item, Rejected):
                self.latest_rejected = item
                if item.text[3:6] == "GGA":
                    self._gga_refused_at, self._latest_gga_refused = now, item
                if self.tap is not None:
                    self.tap.refused(item)
                continue
            if isinstance(item, Gga):
                self._gga_at = now
            for epoch in self.epochs.add(item, now):
                self._publish(epoch)
        if self.parser.counters.sentences > before:
            self._heard = now

    def _publish(self, epoch: Epoch) -> None:
        fix = fix_message(epoch, self.params["uere"])
        self.counters.epochs += 1
        if fix.status is FixStatus.NO_FIX:
            self.counters.no_fix_epochs += 1
        else:
            self.counters.fixes += 1
            self._fix_at = epoch.stamp
            self.latest_fix = epoch
        self.latest = epoch
        if self.tap is not None:
            self.tap.published(epoch, fix)
        if self.enabled:
            self._fix_pub.publish(fix)

    # Watching the receiver -----------------------------------------------

    def _watch(self, now: float) -> None:
        if self.state is not ReceiverState.CLOSED:
            timeout = self.params["silence_timeout"]
            if self._fix_at >= self._opened_at and now - self._fix_at <= timeout:
                self._enter(ReceiverState.FIX, now)
            elif now - max(self._heard, self._opened_at) > timeout:
                self._enter(ReceiverState.SILENT, now)
            elif now - self._opened_at > timeout:
                self._enter(ReceiverState.NO_FIX, now)
        self._watch_bad_sentences(now)

    def _enter(self, state: ReceiverState, now: float) -> None:
        if state is self.state:
            return
        self.state = state
        port, baud, timeout = self.params["port"], self.params["baudrate"], self.params["silence_timeout"]
        if state is ReceiverState.FIX and self.latest_fix is not None:
            gga = self.latest_fix.gga
            self._event(Level.OK, f"fix on {port}: {gga.satellites} satellites, HDOP {gga.hdop} "
                                  f"({QUALITY_NAMES.get(gga.quality, 'unknown')})")
        elif state is ReceiverState.SILENT:
            if now - self._bytes_at <= timeout:
                self._event(Level.ERROR, f"bytes arrive on {port} but no valid NMEA sentence for {timeout:g} s: "
                                         f"is the receiver set to {baud} baud? (--gps {port}:BAUD; 4800 and 9600 "
                                         "are usual)")
            else:
                self._event(Level.ERROR, f"nothing from the receiver on {port} for {timeout:g} s: wrong port, "
                                         "receiver unpowered, or its TX not wired to the adapter's RX?")
        elif state is ReceiverState.NO_FIX:
            if now - self._gga_at > timeout and now - self._gga_refused_at <= timeout:
                self._event(Level.ERROR, f"every GGA from {port} for {timeout:g} s was refused, so no fix is "
                                         f"published; the latest: {self._latest_gga_refused}")
            elif now - self._gga_at > timeout:
                sends = (["RMC"] if self.parser.counters.rmc else []) + sorted(
                    self.parser.ignored, key=self.parser.ignored.__getitem__, reverse=True)[:4]
                self._event(Level.WARN, f"the receiver on {port} sends {', '.join(sends) or 'nothing we read'} but "
                                        "no GGA: enable GGA output in its configuration; no fix is published "
                                        "without it")
            else:
                latest = self.latest
                why = "no epoch complete yet" if latest is None else (
                    f"{latest.why_no_fix()}, {latest.gga.satellites} satellites")
                self._event(Level.WARN, f"no fix on {port} for {timeout:g} s ({why}): the antenna needs open sky; "
                                        "a cold start takes a minute or more")

    def _watch_bad_sentences(self, now: float) -> None:
        counts = self.parser.counters.as_dict()
        refused = {word: counts[k] for k, word in _KIND_NAMES.items()}
        seen = sum(refused.values()) + counts["gga"] + counts["rmc"] + counts["ignored"]
        bad = self._refusals.due(now, refused, seen)
        if bad is not None:
            self._event(Level.WARN, f"{bad.refused} of {bad.seen} sentences from {self.params['port']} refused in "
                                    f"the last {bad.seconds:.0f} s ({bad.kinds}); the latest: {self.latest_rejected}")

    def _event(self, level: Level, message: str) -> None:
        self.runtime.diagnose(self.name, level, message)

    # For the backend's summary -------------------------------------------

    def summary(self) -> Mapping[str, Any]:
        gga = None if self.latest is None else self.latest.gga
        return {"port": self.params["port"], "baudrate": self.params["baudrate"], "state": self.state.value,
                **self.counters.as_dict(), **self.parser.counters.as_dict(),
                "other_sentences": dict(self.parser.ignored),
                "satellites": None if gga is None else gga.satellites, "hdop": None if gga is None else gga.hdop}
