"""What a sonar reading means: echo, no echo or blind, the one rule every consumer follows."""

import math

import pytest

from robomagellan.robot import EchoKind, default_robot, sonar_echo
from robomagellan.runtime.bus import Latest
from robomagellan.runtime.messages import float32

US6 = default_robot().sonar_named("us6")


class StoppedClock:
    def __init__(self, now: float) -> None:
        self._now = now

    def now(self) -> float:
        return self._now


def latest(distance: float, age: float, stamp: float = 10.0) -> Latest:
    """The bus's latest reading of us6, taken at ``stamp``, ``age`` seconds ago."""
    return Latest(US6.reading(distance, stamp), stamp, StoppedClock(stamp + age))


@pytest.mark.parametrize("distance, age, kind, meant", [
    (1.5, 0.1, EchoKind.ECHO, 1.5),
    (0.005, 0.1, EchoKind.ECHO, float32(0.02)),  # nearer than an HC-SR04 can tell: at its minimum range
    (math.inf, 0.1, EchoKind.NO_ECHO, math.inf),
    (4.0, 0.1, EchoKind.NO_ECHO, math.inf),  # "nothing" reported as the maximum range
    (7.0, 0.1, EchoKind.NO_ECHO, math.inf),
    (1.5, 0.51, EchoKind.BLIND, math.nan),  # stale: says nothing about now
    (math.inf, 0.6, EchoKind.BLIND, math.nan),  # a stale "nothing" is not a free path either
    (math.nan, 0.0, EchoKind.BLIND, math.nan),
    (-0.3, 0.0, EchoKind.BLIND, math.nan),
])
def test_a_reading_is_an_echo_no_echo_or_blind(distance, age, kind, meant):
    echo = sonar_echo(latest(distance, age), US6.timeout)
    assert echo.kind is kind
    assert echo.range == meant or (math.isnan(meant) and math.isnan(echo.range))
    assert echo.stamp == 10.0


def test_no_reading_at_all_is_blind_and_has_no_stamp():
    echo = sonar_echo(None, US6.timeout)
    assert echo.blind and math.isnan(echo.range) and echo.stamp == -math.inf


def test_the_timeout_is_the_robots_reading_timeout_inclusive():
    assert US6.timeout == default_robot().reading_timeout == 0.5
    assert sonar_echo(latest(2.0, 0.5), US6.timeout).echo
    assert sonar_echo(latest(2.0, 0.5000001), US6.timeout).blind
