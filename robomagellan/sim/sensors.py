"""Sensor models: what each simulated device reports, given the truth and a seeded generator.

Each model is a small, pure object: it takes the true state (and an injected
``numpy.random.Generator``) and returns the reading the device would give.
The simulator backend samples them at their own rates and publishes them;
:class:`SensorSwitch` applies the failure switches on the way out (off,
stuck, dropouts), so a device that fails stops updating on the bus - visibly
stale - exactly as a dead board would.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from ..robot.sonar import SonarModel

T = TypeVar("T")

#: CEP = sqrt(2 ln 2) sigma for a circular 2-D Gaussian with per-axis sigma
CEP_PER_SIGMA = math.sqrt(2.0 * math.log(2.0))


@dataclass
class SensorSwitch:
    """Failure switches of one sensor: ``mode`` ok / off / stuck, plus random dropouts.

    ``start`` / ``until`` limit the fault to a window of run time (seconds).
    A stuck sensor keeps reporting the reading it had when it stuck, with
    fresh stamps (the board still sends; the device no longer changes).
    """

    name: str
    rng: np.random.Generator
    mode: str = "ok"
    dropout: float = 0.0
    start: float = 0.0
    until: float = math.inf
    dropped: int = 0
    _frozen: Any = field(default=None, repr=False)

    def set(self, mode: str = "ok", dropout: float = 0.0, start: float = 0.0, until: float = math.inf) -> None:
        if mode not in ("ok", "off", "stuck"):
            raise ValueError(f"sensor {self.name}: mode must be ok, off or stuck, got {mode!r}")
        if not 0.0 <= dropout <= 1.0:
            raise ValueError(f"sensor {self.name}: dropout must be a probability, got {dropout!r}")
        self.mode, self.dropout, self.start, self.until = mode, dropout, start, until
        self._frozen = None

    def active(self, now: float) -> bool:
        return self.start <= now < self.until

    def silent(self, now: float) -> bool:
        """True when nothing should be published now (off, or a dropout)."""
        if self.mode == "ok" and self.dropout == 0.0:  # a healthy sensor, the usual case: nothing to check
            return False
        if not self.active(now):
            return False
        if self.mode == "off":
            return True
        if self.dropout > 0.0 and self.rng.random() < self.dropout:
            self.dropped += 1
            return True
        return False

    def output(self, now: float, message: T) -> T:
        """The message to publish (the frozen one, restamped, when stuck)."""
        if self.mode == "stuck" and self.active(now):
            if self._frozen is None:
                self._frozen = message
            return dataclasses.replace(self._frozen, stamp=now)
        self._frozen = None
        return message


# Sonars ---------------------------------------------------------------------


@dataclass(frozen=True)
class SonarReading:
    range: float  # metres, inf = no echo
    true_range: float  # nearest echoing surface in the beam (ground truth)


def sonar_ray_offsets(model: SonarModel, rays: int = 9) -> np.ndarray:
    """Ray directions (radians from the sensor's axis) sampling its beam."""
    return np.linspace(-model.beam / 2, model.beam / 2, rays)


def sonar_reading(model: SonarModel, distances: np.ndarray, incidences: np.ndarray,
                  rng: np.random.Generator) -> SonarReading:
    """The echo of the nearest surface inside the beam that reflects back toward the sensor."""
    echoing = np.where(incidences <= model.specular_angle, distances, math.inf)
    true_range = float(np.min(echoing)) if len(echoing) else math.inf
    if not true_range <= model.max_range:
        return SonarReading(math.inf, true_range)
    measured = true_range + float(rng.normal(0.0, model.sigma_at(true_range)))
    measured = round(measured / model.resolution) * model.resolution
    if measured > model.max_range:
        return SonarReading(math.inf, true_range)
    return SonarReading(max(model.min_range, measured), true_range)


# GPS ------------------------------------------------------------------------


@dataclass
class GpsModel:
    """Fixes with a slowly wandering bias (first-order Gauss-Markov) plus white noise.

    The total per-axis error has standard deviation ``cep / 1.1774``, so half
    the fixes fall within ``cep`` of the truth; ``bias_fraction`` of that
    variance is the bias that wanders with correlation time ``bias_time``.
    """

    cep: float
    bias_fraction: float
    bias_time: float
    rng: np.random.Generator
    bias: np.ndarray = field(init=False)
    _last: float | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.sigma = self.cep / CEP_PER_SIGMA
        self.sigma_bias = self.sigma * math.sqrt(self.bias_fraction)
        self.sigma_white = self.sigma * math.sqrt(1.0 - self.bias_fraction)
        self.bias = self.rng.normal(0.0, self.sigma_bias, 2)  # stationary from the start

    def measure(self, now: float, east: float, north: float) -> tuple[float, float]:
        """A fix's (east, north) for the true antenna position."""
        if self._last is not None:
            a = math.exp(-(now - self._last) / self.bias_time)
            self.bias = a * self.bias + math.sqrt(1.0 - a * a) * self.rng.normal(0.0, self.sigma_bias, 2)
        self._last = now
        white = self.rng.normal(0.0, self.sigma_white, 2)
        return east + float(self.bias[0] + white[0]), north + float(self.bias[1] + white[1])


# IMU ------------------------------------------------------------------------


@dataclass
class ImuModel:
    """Absolute heading with white noise; yaw rate with a constant bias and white noise."""

    yaw_noise: float
    yaw_rate_noise: float
    yaw_rate_bias_sigma: float
    rng: np.random.Generator
    yaw_rate_bias: float = field(init=False)

    def __post_init__(self) -> None:
        self.yaw_rate_bias = float(self.rng.normal(0.0, self.yaw_rate_bias_sigma))

    def measure(self, yaw: float, yaw_rate: float, acceleration: float) -> tuple[float, float, float]:
        """(yaw, yaw rate, forward acceleration) as reported."""
        # One draw of three standard normals, scaled as Generator.normal scales them (0 + sigma z):
        # the same numbers as three normal() calls, for a third of the calls.
        z_yaw, z_rate, z_accel = self.rng.standard_normal(3).tolist()
        noisy_yaw = yaw + (0.0 + self.yaw_noise * z_yaw)
        noisy_yaw = (noisy_yaw + math.pi) % (2.0 * math.pi) - math.pi
        rate = yaw_rate + self.yaw_rate_bias + (0.0 + self.yaw_rate_noise * z_rate)
        accel = acceleration + (0.0 + 0.05 * z_accel)
        return noisy_yaw, rate, accel
