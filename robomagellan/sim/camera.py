"""The simulated camera: a fast software renderer of what the robot's camera sees.

It draws sky and ground, the site's obstacles as shaded vertical walls of
their true height and colour, and, on top, the things that move or are
thin - cones (orange, shaded, optionally with a white collar), people,
banners - with their shadows, under a configurable light. The picture is
good enough that finding the cone needs a real colour-and-shape detector:
there are orange things that are not cones (a bin, a construction fence, a
shirt, a sign), the light changes hue and brightness, and there is sensor
noise.

How it is fast (about half a millisecond per 320 x 240 frame): walls are
found by casting one ray per pair of image columns, all sampled at once
against the occupancy grid with ``cv2.remap`` (dense near the camera,
sparser far away against a slightly fattened grid), then refined by a
second, finer sampling; which wall a hit shows and how lit its face is
come from tables computed tile by tile where rays land
(:mod:`robomagellan.sim.wall_field`), not over the whole site at start-up;
sky and ground are a precomputed background, and the sensor noise a few
precomputed patterns (both kept on disk between runs,
:mod:`robomagellan.storage.arrays`); sprites are a handful of OpenCV convex
polygons drawn far to near, tested against the walls' per-column depth.

Limits: one wall per column (a tall building behind a fence is hidden by
the fence), no ground texture from the map, no occlusion between sprites
other than drawing order.

Camera model (:class:`CameraModel`): a pinhole camera whose optical axis is
level, with the principal point shifted up by ``f tan(pitch)``; a pitched
camera is thus rendered as a y-shear, which keeps vertical edges vertical
(within 1.5 % of a true pitch rotation for pitches up to 10 degrees). Row
``v`` of a ground point at forward distance ``d`` is ``cy + f h / d``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .course import BannerSpec, ConeShape, Course, Lighting, ObstacleSpec
from ..geo.planar import body_to_world
from ..robot.profile import CameraSpec
from ..storage import arrays as stored_arrays
from .camera_effects import glare, motion_blur
from .wall_field import WallField

NEAR = 0.05  # m: nothing closer than this to the lens is drawn
MAX_RANGE = 120.0  # m: walls beyond this are not drawn (lost in the haze)
#: How every column's ray is sampled, in cells: (up to distance, spacing, how many cells the
#: grid is dilated by for those samples). Wider spacing far away, against a fattened grid, so
#: thin walls are not stepped over; the fattening is under a pixel at those distances.
SAMPLING = ((50.0, 0.5, 0), (150.0, 1.0, 1), (300.0, 2.0, 1), (math.inf, 4.0, 2))
REFINE = 16  # each hit is refined by this many samples between its last free and first blocked one
CONE_ORANGE = (250, 90, 10)  # sRGB of traffic-cone orange in daylight
SKIN = (200, 160, 130)
_SQUARE3 = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics and mounting of the simulated camera (the projection every pixel obeys)."""

    width: int
    height: int
    hfov: float
    cam_height: float
    pitch: float
    mount_x: float
    mount_y: float

    @classmethod
    def from_spec(cls, spec: CameraSpec) -> "CameraModel":
        return cls(spec.width, spec.height_px, spec.hfov, spec.height, spec.pitch, spec.mount.x, spec.mount.y)

    # Cached: the renderer reads them for every point it projects (the model is frozen).
    @functools.cached_property
    def f(self) -> float:
        return (self.width / 2.0) / math.tan(self.hfov / 2.0)

    @functools.cached_property
    def cx(self) -> float:
        return self.width / 2.0

    @functools.cached_property
    def cy(self) -> float:
        return self.height / 2.0 - self.f * math.tan(self.pitch)

    def project(self, forward: float, left: float, up: float) -> tuple[float, float]:
        """Camera-frame point (metres; up from the ground) -> pixel (u right, v down)."""
        return self.cx - self.f * left / forward, self.cy + self.f * (self.cam_height - up) / forward

    def column_bearings(self) -> np.ndarray:
        """Bearing (radians, positive left) of each pixel column's centre."""
        u = np.arange(self.width, dtype=np.float64) + 0.5
        return np.arctan((self.cx - u) / self.f)

    def bearing_of(self, u: float) -> float:
        return math.atan((self.cx - u) / self.f)

    def ground_distance(self, v: float) -> float:
        """Forward distance of the ground point seen at row ``v`` (inf at or above the horizon)."""
        return self.f * self.cam_height / (v - self.cy) if v > self.cy else math.inf


@dataclass(frozen=True)
class ConeInView:
    """Ground truth about one cone for one frame: where it is and whether it can be seen."""

    name: str
    bearing: float  # radians, positive left, from the camera to the cone's axis
    distance: float  # metres along the ground from the camera to the cone's axis
    visible: bool  # some of it is in the image and not hidden behind a wall or a person
    visible_fraction: float  # share of its silhouette's columns inside the image and unoccluded
    bbox: tuple[int, int, int, int] | None  # u0, v0, u1, v1 (inclusive, clipped), None if off-image
    knocked_over: bool = False


@dataclass(frozen=True)
class DistractorInView:
    name: str
    kind: str  # "obstacle", "person", "banner"
    bbox: tuple[int, int, int, int]


