"""The IMU, read by the Pi: a Bosch BNO055 on a UART in, ``/imu`` out.

On Bruce the GPS, IMU and camera are read by the Pi itself (SPEC §7). The
BNO055 fuses its gyro, accelerometer and magnetometer on the chip; a
Raspberry Pi reads it over its UART (PS1 high, 115200 8N1), because the
Pi's I2C does not cope with the clock stretching the BNO055 does.
:class:`Bno055Module` asks it ``rate`` times a second for its gyro and
heading together with its calibration and system status - one read of
0x14..0x3A, 45 bytes on the line, 4 ms at 115200 baud: a reading is
published only when the status read with it says the chip's fusion runs (a
chip that reset itself in a power dip answers its CONFIG mode's zeros, which
must not reach localization as a heading of north) - and publishes what the
simulator publishes, so localization cannot tell them apart:

- one :class:`~robomagellan.runtime.messages.Imu` per reading on ``/imu``,
  stamped with the runtime clock when the chip's answer arrived;
- ``yaw``, the heading in the map frame (radians counter-clockwise from
  east), from the chip's (degrees clockwise from magnetic north): the true
  heading is the magnetic one plus the site's ``declination`` (east
  positive), so ``pi/2 - radians(heading + declination) + radians(yaw_offset)``,
  wrapped to (-pi, pi]. NaN - no compass reading, to localization - while the
  magnetometer's or the system's calibration is below
  ``min_mag_calibration`` / ``min_sys_calibration``, and always without the
  compass (``compass`` false: the chip's IMU mode, whose heading is only
  relative to where it started);
- ``yaw_rate``, the gyro's z in rad/s, counter-clockwise positive (z up).
  A chip mounted upside down (``upside_down``: turned over about its x
  axis) is told so in its axis map (AXIS_MAP_SIGN, the datasheet's
  placement P4): its fusion and gyro then work as if it were the right way
  up, so nothing is flipped here;
- the variances from ``yaw_noise`` and ``yaw_rate_noise`` (defaults: the
  simulator's Bruce; 0 leaves localization its own);
- ``linear_acceleration`` is not read (0, the field's default): nothing
  uses it, and it would take a second read per reading.

Start-up: CHIP_ID (0xA0; anything else is another device, a diagnostic),
CONFIG mode, the default units, the axis map, then NDOF mode (IMU mode
without the compass). A request unanswered within ``response_timeout``, or answered
with an error status - the chip drops one now and then with
BUS_OVER_RUN_ERROR - is sent again, ``retries`` times at most, each try
waiting twice as long as the one before (at most ``MAX_BACKOFF`` times
``response_timeout``): 50, 100, 200 and 400 ms by default, 0.75 s in all. A
late answer is still an answer: a chip powered up with the Pi is silent for
its 650 ms power-on, and a Pi busy starting its other modules may read the
first answers late; neither is a missing chip. A chip that
stops answering is lost: nothing is published meanwhile (localization
reports ``/imu`` stale), the port is reopened by
:class:`~.serial_port.KeptPort` and the chip configured again once it
answers. A chip that reports a system error is reset; one found idle (it
reset itself: a power dip) is configured again.

Problems an operator can act on go to ``/diagnostics`` (name ``imu``) when
they start and when they end - the port missing or lost, no answer, another
device, the compass not calibrated (at most every ``DIAGNOSTIC_INTERVAL``),
the chip's resets - and bad answers are summed up at most every ten
seconds; the counters go to ``/modules/imu/report`` every second.

Time comes from the runtime clock only (on the robot, the wall clock).
"""

from __future__ import annotations

import asyncio
import enum
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

from ..executive import topics
from ..runtime.messages import Imu, Level
from ..runtime.module import Module
from ..runtime.params import Param, ParamType
from .bno055 import (
    CHIP_ID_VALUE,
    FROM_CONFIG_TIME,
    FUSION_RUNNING,
    PLACEMENT_UPRIGHT,
    PLACEMENT_UPSIDE_DOWN,
    READ_CHIP_ID,
    READ_SAMPLE,
    RESET,
    RESET_TIME,
    SYSTEM_ERROR,
    TO_CONFIG_TIME,
    UNITS,
    ChipStatus,
    Mode,
    Motion,
    RefusalKind,
    Refused,
    Register,
    Request,
    ResponseDecoder,
    answer_to,
    decode_sample,
    write,
)
from .serial_port import KeptPort, Opener, RefusalWindow, describe_error, open_serial_port

