"""The mission library: the course's cones as waypoints in order, and near_gps."""

import math
from types import SimpleNamespace

import pytest

from robomagellan.app import build_library
from robomagellan.executive import topics
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.functional.localization.module import LocalizationModule
from robomagellan.functional.planner.module import PlannerModule
from robomagellan.mission.actions import (near_gps, next_waypoint, position_good_for_route, waypoint_is_final,
                                          waypoint_order)
from robomagellan.organizational.world import VariableError, WorldModel
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import NavSatFix, Odometry, Pose2D
from robomagellan.sim.course import load_course


def world_of(course: dict) -> tuple[SimpleNamespace, WorldModel]:
    world = WorldModel(Runtime(), build_library(), course)
    return SimpleNamespace(world=world), world


def current(reading, world) -> tuple[int, float, float, bool]:
    library = world.library
    read = {name: library.variable(name).read(reading) for name in
            ("waypoint.number", "waypoint.latitude", "waypoint.longitude")}
    return (read["waypoint.number"], read["waypoint.latitude"], read["waypoint.longitude"],
            waypoint_is_final(SimpleNamespace(world=world)))


def test_bonus_cones_in_course_order_then_the_final_one_and_it_stays_there():
    course = load_course("competition_field/three_cones")
    runtime, world = world_of(course.announced_variables())
    ctx = SimpleNamespace(world=world)
    seen = []
    for _ in range(4):
        seen.append(current(runtime, world))
        next_waypoint(ctx)
    expected = [(k, c.place.latitude, c.place.longitude, c.final) for k, c in enumerate(course.cones, start=1)]
    assert seen == expected + [expected[-1]]  # after the final cone: still the final cone
    assert [c.name for c in course.cones] == ["bonus_1", "bonus_2", "final"]


def test_a_final_cone_listed_first_is_still_visited_last():
    course = {"cone_count": 3, "final.number": 1, "final.latitude": 1.0, "final.longitude": 1.5,
              "cone1.latitude": 1.0, "cone1.longitude": 1.5, "cone2.latitude": 2.0, "cone2.longitude": 2.5,
              "cone3.latitude": 3.0, "cone3.longitude": 3.5}
    assert waypoint_order(course) == [2, 3, 1]
    runtime, world = world_of(course)
    ctx = SimpleNamespace(world=world)
    lats = []
    for _ in range(3):
        lats.append(current(runtime, world)[1])
        next_waypoint(ctx)
    assert lats == [2.0, 3.0, 1.0]


def test_a_course_that_announces_only_its_final_cone_has_that_one_waypoint():
    runtime, world = world_of({"final.latitude": 10.0, "final.longitude": 20.0})
    assert current(runtime, world) == (1, 10.0, 20.0, True)


def test_without_cones_the_variables_say_so():
    runtime, world = world_of({})
    with pytest.raises(VariableError, match="announces no cones"):
        world.library.variable("waypoint.latitude").read(runtime)


def test_near_gps_measures_from_the_localization_estimate():
    runtime = Runtime(seed=0)
    frame = LocalFrame(37.6583, -121.888)
    warnings = []
    ctx = SimpleNamespace(runtime=runtime, warn=warnings.append, memory={})
    goal = frame.to_lat_lon(30.0, 40.0)  # 50 m from the origin
    nearer = frame.to_lat_lon(24.0, 32.0)  # 10 m from the goal

    async def main(rt):
        answers = [near_gps(ctx, *goal, distance=100.0)]  # no estimate yet: false, and said why
        rt.bus.publish(topics.ORIGIN, NavSatFix(latitude=frame.latitude, longitude=frame.longitude, stamp=0.0))
        rt.bus.publish(topics.ODOM_FILTERED, Odometry(pose=Pose2D(x=0.0, y=0.0), frame_id="map", stamp=0.0))
        answers += [near_gps(ctx, *goal, distance=49.9), near_gps(ctx, *goal, distance=50.1)]
        # a new origin (the behaviour set it again): the goal is placed anew in the map frame
        rt.bus.publish(topics.ORIGIN, NavSatFix(latitude=nearer[0], longitude=nearer[1], stamp=0.1))
        answers += [near_gps(ctx, *goal, distance=9.9), near_gps(ctx, *goal, distance=10.1)]
        return answers

    assert runtime.run(main) == [False, False, True, False, True]
    assert len(warnings) == 1 and "no localization estimate" in warnings[0]


def start_line(leeway: float, pending: bool, sigma: float = 3.0, settled: bool = False):
    """position_good_for_route's inputs: a localization and a planner standing in for the modules."""
    localization = SimpleNamespace(origin_received=True, position_sigma=sigma, settled=lambda: settled)
    planner = SimpleNamespace(route_leeway=lambda distance: leeway, route_pending=pending)
    warnings = []
    modules = {LocalizationModule: localization, PlannerModule: planner}
    return SimpleNamespace(module=modules.__getitem__, warn=warnings.append), warnings


def test_the_start_waits_quietly_while_its_route_is_planned_and_says_so_when_none_was_asked_for():
    ctx, warnings = start_line(math.nan, pending=True)
    assert position_good_for_route(ctx, distance=30.0) is False
    assert warnings == []  # the expected answer on every tick until the route is there
    ctx, warnings = start_line(math.nan, pending=False)
    assert position_good_for_route(ctx, distance=30.0) is False
    assert len(warnings) == 1 and "no route" in warnings[0]


@pytest.mark.parametrize("leeway, sigma, settled, good", [
    (3.5, 3.0, False, True),   # within the route's leeway
    (2.0, 3.0, False, False),  # too uncertain for the walls on both sides
    (2.0, 3.0, True, True),    # as good as waiting will make it
    (math.inf, 9.0, False, True),  # open ground: any position will do
])
def test_the_start_sets_off_when_the_position_is_good_for_the_route(leeway, sigma, settled, good):
    ctx, warnings = start_line(leeway, pending=False, sigma=sigma, settled=settled)
    assert position_good_for_route(ctx, distance=30.0) is good and warnings == []
