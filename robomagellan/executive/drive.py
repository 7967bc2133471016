"""Differential-drive conversion and the velocity-command safety gate.

Shared by the simulator and the hardware conversion layer, so both turn a
``/cmd_vel`` into wheel setpoints the same way and both stop the wheels for
the same reasons: the command went stale, the dead-man trigger was released,
the RF remote is in manual mode, or the link to the boards dropped. And one
reflex: while the bumper is pressed the robot does not push on. A command
forward (or to turn, which would sweep what it touches aside) becomes a
stop held while the bumper stays pressed; a command to back away is
obeyed. Once it has let go, forward motion stays refused (turning
is allowed) until a command stops asking for it - a stop or a reverse: the
robot does not bump again and again into what it touched while nobody
above has taken notice. At the board's rate, not after the upper levels have heard
of it: the upper levels take a tenth of a second more to react, pushing on
meanwhile - a touched bonus cone moved 3-7 cm (RoboGames voids a moved
one); held at once it moves ~2 cm (the motors' time constant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..runtime.messages import RfMode, RfState, Twist


@dataclass(frozen=True)
class DiffDrive:
    """Skid-steer / differential kinematics with a per-side speed limit.

    ``track_width`` is the effective distance between the left and right
    contact lines (for a skid-steer robot, larger than the geometric track:
    it absorbs the scrubbing of the middle wheels).
    """

    track_width: float
    max_wheel_speed: float

    def wheel_speeds(self, linear: float, angular: float) -> tuple[float, float, bool]:
        """(left, right, saturated): side speeds in m/s for a body twist.

        When a side would exceed the limit both are scaled by the same
        factor, so the commanded curvature is kept (the robot follows the
        same arc, more slowly) - never clipped one side at a time.
        """
        if not (math.isfinite(linear) and math.isfinite(angular)):
            return 0.0, 0.0, True
        half = 0.5 * self.track_width * angular
        left, right = linear - half, linear + half
        peak = max(abs(left), abs(right))
        if peak > self.max_wheel_speed:
            k = self.max_wheel_speed / peak
            return left * k, right * k, True
        return left, right, False

    def twist(self, left: float, right: float) -> tuple[float, float]:
        """(linear, angular) of the body for measured side speeds."""
        return 0.5 * (left + right), (right - left) / self.track_width


# The bumper reflex holds the robot still while the bumper is pressed, so that the behaviour sees the touch
# for as many readings as it wants (check_touch_sensor(min_times: 2)) and decides what to do. Tried and
# dropped: backing away until the bumper let go (the press lasted under one 20 Hz reading: the touch went
# unseen), a fixed reverse pulse (bounced back into the cone: two contacts), a brake to a standstill or to
# 0.1 m/s (the press lasted one or two readings: seen or not on a hair).


class CommandGate:
    """Decides, at each control step, whether the latest ``/cmd_vel`` may drive.

    Anything that commands motors must stop them when its inputs go stale,
    the link drops or the dead-man is released: this is that rule, written
    once. ``command(now)`` returns the twist to obey (zero when stopped) and
    ``reason`` says why it is stopped.
    """

    def __init__(self, timeout: float = 0.5) -> None:
        if not timeout > 0:
            raise ValueError(f"command timeout must be > 0 s, got {timeout!r}")
        self.timeout = timeout
        self._twist: Twist | None = None
        self._received = -math.inf
        self.rf: RfState | None = None
        self.link_ok = True
        #: the bumper as the board last read it (the backend keeps it up to date)
        self.bumper = False
        #: the bumper was pressed and no command has yet stopped asking to go forward
        self._bumped = False
        self.reason = "no command yet"
        self.rejected = 0

    def accept(self, twist: Twist, now: float) -> None:
        """Take a new command (non-finite values are refused and counted)."""
        if not (math.isfinite(twist.linear) and math.isfinite(twist.angular)):
            self.rejected += 1
            return
        self._twist = twist
        self._received = now

    def command(self, now: float) -> tuple[float, float]:
        """(linear, angular) to obey now."""
        if not self.link_ok:
            self.reason = "link to the boards lost"
        elif self.rf is not None and self.rf.mode is RfMode.MANUAL:
            self.reason = "RF remote in manual mode"
        elif self.rf is not None and not self.rf.trigger:
            self.reason = "dead-man trigger released"
        elif self._twist is None:
            self.reason = "no command yet"
        elif now - self._received > self.timeout:
            self.reason = f"no velocity command for {now - self._received:.2f} s"
        elif self.bumper and self._twist.linear >= 0.0:
            self._bumped = True
            self.reason = "bumper pressed: holding still"
            return 0.0, 0.0
        elif self._bumped and self._twist.linear > 0.0:
            self.reason = "bumped: no forward motion until a command stops asking for it"
            return 0.0, self._twist.angular
        else:
            self._bumped = False
            self.reason = ""
            return self._twist.linear, self._twist.angular
        return 0.0, 0.0

    @property
    def stopped(self) -> bool:
        return bool(self.reason)
