"""The path tracker on its own, driving a first-order unicycle: cross-track error on known paths."""

import math

import numpy as np
import pytest

from robomagellan.functional.polyline import Polyline
from robomagellan.sim.synthetic import UnicycleTruth
from robomagellan.functional.trajectory.pursuit import RouteTracker, TrackerConfig


def follow(route: Polyline, truth: UnicycleTruth, config: TrackerConfig | None = None, seconds: float = 80.0):
    """Run the tracker at 20 Hz on the lagged unicycle; returns (cross-track per tick, commands, time)."""
    tracker = RouteTracker(route, config)
    errors, commands = [], []
    t = 0.0
    while t < seconds:
        cmd = tracker.command(truth.x, truth.y, truth.theta, truth.linear)
        commands.append(cmd)
        if cmd.goal_reached:
            break
        for _ in range(5):
            truth.step(cmd.linear, cmd.angular, 0.01)
        errors.append(route.distance_to(truth.x, truth.y))
        t += 0.05
    return np.array(errors), commands, t


def s_curve() -> Polyline:
    return Polyline([(5 * t, 3 * math.sin(0.8 * t)) for t in np.linspace(0, 2 * math.pi, 60)])


@pytest.mark.parametrize("name, route, settled_bound", [
    ("straight", Polyline([(0, 0), (20, 0)]), 0.05),
    ("L-turn", Polyline([(0, 0), (10, 0), (10, 10)]), 0.30),  # pure pursuit cuts a square corner a little
    ("S-curve", s_curve(), 0.10),
])
def test_cross_track_error_on_known_paths(name, route, settled_bound):
    truth = UnicycleTruth(x=0.0, y=0.5, theta=0.3)  # starts 0.5 m off, pointing 17 degrees away
    errors, commands, t = follow(route, truth)
    assert commands[-1].goal_reached, f"{name}: goal not reached in {t:.0f} s"
    assert math.dist((truth.x, truth.y), route.end) <= TrackerConfig().goal_tolerance + 0.05
    assert errors.max() < 0.6  # never farther than the start offset (plus a little overshoot)
    assert errors[100:].max() < settled_bound  # after 5 s
    assert t < route.length / TrackerConfig().max_speed * 1.6  # it does not crawl


def test_progress_is_reported_and_only_moves_forward():
    route = Polyline([(0, 0), (10, 0)])
    errors, commands, _ = follow(route, UnicycleTruth(y=-0.3))
    along = [c.along for c in commands]
    assert all(b >= a for a, b in zip(along, along[1:]))
    assert commands[0].cross_track == pytest.approx(-0.3)  # right of the route: negative
    assert all(abs(c.along + c.remaining - route.length) < 1e-9 for c in commands if c.along <= route.length)


def test_a_large_heading_error_turns_the_robot_in_place():
    route = Polyline([(0, 0), (-10, 0)])  # the route runs behind the robot
    truth = UnicycleTruth(theta=0.0)
    errors, commands, _ = follow(route, truth)
    first = commands[0]
    assert first.rotating and first.linear == 0.0 and abs(first.angular) > 0.3
    assert commands[-1].goal_reached
    # A skid-steer turn in place, not a loop: it never strays far from the route.
    assert errors.max() < 0.3


def test_slows_for_a_sharp_corner_and_for_the_goal():
    route = Polyline([(0, 0), (10, 0), (10, 10)])
    _, commands, _ = follow(route, UnicycleTruth())
    cruise = max(c.linear for c in commands if c.along < 5)
    at_corner = min(c.linear for c in commands if 9.0 < c.along < 10.5 and not c.rotating)
    near_goal = [c.linear for c in commands if 0 < c.remaining < 0.8 and not c.goal_reached]
    assert cruise == pytest.approx(TrackerConfig().max_speed)
    assert at_corner < 0.8 * cruise
    assert max(near_goal) < 0.8 * cruise


def test_the_goal_is_held_once_reached():
    route = Polyline([(0, 0), (3, 0)])
    tracker = RouteTracker(route)
    assert tracker.command(2.9, 0.1, 0.0).goal_reached
    later = tracker.command(2.0, 0.0, 0.0)  # pushed back a little: still done, holding
    assert later.goal_reached and later.linear == 0.0 and later.angular == 0.0


def test_a_point_route_is_driven_to():
    route = Polyline([(4.0, 3.0)])
    truth = UnicycleTruth()
    _, commands, _ = follow(route, truth)
    assert commands[-1].goal_reached and math.dist((truth.x, truth.y), (4.0, 3.0)) < 0.45
