"""Avoidance in the pymunk simulator: a box on the route, never touched, across seeds and robots.

The full stack below the behaviour: the simulated robot (its profile's
sonars and footprint), the localization on the simulated GPS, IMU and
wheels, the trajectory controller and the velocity arbiter. The box is not
on any map: only the sonars can find it. Ground truth judges.
"""

import math

import numpy as np
import pytest

from ...sim.simkit import write_course
from ..helpers import follow_in_simulator


def box_course(tmp_path, seed: int):
    """An open field; the robot starts at (5, 10) facing east; a box across its path 6-8 m ahead."""
    rng = np.random.default_rng(2000 + seed)
    x, y = 12.0 + rng.uniform(-1.0, 1.0), 10.0 + rng.uniform(-0.4, 0.4)
    length, width, heading = rng.uniform(0.3, 1.4), rng.uniform(0.3, 1.8), rng.uniform(0.0, 180.0)
    body = f"""
start: {{x: 5.0, y: 10.0, heading: 90}}
cones:
  - {{name: final, x: 38.0, y: 18.0, final: true}}
obstacles:
  - {{name: crate, shape: box, x: {x}, y: {y}, size: [{length}, {width}], heading: {heading}, height: 0.8}}
gps: {{cep: 0.5}}
"""
    return write_course(tmp_path / "site", body)


def in_the_way(obstacle, robot_width: float, y: float = 10.0) -> bool:
    """The box reaches into the band a robot driving straight along ``y`` sweeps."""
    c, s = math.cos(obstacle.theta), math.sin(obstacle.theta)
    ys = [obstacle.place.y + dx * s + dy * c for dx in (-obstacle.length / 2, obstacle.length / 2)
          for dy in (-obstacle.width / 2, obstacle.width / 2)]
    return min(ys) < y + robot_width / 2 and max(ys) > y - robot_width / 2


@pytest.mark.parametrize("robot, seed", [("bruce", s) for s in range(20)] + [("pioneer3at", 0)])
def test_a_box_on_the_route_is_never_touched_in_the_simulator(tmp_path, robot, seed):
    result = follow_in_simulator(box_course(tmp_path, seed), seed, robot=robot)
    crate = result.backend.course.obstacles[0]
    assert in_the_way(crate, result.backend.robot.width), "the test's box must block the straight route"
    assert result.backend.truth.collisions == []
    assert result.min_clearance(crate) > 0.05
    assert result.trajectory.goal_reached, f"did not get past the box in {result.ended:.0f} s"


@pytest.mark.parametrize("fault", ["off", "stuck"])
def test_a_failed_front_sonar_stops_forward_motion_in_the_simulator(tmp_path, fault):
    """us6 fails while a wall is about 3 m ahead: silent (off) or repeating its last reading (stuck)."""
    body = f"""
start: {{x: 5.0, y: 10.0, heading: 90}}
cones:
  - {{name: final, x: 38.0, y: 18.0, final: true}}
obstacles:
  - {{name: wall, shape: box, x: 13.0, y: 10.0, size: [0.3, 12.0], heading: 90, height: 1.0}}
gps: {{cep: 0.5}}
sensors:
  us6: {{mode: {fault}, from: 7.0}}
"""
    result = follow_in_simulator(write_course(tmp_path / "site", body), seed=5, route_length=20.0, seconds=14.0)
    trajectory = result.backend.truth.trajectory
    moved_after = max(abs(x - trajectory[-1][1]) for t, x, *_ in trajectory if t >= 10.0)
    assert moved_after < 0.05  # three seconds after the fault it stands still
    assert result.backend.truth.collisions == []
    blind = [d.message for d in result.diagnostics if d.name == "trajectory" and "sonar blind" in d.message]
    assert blind and "us6" in blind[0] and "no forward motion" in blind[0]
