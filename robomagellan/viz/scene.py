"""What a recording holds from its first instant: the frames, the map, the robot's body and sensors, the styles.

All of it is static: logged once, so later rows carry only what changes
(a pose, a beam's length). The map is rerun's ``GridMap`` with the
``nav_msgs/OccupancyGrid`` cells it is read into (0 free, 100 lethal, -1
unknown) and RViz's map colours (white free, black lethal, grey-teal
unknown), placed by its resolution and origin exactly as ``map_server``
places it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import rerun as rr

from ..geo.costmap import CostMap
from ..robot import CameraSpec, RobotProfile
from . import palette, recording
from .geometry import footprint
from .palette import colours

#: heights (m) at which things are drawn, so that on the top-down view the later lies over the earlier
Z_MAP, Z_TRAIL, Z_ROUTE, Z_BODY, Z_MARK = -0.05, 0.02, 0.04, 0.06, 0.08


def log_world(rec: Any, costmap: CostMap | None, robot: RobotProfile, simulated: bool) -> None:
    """The frames, the map, the robot's body and camera, the estimate's body (all static)."""
    rec.log(recording.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if costmap is not None:
        rec.log(recording.MAP, grid_map(costmap), static=True)
    outline = footprint(robot.length, robot.width)
    lifted = np.column_stack([outline, np.full(len(outline), Z_BODY)])
    who = "robot (true pose)" if simulated else "robot"
    rec.log(recording.ROBOT_BODY, rr.LineStrips3D([lifted], colors=colours(palette.TRUTH), radii=-2.0,
                                                  labels=[who], show_labels=False), static=True)
    rec.log(recording.ROBOT_MARKER, rr.Points3D([[0.0, 0.0, Z_MARK]], colors=colours(palette.TRUTH), radii=-5.0,
                                                labels=[who], show_labels=False), static=True)
    rec.log(recording.ESTIMATE_BODY, rr.LineStrips3D([lifted], colors=colours(palette.ESTIMATE), radii=-2.0,
                                                     labels=["estimate"], show_labels=False), static=True)
    if robot.camera is not None:
        log_camera(rec, robot.camera)


def grid_map(costmap: CostMap) -> rr.GridMap:
    """The cost map as rerun's grid map, its lower-left corner (cell (0, 0)'s) at the map's origin.

    rerun reads a grid map's buffer as an image, top row first (as the map's PNG is), and places its
    lower-left corner; the cost map's rows go bottom first (as OccupancyGrid's), so they are flipped.
    """
    height, width = costmap.cost.shape
    ox, oy, yaw = costmap.origin
    return rr.GridMap(data=np.ascontiguousarray(costmap.cost[::-1], np.int8).tobytes(),
                      format=rr.components.ImageFormat(width=width, height=height, color_model="L",
                                                       channel_datatype="U8"),
                      cell_size=costmap.resolution, translation=[ox, oy, Z_MAP],
                      rotation_axis_angle=rr.RotationAxisAngle([0.0, 0.0, 1.0], radians=yaw),
                      colormap=rr.components.Colormap.RvizMap)


def log_camera(rec: Any, camera: CameraSpec) -> None:
    """The camera on the body (its mount, looking down by its pitch) and its pinhole, x forward as the body's."""
    mount = camera.mount
    cy, sy, cp, sp = math.cos(mount.yaw), math.sin(mount.yaw), math.cos(camera.pitch), math.sin(camera.pitch)
    yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])  # about y: x tips down for a positive pitch
    rec.log(recording.CAMERA, rr.Transform3D(translation=[mount.x, mount.y, camera.height], mat3x3=yaw @ pitch),
            static=True)
    focal = 0.5 * camera.width / math.tan(0.5 * camera.hfov)
    rec.log(recording.CAMERA, rr.Pinhole(focal_length=focal, width=camera.width, height=camera.height_px,
                                         camera_xyz=rr.ViewCoordinates.FLU, image_plane_distance=0.6,
                                         color=palette.CAMERA, line_width=-1.0), static=True)


def log_styles(rec: Any) -> None:
    """Colours and sizes of what changes, logged once: later rows carry only geometry."""
    for name, lines in palette.SERIES.items():
        rec.log(f"plots/{name}", rr.SeriesLines(names=[label for label, _ in lines],
                                                colors=colours(*(colour for _, colour in lines))), static=True)
    styles = {
        recording.TRAIL: rr.LineStrips3D.from_fields(colors=colours(palette.TRUTH_TRAIL), radii=-1.5),
        recording.ESTIMATE_TRAIL: rr.LineStrips3D.from_fields(colors=colours(palette.ESTIMATE_TRAIL), radii=-1.5),
        recording.UNCERTAINTY: rr.LineStrips3D.from_fields(colors=colours(palette.UNCERTAINTY), radii=-1.0),
        recording.GPS: rr.Points3D.from_fields(colors=colours(palette.GPS), radii=-2.5),
        recording.SONAR: [rr.LineStrips3D.from_fields(radii=-1.0),
                          rr.Points3D.from_fields(colors=colours(palette.ECHO), radii=-3.0)],
        recording.ROUTE: [rr.LineStrips3D.from_fields(colors=colours(palette.ROUTE), radii=-2.0),
                          rr.Points3D.from_fields(colors=colours(palette.ROUTE), radii=-3.0)],
    }
    for entity, style in styles.items():
        rec.log(entity, *(style if isinstance(style, list) else [style]), static=True)
    rec.log(recording.LEGEND_ENTITY, rr.TextDocument(palette.LEGEND, media_type="text/markdown"), static=True)
