"""A site: the georeferenced cost map, and what the simulator builds from it.

The world the robot drives in is made from the same image the robot plans on
(as the thesis built its Gazebo world from its cost map): every impassable
cell becomes part of a static obstacle, whose outline is extracted with
OpenCV contours and simplified into polygons. Two optional layers next to
the map image, of the same size, tell the camera how tall each impassable
cell is (``heights.png``, decimetres) and what colour it has (``colors.png``);
without them every obstacle is a grey 2.5 m block.

Frames: the simulator's *world* frame is the map's own frame (x along the
image columns, y up the rows, metres, map_server's ``origin``). GPS
coordinates are placed through the map's ``geo:`` corners: a local east-north
frame at the bottom-left corner, and the rigid transform fitted from the four
corners (:meth:`robomagellan.geo.costmap.CostMap.local_transform`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..fileio import ConfigError
from ..geo.costmap import LETHAL, CostMap, MapError, Transform2D, load_map, read_map_image
from ..geo.geodesy import LocalFrame

DEFAULT_HEIGHT = 2.5  # m, for impassable cells without a height layer
DEFAULT_COLOR = (128, 128, 128)


@dataclass(frozen=True, eq=False)
class Site:
    """A loaded site: cost map, georeference, and the camera's layers (row 0 = bottom)."""

    costmap: CostMap
    map_path: Path
    frame: LocalFrame  # east-north frame at the map's bottom-left corner
    to_enu: Transform2D  # world (map frame) -> that east-north frame
    lethal: np.ndarray  # bool (rows, cols)
    heights_dm: np.ndarray  # uint8 decimetres (rows, cols), 0 where free: the layer's own unit, a byte a cell
    colors: np.ndarray  # uint8 RGB (rows, cols, 3)

    @property
    def heights(self) -> np.ndarray:
        """float32 metres (rows, cols), 0 where free (computed: the site keeps decimetres)."""
        return self.heights_dm.astype(np.float32) / 10.0

    @property
    def name(self) -> str:
        return self.map_path.parent.name

    # GPS <-> world -----------------------------------------------------------

    def to_world(self, lat, lon):
        """WGS84 degrees -> world metres."""
        east, north = self.frame.to_xy(lat, lon)
        return self.to_enu.inverse(east, north)

    def to_lat_lon(self, x, y):
        """World metres -> WGS84 degrees."""
        east, north = self.to_enu.apply(x, y)
        return self.frame.to_lat_lon(east, north)

    def enu_of(self, x, y):
        """World metres -> east, north metres at the bottom-left corner."""
        return self.to_enu.apply(x, y)

    def heading_to_world(self, compass_deg: float) -> float:
        """Compass degrees (0 north, 90 east) -> world yaw (radians CCW from the map's x axis)."""
        return self.to_enu.inverse_heading(math.radians(90.0 - compass_deg))

    def world_to_enu_yaw(self, theta: float) -> float:
        """World yaw -> yaw in the east-north frame (radians CCW from east)."""
        return self.to_enu.apply_heading(theta)

    # Geometry ------------------------------------------------------------------

    def contains(self, x: float, y: float) -> bool:
        i, j = self.costmap.world_to_cell(x, y)
        return bool(self.costmap.in_bounds(i, j))

    def obstacle_outlines(self, epsilon_cells: float = 0.35) -> list[np.ndarray]:
        """Simplified outlines (N x 2 world metres, closed) of every impassable region.

        Holes (courtyards) come out as outlines of their own, so a region's
        boundary is complete for collision purposes whatever its shape.
        """
        mask = self.lethal.astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
        outlines = []
        for contour in contours:
            poly = cv2.approxPolyDP(contour, epsilon_cells, True).reshape(-1, 2)
            x, y = self.costmap.cell_to_world(poly[:, 0], poly[:, 1])
            outlines.append(np.stack([np.asarray(x, float), np.asarray(y, float)], axis=1))
        # Contour order from OpenCV is deterministic; sort anyway so the world never
        # depends on it (largest first, then by position).
        outlines.sort(key=lambda p: (-len(p), float(p[0, 0]), float(p[0, 1])))
        return outlines

    def footprint_blocked(self, x: float, y: float, theta: float, length: float, width: float) -> bool:
        """True if a ``length x width`` rectangle at the pose touches an impassable or off-map cell."""
        c, s = math.cos(theta), math.sin(theta)
        step = self.costmap.resolution / 2
        u = np.arange(-length / 2, length / 2 + 1e-9, step)
        v = np.arange(-width / 2, width / 2 + 1e-9, step)
        uu, vv = np.meshgrid(u, v)
        px, py = x + c * uu - s * vv, y + s * uu + c * vv
        return bool(np.any(self.costmap.value_at(px, py, outside=LETHAL) == LETHAL))


def _layer(path: Path, shape: tuple[int, int], colour: bool, map_path: Path) -> np.ndarray | None:
    if not path.exists():
        return None
    try:
        img = read_map_image(path, "layer image", colour)
    except ConfigError as exc:
        raise MapError(path, exc.detail) from None
    if img.shape[:2] != shape:
        raise MapError(path, f"is {img.shape[1]} x {img.shape[0]} px but the map image of {map_path} is "
                             f"{shape[1]} x {shape[0]}; the simulator's layers must match the map")
    if colour:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(img[::-1])


def load_site(map_yaml: str | Path) -> Site:
    """Load ``map.yaml`` (it must have ``geo:`` corners) and the optional camera layers."""
    costmap = load_map(map_yaml)
    path = Path(map_yaml)
    if costmap.geo is None:
        raise MapError(path, "the simulator needs the geo: block (the [lat, lon] of the image corners) "
                             "to place GPS coordinates on the map", field_name="geo")
    frame = LocalFrame(*costmap.geo.bottom_left)
    lethal = costmap.cost == LETHAL
    shape = lethal.shape
    heights_img = _layer(path.parent / "heights.png", shape, False, path)
    colors_img = _layer(path.parent / "colors.png", shape, True, path)
    default_dm = int(round(DEFAULT_HEIGHT * 10))
    if heights_img is None:
        heights = np.zeros(shape, np.uint8)
        heights[lethal] = default_dm
    else:
        heights = heights_img
        heights[lethal & (heights_img == 0)] = default_dm
        heights[~lethal] = 0
    colors = np.empty(shape + (3,), np.uint8)
    colors[:] = DEFAULT_COLOR
    if colors_img is not None:
        colors[lethal] = colors_img[lethal]
    return Site(costmap, path, frame, costmap.local_transform(frame), lethal, heights, colors)
