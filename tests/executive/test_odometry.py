"""The shared wheel odometry (simulator and hardware)."""

import math

import pytest

from robomagellan.executive.odometry import WheelOdometry


def test_a_full_circle_comes_back_home_and_grows_the_uncertainty() -> None:
    odo = WheelOdometry(track_width=0.4)
    left, right = 0.3, 0.5  # 0.4 m/s at 0.5 rad/s: a circle of radius 0.8 m in 4 pi s
    steps = round(4 * math.pi / 0.02)
    for _ in range(steps):
        odo.integrate(left * 0.02, right * 0.02)
    assert math.hypot(odo.x, odo.y) < 0.01
    assert odo.distance == pytest.approx(2 * math.pi * 0.8, rel=1e-3)
    assert odo.turned == pytest.approx(2 * math.pi, rel=1e-3)
    c = odo.covariance()
    assert c[0] == c[4] == pytest.approx((0.01 + 0.02 * odo.distance) ** 2)
    assert c[8] > 0.01**2  # the heading uncertainty grew from its floor too
    odo.reset()
    assert (odo.x, odo.y, odo.theta) == (0.0, 0.0, 0.0)
