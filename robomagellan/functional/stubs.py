"""Actions, conditions and variables of the modules not written yet: their contract.

Each entry has its final name and signature (the original robot's), and
drives its module through ``ctx.module(name)``: until the module exists that
raises ``ModuleNotRunning`` and the controller reports "module planner is not
running" at the calling line - a behaviour never silently does nothing.
Each group documents the methods and attributes its module must offer; when
a module is written its group moves next to it.
"""

from __future__ import annotations

import math

from ..executive import topics
from ..runtime.messages import ConeDetection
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


# --- vision ---------------------------------------------------------------------
# module "vision" offers:
#   cone_found(min_confidence, min_frames) -> bool   seen in the last min_frames frames
#   insert_camera_reading()   the cone's position becomes the planner's goal


@condition("cone_found", params=[
    Param("min_confidence", ParamType.NUMBER, 0.5, "minimum detection confidence", minimum=0.0, maximum=1.0),
    Param("min_frames", ParamType.INTEGER, 3, "consecutive frames with the cone", minimum=1)],
    module="vision", doc="True while the camera sees the cone (level-based: reading it does not clear it).")
def cone_found(ctx, min_confidence: float, min_frames: int) -> bool:
    return bool(ctx.module("vision").cone_found(min_confidence, min_frames))


@action("insert_camera_readings_in_map", module="vision",
        doc="Make the cone's position, as the camera sees it, the planner's goal.")
def insert_camera_readings_in_map(ctx) -> None:
    ctx.module("vision").insert_camera_reading()


def _cone(runtime) -> ConeDetection | None:
    return runtime.bus.latest_message(topics.CONE)


@variable("cone_encontrado", ParamType.BOOLEAN, "the latest camera frame shows the cone", module="vision")
def _cone_found(runtime):
    cone = _cone(runtime)
    return None if cone is None else cone.found


@variable("cameraReadDistance", ParamType.NUMBER, "distance to the cone (m), latest detection", module="vision")
def _camera_distance(runtime):
    cone = _cone(runtime)
    return None if cone is None else cone.distance


@variable("cameraReadOrientation", ParamType.NUMBER, "bearing of the cone (degrees, + left), latest detection",
          module="vision")
def _camera_bearing(runtime):
    cone = _cone(runtime)
    return None if cone is None else math.degrees(cone.bearing)


# --- approach ---------------------------------------------------------------------
# module "approach" offers: enable() / disable() (the Module interface): servo on the cone.


@action("send_enable_follow_camera", params=[_FLAG], module="approach",
        doc="Start (true) or stop (false) the camera approach; also sets the trajectory mode to 3 or 0.")
def send_enable_follow_camera(ctx, value: bool) -> None:
    approach = ctx.module("approach")
    trajectory = ctx.module("trajectory")
    if value:
        trajectory.set_mode(3)
        approach.enable()
    else:
        approach.disable()
        trajectory.set_mode(0)
