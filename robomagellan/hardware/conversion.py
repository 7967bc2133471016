"""The conversion layer's arithmetic, free of I/O: board units to messages.

The boards speak integers (millimetres, milli-revolutions per second); the
upper levels speak the messages of :mod:`robomagellan.runtime.messages` in
SI units. Everything here is a pure function of its inputs so it is tested
without a port. A sensor's limits are the robot description's
(:mod:`robomagellan.robot`), not written again here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..robot.sonar import Sonar
from ..runtime.messages import Range
from .protocol import MAX_SETPOINT_MREV, SONAR_NO_ECHO, StopReason

#: the motor board's sample period: every measured-speed pair covers this long
SPEED_SAMPLE_PERIOD = 0.02


@dataclass(frozen=True)
class WheelGeometry:
    """Wheel radius and the effective track of a skid-steer robot (m), as its robot profile gives them.

    The effective track is wider than the geometric one because the middle
    wheels scrub when turning (calibrate by spinning on the spot,
    docs/hardware.md).
    """

    wheel_radius: float
    track_width: float

    def __post_init__(self) -> None:
        if not (self.wheel_radius > 0 and self.track_width > 0):
            raise ValueError(f"wheel radius and track width must be > 0, got {self.wheel_radius}, {self.track_width}")

    def speed(self, mrev_per_s: int) -> float:
        """Surface speed (m/s) of a wheel turning at ``mrev_per_s``."""
        return mrev_per_s / 1000.0 * 2.0 * math.pi * self.wheel_radius

    def setpoint(self, speed: float) -> tuple[int, bool]:
        """(milli-rev/s, clamped) for a surface speed, within the motor's limit."""
        mrev = round(speed / (2.0 * math.pi * self.wheel_radius) * 1000.0)
        if abs(mrev) > MAX_SETPOINT_MREV:
            return int(math.copysign(MAX_SETPOINT_MREV, mrev)), True
        return int(mrev), False

    @property
    def max_speed(self) -> float:
        """The fastest surface speed the motor board accepts (m/s)."""
        return self.speed(MAX_SETPOINT_MREV)


def sonar_range(millimetres: int, sonar: Sonar, stamp: float) -> Range:
    """A sonar datum as ``sonar``'s Range; ``inf`` when there was no echo, never below its minimum range."""
    distance = math.inf if millimetres == SONAR_NO_ECHO else max(sonar.min_range, millimetres / 1000.0)
    return sonar.reading(distance, stamp)


_STOP_TEXT = {
    StopReason.DRIVING: "driving",
    StopReason.NO_COMMAND_YET: "no command received yet",
    StopReason.HEARTBEAT_LOST: "the Pi's heartbeat is missing",
    StopReason.SETPOINT_TIMEOUT: "wheel setpoints went stale",
    StopReason.TRIGGER_RELEASED: "dead-man trigger released",
    StopReason.RF_SIGNAL_LOST: "no signal from the RC receiver",
    StopReason.MANUAL_MODE: "RC remote in manual mode: the remote drives",
    StopReason.MOTOR_LINK_LOST: "the motor board does not answer",
}


def stop_reason_text(value: int) -> str:
    try:
        return _STOP_TEXT[StopReason(value)]
    except ValueError:
        return f"unknown reason {value}"
