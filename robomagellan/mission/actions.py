"""The mission's library: the course's cones as a sequence of goals, and how far the robot is from one.

``near_gps`` tells a behaviour that the robot is close to a GPS point (its
goal): the competition behaviour looks for the cone with the camera from
there on, and not 200 m away, where no cone it could see is the one it wants.

The waypoints. Thesis test 3 (section 4.4) drives to one cone after another: the bonus cones

Thesis test 3 (section 4.4) drives to one cone after another: the bonus cones
first, in the order the course lists them, then the final cone. The course
announces every cone (``cone<N>.latitude`` / ``.longitude``, ``cone_count``,
``final.number``: see ``robomagellan.sim.course.Course.announced_variables``);
this library walks that list so that one behaviour runs on any course::

    definir_alvo_gps(latitude: waypoint.latitude, longitude: waypoint.longitude)
    ...
    encostou_algo() && alvo_final() >> mudar_estado(next: fim)
    encostou_algo() >> proximo_alvo() && mudar_estado(next: recuar)

The current waypoint's number is kept in the world model, so it survives a
``--watch`` reload. ``next_waypoint`` advances it each time it runs: call it
on a transition line (it runs once there), not on a line repeated every tick.
"""

from __future__ import annotations

import math

from ..executive import topics
from ..geo.geodesy import LocalFrame
from ..declarations import action, condition, variable
from ..functional.localization.module import LocalizationModule
from ..functional.planner.module import PlannerModule
from ..organizational.world import VariableError
from ..runtime.messages import NavSatFix, Odometry
from ..runtime.params import Param, ParamType

#: the world model's stored value holding the current waypoint's number (1 = the first)
CURRENT = "waypoint.current"


def waypoint_order(course: dict) -> list[int]:
    """The cones to visit, as their course numbers ``N`` of ``cone<N>``: bonus cones in order, then the final one.

    A course that announces no cone list but its final cone (``final.*``
    only) gives ``[0]``: the final cone alone (``0`` names ``final.*``).
    """
    count = course.get("cone_count")
    final = course.get("final.number")
    if not isinstance(count, int) or not isinstance(final, int) or not 1 <= final <= count:
        if "final.latitude" in course:
            return [0]
        raise VariableError("the course announces no cones (cone_count, final.number, final.latitude)")
    return [k for k in range(1, count + 1) if k != final] + [final]


def _current(world) -> tuple[int, list[int]]:
    order = waypoint_order(world.course)
    number = world.values.get(CURRENT, 1)
    return min(number, len(order)), order


def _coordinate(world, axis: str) -> float:
    number, order = _current(world)
    cone = order[number - 1]
    return world.course[f"final.{axis}" if cone == 0 else f"cone{cone}.{axis}"]


@variable("waypoint.latitude", ParamType.NUMBER,
          "latitude of the current waypoint: the course's bonus cones in order, then the final cone")
def _waypoint_latitude(ctx):
    return _coordinate(ctx.world, "latitude")


@variable("waypoint.longitude", ParamType.NUMBER, "longitude of the current waypoint")
def _waypoint_longitude(ctx):
    return _coordinate(ctx.world, "longitude")


@variable("waypoint.number", ParamType.INTEGER, "the current waypoint, counting from 1")
def _waypoint_number(ctx):
    return _current(ctx.world)[0]


@action("next_waypoint",
        doc="Go on to the next waypoint (the course's bonus cones in order, then the final cone; it stays at the "
            "final one). Runs each time it is called: use it on a transition line.")
def next_waypoint(ctx) -> None:
    number, order = _current(ctx.world)
    ctx.world.set(CURRENT, min(number + 1, len(order)))


@condition("waypoint_is_final", doc="True when the current waypoint is the final cone.")
def waypoint_is_final(ctx) -> bool:
    number, order = _current(ctx.world)
    return number == len(order)


@condition("position_good_for_route", params=[
    Param("distance", ParamType.NUMBER, 30.0, "how much of the route ahead the position must be good for (m)",
          minimum=0.0)],
    doc="True when the position is good enough to set off on the route: its 1-sigma within how far the robot may "
        "stray from the route over the next `distance` metres (the free width between walls on both sides), or "
        "as good as waiting will make it soon (its uncertainty stopped shrinking). Replaces odom_ok's fixed sigma "
        "at the start line.")
def position_good_for_route(ctx, distance: float) -> bool:
    localization = ctx.module(LocalizationModule)
    if not localization.origin_received:
        return False
    planner = ctx.module(PlannerModule)
    leeway = planner.route_leeway(distance)
    if math.isnan(leeway):
        # While the route asked for is being planned, false is the expected answer (a line with
        # route_calculated() & position_good_for_route() asks both every tick): only a route never asked
        # for, or one there with no pose to measure from, is the user's to know.
        if not planner.route_pending:
            ctx.warn("position_good_for_route: no route (or no pose) yet: false")
        return False
    return localization.position_sigma <= leeway or localization.settled()


@condition("near_gps", params=[
    Param("latitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-90.0, maximum=90.0),
    Param("longitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-180.0, maximum=180.0),
    Param("distance", ParamType.NUMBER, doc="metres", minimum=0.0)],
    doc="True when the localization estimate is within `distance` of this GPS position.")
def near_gps(ctx, latitude: float, longitude: float, distance: float) -> bool:
    bus = ctx.runtime.bus
    latest_origin, latest_estimate = bus.latest(topics.ORIGIN), bus.latest(topics.ODOM_FILTERED)
    if latest_origin is None or latest_estimate is None or latest_estimate.message.frame_id != "map":
        ctx.warn("near_gps: no localization estimate in the map frame yet (no origin?): false")
        return False
    origin: NavSatFix = latest_origin.message
    estimate: Odometry = latest_estimate.message
    # The goal in the map frame, kept at this call site until the origin or the coordinates change
    # (a cruise line asks twenty times a second).
    key = (origin.latitude, origin.longitude, origin.altitude, latitude, longitude)
    if ctx.memory.get("near_gps_key") != key:
        ctx.memory["near_gps_key"] = key
        ctx.memory["near_gps_xy"] = LocalFrame(origin.latitude, origin.longitude, origin.altitude).to_xy(
            latitude, longitude)
    x, y = ctx.memory["near_gps_xy"]
    return math.hypot(estimate.pose.x - x, estimate.pose.y - y) <= distance
