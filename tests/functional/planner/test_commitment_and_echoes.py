"""Keeping to the current route unless a new one is clearly better; echoes the map explains are not obstacles."""

import numpy as np

from robomagellan.functional.planner.commitment import choose
from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings
from robomagellan.functional.planner.obstacles import Echo, echo_points_of, echo_tolerance, explained_by_map
from robomagellan.robot import default_robot
from robomagellan.geo.costmap import CostMap

RES = 0.2


def field(walls=()) -> CostMap:
    """A 40 x 20 m free map with lethal rectangles (x0, y0, x1, y1) in metres."""
    cost = np.zeros((100, 200), np.int8)
    for x0, y0, x1, y1 in walls:
        cost[int(y0 / RES):int(y1 / RES), int(x0 / RES):int(x1 / RES)] = 100
    return CostMap(cost, RES, (0.0, 0.0, 0.0))


def test_a_replan_keeps_the_current_route_unless_it_is_blocked_or_the_new_one_clearly_shorter():
    # a wall with a gap at y 9..11 and the open end at y > 16: through the gap, or round the end
    cs = ConfigurationSpace(field([(20.0, 0.0, 20.4, 9.0), (20.0, 11.0, 20.4, 16.0)]), InflationSettings(0.26, 0.1))
    through = np.array([[5.0, 10.0], [35.0, 10.0]])
    round_end = np.array([[5.0, 10.0], [20.2, 17.0], [35.0, 10.0]])
    robot = (18.0, 10.1)  # in the gap's mouth
    # the search came back with the way round: the robot keeps to the gap (the new one is longer)
    kept, note = choose(through, round_end, robot, cs)
    assert "kept the current route" in note and kept is through  # as it was: the follower carries on along it
    # a clearly shorter new route is taken; so is any new one when the current is blocked
    longer = np.array([[5.0, 10.0], [10.0, 18.0], [20.2, 17.0], [35.0, 10.0]])
    assert choose(longer, through, robot, cs) == (through, "")
    blocked = cs.with_obstacles(np.pad(np.ones((10, 2), bool), ((45, 45), (110, 88))))  # a box in the gap
    new, note = choose(through, round_end, robot, blocked)
    assert note == "" and new is round_end
    # another goal, or a robot that has left its route: the new route
    assert choose(through, np.array([[5.0, 10.0], [30.0, 5.0]]), robot, cs)[1] == ""
    assert choose(through, round_end, (18.0, 14.5), cs)[1] == ""


def test_echoes_within_their_uncertainty_of_a_mapped_obstacle_are_explained_by_the_map():
    costmap = field([(20.0, 0.0, 20.4, 9.0), (20.0, 11.0, 20.4, 20.0)])  # a fence with a 2 m gap
    obstacle = costmap.cost >= 100
    us5, us6, us7 = default_robot().sonars[4:7]
    # the robot 1.5 m before the gap (by its estimate), looking east: us5 and us7 hear the gap's edges
    pose = (18.3, 10.0, 0.0)
    edges = [Echo(us5, 1.6), Echo(us7, 1.6)]
    crate = [Echo(us6, 1.2)]  # and us6 something in the gap itself, 0.5 m before it
    points = echo_points_of(pose, edges + crate)
    assert np.allclose(points[2], (18.3 + 0.215 + 1.2, 10.0))
    # with a good position (sigma 0.1 m) the edges are the fence's own; the crate is nothing the map has
    known = explained_by_map(obstacle, costmap, points, echo_tolerance(edges + crate, 0.1))
    assert known.tolist() == [True, True, False]
    # with a hobby GPS's 2 m sigma, anything near the fence may be the fence itself (the gap stays open; the
    # reactive avoider deals with the crate, and a blocked robot inserts every echo)
    assert explained_by_map(obstacle, costmap, points, echo_tolerance(edges + crate, 2.0)).all()
    # in the open, far from anything mapped, an echo is an obstacle whatever the sigma
    open_field = explained_by_map(obstacle, costmap, np.array([[5.0, 10.0]]), np.array([4.0]))
    assert open_field.tolist() == [False]
