"""The vision module's conditions, action and world-model variables (tables 3.1 and 3.2).

``cone_found`` is level-based (the original cleared its latch when read).
``insert_camera_readings_in_map`` places the cone the camera sees in the map
frame, from the localization pose at the frame's time, and keeps it in the
vision module (``last_sighting``, reported on ``/modules/vision/report``);
``cone_near_gps`` then tells whether that cone is the expected one rather
than any orange cone. (The original also made it the planner's goal; a
planner that offers a route to the camera's cone reads ``last_sighting``.)
"""

from __future__ import annotations

import math

from ...declarations import action, condition, variable
from ...executive import topics
from ...geo.geodesy import LocalFrame
from ...runtime.messages import NavSatFix
from ...runtime.params import Param, ParamType
from .module import VisionModule

MODULE = VisionModule


@condition("cone_found", params=[
    Param("min_confidence", ParamType.NUMBER, 0.5, "minimum detection confidence", minimum=0.0, maximum=1.0),
    Param("min_frames", ParamType.INTEGER, 3, "consecutive camera frames with the cone", minimum=1)],
    module=MODULE,
    doc="True while the camera sees the cone in the last `min_frames` frames (reading it does not clear it).")
def cone_found(ctx, min_confidence: float, min_frames: int) -> bool:
    return bool(ctx.module(MODULE).cone_found(min_confidence, min_frames))


@action("insert_camera_readings_in_map", module=MODULE,
        doc="Place the cone the camera sees in the map (for cone_near_gps and the planner).")
def insert_camera_readings_in_map(ctx) -> None:
    vision = ctx.module(MODULE)
    if vision.insert_camera_reading() is None:
        ctx.warn(f"insert_camera_readings_in_map: nothing placed: {vision.last_insert_failure}")


@condition("cone_near_gps", params=[
    Param("latitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-90.0, maximum=90.0),
    Param("longitude", ParamType.NUMBER, doc="degrees (WGS84)", minimum=-180.0, maximum=180.0),
    Param("distance", ParamType.NUMBER, 3.0, "metres", minimum=0.0)],
    module=MODULE,
    doc="True when the cone last placed in the map is within `distance` of this GPS position.")
def cone_near_gps(ctx, latitude: float, longitude: float, distance: float) -> bool:
    latest = ctx.runtime.bus.latest(topics.ORIGIN)
    if latest is None:
        ctx.warn("cone_near_gps: the local frame has no origin yet (request_set_origin)")
        return False
    origin: NavSatFix = latest.message
    x, y = LocalFrame(origin.latitude, origin.longitude, origin.altitude).to_xy(latitude, longitude)
    return bool(ctx.module(MODULE).cone_near(x, y, distance))


def _seen(ctx):
    """The latest detection if it is a fresh, confident one, else None."""
    vision = ctx.module(MODULE)
    if not vision.cone_found(vision.params["found_confidence"], 1):
        return None
    return vision.last_detection


@variable("cone_encontrado", ParamType.BOOLEAN, "the camera sees the cone now (original name)", module=MODULE)
def _cone_encontrado(ctx):
    return _seen(ctx) is not None


@variable("cone.found", ParamType.BOOLEAN, "the camera sees the cone now", module=MODULE)
def _cone_seen(ctx):
    return _seen(ctx) is not None


@variable("cameraReadDistance", ParamType.NUMBER, "distance to the cone seen now (m; original name)", module=MODULE)
def _camera_distance(ctx):
    cone = _seen(ctx)
    return None if cone is None else cone.distance


@variable("cameraReadOrientation", ParamType.NUMBER, "bearing of the cone seen now (degrees, + left; original name)",
          module=MODULE)
def _camera_bearing(ctx):
    cone = _seen(ctx)
    return None if cone is None else math.degrees(cone.bearing)


@variable("cone.x", ParamType.NUMBER, "east of the cone last placed in the map (m)", module=MODULE)
def _cone_x(ctx):
    sighting = ctx.module(MODULE).last_sighting
    return None if sighting is None else sighting.x


@variable("cone.y", ParamType.NUMBER, "north of the cone last placed in the map (m)", module=MODULE)
def _cone_y(ctx):
    sighting = ctx.module(MODULE).last_sighting
    return None if sighting is None else sighting.y
