"""One side of a differential drive: motor, encoder and the wheel-speed controller.

The chain is the real robot's: the motor board measures wheel speed from the
encoder ticks at a fixed rate and closes a PI loop (with feed-forward) on it;
the motor answers its duty with a first-order lag up to its no-load speed;
the encoder counts whole ticks of the wheel's rotation, so the speed the
controller sees is quantised, and it counts the wheel's turning, not the
ground's motion - a wheel that slips still ticks.

Speeds here are *nominal* surface speeds (m/s): wheel rotation times the
wheel radius the robot believes it has. The true ground speed also depends
on the true radius and on slip; :mod:`robomagellan.sim.world` applies those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class WheelSpeedController:
    """PI on measured side speed, with feed-forward and anti-windup; output is duty in [-1, 1]."""

    kp: float
    ki: float
    no_load_speed: float
    integral: float = 0.0

    def update(self, setpoint: float, measured: float, dt: float) -> float:
        if setpoint == 0.0:
            # A zero reference brakes: no integral creep may keep a stopped robot moving.
            self.integral = 0.0
            return 0.0
        error = setpoint - measured
        feed_forward = setpoint / self.no_load_speed
        candidate = self.integral + error * dt
        duty = feed_forward + self.kp * error + self.ki * candidate
        if -1.0 < duty < 1.0:
            self.integral = candidate  # integrate only while not saturated
            return duty
        return max(-1.0, min(1.0, feed_forward + self.kp * error + self.ki * self.integral))


@dataclass
class Encoder:
    """Quadrature encoder on a wheel: whole counts of its rotation."""

    counts_per_rev: float
    wheel_radius: float  # nominal, metres
    position: float = 0.0  # counts, fractional (the true rotation)
    _read: int = 0

    @property
    def count(self) -> int:
        return math.floor(self.position)

    def advance(self, surface_distance: float) -> None:
        self.position += surface_distance / (2.0 * math.pi * self.wheel_radius) * self.counts_per_rev

    def read_delta(self) -> int:
        """Counts since the last read."""
        count = self.count
        delta, self._read = count - self._read, count
        return delta

    def counts_to_metres(self, counts: float) -> float:
        return counts / self.counts_per_rev * 2.0 * math.pi * self.wheel_radius


@dataclass
class SideDrive:
    """Motor + encoder + controller of one side."""

    controller: WheelSpeedController
    encoder: Encoder
    time_constant: float
    no_load_speed: float
    speed: float = 0.0  # nominal surface speed of the wheels, m/s
    duty: float = 0.0
    measured: float = 0.0  # last speed the controller computed from ticks
    _lag: tuple[float, float] = (0.0, 0.0)  # (dt, 1 - exp(-dt / time_constant)), cached

    def control(self, setpoint: float, dt: float) -> tuple[float, int]:
        """One controller period: read the encoder, update the duty. Returns (measured speed, ticks)."""
        ticks = self.encoder.read_delta()
        self.measured = self.encoder.counts_to_metres(ticks) / dt
        self.duty = self.controller.update(setpoint, self.measured, dt)
        return self.measured, ticks

    def advance(self, dt: float) -> None:
        """The motor's first-order response over one physics step, and the ticks it turns."""
        if self._lag[0] != dt:
            self._lag = (dt, 1.0 - math.exp(-dt / self.time_constant))
        self.speed += (self.duty * self.no_load_speed - self.speed) * self._lag[1]
        self.encoder.advance(self.speed * dt)
