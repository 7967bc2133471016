"""Georeferenced cost maps in the ROS map_server format.

``map.yaml`` + an image, with the same semantics as ROS/Nav2 ``map_io``:
``image, resolution, origin [x, y, yaw], negate, occupied_thresh,
free_thresh`` and ``mode`` (``trinary`` by default, ``scale`` or ``raw``).
Cell values follow ``nav_msgs/OccupancyGrid``: 0 free ... 100 impassable,
-1 unknown. Row 0 of :attr:`CostMap.cost` is the *bottom* of the image
(lowest y), as in OccupancyGrid data, so ``cost[j, i]`` is the cell at
column ``i`` from the left and row ``j`` from the bottom.

An optional ``geo:`` block gives the ``[lat, lon]`` of the image corners
``bottom_left, bottom_right, top_left, top_right``. Once the robot's local
frame is known (its origin is set), :meth:`CostMap.local_transform` fits the
map -> local east-north transform from those corners, once; after that a
point moves between the image and the robot's frame with a rotation and a
translation (thesis §3.3.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..fileio import ConfigError, YamlDoc, read_image, read_yaml
from .geodesy import GeodesyError, LocalFrame, check_lat_lon

FREE = 0
LETHAL = 100
UNKNOWN = -1

MODES = ("trinary", "scale", "raw")
#: a cell between 5 mm (finer than the robot's sensors place anything) and 10 m (coarser than any gap it
#: drives through); beyond these the planner's arithmetic overflows (1e-300) or means nothing (1e300)
MIN_RESOLUTION, MAX_RESOLUTION = 0.005, 10.0
#: the farthest a map's origin may be from its frame's zero (m): a UTM northing is under 10 000 km
MAX_ORIGIN = 1e7
CORNERS = ("bottom_left", "bottom_right", "top_left", "top_right")


class MapError(ConfigError):
    """A map file (YAML or image) that cannot be used, with file and field."""


@dataclass(frozen=True)
class GeoCorners:
    """The ``geo:`` block: WGS84 ``(lat, lon)`` of the four image corners, and the site's magnetic declination."""

    bottom_left: tuple[float, float]
    bottom_right: tuple[float, float]
    top_left: tuple[float, float]
    top_right: tuple[float, float]
    #: degrees east of true north (``geo.magnetic_declination``), for a compass; None when the map does not say
    magnetic_declination: float | None = None

    def as_dict(self) -> dict[str, tuple[float, float]]:
        return {name: getattr(self, name) for name in CORNERS}


@dataclass(frozen=True)
class Transform2D:
    """``p_local = R(theta) p_map + t``: a rigid transform between planar frames."""

    theta: float
    tx: float
    ty: float
    #: RMS distance (m) between the corners' GPS positions and the fitted image corners
    residual_m: float = 0.0
    #: image size / GPS size along the image's axes (1.0 = consistent)
    scale: float = 1.0

    def apply(self, x, y):
        c, s = math.cos(self.theta), math.sin(self.theta)
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        return c * x - s * y + self.tx, s * x + c * y + self.ty

    def inverse(self, x, y):
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx = np.asarray(x, float) - self.tx
        dy = np.asarray(y, float) - self.ty
        return c * dx + s * dy, -s * dx + c * dy

    def apply_heading(self, heading: float) -> float:
        return heading + self.theta

    def inverse_heading(self, heading: float) -> float:
        return heading - self.theta


