"""The real robot's executive level: the two Arduino boards, as topics.

:class:`BoardsModule` is the hardware conversion layer. It owns the serial
link to the sensor board and publishes what the boards report on the same
topics, with the same types, as the simulator (``/sonar/us1..us11``,
``/bumper``, ``/buttons``, ``/rf``, ``/link``, ``/wheels/measured``,
``/odom``), and it turns ``/cmd_vel`` into wheel setpoints through the
shared :class:`~robomagellan.executive.drive.CommandGate` and
:class:`~robomagellan.executive.drive.DiffDrive`: a stale command, a lost
link, a released dead-man trigger or manual mode send zero.

The boards enforce the same rules on their own (heartbeat, setpoint and RC
timeouts), so a hung Pi, a crashed module or a pulled cable stops the robot
even when this code cannot.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from ..executive import topics
from ..executive.drive import CommandGate, DiffDrive
from ..executive.odometry import WheelOdometry
from ..robot import Sonar, default_robot
from ..runtime.messages import Bool, Buttons, Level, Odometry, Pose2D, Range, RfMode, RfState, Twist, WheelSpeeds
from ..runtime.module import Module
from ..runtime.params import STALE_LIMIT, Param, ParamType
from .conversion import SPEED_SAMPLE_PERIOD, WheelGeometry, sonar_range, stop_reason_text
from .link import LinkState, SerialLink
from .protocol import (
    BUTTON_BLACK,
    BUTTON_GREEN,
    PROTOCOL_VERSION,
    Datum,
    DatumId,
    FirmwareVersion,
    RfModeValue,
    StopReason,
)
from .serial_port import Opener, open_serial_port

ID = DatumId
# Board-side counters worth an operator's attention when they grow.
_WATCHED_COUNTERS = {
    ID.PI_RX_CRC_ERRORS: "damaged frames from the Pi (CRC)",
    ID.PI_RX_FRAMING_ERRORS: "malformed frames from the Pi",
    ID.PI_RX_UNKNOWN_IDS: "unknown identifiers from the Pi",
    ID.PI_RX_OUT_OF_RANGE: "out-of-range values from the Pi (setpoints clamped)",
    ID.MOTOR_LINK_RX_CRC_ERRORS: "damaged frames from the motor board",
    ID.MOTOR_RX_CRC_ERRORS: "damaged frames on the motor board",
    ID.MOTOR_RX_OUT_OF_RANGE: "out-of-range setpoints on the motor board (clamped)",
}
#: stops that are no fault: driving, the remote driving, and the board's start, before the Pi's first setpoints
#: (it reports that until they arrive - a race with the first command at every start, not worth a warning)
_HARMLESS_STOPS = (StopReason.DRIVING, StopReason.MANUAL_MODE, StopReason.NO_COMMAND_YET)
#: the two boards boot together: the motor board's silence only counts after this long (board uptime)
MOTOR_BOOT_GRACE_MS = 1000
#: the robot whose geometry the parameters default to (the cli gives the --robot profile's)
_ROBOT = default_robot()


class BoardsModule(Module):
    """The sensor and motor boards behind the serial link."""

    name: ClassVar[str] = "boards"
    description: ClassVar[str] = "serial link to the robot's boards: sensors in, wheel setpoints out"
    enabled_at_start: ClassVar[bool] = True
    PARAMETERS: ClassVar[tuple[Param, ...]] = (
        Param("port", ParamType.TEXT, "/dev/ttyACM0", "the sensor board's serial port"),
        Param("baudrate", ParamType.INTEGER, 115200, "must match the firmware (firmware/common/config.h)", minimum=300,
              maximum=4_000_000),
        Param("wheel_radius", ParamType.NUMBER, _ROBOT.wheel_radius, "m (the robot profile's)", minimum=0.01, maximum=1.0),
        Param("track_width", ParamType.NUMBER, _ROBOT.track_width,
              "effective track of the skid-steer robot, m (the robot profile's)", minimum=0.05,
              maximum=5.0),
        Param("max_wheel_speed", ParamType.NUMBER, _ROBOT.max_wheel_speed,
              "side speed limit, m/s, the robot profile's (the firmware caps it at 5.5 rev/s)", minimum=0.0, maximum=20.0),
        Param("command_timeout", ParamType.NUMBER, 0.5, "a /cmd_vel older than this stops the wheels, s",
              minimum=0.05, maximum=STALE_LIMIT),
        Param("heartbeat_period", ParamType.NUMBER, 0.02, "heartbeat and setpoint period, s (firmware times "
              "out after 0.08 s)", minimum=0.005, maximum=0.04),
        Param("board_timeout", ParamType.NUMBER, 0.3, "the link is down after this long without the board's "
              "heartbeat, s", minimum=0.15, maximum=STALE_LIMIT),
    )

    def __init__(self, runtime: Any, *, opener: Opener | None = None, sonars: Sequence[Sonar] | None = None,
                 **params: Any) -> None:
        """``sonars``: the robot's, us1 first, as the sensor board numbers them (default the default robot's)."""
        super().__init__(runtime, **params)
        p = self.params
        self.geometry = WheelGeometry(p["wheel_radius"], p["track_width"])
        self.drive = DiffDrive(p["track_width"], min(p["max_wheel_speed"], self.geometry.max_speed))
        self.gate = CommandGate(p["command_timeout"])
        self.odometry = WheelOdometry(p["track_width"])
        self.link = SerialLink(
            p["port"], self.clock, on_datums=self._datums, on_event=self._event, baudrate=p["baudrate"],
            heartbeat_period=p["heartbeat_period"], board_timeout=p["board_timeout"],
            opener=opener or open_serial_port,
        )
        bus = runtime.bus
        fan = default_robot().sonars if sonars is None else tuple(sonars)
        #: the sensor board's sonar datums: identifier -> (the sonar, its topic's publisher)
        self._sonars = {int(ID.SONAR_1) + k: (sonar, bus.advertise(topics.sonar_topic(sonar.name), Range))
                        for k, sonar in enumerate(fan)}
        self._bumper_pub = bus.advertise(topics.BUMPER, Bool)
        self._buttons_pub = bus.advertise(topics.BUTTONS, Buttons)
        self._rf_pub = bus.advertise(topics.RF, RfState)
        self._link_pub = bus.advertise(topics.LINK, Bool)
        self._measured_pub = bus.advertise(topics.WHEELS_MEASURED, WheelSpeeds)
        self._setpoint_pub = bus.advertise(topics.WHEELS_SETPOINT, WheelSpeeds)
        self._odom_pub = bus.advertise(topics.ODOM, Odometry)
        self._stop_reasons: dict[int, int] = {}
        self._motor_link: int | None = None
        self._versions: dict[int, int] = {}
        self._board_counters: dict[int, int] = {}
        self._reported_counters: dict[int, int] = {}
        self._setpoints_clamped = 0
        self._link_up: bool | None = None

    # The module's work ---------------------------------------------------

    async def run(self) -> None:
        unsubscribe = self.bus.listen(topics.CMD_VEL, Twist, self._command)
        # Wheel odometry starts at the origin: publish it before the boards
        # answer, so a behaviour can set its reference at once.
        self._publish_odometry(0.0, 0.0, self.clock.now())
        link = asyncio.ensure_future(self.link.run())
        tick = 0
        try:
            async for _ in self.clock.rate(1.0 / self.params["heartbeat_period"]):
                if link.done():
                    link.result()  # a fault in the link code fails the module (the board stops itself)
                self._control(tick)
                tick += 1
        finally:
            unsubscribe()
            link.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await link
            self.link.close()

    def _command(self, twist: Twist) -> None:
        self.gate.accept(twist, self.clock.now())

    def _control(self, tick: int) -> None:
        now = self.clock.now()
        up = self.link.state is LinkState.UP
        self.gate.link_ok = up
        linear, angular = self.gate.command(now) if self.enabled else (0.0, 0.0)
        left, right, _ = self.drive.wheel_speeds(linear, angular)
        left_mrev, left_clamped = self.geometry.setpoint(left)
        right_mrev, right_clamped = self.geometry.setpoint(right)
        self._setpoints_clamped += left_clamped + right_clamped
        self.link.set_setpoints(left_mrev, right_mrev)
        self._setpoint_pub.publish(WheelSpeeds(left=self.geometry.speed(left_mrev),
                                               right=self.geometry.speed(right_mrev), stamp=now))
        if up != self._link_up or tick % 5 == 0:
            self._link_pub.publish(Bool(data=up, stamp=now))
            self._link_up = up
        if tick % round(1.0 / self.params["heartbeat_period"]) == 0:
            self.report(**self.link.summary(), gate=self.gate.reason or "driving",
                        setpoints_clamped=self._setpoints_clamped, board_counters=dict(self._board_counters))

    def on_stop(self) -> None:
        self.link.stop_motors()

    # What the boards say -------------------------------------------------

    def _datums(self, datums: list[Datum], now: float) -> None:
        values = {d.id: d.value for d in datums}
        for ident, value in values.items():
            sonar = self._sonars.get(ident)
            if sonar is not None:
                sonar[1].publish(sonar_range(value, sonar[0], now))
        if ID.MEASURED_LEFT in values and ID.MEASURED_RIGHT in values:
            left = self.geometry.speed(values[ID.MEASURED_LEFT])
            right = self.geometry.speed(values[ID.MEASURED_RIGHT])
            self._measured_pub.publish(WheelSpeeds(left=left, right=right, stamp=now))
            # each measured pair covers one motor-board sample exactly (arrival times jitter)
            self.odometry.integrate(left * SPEED_SAMPLE_PERIOD, right * SPEED_SAMPLE_PERIOD)
            self._publish_odometry(*self.drive.twist(left, right), now)
        if ID.BUMPER in values:
            self._bumper_pub.publish(Bool(data=bool(values[ID.BUMPER]), stamp=now))
        if ID.BUTTONS in values:
            bits = values[ID.BUTTONS]
            self._buttons_pub.publish(Buttons(green=bool(bits & BUTTON_GREEN), black=bool(bits & BUTTON_BLACK),
                                              stamp=now))
        if ID.RF_MODE in values:
            self._rf(values[ID.RF_MODE], values.get(ID.RF_TRIGGER, 0), now)
        for ident, board in ((ID.SENSOR_STOP_REASON, "sensor board"), (ID.MOTOR_STOP_REASON, "motor board")):
            if ident in values:
                self._stop_reason(ident, board, values[ident])
        if ID.MOTOR_LINK in values:
            self._motor_link_state(values[ID.MOTOR_LINK], values.get(ID.HEARTBEAT_SENSOR))
        if ID.FIRMWARE_VERSION in values:
            self._firmware(values[ID.FIRMWARE_VERSION])
        for ident in _WATCHED_COUNTERS:
            if ident in values:
                self._board_counters[ident] = values[ident]
        if ID.PI_RX_FRAMES in values or ID.MOTOR_RX_FRAMES in values:
            self._counters_grew()

    def _publish_odometry(self, linear: float, angular: float, now: float) -> None:
        o = self.odometry
        self._odom_pub.publish(Odometry(pose=Pose2D(x=o.x, y=o.y, theta=o.theta), linear=linear, angular=angular,
                                        covariance=o.covariance(), stamp=now))

    def _rf(self, mode: int, trigger: int, now: float) -> None:
        if mode == RfModeValue.NO_SIGNAL:
            state = RfState(mode=RfMode.AUTONOMOUS, trigger=False, stamp=now)  # cannot drive: as a released trigger
        else:
            state = RfState(mode=RfMode.MANUAL if mode == RfModeValue.MANUAL else RfMode.AUTONOMOUS,
                            trigger=bool(trigger), stamp=now)
        self.gate.rf = state
        self._rf_pub.publish(state)

    def _stop_reason(self, ident: int, board: str, reason: int) -> None:
        if self._stop_reasons.get(ident) == reason:
            return
        self._stop_reasons[ident] = reason
        if reason in _HARMLESS_STOPS:
            self._event(Level.OK, f"{board}: {stop_reason_text(reason)}")
        else:
            self._event(Level.WARN, f"{board}: motors stopped: {stop_reason_text(reason)}")

    def _motor_link_state(self, up: int, sensor_uptime_ms: int | None) -> None:
        if up == self._motor_link:
            return
        booting = sensor_uptime_ms is not None and sensor_uptime_ms < MOTOR_BOOT_GRACE_MS
        if not up and self._motor_link is None and booting:
            return  # both boards are still starting
        self._motor_link = up
        if up:
            self._event(Level.OK, "the motor board answers the sensor board")
        else:
            self._event(Level.ERROR, "the motor board does not answer the sensor board (UART2 wiring, power?)")

    def _firmware(self, packed: int) -> None:
        version = FirmwareVersion.unpack(packed)
        if self._versions.get(version.board) == packed:
            return
        self._versions[version.board] = packed
        if version.protocol != PROTOCOL_VERSION:
            self._event(Level.ERROR, f"{version} but this software speaks protocol {PROTOCOL_VERSION}: "
                                     "reflash it (make -C firmware flash-sensor / flash-motor)")
        else:
            self._event(Level.OK, str(version))

    def _counters_grew(self) -> None:
        grown = []
        for ident, what in _WATCHED_COUNTERS.items():
            value = self._board_counters.get(ident)
            if value is None:
                continue
            before = self._reported_counters.get(ident)
            self._reported_counters[ident] = value
            if before is not None and value > before:
                grown.append(f"{value - before} {what}")
        if grown:
            self._event(Level.WARN, "the boards counted " + ", ".join(grown) + " in the last second")

    def _event(self, level: Level, message: str) -> None:
        self.runtime.diagnose(self.name, level, message)

    # For the backend's summary -------------------------------------------

    def summary(self) -> Mapping[str, Any]:
        return {**self.link.summary(), "odometry_distance_m": round(self.odometry.distance, 3),
                "setpoints_clamped": self._setpoints_clamped}
