"""The planner's actions, conditions and variables (the original robot's names and parameters).

Each drives the ``planner`` module (:class:`.module.PlannerModule`). A
request the module cannot take at once (no goal yet, no pose, no origin) is
reported at the calling line; what happens later - a route, or no route and
why - is on ``/route``, ``/diagnostics`` and the module's report, and
``route_calculated()`` says when the route is there.
"""

from __future__ import annotations

from ...declarations import action, condition, variable
from ...runtime.params import Param, ParamType
from .module import PlannerModule

MODULE = PlannerModule

_LAT = Param("latitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-90.0, maximum=90.0)
_LON = Param("longitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-180.0, maximum=180.0)


def _warn(ctx, message: str) -> None:
    if message:
        ctx.warn(message)


@action("publish_map_bottom_left_corner", params=[_LAT, _LON], module=MODULE,
        doc="Georeference the map by its bottom-left corner (GPS): for a map without a geo: block it places "
            "the map, north-aligned; with one, it is checked against the block.")
def publish_map_bottom_left_corner(ctx, latitude: float, longitude: float) -> None:
    _warn(ctx, ctx.module(MODULE).set_map_bottom_left(latitude, longitude))


@action("set_map_path_goal_gps", params=[_LAT, _LON], module=MODULE,
        doc="Set the goal (GPS) of the next route (ignored while calculating).")
def set_map_path_goal_gps(ctx, latitude: float, longitude: float) -> None:
    ctx.module(MODULE).set_goal_gps(latitude, longitude)


@action("request_route_calculation", module=MODULE,
        doc="Ask the planner for a route from the current pose to the goal (ignored while calculating).")
def request_route_calculation(ctx) -> None:
    _warn(ctx, ctx.module(MODULE).request_route())


@action("set_calculating_route", params=[Param("value", ParamType.BOOLEAN)], module=MODULE,
        doc="Set the planner's calculating-route guard (the original's idiom around route requests).")
def set_calculating_route(ctx, value: bool) -> None:
    ctx.module(MODULE).set_calculating(value)


@action("insert_us_obstacles_in_map", params=[
    Param("obstacle_inflation", ParamType.NUMBER, doc="radius of the obstacle put behind each sonar echo (m)",
          minimum=0.0),
    Param("all_echoes", ParamType.BOOLEAN, False,
          "also the echoes the map may explain (an obstacle of the map within the echo's uncertainty)")],
    module=MODULE,
    doc="Put the current sonar echoes into the map as temporary obstacles for the next route - but those the map "
        "already explains and people walking (the route follower's people tracker tells), unless all_echoes "
        "(ignored while calculating; refused for a cool-down after a route that used them).")
def insert_us_obstacles_in_map(ctx, obstacle_inflation: float, all_echoes: bool) -> None:
    _warn(ctx, ctx.module(MODULE).insert_sonar_obstacles(obstacle_inflation, all_echoes))


@condition("route_calculated", module=MODULE,
           doc="True while the route for the latest request is on /route (until a new request).")
def route_calculated(ctx) -> bool:
    return bool(ctx.module(MODULE).route_calculated)


@condition("route_failed", module=MODULE,
           doc="True when the latest request ended without a route (the planner says why on /diagnostics); "
               "false again at the next request.")
def route_failed(ctx) -> bool:
    return bool(ctx.module(MODULE).route_failed)


@variable("route_calculated", ParamType.BOOLEAN, "the route for the latest request is on /route", module=MODULE)
def _route_calculated(ctx):
    return bool(ctx.module(MODULE).route_calculated)


@variable("calculating_route", ParamType.BOOLEAN, "the planner's calculating guard", module=MODULE)
def _calculating_route(ctx):
    return bool(ctx.module(MODULE).calculating)
