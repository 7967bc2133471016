"""The reference route: grid Dijkstra on the inflated grid, then string pulling."""

import math

import numpy as np
import pytest

from .plannertools import cspace_of, route_is_free

from robomagellan.functional.planner.reference import ReferenceGraph


def test_around_a_square_the_reference_is_the_taut_string():
    cost = np.zeros((200, 200), np.int8)
    cost[90:110, 90:110] = 100  # a 4 m block; radius 0 inflates nothing beyond the block itself
    cs = cspace_of(cost, robot_radius=0.0)
    route = ReferenceGraph(cs).route((10.0, 20.0), (30.0, 20.0))
    # By hand: over the block's top corners (18, 22) and (22, 22) m: 2 * hypot(8, 2) + 4 = 20.4924 m.
    taut = 2 * math.hypot(8.0, 2.0) + 4.0
    assert route.ok
    assert taut <= route.length_m <= taut + 0.3  # vertices at free cell centres, a little off the corners
    assert route.grid_length_m >= route.length_m
    assert route_is_free(cs, route.path)


def test_free_line_and_no_route():
    cost = np.zeros((100, 100), np.int8)
    cs = cspace_of(cost, robot_radius=0.0)
    straight = ReferenceGraph(cs).route((1.0, 1.0), (17.0, 13.0))
    assert straight.ok and straight.length_m == pytest.approx(20.0)
    assert len(straight.path) == 2
    cost[:, 50] = 100
    walled = ReferenceGraph(cspace_of(cost, robot_radius=0.0)).route((1.0, 1.0), (17.0, 13.0))
    assert not walled.ok and "separate free regions" in walled.reason