@dataclass(frozen=True, eq=False)
class CostMap:
    """An occupancy/cost grid in its own ``map`` frame (map_server's origin)."""

    cost: np.ndarray  # int8, (height, width), row 0 = bottom
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # pose of cell (0, 0)'s lower-left corner
    geo: GeoCorners | None = None
    source: Path | None = None
    mode: str = "trinary"
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.25
    extra: dict = field(default_factory=dict)

    @property
    def height(self) -> int:
        return int(self.cost.shape[0])

    @property
    def width(self) -> int:
        return int(self.cost.shape[1])

    @property
    def size_m(self) -> tuple[float, float]:
        return self.width * self.resolution, self.height * self.resolution

    # Frames ----------------------------------------------------------------

    def _axes(self) -> tuple[float, float, float, float, float, float]:
        ox, oy, yaw = self.origin
        return ox, oy, math.cos(yaw), math.sin(yaw), yaw, self.resolution

    def world_to_grid(self, x, y):
        """Map-frame metres -> fractional grid coordinates (column, row from bottom)."""
        ox, oy, c, s, _, r = self._axes()
        dx = np.asarray(x, float) - ox
        dy = np.asarray(y, float) - oy
        return (c * dx + s * dy) / r, (-s * dx + c * dy) / r

    def world_to_cell(self, x, y):
        """Map-frame metres -> integer cell indices ``(i, j)`` (may be out of bounds)."""
        gx, gy = self.world_to_grid(x, y)
        return np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)

    def cell_to_world(self, i, j):
        """Cell indices -> map-frame metres of the cell's centre."""
        ox, oy, c, s, _, r = self._axes()
        gx = (np.asarray(i, float) + 0.5) * r
        gy = (np.asarray(j, float) + 0.5) * r
        return ox + c * gx - s * gy, oy + s * gx + c * gy

    def in_bounds(self, i, j):
        i = np.asarray(i)
        j = np.asarray(j)
        return (i >= 0) & (i < self.width) & (j >= 0) & (j < self.height)

    def value_at(self, x, y, outside: int = LETHAL):
        """Cell value at map-frame points; ``outside`` for points off the map."""
        i, j = self.world_to_cell(x, y)
        ok = self.in_bounds(i, j)
        out = np.full(np.shape(i), outside, dtype=np.int16)
        out[ok] = self.cost[j[ok], i[ok]]
        return out if out.ndim else int(out)

    def image_corners_map(self) -> dict[str, tuple[float, float]]:
        """The image's outer corners in map-frame metres."""
        ox, oy, c, s, _, _ = self._axes()
        w, h = self.size_m
        local = {"bottom_left": (0.0, 0.0), "bottom_right": (w, 0.0), "top_left": (0.0, h), "top_right": (w, h)}
        return {k: (ox + c * u - s * v, oy + s * u + c * v) for k, (u, v) in local.items()}

    def local_transform(self, frame: LocalFrame) -> Transform2D:
        """Fit the map-frame -> local-ENU transform from the geo corners (once per origin)."""
        if self.geo is None:
            raise MapError(self.source or "map", "has no geo: block, so it cannot be placed on GPS coordinates",
                           field_name="geo")
        return fit_corners(self.image_corners_map(), self.geo, frame)

    def with_cost(self, cost: np.ndarray) -> "CostMap":
        """The same map with another grid of the same shape (an inflated copy, say)."""
        if cost.shape != self.cost.shape:
            raise ValueError(f"cost grid shape {cost.shape} differs from the map's {self.cost.shape}")
        return CostMap(cost, self.resolution, self.origin, self.geo, self.source, self.mode, self.negate,
                       self.occupied_thresh, self.free_thresh, self.extra)


def fit_corners(map_corners: dict[str, tuple[float, float]], geo: GeoCorners, frame: LocalFrame) -> Transform2D:
    """Least-squares rigid transform (rotation + translation) from map corners to ENU."""
    src = np.array([map_corners[k] for k in CORNERS], dtype=float)
    dst = np.array([frame.to_xy(*geo.as_dict()[k]) for k in CORNERS], dtype=float)
    sc, dc = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - sc, dst - dc
    h = a.T @ b
    theta = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    t = dc - rot @ sc
    fitted = src @ rot.T + t
    residual = float(np.sqrt(np.mean(np.sum((fitted - dst) ** 2, axis=1))))
    scale = float(np.sqrt(np.sum(a**2) / max(np.sum(b**2), 1e-12)))
    return Transform2D(theta, float(t[0]), float(t[1]), residual, scale)


# Loading --------------------------------------------------------------------


