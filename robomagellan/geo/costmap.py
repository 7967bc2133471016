"""Georeferenced cost maps in the ROS map_server format.

``map.yaml`` + an image, read as Nav2's ``map_io`` reads it today (Nav2
Jazzy, 2025: :data:`NAV2_VERSION`): ``image, resolution, origin [x, y,
yaw], negate, occupied_thresh, free_thresh`` (all required) and ``mode``
(``trinary`` by default, ``scale`` or ``raw``, in any case); colour by
luminance, alpha < 255 unknown, inclusive thresholds, a PGM's maxval
rescaled (:func:`occupancy_from_image`). One check Nav2 does not make:
``free_thresh`` must be below ``occupied_thresh`` (Nav2 would read such a
map with every grey both free and occupied).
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
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..fileio import (
    MAX_IMAGE_BYTES,
    ConfigError,
    YamlDoc,
    check_image_size,
    decode_image,
    image_header,
    read_bytes,
    read_image,
    read_yaml,
)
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


#: the Nav2 release whose ``map_io`` this loader follows, pixel for pixel
NAV2_VERSION = "Jazzy (2025: map_io reading images in one pass, luminance and alpha as below)"
#: the netpbm magic numbers read here (grey PGM), so that a maxval below 255 is rescaled as Nav2 does
_PGM_MAGIC = (b"P2", b"P5")
_NETPBM_TOKEN = re.compile(rb"\s*(?:#[^\n]*\n\s*)*(\S+)")


def _read_pgm(path: Path, data: bytes, doc: YamlDoc) -> np.ndarray:
    """A grey PGM (P5 binary, P2 text) as 8-bit pixels, its maxval rescaled to 255.

    OpenCV returns a P5 of maxval 15 as values 0..15 (a black map) and only a
    P2 rescaled; Nav2's image library rescales every maxval, so this reader does.
    """

    def bad(problem: str) -> MapError:
        return MapError(doc.path, f"image {str(path)!r} is not a valid PGM: {problem}", field_name="image",
                        line=doc.line_of("image"))

    tokens, at = [], 0
    for _ in range(4):  # magic, width, height, maxval
        m = _NETPBM_TOKEN.match(data, at)
        if m is None:
            raise bad("its header is cut short")
        tokens.append(m.group(1))
        at = m.end()
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise bad("its width, height and maxval must be whole numbers") from None
    if width < 1 or height < 1 or not 1 <= maxval <= 65535:
        raise bad(f"width {width}, height {height}, maxval {maxval} (1 to 65535)")
    count = width * height
    if tokens[0] == b"P5":
        body = data[at + 1:]  # one whitespace byte ends the header
        depth = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        if len(body) < count * depth.itemsize:
            raise bad(f"{len(body)} bytes of pixels for {width} x {height}")
        values = np.frombuffer(body, depth, count).astype(np.uint32)
    else:
        try:
            values = np.array(data[at:].split()[:count], dtype=np.uint32)
        except ValueError:
            raise bad("a pixel is not a whole number") from None
        if values.size < count:
            raise bad(f"{values.size} pixels for {width} x {height}")
    if values.max(initial=0) > maxval:
        raise bad(f"a pixel is {int(values.max())}, above its maxval {maxval}")
    if maxval != 255:
        values = (values * 255 + maxval // 2) // maxval  # to 0..255, rounded
    return values.astype(np.uint8).reshape(height, width)


def _read_image(path: Path, doc: YamlDoc) -> np.ndarray:
    what = f"image {str(path)!r}"
    if not os.path.lexists(path):
        raise MapError(doc.path, f"{what} does not exist", field_name="image", line=doc.line_of("image"))
    try:
        data = read_bytes(path, what, MAX_IMAGE_BYTES)
        header = image_header(data)
        pgm = data[:2] in _PGM_MAGIC
        if pgm and (header is None or min(header.width, header.height) < 1):
            return _read_pgm(path, data, doc)  # its header broken: the PGM reader says how
        check_image_size(header, path, what, max_side=MAX_MAP_SIDE, max_pixels=MAX_MAP_CELLS, why=MAP_LIMIT_WHY)
        if pgm:
            return _read_pgm(path, data, doc)
        img = decode_image(data, header, path, what)
    except MapError:
        raise
    except ConfigError as exc:
        raise MapError(doc.path, exc.detail, field_name="image", line=doc.line_of("image")) from None
    if img.dtype == np.uint16:
        img = (img.astype(np.float64) / 257.0).round().astype(np.uint8)
    elif img.dtype != np.uint8:
        raise MapError(doc.path, f"image {str(path)!r} has {img.dtype} pixels; use 8- or 16-bit",
                       field_name="image", line=doc.line_of("image"))
    return img


def luminance(img: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """8-bit grey (Rec. 601 luma: 0.299 R + 0.587 G + 0.114 B, rounded) and the alpha channel, if any.

    ``img`` is as OpenCV reads it: grey, BGR or BGRA. Nav2 converts a colour
    map to grey by luminance (its image library's grayscale), not by the
    mean of the channels: pure green is a light grey (150), not a dark one (85).
    """
    import cv2

    if img.ndim == 2:
        return img, None
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY), img[:, :, 3]
    return cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2GRAY), None


def occupancy_table(mode: str, negate: bool, occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """OccupancyGrid value of each grey level 0..255 (int8), by Nav2 map_io's rules.

    ``occ`` = how occupied a grey is: ``(255 - g) / 255`` (``g / 255`` with
    negate). trinary: ``occ >= occupied_thresh`` is 100, ``occ <= free_thresh``
    is 0, between is unknown (-1); scale: the same ends, between them
    ``(occ - free) / (occupied - free) x 100`` rounded half up; raw: the grey
    itself when 0..100, else unknown. The thresholds are inclusive: a grey
    exactly on one takes its side (with 0.196, grey 205 - map_saver's unknown
    - is 0.19608, above it: unknown).
    """
    grey = np.arange(256, dtype=np.float64)
    if mode == "raw":
        return np.where(grey <= 100, grey, UNKNOWN).astype(np.int8)
    occ = grey / 255.0 if negate else (255.0 - grey) / 255.0
    table = np.full(256, UNKNOWN, dtype=np.int8)
    if mode == "scale":
        between = np.floor((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0 + 0.5)
        table[:] = np.clip(between, 0, 100).astype(np.int8)
    table[occ >= occupied_thresh] = LETHAL
    table[occ <= free_thresh] = FREE
    return table


def occupancy_from_image(img: np.ndarray, mode: str, negate: bool, occupied_thresh: float,
                         free_thresh: float) -> np.ndarray:
    """Pixel values -> OccupancyGrid values, as Nav2's ``map_io`` reads them (:data:`NAV2_VERSION`).

    ``img`` is as OpenCV reads it (grey, BGR or BGRA, top row first); the
    result has row 0 at the bottom. Colour is read by :func:`luminance`; in
    trinary and scale modes a pixel that is not fully opaque (alpha < 255) is
    unknown, whatever its colour (raw mode reads the grey alone). The grey
    levels go through a 256-entry table (:func:`occupancy_table`), so a large
    map never has float copies of its pixels.
    """
    grey, alpha = luminance(img)
    out = occupancy_table(mode, negate, occupied_thresh, free_thresh)[grey]
    if alpha is not None and mode != "raw":
        out[alpha < 255] = UNKNOWN
    return np.ascontiguousarray(out[::-1])


def _read_negate(doc: YamlDoc) -> bool:
    """``negate``: true/false, or a whole number - any non-zero one is true, as Nav2 reads it."""
    value = doc.require("negate")
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value != 0
    raise doc.error("negate", f"must be 0 or 1 (or true/false), got {value!r}")


def _read_mode(doc: YamlDoc) -> str:
    """``mode``: trinary (the default), scale or raw, in any case (Nav2 lowers it)."""
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in MODES:
        raise doc.error("mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    return mode.lower()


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
        # Nav2 requires these three: a map without them is refused, not given defaults
        negate = _read_negate(doc)
        occupied = doc.number("occupied_thresh", minimum=0.0, maximum=1.0)
        free = doc.number("free_thresh", minimum=0.0, maximum=1.0)
        mode = _read_mode(doc)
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
