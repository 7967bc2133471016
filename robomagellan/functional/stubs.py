"""Actions, conditions and variables of the modules not written yet: their contract.

Each entry has its final name and signature (the original robot's), and
drives its module through ``ctx.module(name)``: until the module exists that
raises ``ModuleNotRunning`` and the controller reports "module planner is not
running" at the calling line - a behaviour never silently does nothing.
Each group documents the methods and attributes its module must offer; when
a module is written its group moves next to it.
"""

from __future__ import annotations

from ..runtime.params import Param, ParamType
from ..organizational.library import action, condition, variable

_LAT = Param("latitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-90.0, maximum=90.0)
_LON = Param("longitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-180.0, maximum=180.0)
_FLAG = Param("value", ParamType.BOOLEAN)

# --- planner ----------------------------------------------------------------
# module "planner" offers:
#   set_map_bottom_left(lat, lon)    the map image's bottom-left corner (GPS)
#   set_goal_gps(lat, lon)           the goal of the next route
#   request_route()                  plan from the current pose (no-op while calculating)
#   set_calculating(flag)            the original's calculating_route guard
#   route_calculated: bool           a route for the last request is ready (level, not a latch)
#   insert_sonar_obstacles(inflation) current sonar hits become temporary obstacles (m)
#   calculating: bool


@action("publish_map_bottom_left_corner", params=[_LAT, _LON], module="planner",
        doc="Give the planner the GPS position of the map's bottom-left corner.")
def publish_map_bottom_left_corner(ctx, latitude: float, longitude: float) -> None:
    ctx.module("planner").set_map_bottom_left(latitude, longitude)


@action("set_map_path_goal_gps", params=[_LAT, _LON], module="planner",
        doc="Set the goal (GPS) of the next route.")
def set_map_path_goal_gps(ctx, latitude: float, longitude: float) -> None:
    ctx.module("planner").set_goal_gps(latitude, longitude)


@action("request_route_calculation", module="planner",
        doc="Ask the planner for a route from the current pose to the goal (ignored while calculating).")
def request_route_calculation(ctx) -> None:
    ctx.module("planner").request_route()


@action("set_calculating_route", params=[_FLAG], module="planner",
        doc="Set the planner's calculating-route guard (the original's idiom around route requests).")
def set_calculating_route(ctx, value: bool) -> None:
    ctx.module("planner").set_calculating(value)


@action("insert_us_obstacles_in_map", params=[
    Param("obstacle_inflation", ParamType.NUMBER, doc="radius added around each sonar hit (m)", minimum=0.0)],
    module="planner", doc="Insert the current sonar hits as temporary obstacles for the next route.")
def insert_us_obstacles_in_map(ctx, obstacle_inflation: float) -> None:
    ctx.module("planner").insert_sonar_obstacles(obstacle_inflation)


@condition("route_calculated", module="planner", doc="True while a route for the last request is ready.")
def route_calculated(ctx) -> bool:
    return bool(ctx.module("planner").route_calculated)


@variable("route_calculated", ParamType.BOOLEAN, "a route for the last request is ready", module="planner")
def _route_calculated(runtime):
    return bool(runtime.module("planner").route_calculated)


@variable("calculating_route", ParamType.BOOLEAN, "the planner's calculating guard", module="planner")
def _calculating_route(runtime):
    return bool(runtime.module("planner").calculating)