@dataclass(frozen=True)
class FrameTruth:
    """What was in view when a frame was rendered."""

    stamp: float
    camera_pose: tuple[float, float, float]  # world x, y, yaw
    cones: tuple[ConeInView, ...]
    orange_things: tuple[DistractorInView, ...] = ()


@dataclass
class Sprite:
    """Something drawn over the walls, at ``depth`` metres."""

    depth: float
    kind: str  # cone / person / banner
    name: str
    data: dict = field(default_factory=dict)


def color_temperature_gains(kelvin: float) -> np.ndarray:
    """RGB multipliers of a light of that colour temperature, relative to 6500 K daylight.

    Tanner Helland's fit of the Planckian locus in sRGB, normalised so
    6500 K gives (1, 1, 1).
    """

    def rgb(k: float) -> np.ndarray:
        t = k / 100.0
        r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
        g = 99.4708025861 * math.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
        b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307)
        return np.clip(np.array([r, g, b]), 1.0, 255.0)

    return rgb(kelvin) / rgb(6500.0)


#: the noise patterns are fixed (which one a frame gets is seeded by the run)
_NOISE_SEED = 12345
#: precomputed sensor-noise patterns a renderer picks one of per frame
NOISE_PATTERNS = 6


def noise_patterns(shape: tuple[int, int, int], sigma: float, count: int) -> np.ndarray:
    """``count`` sensor-noise patterns of normal noise, split into their positive and negative parts.

    count x 2 x shape, uint8: the pattern is added to a frame, the second
    part subtracted (saturating, like a sensor).
    """
    out = np.empty((count, 2) + tuple(shape), np.uint8)
    gen = np.random.default_rng(_NOISE_SEED)
    for i in range(count):
        n = gen.normal(0.0, sigma, shape)
        out[i, 0] = np.clip(n, 0, 255).astype(np.uint8)
        out[i, 1] = np.clip(-n, 0, 255).astype(np.uint8)
    return out


@functools.lru_cache(maxsize=256)  # every renderer of a course (and the course check) asks for the same outlines
def obstacle_outline(o: ObstacleSpec) -> np.ndarray:
    """An obstacle's footprint as a polygon in the world (N x 2, metres): a box's corners, a cylinder's 24-gon.

    Read-only: the cache hands the same array to every caller, so none may change it (copy it to).
    """
    c, s = math.cos(o.theta), math.sin(o.theta)
    if o.shape == "cylinder":
        a = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        outline = np.stack([o.place.x + o.length / 2 * np.cos(a), o.place.y + o.length / 2 * np.sin(a)], axis=1)
    else:
        hl, hw = o.length / 2, o.width / 2
        outline = np.array([body_to_world(o.place.x, o.place.y, c, s, u, v)
                            for u, v in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))])
    outline.flags.writeable = False
    return outline


def _background(m: CameraModel, gain: np.ndarray) -> np.ndarray:
    """The frame before anything is drawn: a sky gradient above the horizon, textured grass below, lit by ``gain``."""
    img = np.zeros((m.height, m.width, 3), np.float32)
    rows = np.arange(m.height, dtype=np.float32)
    horizon = m.cy
    sky_top, sky_low = np.array([70.0, 120.0, 200.0]), np.array([190.0, 210.0, 230.0])
    t = np.clip((horizon - rows) / max(horizon, 1.0), 0.0, 1.0)[:, None]
    sky = sky_low * (1 - t) + sky_top * t
    grass_far, grass_near = np.array([120.0, 140.0, 100.0]), np.array([80.0, 120.0, 55.0])
    g = np.clip((rows - horizon) / max(m.height - horizon, 1.0), 0.0, 1.0)[:, None] ** 0.5
    ground = grass_far * (1 - g) + grass_near * g
    above = (rows < horizon)[:, None]
    img[:] = np.where(above, sky, ground)[:, None, :]
    texture = np.random.default_rng(7).normal(0.0, 9.0, (m.height, m.width, 1)).astype(np.float32)
    texture = cv2.GaussianBlur(texture, (3, 3), 0)[:, :, None]
    img += np.where(above[:, :, None], 0.0, texture)
    img *= gain
    return np.clip(img, 0, 255).astype(np.uint8)


def is_orange(rgb: tuple[int, int, int]) -> bool:
    r, g, b = rgb
    hsv = cv2.cvtColor(np.uint8([[[r, g, b]]]), cv2.COLOR_RGB2HSV)[0, 0]
    return 5 <= int(hsv[0]) <= 22 and hsv[1] > 150 and hsv[2] > 120