#: how often the chip's state is checked, Hz (the counters are reported every second)
WATCH_RATE = 4
#: the same warning (the compass not calibrated, the chip reset) is repeated at most this often, s
DIAGNOSTIC_INTERVAL = 10.0
#: after an error status the chip gets this long before the request is sent again, s
RETRY_PAUSE = 0.005
#: each try of a request waits twice as long for its answer as the one before, at most this many times
#: ``response_timeout``: 50 + 100 + 200 + 400 ms by default, longer than the chip's 650 ms power-on silence
MAX_BACKOFF = 8
#: a chip still starting its fusion after this long (it takes under a second) is reported, s
STARTING_PATIENCE = 3.0
#: SYS_STATUS values of a chip still starting its fusion (initializing, self-test): wait for it
_STARTING_STATES = frozenset({2, 3, 4})
_TAU = 2.0 * math.pi


def wrap(angle: float) -> float:
    """``angle`` (radians) wrapped to (-pi, pi]."""
    a = math.remainder(angle, _TAU)
    return a + _TAU if a <= -math.pi else a


@dataclass(frozen=True, slots=True)
class Mounting:
    """Where the robot is and how the chip sits on it: what turns the chip's heading and gyro into the robot's.

    Upside down is not here: the chip's axis map takes care of it (see the module's docstring).
    """

    #: the site's magnetic declination, degrees east of true north (true heading = magnetic + declination)
    declination: float = 0.0
    #: added to the yaw, degrees counter-clockwise: the robot's heading minus the chip's
    yaw_offset: float = 0.0

    def yaw(self, heading: float) -> float:
        """The robot's yaw in the map frame (rad CCW from east) from the chip's heading (deg CW from magnetic north)."""
        return wrap(math.pi / 2 - math.radians(heading + self.declination) + math.radians(self.yaw_offset))

    def yaw_rate(self, gyro_z: float) -> float:
        """The robot's yaw rate (rad/s CCW) from the chip's z rate (deg/s about z, z up)."""
        return math.radians(gyro_z)


def imu_message(motion: Motion, mounting: Mounting, *, compass: bool, yaw_variance: float,
                yaw_rate_variance: float, stamp: float) -> Imu:
    """The ``/imu`` of one reading; without ``compass`` (uncalibrated, or IMU mode) the yaw is NaN."""
    return Imu(yaw=mounting.yaw(motion.heading) if compass else math.nan, yaw_rate=mounting.yaw_rate(motion.gyro[2]),
               yaw_variance=yaw_variance, yaw_rate_variance=yaw_rate_variance, stamp=stamp)


class ChipState(enum.Enum):
    CLOSED = "closed"  # the port is not open (missing, vanished, or not tried yet)
    STARTING = "starting"  # the port open: the chip being checked and configured
    SILENT = "silent"  # no valid answer from the chip
    WRONG_CHIP = "wrong_chip"  # a device answers, but not a BNO055
    RUNNING = "running"  # configured, its fusion running: readings published


@dataclass
class ImuCounters:
    """What the module has done since it started (with the decoder's, on /modules/imu/report)."""

    requests: int = 0
    retries: int = 0
    #: requests with no answer within response_timeout
    timeouts: int = 0
    #: requests given up after every retry
    unanswered: int = 0
    wrong_answers: int = 0
    #: responses that came with no request waiting (late ones)
    unexpected: int = 0
    readings: int = 0
    #: readings published with a NaN yaw (compass uncalibrated, or IMU mode)
    readings_without_yaw: int = 0
    configurations: int = 0
    resets: int = 0
    reconnects: int = 0
    open_failures: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class _PortLost(Exception):
    """The port closed under the module."""


class _Unanswered(Exception):
    """A request given up after every retry; the message says which and why."""