#: the largest map the planner and the simulator take: their tables hold ~55 bytes a cell (measured on the
#: 1500 x 1500 competition field: 120 MB), so 10 million cells - 630 x 630 m at 0.2 m - are ~550 MB, half the
#: robot's 1 GB Raspberry Pi; a side of 10000 cells is 2 km at 0.2 m (longer ones stall the roadmap's search)
MAX_MAP_CELLS = 10_000_000
MAX_MAP_SIDE = 10_000
MAP_LIMIT_WHY = ("the planner's tables take ~55 bytes a cell, and the robot's Raspberry Pi has 1 GB; "
                 "crop the map to the course, or use a coarser resolution")


def read_map_image(path: Path, what: str = "map image", colour: bool | None = None) -> np.ndarray:
    """A map image (or a layer beside it) decoded, refused before decoding when too large for the planner."""
    return read_image(path, what, colour=colour, max_side=MAX_MAP_SIDE, max_pixels=MAX_MAP_CELLS,
                      why=MAP_LIMIT_WHY)


def _read_image(path: Path, doc: YamlDoc) -> np.ndarray:
    try:
        img = read_map_image(path, f"image {str(path)!r}")
    except ConfigError as exc:
        if not path.exists() and not path.is_symlink():
            raise MapError(doc.path, f"image {str(path)!r} does not exist", field_name="image",
                           line=doc.line_of("image")) from None
        raise MapError(doc.path, exc.detail, field_name="image", line=doc.line_of("image")) from None
    if img.dtype == np.uint16:
        img = (img.astype(np.float64) / 257.0).round().astype(np.uint8)
    elif img.dtype != np.uint8:
        raise MapError(doc.path, f"image {str(path)!r} has {img.dtype} pixels; use 8- or 16-bit",
                       field_name="image", line=doc.line_of("image"))
    return img


def occupancy_from_image(img: np.ndarray, mode: str, negate: bool, occupied_thresh: float,
                         free_thresh: float) -> np.ndarray:
    """Pixel values -> OccupancyGrid values, exactly as Nav2's ``map_io`` does.

    ``img`` is as OpenCV reads it (gray, BGR or BGRA, top row first); the
    result has row 0 at the bottom.

    The arithmetic runs on a table of the channel sums, not on the pixels:
    a pixel's channels sum to an integer of at most 4 x 255, and each sum
    always gives the same value, so the image never has float64 copies (a
    1500 x 1500 map had 60 MB of them).
    """
    alpha = None
    if img.ndim == 2:
        channels = [img]
    else:
        channels = [img[:, :, k] for k in range(3)]
        if img.shape[2] == 4:
            alpha = img[:, :, 3]
    if mode == "trinary" and alpha is not None:
        # Nav2 averages opacity in with the colour channels in trinary mode.
        channels.append(alpha)
    total = channels[0].astype(np.uint16)
    for channel in channels[1:]:
        total += channel
    shade = np.arange(len(channels) * 255 + 1, dtype=np.float64) / (len(channels) * 255.0)
    occ = shade if negate else 1.0 - shade
    table = np.empty(shade.shape, dtype=np.int8)
    if mode == "raw":
        v = np.round(shade * 255.0)
        table[:] = np.where((v >= 0) & (v <= 100), v, UNKNOWN).astype(np.int8)
    else:
        table[:] = UNKNOWN
        free = occ < free_thresh
        occupied = occ > occupied_thresh
        table[free] = FREE
        table[occupied] = LETHAL
        if mode == "scale":
            mid = ~free & ~occupied
            scaled = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
            table[mid] = scaled[mid].astype(np.int8)
    out = table[total]
    if mode == "scale" and alpha is not None:
        out[alpha != 255] = UNKNOWN
    return np.ascontiguousarray(out[::-1])


