"""The conversion layer's arithmetic, free of I/O: board units to messages.

The boards speak integers (millimetres, milli-revolutions per second); the
upper levels speak the messages of :mod:`robomagellan.runtime.messages` in
SI units. Everything here is a pure function of its inputs so it is tested
without a port.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..runtime.messages import Odometry, Pose2D, Range
from .protocol import MAX_SETPOINT_MREV, SONAR_NO_ECHO, StopReason

#: HC-SR04 range limits and beam (15 degrees nominal, wider in practice; the
#: simulator's model uses 20): echoes beyond 4 m are reported as none.
SONAR_MIN_RANGE = 0.02
SONAR_MAX_RANGE = 4.0
SONAR_FIELD_OF_VIEW = math.radians(20.0)
#: the motor board's sample period: every measured-speed pair covers this long
SPEED_SAMPLE_PERIOD = 0.02


@dataclass(frozen=True)
class WheelGeometry:
    """Wheel radius and the effective track of a skid-steer robot (m).

    Defaults: the Wild Thumper's 120 mm wheels; the effective track is wider
    than the geometric one because the middle wheels scrub when turning
    (calibrate by spinning on the spot, docs/hardware.md).
    """

    wheel_radius: float = 0.06
    track_width: float = 0.40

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


def sonar_range(millimetres: int, name: str, stamp: float) -> Range:
    """A sonar datum as a Range; ``inf`` when there was no echo."""
    distance = math.inf if millimetres == SONAR_NO_ECHO else millimetres / 1000.0
    return Range(range=distance, min_range=SONAR_MIN_RANGE, max_range=SONAR_MAX_RANGE,
                 field_of_view=SONAR_FIELD_OF_VIEW, frame_id=name, stamp=stamp)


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


@dataclass
class WheelOdometry:
    """Dead reckoning from measured side speeds, one motor-board sample at a time.

    The covariance is a rough random-walk model: position variance grows by
    ``position_noise`` m^2 per metre travelled plus the heading uncertainty
    projected along the step, heading variance by ``turn_noise`` rad^2 per
    radian turned and ``heading_noise`` rad^2 per metre (skid steering slips,
    most when turning).
    """

    track_width: float
    position_noise: float = 0.01
    turn_noise: float = 0.05
    heading_noise: float = 0.001
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    position_variance: float = 0.0
    heading_variance: float = 0.0
    distance: float = field(default=0.0)

    def step(self, left: float, right: float, dt: float) -> tuple[float, float]:
        """Advance by one sample of side speeds (m/s); returns (linear, angular)."""
        linear = 0.5 * (left + right)
        angular = (right - left) / self.track_width
        ds, dtheta = linear * dt, angular * dt
        heading = self.theta + 0.5 * dtheta  # midpoint: exact for constant-curvature steps to second order
        self.x += ds * math.cos(heading)
        self.y += ds * math.sin(heading)
        self.theta = math.remainder(self.theta + dtheta, math.tau)
        self.heading_variance += self.turn_noise * abs(dtheta) + self.heading_noise * abs(ds)
        self.position_variance += self.position_noise * abs(ds) + ds * ds * self.heading_variance
        self.distance += abs(ds)
        return linear, angular

    def message(self, linear: float, angular: float, stamp: float) -> Odometry:
        pv, hv = self.position_variance, self.heading_variance
        return Odometry(pose=Pose2D(x=self.x, y=self.y, theta=self.theta), linear=linear, angular=angular,
                        covariance=(pv, 0.0, 0.0, 0.0, pv, 0.0, 0.0, 0.0, hv), stamp=stamp)
