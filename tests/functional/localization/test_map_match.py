"""Matching the sonars' echoes to the map: the shift that puts them on its obstacles, and how sure it is."""

import math

import numpy as np
import pytest

from robomagellan.functional.localization.map_match import MatchConfig, ObstacleDistance, match
from robomagellan.geo.costmap import CostMap

RES = 0.2


def site(walls) -> tuple[CostMap, np.ndarray]:
    cost = np.zeros((150, 250), np.int8)  # 50 x 30 m
    for x0, y0, x1, y1 in walls:
        cost[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = 100
    return CostMap(cost, RES, (0.0, 0.0, 0.0)), cost >= 100


def arcs_on(surfaces: list[tuple[float, float]], width: float = 0.3) -> np.ndarray:
    """An echo per surface point: three points across a cone, the middle one on the surface."""
    return np.array([[(x, y - width), (x, y), (x, y + width)] for x, y in surfaces], float)


def test_echoes_of_a_corner_pin_the_position_and_a_person_does_not_pull_it():
    costmap, obstacle = site([(20.0, 10.0, 30.0, 20.0)])  # a building; its south-west corner at (20, 10)
    field = ObstacleDistance(costmap, obstacle)
    rng = np.random.default_rng(3)
    west = [(20.0, y) for y in rng.uniform(11.0, 16.0, 12)]
    south = [(x, 10.0) for x in rng.uniform(21.0, 26.0, 12)]
    true = np.concatenate([arcs_on(west), np.array([[(x - 0.3, y), (x, y), (x + 0.3, y)] for x, y in south])])
    true += rng.normal(0.0, 0.03, true.shape)
    error = np.array([1.1, -0.8])  # where the GPS-biased estimate puts the echoes
    person = np.array([[(14.0, 8.0), (14.0, 8.2), (14.0, 8.4)]] * 5)  # five echoes off someone in the open
    result = match(field, np.concatenate([true + error, person]), np.eye(2) * 1.5**2)
    assert result.ok and result.inliers >= 24
    assert result.shift == pytest.approx(tuple(-error), abs=0.1)
    assert np.sqrt(np.linalg.eigvalsh(result.covariance)).max() < 0.3  # a corner says both ways


def test_a_corridor_pins_the_position_across_it_not_along_it():
    costmap, obstacle = site([(10.0, 12.0, 40.0, 14.0), (10.0, 16.0, 40.0, 18.0)])  # 2 m wide, along x
    field = ObstacleDistance(costmap, obstacle)
    xs = np.linspace(20.0, 26.0, 10)
    walls = [[(x - 0.3, 14.0), (x, 14.0), (x + 0.3, 14.0)] for x in xs] + \
            [[(x - 0.3, 16.0), (x, 16.0), (x + 0.3, 16.0)] for x in xs]
    result = match(field, np.array(walls) + np.array([0.5, 0.6]), np.eye(2) * 2.0**2, robot=(23.5, 15.6))
    assert result.ok
    assert result.shift[1] == pytest.approx(-0.6, abs=0.1)  # across: found
    assert math.sqrt(result.covariance[1, 1]) < 0.3 and math.sqrt(result.covariance[0, 0]) > 10.0  # along: unknown


def test_nothing_to_match_in_the_open_and_too_few_echoes_on_the_map():
    costmap, obstacle = site([(40.0, 0.0, 41.0, 30.0)])
    field = ObstacleDistance(costmap, obstacle)
    scattered = arcs_on([(10.0 + k, 15.0) for k in range(15)])  # echoes off things the map does not have
    result = match(field, scattered, np.eye(2) * 2.0**2)
    assert not result.ok and "no match" in result.reason
    assert not match(field, scattered[:3], np.eye(2)).ok  # too few to try
    assert MatchConfig().min_inliers > 3