def _read_geo(doc: YamlDoc) -> GeoCorners | None:
    geo = doc.get("geo")
    if geo is None:
        return None
    if not isinstance(geo, dict):
        raise doc.error("geo", "must be a mapping with bottom_left, bottom_right, top_left, top_right")
    corners = {}
    for name in CORNERS:
        lat, lon = doc.numbers(f"geo.{name}", 2)
        try:
            check_lat_lon(lat, lon)
        except GeodesyError as exc:
            raise doc.error(f"geo.{name}", str(exc)) from None
        corners[name] = (lat, lon)
    declination = None
    if "magnetic_declination" in geo:
        declination = doc.number("geo.magnetic_declination", minimum=-180.0, maximum=180.0)
    unknown = sorted(set(geo) - set(CORNERS) - {"magnetic_declination"})
    if unknown:
        raise doc.error(f"geo.{unknown[0]}", f"unknown corner (expected {', '.join(CORNERS)}, and optionally "
                                             "magnetic_declination)")
    return GeoCorners(**corners, magnetic_declination=declination)


def load_map(yaml_path: str | Path, *, corner_tolerance: float = 0.02) -> CostMap:
    """Load ``map.yaml`` and its image; raise :class:`MapError` naming file and field.

    With a ``geo:`` block the corners are checked against the image: they
    must form a rectangle of the image's size (within ``corner_tolerance``,
    a fraction of the map's diagonal) - otherwise the planner's map and the
    world would disagree.
    """
    try:
        doc = read_yaml(yaml_path, "map file")
    except ConfigError as exc:
        raise MapError(exc.path, exc.detail, line=exc.line) from None
    try:
        image_name = doc.text("image")
        resolution = doc.number("resolution", positive=True, minimum=MIN_RESOLUTION, maximum=MAX_RESOLUTION)
        origin = doc.numbers("origin", 3)
        if max(abs(origin[0]), abs(origin[1])) > MAX_ORIGIN or abs(origin[2]) > math.tau:
            raise doc.error("origin", f"must be [x, y, yaw] with x and y within {MAX_ORIGIN:g} m (a UTM northing "
                                      f"fits) and the yaw within -2 pi .. 2 pi radians, got {list(origin)}")
        negate = doc.boolean("negate", False)
        occupied = doc.number("occupied_thresh", 0.65, minimum=0.0, maximum=1.0)
        free = doc.number("free_thresh", 0.25, minimum=0.0, maximum=1.0)
        mode = doc.get("mode", "trinary")
        if mode not in MODES:
            raise doc.error("mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
        if not free < occupied:
            raise doc.error("free_thresh", f"must be below occupied_thresh ({free} >= {occupied})")
        geo = _read_geo(doc)
    except ConfigError as exc:
        raise MapError(exc.path, exc.detail, field_name=exc.field_name, line=exc.line) from None
    image_path = Path(image_name)
    if not image_path.is_absolute():
        image_path = doc.path.parent / image_path
    img = _read_image(image_path, doc)
    cost = occupancy_from_image(img, mode, negate, occupied, free)
    known = {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode", "geo"}
    extra = {k: v for k, v in doc.data.items() if k not in known}
    cmap = CostMap(cost, resolution, origin, geo, doc.path, mode, negate, occupied, free, extra)
    if geo is not None:
        _check_corners(cmap, doc, corner_tolerance)
    return cmap


def _check_corners(cmap: CostMap, doc: YamlDoc, tolerance: float) -> None:
    frame = LocalFrame(*cmap.geo.bottom_left)  # type: ignore[union-attr]
    fit = cmap.local_transform(frame)
    w, h = cmap.size_m
    diagonal = math.hypot(w, h)
    if fit.residual_m > tolerance * diagonal:
        raise MapError(
            doc.path,
            f"the four corners do not form the image's rectangle: they are {fit.residual_m:.1f} m (RMS) "
            f"from a {w:.1f} x {h:.1f} m rectangle; check each corner's [lat, lon] and the resolution",
            field_name="geo", line=doc.line_of("geo"),
        )
    if abs(fit.scale - 1.0) > tolerance:
        raise MapError(
            doc.path,
            f"the image ({cmap.width} x {cmap.height} px at {cmap.resolution} m/px) is {fit.scale:.3f} times "
            "the size of the area its corners cover; fix resolution or the corners",
            field_name="resolution", line=doc.line_of("resolution"),
        )