class Bno055Module(Module):
    """A BNO055 on a serial port in UART mode, published as the simulator's ``/imu``."""

    name: ClassVar[str] = "imu"
    description: ClassVar[str] = "the BNO055 IMU on a serial port (UART mode): /imu out"
    enabled_at_start: ClassVar[bool] = True
    PARAMETERS: ClassVar[tuple[Param, ...]] = (
        Param("port", ParamType.TEXT, "/dev/serial0", "the BNO055's serial port (the Pi's UART: /dev/serial0 or "
              "/dev/ttyAMA0)"),
        Param("baudrate", ParamType.INTEGER, 115200, "the UART's rate (the BNO055 talks at 115200)",
              minimum=1200, maximum=921600),
        Param("rate", ParamType.NUMBER, 50.0, "gyro and heading readings per second (50: the simulator's /imu)",
              minimum=1.0, maximum=100.0),
        Param("compass", ParamType.BOOLEAN, True, "NDOF mode, the magnetometer's absolute yaw; false: IMU mode, "
              "yaw rate only (where the magnetic field is disturbed)"),
        Param("declination", ParamType.NUMBER, 0.0, "the site's magnetic declination, degrees east of true north",
              minimum=-180.0, maximum=180.0),
        Param("yaw_offset", ParamType.NUMBER, 0.0, "added to the yaw for how the chip is mounted, degrees CCW",
              minimum=-360.0, maximum=360.0),
        Param("upside_down", ParamType.BOOLEAN, False, "the chip is mounted upside down (turned over about its x "
              "axis, z down): its axis map is set so that it works as if the right way up"),
        Param("min_mag_calibration", ParamType.INTEGER, 2, "the yaw is published only while the magnetometer's "
              "calibration (0-3) is at least this", minimum=0, maximum=3),
        Param("min_sys_calibration", ParamType.INTEGER, 1, "... and the system's calibration (0-3) at least this",
              minimum=0, maximum=3),
        Param("yaw_noise", ParamType.NUMBER, 1.0, "1-sigma of the yaw, degrees, sent as its variance (1: the "
              "simulator's Bruce; 0: localization's default)", minimum=0.0, maximum=180.0),
        Param("yaw_rate_noise", ParamType.NUMBER, 0.01, "1-sigma of the yaw rate, rad/s (0.01: the simulator's "
              "Bruce; 0: localization's default)", minimum=0.0, maximum=10.0),
        Param("response_timeout", ParamType.NUMBER, 0.05, "a request unanswered for this long is sent again "
              "(each try after the first waits twice as long as the one before, up to 8 times this), s",
              minimum=0.005, maximum=1.0),
        Param("retries", ParamType.INTEGER, 3, "a request is sent again at most this many times; then the chip is "
              "lost", minimum=0, maximum=20),
        Param("retry_interval", ParamType.NUMBER, 1.0, "a port without a working BNO055 is tried again after "
              "this, s", minimum=0.05, maximum=60.0),
    )

    def __init__(self, runtime: Any, *, opener: Opener | None = None, **params: Any) -> None:
        super().__init__(runtime, **params)
        p = self.params
        self.decoder = ResponseDecoder()
        self.counters = ImuCounters()
        #: error statuses the chip answered, by name
        self.error_statuses: dict[str, int] = {}
        self.state = ChipState.CLOSED
        self.mode: Mode | None = None
        self.serial = KeptPort(p["port"], p["baudrate"], self.clock, on_data=self._received, on_event=self._event,
                               counters=self.counters, waiting_for=f"the BNO055 at {p['baudrate']} baud",
                               opener=opener or open_serial_port)
        self._imu_pub = runtime.bus.advertise(topics.IMU, Imu)
        #: the latest status block and reading, and the latest bad answer
        self.chip_status: ChipStatus | None = None
        self.latest: Motion | None = None
        #: the latest bad answer (or missing one), as the diagnostics say it
        self.latest_problem: str | None = None
        self._compass_ok = False  # the latest status allows a yaw
        self._starting_since: float | None = None  # when the chip was first seen starting its fusion, this time
        self._lost: asyncio.Future[BaseException | None] | None = None
        self._waiter: asyncio.Future[tuple[Any, float]] | None = None
        self._reported_state: ChipState | None = None
        self._compass_reported: bool | None = None
        self._warned_at: dict[str, float] = {}
        self._refusals = RefusalWindow()
        # timeouts of requests answered in the end: the window's "no answer" (those of requests given up are the
        # chip's silence, reported as such); counted once the request is done, so that the count never goes back
        self._recovered_timeouts = 0

    # The module's work ---------------------------------------------------

    async def run(self) -> None:
        self._refusals.start(self.clock.now())
        await self.serial.run_watched(self._serve, self._tick, WATCH_RATE)

    def _tick(self, now: float, tick: int) -> None:
        self._watch_compass()
        self._watch_answers(now)
        if tick % WATCH_RATE == 0:
            self.report(**self.summary())

    async def _serve(self, lost: asyncio.Future[BaseException | None]) -> str:
        self.decoder.restart()  # a new stream: a response cut off by the old one's end is not a bad answer
        self._lost = lost
        self.chip_status, self._compass_ok, self._starting_since = None, False, None
        try:
            while True:
                self._enter(ChipState.STARTING)
                if await self._start_up():
                    await self._poll()
                else:
                    await self.clock.sleep(self.params["retry_interval"])
        except _PortLost:
            return describe_error(lost.result())
        except _Unanswered as exc:
            return f"the BNO055 stopped answering ({exc})"
        finally:
            self._lost = None
            self._enter(ChipState.CLOSED)

    async def _start_up(self) -> bool:
        """Check the chip and configure it; False (and a diagnostic) when the port has no BNO055 that answers."""
        p = self.params
        port, heard = p["port"], self.decoder.counters.bytes
        try:
            chip = (await self._ask(READ_CHIP_ID))[0][0]
            if chip != CHIP_ID_VALUE:
                # a chip left on register page 1 (by another program; it keeps it until it resets) reads
                # other registers at every address used here, CHIP_ID's included: page 0, and ask again
                await self._ask(write(Register.PAGE_ID, 0))
                chip = (await self._ask(READ_CHIP_ID))[0][0]
        except _Unanswered as exc:
            if self.decoder.counters.bytes > heard:
                self._enter(ChipState.SILENT, Level.ERROR,
                            f"bytes arrive on {port} but no valid answer from a BNO055 ({exc}): is it in UART mode "
                            f"(PS1 high) and at {p['baudrate']} baud? the Pi's serial console off?")
            else:
                self._enter(ChipState.SILENT, Level.ERROR,
                            f"no answer from a BNO055 on {port} ({exc}): is it powered, in UART mode (PS1 high), "
                            "its TX on the Pi's RX and its RX on the Pi's TX?")
            return False
        if chip != CHIP_ID_VALUE:
            self._enter(ChipState.WRONG_CHIP, Level.ERROR,
                        f"not a BNO055 on {port} (chip id 0x{chip:02X}; a BNO055's is 0x{CHIP_ID_VALUE:02X}): "
                        "another device on this port? (--imu PORT names the BNO055's)")
            return False
        mode = Mode.NDOF if p["compass"] else Mode.IMU
        placement = PLACEMENT_UPSIDE_DOWN if p["upside_down"] else PLACEMENT_UPRIGHT
        await self._ask(write(Register.OPR_MODE, Mode.CONFIG))
        await self.clock.sleep(TO_CONFIG_TIME)
        await self._ask(write(Register.UNIT_SEL, UNITS))
        # written either way: a chip still powered from a run with the other setting keeps its axis map
        await self._ask(write(Register.AXIS_MAP_CONFIG, *placement))
        await self._ask(write(Register.OPR_MODE, mode))
        await self.clock.sleep(FROM_CONFIG_TIME)
        self.mode = mode
        self.counters.configurations += 1
        return True

    async def _poll(self) -> None:
        """Read the chip at ``rate`` until it must be configured again; publish what its status vouches for."""
        async for _ in self.clock.rate(self.params["rate"]):
            data, stamp = await self._ask(READ_SAMPLE)
            motion, status = decode_sample(data)
            if not await self._check_status(status):
                return
            if self.state is ChipState.RUNNING:
                self._publish(motion, stamp)

    async def _check_status(self, status: ChipStatus) -> bool:
        """Take the status block in; False when the chip must be configured again."""
        p, port = self.params, self.params["port"]
        self.chip_status = status
        calibration = status.calibration
        self._compass_ok = (self.mode is Mode.NDOF and calibration.mag >= p["min_mag_calibration"]
                            and calibration.system >= p["min_sys_calibration"])
        if status.system == FUSION_RUNNING:
            self._starting_since = None
            assert self.mode is not None  # configured before the first status read
            self._enter(ChipState.RUNNING, Level.OK, f"the BNO055 on {port} answers: {self.mode.name} mode, read "
                                                     f"{p['rate']:g} times a second")
            return True
        if status.system in _STARTING_STATES:  # its fusion is starting: nothing is published until it runs
            now = self.clock.now()
            if self._starting_since is None:
                self._starting_since = now
            elif now - self._starting_since > STARTING_PATIENCE and self._warn(
                    "starting", Level.WARN, f"the BNO055 on {port} has been in SYS_STATUS {status.system} "
                    f"({status.system_name}) for {now - self._starting_since:.0f} s, which takes it under a second: "
                    "no readings until it runs its fusion; power it off and on"):
                self._reported_state = None  # so that its running at last is reported, ending the warning
            return True
        self._starting_since = None
        if status.system == SYSTEM_ERROR:
            warned = self._warn("reset", Level.ERROR, f"the BNO055 on {port} reports a system error (SYS_ERR "
                                f"{status.error}: {status.error_name}): resetting it; if this repeats, power it off "
                                "and on, and check its supply")
            await self._reset()
        else:
            warned = self._warn("reconfigure", Level.WARN, f"the BNO055 on {port} is not running its fusion "
                                f"(SYS_STATUS {status.system}: {status.system_name}): it has reset (a power dip? "
                                "check its supply and wiring); configuring it again")
        if warned:
            self._reported_state = None  # so that its running again is reported, ending the warning
        return False

    async def _reset(self) -> None:
        """Reset the chip and wait until it can answer; whether it answers the reset itself does not matter.

        CONFIG mode first, as the datasheet's register map has SYS_TRIGGER written there; a chip too far
        gone to take that is reset all the same.
        """
        self.counters.resets += 1
        try:
            await self._ask(write(Register.OPR_MODE, Mode.CONFIG))
            await self.clock.sleep(TO_CONFIG_TIME)
        except _Unanswered:
            pass
        waiter: asyncio.Future[tuple[Any, float]] = asyncio.get_running_loop().create_future()
        self._waiter = waiter  # takes its answer, if it sends one, so that it is not counted as unexpected
        try:
            if self.serial.write(write(Register.SYS_TRIGGER, RESET).encode()):
                self.counters.requests += 1
            await self.clock.sleep(RESET_TIME)
        finally:
            self._waiter = None
        self.decoder.restart()  # whatever the chip sent while it reset

    # Requests and answers ------------------------------------------------

    async def _ask(self, request: Request) -> tuple[bytes, float]:
        """The data answering ``request`` and when it arrived; sent again up to ``retries`` times, each try
        waiting twice as long as the one before (up to ``MAX_BACKOFF`` times ``response_timeout``).

        Raises ``_Unanswered`` when every try failed, ``_PortLost`` when the port closed.
        """
        p, lost = self.params, self._lost
        assert lost is not None  # asked only while serving the port
        why = ""
        tries = p["retries"] + 1
        timeouts = 0
        for attempt in range(tries):
            if attempt:
                self.counters.retries += 1
            self._note(self.decoder.flush())  # a response left cut short by the last try is refused now
            waiter: asyncio.Future[tuple[Any, float]] = asyncio.get_running_loop().create_future()
            self._waiter = waiter
            try:
                if not self.serial.write(request.encode()):
                    await lost
                    raise _PortLost
                self.counters.requests += 1
                wait = p["response_timeout"] * min(2 ** attempt, MAX_BACKOFF)
                await self._answer(waiter, lost, wait)
            finally:
                self._waiter = None
            if not waiter.done():
                self.counters.timeouts += 1
                timeouts += 1
                why = f"no answer within {wait * 1000:g} ms"
                self.latest_problem = f"{why} to the {request}"
                continue
            response, stamp = waiter.result()
            answer = answer_to(request, response)
            if not isinstance(answer, Refused):
                self._recovered_timeouts += timeouts
                return answer, stamp
            self.latest_problem, why = str(answer), answer.reason
            if answer.status is not None:
                self.error_statuses[answer.status.name] = self.error_statuses.get(answer.status.name, 0) + 1
                await self.clock.sleep(RETRY_PAUSE)
            else:
                self.counters.wrong_answers += 1
        self.counters.unanswered += 1
        self._note(self.decoder.flush())
        raise _Unanswered(f"{tries} tr{'ies' if tries != 1 else 'y'} at the {request}, the last: {why}")

    async def _answer(self, waiter: asyncio.Future[Any], lost: asyncio.Future[Any], timeout: float) -> None:
        """Wait for ``waiter`` at most ``timeout`` (on the runtime clock); raises ``_PortLost`` if the port closes."""
        timer = asyncio.ensure_future(self.clock.sleep(timeout))
        try:
            await asyncio.wait((waiter, timer, lost), return_when=asyncio.FIRST_COMPLETED)
        finally:
            timer.cancel()
        if lost.done():
            raise _PortLost

    def _received(self, data: bytes) -> None:
        now = self.clock.now()
        for item in self.decoder.feed(data):
            if isinstance(item, Refused):
                self.latest_problem = str(item)
                continue
            waiter = self._waiter
            if waiter is not None and not waiter.done():
                waiter.set_result((item, now))
            else:
                self.counters.unexpected += 1
                self.latest_problem = str(Refused(RefusalKind.UNEXPECTED, "a response that no request waits for (a "
                                                  "late answer to a request given up?)", item.offset))

    def _note(self, refusals: Iterable[Refused]) -> None:
        for refused in refusals:
            self.latest_problem = str(refused)

    def _publish(self, motion: Motion, stamp: float) -> None:
        p = self.params
        self.latest = motion
        message = imu_message(motion, Mounting(p["declination"], p["yaw_offset"]),
                              compass=self._compass_ok, yaw_variance=math.radians(p["yaw_noise"]) ** 2,
                              yaw_rate_variance=p["yaw_rate_noise"] ** 2, stamp=stamp)
        self.counters.readings += 1
        if math.isnan(message.yaw):
            self.counters.readings_without_yaw += 1
        if self.enabled:
            self._imu_pub.publish(message)

    # Watching the chip ---------------------------------------------------

    def _enter(self, state: ChipState, level: Level | None = None, message: str = "") -> None:
        """Change state; ``message`` goes out when the state is not the one last reported since the port opened."""
        self.state = state
        if state is ChipState.CLOSED:
            self._reported_state = None  # the port's loss is reported by KeptPort; the next state is news
        elif level is not None and state is not self._reported_state:
            self._reported_state = state
            self._event(level, message)

    def _watch_compass(self) -> None:
        ok, status = self._compass_ok, self.chip_status
        if self.state is not ChipState.RUNNING or self.mode is not Mode.NDOF or status is None:
            return
        if ok == self._compass_reported:
            return
        port, calibration = self.params["port"], status.calibration
        if ok:
            if self._compass_reported is False:
                self._event(Level.OK, f"compass calibrated on {port} ({calibration}): yaw published")
            self._compass_reported = True
        elif self._warn("compass", Level.WARN, f"compass not calibrated on {port} ({calibration}; the yaw needs "
                        f"mag {self.params['min_mag_calibration']} and sys {self.params['min_sys_calibration']}): "
                        "no yaw published until it is; turn the robot slowly through a few figure eights, away "
                        "from steel and the motors"):
            self._compass_reported = False

    def _watch_answers(self, now: float) -> None:
        c = self.decoder.counters
        refused = {"no answer": self._recovered_timeouts, **self.error_statuses, "wrong answer":
                   self.counters.wrong_answers, "cut short": c.short, "wrong start byte": c.wrong_start,
                   "malformed": c.malformed, "unexpected": self.counters.unexpected}
        bad = self._refusals.due(now, refused, self.counters.requests)
        if bad is not None:
            self._event(Level.WARN, f"the BNO055 on {self.params['port']}: {bad.kinds} in {bad.seen} requests over "
                                    f"the last {bad.seconds:.2g} s (each sent again up to {self.params['retries']} "
                                    f"times); the latest: {self.latest_problem}")

    def _warn(self, key: str, level: Level, message: str) -> bool:
        """Report ``message`` unless the same ``key`` was reported less than DIAGNOSTIC_INTERVAL ago."""
        now = self.clock.now()
        if now - self._warned_at.get(key, -math.inf) < DIAGNOSTIC_INTERVAL:
            return False
        self._warned_at[key] = now
        self._event(level, message)
        return True

    def _event(self, level: Level, message: str) -> None:
        self.runtime.diagnose(self.name, level, message)

    # For the backend's summary -------------------------------------------

    def summary(self) -> Mapping[str, Any]:
        status, latest = self.chip_status, self.latest
        return {"port": self.params["port"], "baudrate": self.params["baudrate"], "state": self.state.value,
                "mode": None if self.mode is None else self.mode.name, **self.counters.as_dict(),
                **self.decoder.counters.as_dict(), "error_statuses": dict(self.error_statuses),
                "calibration": None if status is None else asdict(status.calibration),
                "heading": None if latest is None else latest.heading}