class CameraRenderer:
    """Renders frames of one course for one camera. Build once per run; ``render`` per frame."""

    def __init__(self, course: Course, spec: CameraSpec, lighting: Lighting | None = None,
                 rng: np.random.Generator | None = None, noise: float = 4.0, ray_stride: int = 2) -> None:
        self.course = course
        self.model = CameraModel.from_spec(spec)
        site = course.site
        cm = site.costmap
        self._res = cm.resolution
        self._ox, self._oy, self._oyaw = cm.origin
        self._inv_res = 1.0 / cm.resolution
        heights, colors, lethal = site.heights_dm, site.colors, site.lethal  # decimetres, RGB, impassable
        if course.obstacles:  # drawn into copies: the site is shared
            heights, colors, lethal = heights.copy(), colors.copy(), lethal.copy()
            for obstacle in course.obstacles:
                self._rasterise(obstacle, lethal, heights, colors)
        h, w = lethal.shape
        self._gw, self._gh = w, h
        # Sample codes: 3 = impassable, 2 = within one cell of it, 1 = within two cells, 0 = free
        # (each dilation holds the next: their sum; two 3 x 3 dilations are the 5 x 5 one).
        blocked8 = lethal.view(np.uint8)
        near = cv2.dilate(blocked8, _SQUARE3)
        code = cv2.dilate(near, _SQUARE3)
        cv2.add(code, near, dst=code)
        cv2.add(code, blocked8, dst=code)
        del near
        self._code = code
        self._code_flat = code.ravel()
        self._lethal = lethal
        self._walls: WallField | None = None  # made by the first _light (it needs the sun)
        self._heights = heights.ravel()
        self._colors = colors.reshape(-1, 3)
        self._radii, self._thresholds = self._sample_radii(self._res)
        self._cone_shapes: dict = {}  # corner tables of the cone's strips, by shape (see _cone_shape)
        self._radii_before = np.concatenate([np.zeros(1, np.float32), self._radii[:-1]])  # 0 before the first
        self._refine_steps = (np.arange(1, REFINE + 1, dtype=np.float32) / REFINE)
        # One wall ray per ``ray_stride`` columns, through the middle of each group of columns.
        if ray_stride not in (1, 2, 4) or self.model.width % ray_stride:
            raise ValueError(f"ray_stride must be 1, 2 or 4 and divide the image width, got {ray_stride!r}")
        self._stride = ray_stride
        u = np.arange(0, self.model.width, ray_stride, dtype=np.float64) + ray_stride / 2.0
        self._bearings = np.arctan((self.model.cx - u) / self.model.f)
        self._cos_b = np.cos(self.model.column_bearings())
        self._px = (np.cos(self._bearings)[:, None] * self._radii[None, :]).astype(np.float32)
        self._py = (np.sin(self._bearings)[:, None] * self._radii[None, :]).astype(np.float32)
        hh, ww = self.model.height, self.model.width
        self._rows16 = np.arange(hh, dtype=np.int16)[:, None]
        self._top = np.empty(ww, np.int16)
        self._span = np.empty(ww, np.uint16)
        self._col_rgb = np.empty((ww, 3), np.uint8)
        self._offset = np.empty((hh, ww), np.int16)
        self._mask = np.empty((hh, ww), bool)
        self._fill = np.empty((hh, ww, 3), np.uint8)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._noise = self._noise_frames(noise)
        self.orange_obstacles = tuple(o for o in course.obstacles if is_orange(o.color))
        self._light(lighting or course.lighting)

    # Set-up --------------------------------------------------------------------

    @staticmethod
    def _sample_radii(resolution: float) -> tuple[np.ndarray, np.ndarray]:
        """Distances (cells) at which every column's ray is sampled, and the code each must reach to hit."""
        end = MAX_RANGE / resolution
        radii, codes, start = [], [], 0.25
        for until, spacing, dilation in SAMPLING:
            r = np.arange(start, min(until, end), spacing)
            radii.append(r)
            codes.append(np.full(len(r), 3 - dilation, np.uint8))
            start = min(until, end)
            if start >= end:
                break
        return np.concatenate(radii).astype(np.float32), np.concatenate(codes)[None, :]

    def _rasterise(self, o: ObstacleSpec, lethal, heights, colors) -> None:
        pts = obstacle_outline(o)
        gx, gy = self.course.site.costmap.world_to_grid(pts[:, 0], pts[:, 1])
        poly = np.round(np.stack([gx, gy], axis=1) * 8).astype(np.int32)
        # Filled in a window around the polygon, not over the whole grid: a whole-cell shift
        # (8 in fixed point) moves every pixel it covers by exactly one cell.
        h, w = lethal.shape
        x0, y0 = max(int(poly[:, 0].min()) // 8 - 1, 0), max(int(poly[:, 1].min()) // 8 - 1, 0)
        x1, y1 = min(int(poly[:, 0].max()) // 8 + 2, w), min(int(poly[:, 1].max()) // 8 + 2, h)
        window = (slice(y0, max(y1, y0)), slice(x0, max(x1, x0)))
        mask = np.zeros((window[0].stop - y0, window[1].stop - x0), np.uint8)
        if mask.size:
            cv2.fillPoly(mask, [poly - np.array([x0 * 8, y0 * 8], np.int32)], 1, cv2.LINE_8, 3)
        if not mask.any():  # thinner than a cell: mark the cell under its centre
            i, j = self.course.site.costmap.world_to_cell(o.place.x, o.place.y)
            window = (slice(int(j), int(j) + 1), slice(int(i), int(i) + 1))
            mask = np.ones((1, 1), np.uint8)
        m = mask.astype(bool)
        lethal[window][m] = True
        heights[window][m] = min(255, int(round(o.height * 10)))
        colors[window][m] = o.color

    def _noise_frames(self, sigma: float, count: int = NOISE_PATTERNS) -> list[tuple[np.ndarray, np.ndarray]]:
        """A few precomputed sensor-noise patterns (positive part, negative part), kept on disk between runs."""
        shape = (self.model.height, self.model.width, 3)
        stack = stored_arrays.load_or_build("camera-noise", (shape, float(sigma), count, _NOISE_SEED),
                                         lambda: noise_patterns(shape, sigma, count))
        return [(stack[i, 0], stack[i, 1]) for i in range(count)]

    def set_lighting(self, lighting: Lighting) -> None:
        """Change the light (brightness, colour temperature, sun, shadows) from the next frame."""
        self._light(lighting)

    def _light(self, lighting: Lighting) -> None:
        self.lighting = lighting
        self._gain = color_temperature_gains(lighting.color_temperature) * lighting.brightness
        self._gain_tuple = tuple(float(g) for g in self._gain)
        az = math.radians(lighting.sun_azimuth)
        # Direction *toward* the sun in the east-north frame, then in the world frame.
        to_enu = self.course.site.to_enu.theta
        east, north = math.sin(az), math.cos(az)
        c, s = math.cos(-to_enu), math.sin(-to_enu)
        self._sun = np.array([c * east - s * north, s * east + c * north])
        self._sun_elev = math.radians(lighting.sun_elevation)
        self._background = self._draw_background()
        # The walls' faces: lit by the sun along the distance field's gradient.
        sun, k = (float(self._sun[0]), float(self._sun[1])), 0.45 * math.cos(self._sun_elev * 0.5)
        if self._walls is None:
            self._walls = WallField(self._lethal, sun, k)
        else:
            self._walls.set_light(sun, k)
        self._haze = np.array([200.0, 212.0, 225.0]) * self._gain

    def _draw_background(self) -> np.ndarray:
        """Sky and grass under the current light (kept on disk: a function of the camera and the light alone)."""
        m = self.model
        key = (m.height, m.width, float(m.cy), tuple(float(g) for g in self._gain))
        return stored_arrays.load_or_build("camera-background", key, lambda: _background(m, self._gain))


    # Rendering ---------------------------------------------------------------

    def camera_pose(self, robot_pose: tuple[float, float, float]) -> tuple[float, float, float]:
        x, y, th = robot_pose
        c, s = math.cos(th), math.sin(th)
        m = self.model
        return x + c * m.mount_x - s * m.mount_y, y + s * m.mount_x + c * m.mount_y, th

    def cast_columns(self, cam: tuple[float, float, float]):
        """Per image column: distance (m) to the first wall (inf if none), its cell (-1), the ray's direction.

        Every column's ray is sampled at once with ``cv2.remap`` (a fixed cost,
        whatever the scene), then each hit is refined between its last free
        and first blocked sample, with a second remap.
        """
        x, y, yaw = cam
        inv = self._inv_res
        c0, s0 = math.cos(self._oyaw), math.sin(self._oyaw)
        gx0 = (c0 * (x - self._ox) + s0 * (y - self._oy)) * inv
        gy0 = (-s0 * (x - self._ox) + c0 * (y - self._oy)) * inv
        a = yaw - self._oyaw
        c, s = math.cos(a), math.sin(a)
        # remap samples pixel centres at integer coordinates; cell i spans [i, i + 1).
        map_x = cv2.addWeighted(self._px, c, self._py, -s, gx0 - 0.5)
        map_y = cv2.addWeighted(self._px, s, self._py, c, gy0 - 0.5)
        samples = cv2.remap(self._code, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=0)
        hits = samples >= self._thresholds
        k = np.argmax(hits, axis=1)
        cols = np.arange(len(k))
        has = hits[cols, k]
        ang = a + self._bearings
        dx, dy = np.cos(ang), np.sin(ang)
        distance = np.full(len(k), np.inf)
        cells = np.full(len(k), -1, np.int64)
        if has.any():
            # Refine each hit: REFINE more samples between the last free sample and the first blocked one,
            # again in one remap; the first blocked of those is the wall's face (to 1/32 cell near by).
            idx = np.nonzero(has)[0]
            kk = k[idx]
            hi = self._radii[kk]
            lo = self._radii_before[kk]
            t = lo[:, None] + (hi - lo)[:, None] * self._refine_steps[None, :]
            ddx, ddy = dx[idx].astype(np.float32)[:, None], dy[idx].astype(np.float32)[:, None]
            fine = cv2.remap(self._code, t * ddx + np.float32(gx0 - 0.5), t * ddy + np.float32(gy0 - 0.5),
                             cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            first = np.argmax(fine >= self._thresholds[0, kk][:, None], axis=1)
            d = t[np.arange(len(idx)), first].astype(np.float64)
            distance[idx] = d * self._res
            cells[idx] = self._walls.nearest(self._flat(gx0 + d * dx[idx], gy0 + d * dy[idx]))
        return distance, cells, dx, dy

    def _flat(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """Flat cell index of grid coordinates inside the grid.

        Points between the camera and a hit are inside the map (it is convex
        and both ends are in it), so no clamping is needed; ``take(...,
        mode="clip")`` guards the one exception, a camera poking past the edge.
        """
        return gy.astype(np.int64) * self._gw + gx.astype(np.int64)

    def _wall_shading(self, cells: np.ndarray, distance: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Per column RGB of the wall: its colour, lit by the sun on the face's normal, hazy with distance."""
        base = self._colors[cells].astype(np.float64)
        # The face's lighting, read one cell in front of the hit, along the ray.
        gw = self._gw
        front = (cells // gw - np.round(dy).astype(np.int64)) * gw + cells % gw - np.round(dx).astype(np.int64)
        shade = self._walls.shade(front)[:, None] * (1.0 / 255.0)
        rgb = base * shade * self._gain
        haze = (1.0 - np.exp(-distance / 250.0))[:, None]
        return rgb * (1.0 - haze) + self._haze * haze

    def render(self, robot_pose: tuple[float, float, float], cones, movers, stamp: float = 0.0,
               yaw_rate: float = 0.0, noise_pattern: int | None = None):
        """One frame (H x W x 3 uint8 RGB) and the truth about the cones in it.

        ``cones`` are :class:`robomagellan.sim.world.ConeState`, ``movers``
        :class:`robomagellan.sim.world.MoverState` (their current poses);
        ``yaw_rate`` (rad/s) smears the frame over the light's exposure time; ``noise_pattern`` picks the
        sensor noise (one of ``NOISE_PATTERNS``; None: drawn from the renderer's generator) - a frame
        rendered from its own plan, whatever was rendered before it (the detector's training frames).
        """
        cam = self.camera_pose(robot_pose)
        img = self._background.copy()
        distance, cells, dx, dy = self.cast_columns(cam)
        walls = np.nonzero(cells >= 0)[0]
        rgb = np.zeros((len(cells), 3))
        heights = np.zeros(len(cells))
        if len(walls):
            rgb[walls] = self._wall_shading(cells[walls], distance[walls], dx[walls], dy[walls])
            heights[walls] = self._heights.take(cells[walls]) / 10.0
        k = self._stride
        distance = np.repeat(distance, k)
        depth = (distance * self._cos_b).astype(np.float32)  # along the optical axis, per pixel column
        self._draw_walls(img, depth, np.repeat(heights, k), np.repeat(rgb, k, axis=0))
        sprites = self._sprites(cam, cones, movers)
        truths = self._draw_sprites(img, sprites, depth, cam)
        img = self._lens(img, cam, yaw_rate)
        if noise_pattern is None:
            noise_pattern = int(self._rng.integers(len(self._noise)))
        pos, neg = self._noise[noise_pattern]
        cv2.add(img, pos, dst=img)
        cv2.subtract(img, neg, dst=img)
        cone_truth = tuple(truths[c.name] for c in cones if c.name in truths)
        orange = tuple(t for t in truths.values() if isinstance(t, DistractorInView))
        return img, FrameTruth(stamp, cam, cone_truth, orange)

    def _lens(self, img: np.ndarray, cam, yaw_rate: float) -> np.ndarray:
        """What the lens and the shutter add: motion blur while turning, the low sun's glare."""
        light, m = self.lighting, self.model
        if light.exposure > 0.0:
            img = motion_blur(img, yaw_rate, light.exposure, m.f)
        if light.glare:
            c, s = math.cos(cam[2]), math.sin(cam[2])
            sun_fwd = c * self._sun[0] + s * self._sun[1]
            sun_left = -s * self._sun[0] + c * self._sun[1]
            img = glare(img, math.atan2(sun_left, sun_fwd), self._sun_elev, m.f, (m.cx, m.cy), self._gain)
        return img

    def _draw_walls(self, img, depth: np.ndarray, heights: np.ndarray, rgb: np.ndarray) -> None:
        """Fill each column's wall, from its foot on the ground to its top, in one masked copy."""
        m = self.model
        wall_cols = np.nonzero(np.isfinite(depth))[0]
        if not len(wall_cols):
            return
        z = depth[wall_cols]
        bottom = np.minimum(np.round(m.cy + m.f * m.cam_height / z), m.height)
        top = np.minimum(np.maximum(np.round(m.cy - m.f * (heights[wall_cols] - m.cam_height) / z), 0.0), bottom)
        rgb = rgb[wall_cols]
        self._top[:] = m.height
        self._top[wall_cols] = top
        self._span[:] = 0
        self._span[wall_cols] = bottom - top
        self._col_rgb[:] = 0
        self._col_rgb[wall_cols] = np.minimum(rgb, 255.0)
        # Only the band of rows some wall reaches is touched (far walls are a strip about the horizon).
        rows = slice(int(top.min()), int(bottom.max()))
        # row - top, read as unsigned, is below the span exactly for the wall's rows.
        offset, mask, fill = self._offset[rows], self._mask[rows], self._fill[rows]
        np.subtract(self._rows16[rows], self._top, out=offset)
        np.less(offset.view(np.uint16), self._span, out=mask)
        fill[:] = self._col_rgb[None, :, :]
        cv2.copyTo(fill, mask.view(np.uint8), img[rows])

    # Sprites -------------------------------------------------------------------

    def _to_camera(self, cam, x: float, y: float) -> tuple[float, float]:
        cx, cy, yaw = cam
        dx, dy = x - cx, y - cy
        c, s = math.cos(yaw), math.sin(yaw)
        return c * dx + s * dy, -s * dx + c * dy  # forward, left

    def _sprites(self, cam, cones, movers) -> list[Sprite]:
        out = []
        for cone in cones:
            x, y = cone.position
            fwd, left = self._to_camera(cam, x, y)
            out.append(Sprite(fwd, "cone", cone.name, {"fwd": fwd, "left": left, "x": x, "y": y,
                                                       "collar": cone.spec.collar, "down": cone.knocked_over,
                                                       "form": cone.spec.form}))
        for mover in movers:
            x, y = mover.position
            fwd, left = self._to_camera(cam, x, y)
            out.append(Sprite(fwd, "person", mover.spec.name, {"fwd": fwd, "left": left, "x": x, "y": y,
                                                               "spec": mover.spec}))
        for banner in self.course.banners:
            fa, la = self._to_camera(cam, *banner.a)
            fb, lb = self._to_camera(cam, *banner.b)
            out.append(Sprite(max(fa, fb), "banner", banner.name, {"a": (fa, la), "b": (fb, lb), "spec": banner}))
        out.sort(key=lambda s: -s.depth)  # painter's order: far first
        return out

    def _shade(self, rgb, factor: float = 1.0) -> tuple[int, int, int]:
        g = self._gain_tuple
        return (min(255, int(rgb[0] * g[0] * factor)), min(255, int(rgb[1] * g[1] * factor)),
                min(255, int(rgb[2] * g[2] * factor)))

    def _draw_sprites(self, img: np.ndarray, sprites: list[Sprite], wall_depth: np.ndarray, cam) -> dict:
        m = self.model
        truths: dict = {}
        near_cover = np.full(m.width, np.inf, np.float32)  # depth of nearer people per column (occluders)
        for sp in sprites:
            if sp.kind == "cone":
                truths[sp.name] = self._draw_cone(img, sp, wall_depth, cam)
            elif sp.kind == "person":
                box = self._draw_person(img, sp, wall_depth, cam)
                if box is not None:
                    u0, u1 = box[0], box[2]
                    near_cover[u0:u1 + 1] = np.minimum(near_cover[u0:u1 + 1], sp.depth)
                    if is_orange(sp.data["spec"].shirt):
                        truths[f"person:{sp.name}"] = DistractorInView(sp.name, "person", box)
            else:
                box = self._draw_banner(img, sp, wall_depth)
                if box is not None and is_orange(sp.data["spec"].color):
                    truths[f"banner:{sp.name}"] = DistractorInView(sp.name, "banner", box)
        # A cone is hidden by a person standing in front of it.
        for name, t in list(truths.items()):
            if isinstance(t, ConeInView) and t.bbox is not None and t.visible:
                u0, u1 = t.bbox[0], t.bbox[2]
                cover = near_cover[u0:u1 + 1] < t.distance
                if cover.any():
                    frac = t.visible_fraction * (1.0 - float(cover.mean()))
                    truths[name] = ConeInView(t.name, t.bearing, t.distance, frac > 0.0, frac, t.bbox, t.knocked_over)
        for o in self.orange_obstacles:
            box = self._obstacle_box(o, cam, wall_depth)
            if box is not None:
                truths[f"obstacle:{o.name}"] = DistractorInView(o.name, "obstacle", box)
        return truths

    def _columns_visible(self, u0: float, u1: float, depth: float, wall_depth: np.ndarray):
        """Integer column range of a sprite and which of its columns are in front of the walls."""
        m = self.model
        a, b = int(math.floor(u0)), int(math.ceil(u1))
        a_c, b_c = max(a, 0), min(b, m.width - 1)
        if b_c < a_c:
            return a, b, a_c, b_c, np.zeros(0, bool)
        return a, b, a_c, b_c, wall_depth[a_c:b_c + 1] > depth

    def _paint(self, img: np.ndarray, polys: list[tuple[np.ndarray, tuple[int, int, int]]],
               a_c: int, b_c: int, visible: np.ndarray) -> None:
        """Fill convex polygons, only in the columns where the sprite is in front of the walls."""
        if visible.all():
            for pts, colour in polys:
                cv2.fillConvexPoly(img, pts, colour, cv2.LINE_AA, 4)
            return
        if not visible.any():
            return
        strip = img[:, a_c:b_c + 1].copy()
        for pts, colour in polys:
            shifted = pts - np.array([a_c * 16, 0], np.int32)
            cv2.fillConvexPoly(strip, shifted, colour, cv2.LINE_AA, 4)
        cols = np.nonzero(visible)[0]
        img[:, a_c + cols] = strip[:, cols]

    @staticmethod
    def _fx(points) -> np.ndarray:
        return np.round(np.asarray(points, np.float64) * 16).astype(np.int32)

    def _shadow(self, img, x: float, y: float, half_width: float, height: float, cam, depth: float,
                wall_depth: np.ndarray) -> None:
        """A darker quadrilateral on the ground, from the object's foot away from the sun."""
        if not self.lighting.shadows:
            return
        length = height / math.tan(self._sun_elev)
        ax, ay = -self._sun  # shadows fall away from the sun
        px, py = -ay, ax
        corners = [(x + px * half_width, y + py * half_width), (x - px * half_width, y - py * half_width),
                   (x - px * half_width * 0.2 + ax * length, y - py * half_width * 0.2 + ay * length),
                   (x + px * half_width * 0.2 + ax * length, y + py * half_width * 0.2 + ay * length)]
        pts = []
        for wx, wy in corners:
            fwd, left = self._to_camera(cam, wx, wy)
            if fwd < NEAR:
                return
            pts.append(self.model.project(fwd, left, 0.0))
        xy = np.asarray(pts, np.float64)
        pts_arr = np.round(xy * 16).astype(np.int32)
        # the corners' mean: numpy's sum over four, as np.mean takes it
        row = int(min(max(xy[:, 1].sum() / 4, 0), self.model.height - 1))
        col = int(min(max(xy[:, 0].sum() / 4, 0), self.model.width - 1))
        ground = img[row, col].astype(float) * 0.55
        colour = (int(ground[0]), int(ground[1]), int(ground[2]))
        _, _, a_c, b_c, visible = self._columns_visible(min(p[0] for p in pts), max(p[0] for p in pts), depth,
                                                        wall_depth)
        if len(visible):
            self._paint(img, [(pts_arr, colour)], a_c, b_c, visible)

    def _draw_cone(self, img, sp: Sprite, wall_depth, cam) -> ConeInView:
        m = self.model
        fwd, left = sp.data["fwd"], sp.data["left"]
        bearing = math.atan2(left, fwd)
        distance = math.hypot(fwd, left)
        form: ConeShape = sp.data["form"]
        if fwd < NEAR + form.base / 2:
            return ConeInView(sp.name, bearing, distance, False, 0.0, None, sp.data["down"])
        f = m.f
        uc = m.cx - f * left / fwd
        bands: tuple = ()
        if sp.data["down"]:
            half_base = max(0.23, 0.5 * form.height)
            profile = ((0.0, half_base), (0.25, 0.05))  # lying: a long low shape
        else:
            profile = form.profile
            half_base = form.base / 2
            if sp.data["collar"]:
                bands = tuple((lo, form.radius_at(lo), hi, form.radius_at(hi)) for lo, hi in form.collars)
        u0, u1 = uc - f * half_base / fwd, uc + f * half_base / fwd
        a, b, a_c, b_c, visible = self._columns_visible(u0, u1, fwd, wall_depth)
        v_bottom = m.cy + f * m.cam_height / fwd
        top_h = profile[-1][0]
        v_top = m.cy + f * (m.cam_height - top_h) / fwd
        if v_bottom - v_top < 1.0:  # under a pixel tall: nothing a camera would show
            return ConeInView(sp.name, bearing, distance, False, 0.0, None, sp.data["down"])
        if len(visible) and visible.any():
            self._shadow(img, sp.data["x"], sp.data["y"], half_base, top_h, cam, fwd, wall_depth)
            strips = 1 if u1 - u0 < 4 else (2 if u1 - u0 < 10 else 4)  # shading detail only where it shows
            polys = self._cone_polygons(uc, fwd, profile, bands, cam, strips)
            self._paint(img, polys, a_c, b_c, visible)
        total = max(b - a + 1, 1)
        frac = float(visible.sum()) / total if len(visible) else 0.0
        bbox = None
        if len(visible) and v_top < m.height and v_bottom >= 0:
            bbox = (a_c, int(max(v_top, 0)), b_c, int(min(v_bottom, m.height - 1)))
        return ConeInView(sp.name, bearing, distance, frac > 0.0 and bbox is not None, frac, bbox, sp.data["down"])

    def _cone_shape(self, profile: tuple, bands: tuple, strips: int):
        """The corners of a cone's strips, independent of where it stands: (quadrilaterals per strip, each
        corner's height and radius, and its side's position across the cone, per strip). Kept per shape.
        ``bands`` are its white collars, (from, its radius, to, its radius), drawn last."""
        key = (profile, bands, strips)
        shape = self._cone_shapes.get(key)
        if shape is None:
            # The quadrilaterals of one strip, as (height, radius, which side) per corner.
            quads = [((h0, r0, 0), (h0, r0, 1), (h1, r1, 1), (h1, r1, 0))
                     for (h0, r0), (h1, r1) in zip(profile, profile[1:])]
            for lo, r_lo, hi, r_hi in bands:
                quads.append(((lo, r_lo, 0), (lo, r_lo, 1), (hi, r_hi, 1), (hi, r_hi, 0)))
            corners = np.array(quads, np.float64).reshape(-1, 3)
            edges = -1.0 + 2.0 * np.arange(strips + 1) / strips
            a = np.stack([edges[:-1], edges[1:]], axis=1)[:, corners[:, 2].astype(np.intp)]
            shape = self._cone_shapes[key] = (len(quads), corners[:, 0].copy(), corners[:, 1].copy(), a)
        return shape

    def _cone_polygons(self, uc: float, fwd: float, profile, bands: tuple, cam, strips: int):
        """Shaded vertical strips of the cone's silhouette: lit on the sun's side, darker away from it.

        Every corner of every strip's quadrilaterals is computed in one numpy expression (the same
        floating-point operations, in the same order, as one corner at a time); painted strip by strip,
        its sections from the base up and then its collars.
        """
        m = self.model
        f = m.f
        # Which side the sun lights, as seen from the camera: the sun's direction in the camera frame.
        _, _, yaw = cam
        c, s = math.cos(yaw), math.sin(yaw)
        sun_left = -s * self._sun[0] + c * self._sun[1]
        sun_fwd = c * self._sun[0] + s * self._sun[1]
        n_quads, heights, radii, a = self._cone_shape(tuple(profile), bands, strips)
        v = m.cy + f * (m.cam_height - heights) / fwd
        u = uc + f * radii * a / fwd
        xy = np.empty(u.shape + (2,))
        xy[..., 0], xy[..., 1] = u, v
        pts = np.round(xy * 16).astype(np.int32).reshape(strips, n_quads, 4, 2)  # 1/16 pixel fixed point
        polys = []
        for k in range(strips):
            a0, a1 = -1.0 + 2.0 * k / strips, -1.0 + 2.0 * (k + 1) / strips
            # surface normal of this strip, as a unit vector (x right in the image, toward the camera)
            mid = 0.5 * (a0 + a1)
            normal_left = -mid
            normal_fwd = -math.sqrt(max(0.0, 1.0 - mid * mid))
            lit = max(0.0, normal_left * sun_left + normal_fwd * sun_fwd)
            factor = 0.5 + 0.55 * lit
            orange = self._shade(CONE_ORANGE, factor)
            for j in range(n_quads - len(bands)):
                polys.append((pts[k, j], orange))
            for j in range(n_quads - len(bands), n_quads):
                polys.append((pts[k, j], self._shade((235, 235, 230), factor)))
        return polys

    def _draw_person(self, img, sp: Sprite, wall_depth, cam):
        m = self.model
        fwd, left = sp.data["fwd"], sp.data["left"]
        spec = sp.data["spec"]
        if fwd < NEAR + spec.radius:
            return None
        f = m.f
        uc = m.cx - f * left / fwd
        h = spec.height
        parts = [  # (bottom, top, half width, colour)
            (0.0, 0.48 * h, 0.16, spec.trousers),
            (0.48 * h, 0.82 * h, 0.23, spec.shirt),
            (0.86 * h, h, 0.09, SKIN),
        ]
        half = max(p[2] for p in parts)
        a, b, a_c, b_c, visible = self._columns_visible(uc - f * half / fwd, uc + f * half / fwd, fwd, wall_depth)
        if not len(visible):
            return None
        self._shadow(img, sp.data["x"], sp.data["y"], 0.2, h, cam, fwd, wall_depth)
        polys = []
        for z0, z1, hw, colour in parts:
            pts = [(uc - f * hw / fwd, m.cy + f * (m.cam_height - z0) / fwd),
                   (uc + f * hw / fwd, m.cy + f * (m.cam_height - z0) / fwd),
                   (uc + f * hw / fwd, m.cy + f * (m.cam_height - z1) / fwd),
                   (uc - f * hw / fwd, m.cy + f * (m.cam_height - z1) / fwd)]
            polys.append((self._fx(pts), self._shade(colour)))
        self._paint(img, polys, a_c, b_c, visible)
        if not visible.any():
            return None
        v_top = m.cy + f * (m.cam_height - 0.82 * h) / fwd
        v_bot = m.cy + f * (m.cam_height - 0.48 * h) / fwd
        if v_bot < 0 or v_top >= m.height:
            return None
        return (a_c, int(max(v_top, 0)), b_c, int(min(v_bot, m.height - 1)))

    def _draw_banner(self, img, sp: Sprite, wall_depth):
        m = self.model
        (fa, la), (fb, lb) = sp.data["a"], sp.data["b"]
        spec: BannerSpec = sp.data["spec"]
        if fa < NEAR and fb < NEAR:
            return None
        if fa < NEAR or fb < NEAR:  # clip the banner at the near plane
            k = (NEAR - fa) / (fb - fa)
            if fa < NEAR:
                fa, la = NEAR, la + k * (lb - la)
            else:
                fb, lb = NEAR, la + k * (lb - la)
        pts = [m.project(fa, la, spec.bottom), m.project(fb, lb, spec.bottom),
               m.project(fb, lb, spec.top), m.project(fa, la, spec.top)]
        u0, u1 = min(p[0] for p in pts), max(p[0] for p in pts)
        a, b, a_c, b_c, visible = self._columns_visible(u0, u1, max(fa, fb), wall_depth)
        if not len(visible) or not visible.any():
            return None
        self._paint(img, [(self._fx(pts), self._shade(spec.color))], a_c, b_c, visible)
        v0 = int(max(min(p[1] for p in pts), 0))
        v1 = int(min(max(p[1] for p in pts), m.height - 1))
        return (a_c, v0, b_c, v1) if v1 >= v0 else None

    def _obstacle_box(self, o: ObstacleSpec, cam, wall_depth):
        """Image box of an orange obstacle (a distractor), if some of it is in view."""
        m = self.model
        fwd, left = self._to_camera(cam, o.place.x, o.place.y)
        r = 0.5 * math.hypot(o.length, o.width)
        if fwd < NEAR + r:
            return None
        uc = m.cx - m.f * left / fwd
        a, b, a_c, b_c, visible = self._columns_visible(uc - m.f * r / fwd, uc + m.f * r / fwd, fwd - r - 0.2,
                                                        wall_depth)
        if not len(visible) or not visible.any():
            return None
        v0 = m.cy + m.f * (m.cam_height - o.height) / fwd
        v1 = m.cy + m.f * m.cam_height / fwd
        if v1 < 0 or v0 >= m.height:
            return None
        return (a_c, int(max(v0, 0)), b_c, int(min(v1, m.height - 1)))
