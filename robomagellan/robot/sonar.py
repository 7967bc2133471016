"""A robot's sonars: where each sits, what kind of sensor it is, and what a reading of it means.

The meaning of a reading is written once, here (:func:`sonar_echo`), and
every consumer asks it: the trajectory's avoidance, the planner's temporary
obstacles, the behaviour's ``us_reading_smaller`` and ``us1``..``us11``, the
viewer. A reading says one of three things:

- **echo**: something is at ``range`` metres, somewhere in the cone (a range
  below the sensor's minimum is reported at the minimum: it is near, how near
  the sensor cannot tell);
- **no echo**: nothing within the sensor's maximum range (a driver reports it
  as ``inf`` or as the maximum range itself);
- **blind**: the reading says nothing about the world now - there is none
  yet, it is older than the sonar's ``timeout``, or it is not a distance
  (NaN, negative). A blind sonar must not be read as a free one.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from ..runtime.bus import Latest
from ..runtime.messages import Range, float32
from .mount import Mount

#: The 11 sonars of the front arc, right (us1, -90 deg) to left (us11, +90 deg),
#: as on the original robot (bruce_tf: 18 degree steps); their topics are ``/sonar/<name>``.
SONAR_NAMES = tuple(f"us{k}" for k in range(1, 12))

#: a reading older than this (s) says nothing about now, unless the robot profile says otherwise:
#: five periods of a sonar board reading at 10 Hz
DEFAULT_TIMEOUT = 0.5


@dataclass(frozen=True)
class SonarModel:
    """An ultrasonic range sensor type: range limits, beam, noise, reporting resolution."""

    name: str
    min_range: float
    max_range: float
    beam: float  # full cone angle, radians
    noise: float  # 1-sigma, metres
    noise_fraction: float  # extra 1-sigma per metre of range
    resolution: float  # what the board reports in (m)
    #: beyond this angle of incidence (radians from the surface normal) the echo
    #: is reflected away and the sensor hears nothing
    specular_angle: float = math.radians(75)

    def sigma_at(self, distance: float) -> float:
        """The 1-sigma error of a reading at ``distance`` (m): a floor plus a share of the range."""
        return self.noise + self.noise_fraction * distance


SONAR_MODELS = {
    # HC-SR04: 2 cm - 4 m, 15 degree nominal cone (wider in practice), centimetre reports.
    "hc_sr04": SonarModel("hc_sr04", 0.02, 4.0, math.radians(20), 0.01, 0.005, 0.01),
    # MaxBotix LV-MaxSonar EZ: 6.45 m (254 in), wider beam, one-inch reports.
    "maxbotix": SonarModel("maxbotix", 0.15, 6.45, math.radians(30), 0.02, 0.005, 0.0254),
}


@dataclass(frozen=True, slots=True)
class Sonar:
    """One sonar of the robot: its name (``us1``..), where it sits, its sensor type, and when a reading is stale."""

    name: str
    mount: Mount
    model: SonarModel
    #: a reading older than this (s) is blind
    timeout: float = DEFAULT_TIMEOUT

    @property
    def x(self) -> float:
        return self.mount.x

    @property
    def y(self) -> float:
        return self.mount.y

    @property
    def yaw(self) -> float:
        return self.mount.yaw

    @property
    def field_of_view(self) -> float:
        """The cone's full width (rad)."""
        return self.model.beam

    @property
    def min_range(self) -> float:
        return self.model.min_range

    @property
    def max_range(self) -> float:
        return self.model.max_range

    def reading(self, distance: float, stamp: float) -> Range:
        """This sonar's ``Range`` message for ``distance`` (m; ``inf`` = no echo), with its limits, beam and the
        variance its model gives a reading there (0, unknown, for no echo).

        Its numbers are float32 values, as ``sensor_msgs/Range`` carries them: a
        recording then holds exactly what the modules saw (``bag/convert.py``).
        """
        model = self.model
        variance = model.sigma_at(distance) ** 2 if distance < math.inf else 0.0
        return Range(range=float32(distance), min_range=float32(model.min_range), max_range=float32(model.max_range),
                     field_of_view=float32(model.beam), variance=float32(variance), frame_id=self.name, stamp=stamp)


class EchoKind(enum.Enum):
    """What a sonar reading says about the world now."""

    ECHO = "echo"
    NO_ECHO = "no echo"
    BLIND = "blind"


@dataclass(frozen=True, slots=True)
class SonarEcho:
    """A reading's meaning: its kind and its ``range`` (m; ``inf`` for no echo, NaN when blind)."""

    kind: EchoKind
    range: float
    #: when the reading was taken (-inf: no reading at all)
    stamp: float

    @property
    def echo(self) -> bool:
        return self.kind is EchoKind.ECHO

    @property
    def blind(self) -> bool:
        return self.kind is EchoKind.BLIND


def sonar_echo(latest: Latest[Range] | None, timeout: float) -> SonarEcho:
    """What the latest reading of a sonar says now (see the module docstring): echo, no echo or blind.

    ``latest`` is the bus's latest ``Range`` with its age (``Bus.latest``);
    ``timeout`` the sonar's (:attr:`Sonar.timeout`).
    """
    if latest is None:
        return SonarEcho(EchoKind.BLIND, math.nan, -math.inf)
    reading: Range = latest.message
    value = reading.range
    if latest.age > timeout or not value >= 0.0:  # stale, NaN or negative
        return SonarEcho(EchoKind.BLIND, math.nan, reading.stamp)
    if value >= reading.max_range:
        return SonarEcho(EchoKind.NO_ECHO, math.inf, reading.stamp)
    return SonarEcho(EchoKind.ECHO, max(value, reading.min_range), reading.stamp)
