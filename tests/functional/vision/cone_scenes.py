"""Synthetic camera frames of cones and orange distractors, with their ground truth.

A small renderer written independently of the detector (it projects 3D
points; the detector back-projects pixels), so a geometry mistake in one is
not silently mirrored by the other. What it draws:

- a sky (a gradient) above the horizon and a perspective-correct textured
  ground below it (grass, dirt or asphalt, fading with distance);
- traffic cones as solids: a frustum on a square base slab (18-inch by
  default; any height and radii), optionally with white reflective collars,
  each silhouette the convex hull of the projected vertices, drawn 4x
  supersampled (anti-aliased edges) and shaded by the sun's side;
- orange distractors of the wrong shape: boxes, balls, an inverted cone, a
  pole, a horizontal bar, a patch painted on the ground, and a cone-shaped
  sign on a pole (right silhouette, wrong place: it stands on nothing);
- lighting: brightness, colour temperature (a per-channel tint), sensor
  noise and blur.

Used by the vision tests and by ``benchmarks/vision.py``. The body frame is
the camera's footprint: x forward, y left, z up; bearings are + left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

TRAFFIC_ORANGE = (226, 83, 3)
#: a red-orange whose hue (about 356 degrees) sits across OpenCV's 179/0 wrap
RED_ORANGE = (230, 10, 25)
CONE_COLOURS = ((226, 83, 3), (238, 100, 25), (214, 62, 12), (245, 120, 40))
#: a reflective collar in daylight
COLLAR_WHITE = (235, 235, 228)
_SUPERSAMPLE = 4


@dataclass(frozen=True)
class SceneCamera:
    width: int = 320
    height: int = 240
    horizontal_fov: float = math.radians(62.0)
    #: metres above the ground; pitch radians, + down
    mount_height: float = 0.2
    pitch: float = 0.0

    @property
    def focal(self) -> float:
        return 0.5 * self.width / math.tan(0.5 * self.horizontal_fov)

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, down, forward) unit vectors of the camera in the body frame."""
        s, c = math.sin(self.pitch), math.cos(self.pitch)
        return np.array([0.0, -1.0, 0.0]), np.array([-s, 0.0, -c]), np.array([c, 0.0, -s])

    def project(self, points: np.ndarray) -> np.ndarray | None:
        """Body-frame points (N x 3, z from the ground) -> continuous pixel coordinates (N x 2).

        None when a point is behind (or nearly at) the camera.
        """
        right, down, forward = self.axes()
        rel = points - np.array([0.0, 0.0, self.mount_height])
        z = rel @ forward
        if np.any(z < 0.05):
            return None
        f = self.focal
        u = 0.5 * self.width + f * (rel @ right) / z
        v = 0.5 * self.height + f * (rel @ down) / z
        return np.stack([u, v], axis=1)


@dataclass(frozen=True)
class Lighting:
    brightness: float = 1.0
    #: per-channel gains (R, G, B): a colour temperature or a white-balance error
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    #: where the sun is, radians + left of the camera's forward axis
    sun_azimuth: float = math.radians(40.0)
    ambient: float = 0.45
    noise_sigma: float = 2.0
    blur_sigma: float = 0.0
    name: str = "noon"


LIGHTINGS = (
    Lighting(name="noon"),
    Lighting(brightness=1.35, sun_azimuth=math.radians(-70.0), ambient=0.55, name="bright"),
    Lighting(brightness=0.45, ambient=0.6, noise_sigma=4.0, name="dusk"),
    Lighting(brightness=0.3, ambient=0.7, noise_sigma=6.0, blur_sigma=0.8, name="dark"),
    Lighting(tint=(1.25, 1.0, 0.7), sun_azimuth=math.radians(80.0), name="warm"),
    Lighting(tint=(0.8, 0.97, 1.3), ambient=0.6, name="cold"),
    Lighting(brightness=0.8, noise_sigma=3.0, blur_sigma=1.2, name="blurred"),
)


@dataclass(frozen=True)
class Cone:
    bearing: float
    distance: float
    colour: tuple[int, int, int] = TRAFFIC_ORANGE
    height: float = 0.457
    top_radius: float = 0.02
    bottom_radius: float = 0.125
    base_half_width: float = 0.14
    base_thickness: float = 0.03
    #: rotation of the square base about the axis, radians
    base_yaw: float = 0.0
    #: white reflective bands around the body: (from, to) heights, m
    collars: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Distractor:
    """An orange object that is not a cone. ``kind`` picks the shape."""

    kind: str  # box, ball, inverted_cone, pole, bar, patch, sign
    bearing: float
    distance: float
    size: float = 0.4
    colour: tuple[int, int, int] = TRAFFIC_ORANGE
    #: height of its lowest point above the ground (a sign on a pole, a bar)
    lift: float = 0.0
    yaw: float = 0.0


DISTRACTOR_KINDS = ("box", "ball", "inverted_cone", "pole", "bar", "patch", "sign")


@dataclass(frozen=True)
class Scene:
    camera: SceneCamera = field(default_factory=SceneCamera)
    lighting: Lighting = field(default_factory=Lighting)
    ground: str = "grass"  # grass, dirt, asphalt
    cones: tuple[Cone, ...] = ()
    distractors: tuple[Distractor, ...] = ()
    #: shifts the ground texture (a different patch of lawn each frame)
    texture_offset: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class ConeTruth:
    bearing: float
    distance: float
    #: the whole silhouette is inside the frame
    fully_visible: bool
    #: some of it is inside the frame
    in_view: bool
    #: its box in pixels (x0, y0, x1, y1), clipped to the frame; None if out of view
    box: tuple[float, float, float, float] | None


# Geometry ------------------------------------------------------------------


def _ring(cx: float, cy: float, z: float, radius: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.stack([cx + radius * np.cos(a), cy + radius * np.sin(a), np.full(n, z)], axis=1)


def _box(cx: float, cy: float, z0: float, z1: float, half_x: float, half_y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    corners = []
    for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        x, y = dx * half_x, dy * half_y
        for z in (z0, z1):
            corners.append((cx + c * x - s * y, cy + s * x + c * y, z))
    return np.array(corners)


def _sphere(cx: float, cy: float, cz: float, radius: float) -> np.ndarray:
    golden = math.pi * (3.0 - math.sqrt(5.0))
    k = np.arange(200)
    z = 1.0 - 2.0 * (k + 0.5) / 200
    r = np.sqrt(1.0 - z * z)
    return np.stack([cx + radius * r * np.cos(golden * k), cy + radius * r * np.sin(golden * k), cz + radius * z], axis=1)


def _place(bearing: float, distance: float) -> tuple[float, float]:
    return distance * math.cos(bearing), distance * math.sin(bearing)


def cone_solids(cone: Cone) -> list[np.ndarray]:
    """The convex pieces of a cone: its body (a frustum) and its base slab."""
    x, y = _place(cone.bearing, cone.distance)
    body = np.vstack([_ring(x, y, cone.base_thickness, cone.bottom_radius), _ring(x, y, cone.height, cone.top_radius)])
    hw = cone.base_half_width
    base = _box(x, y, 0.0, cone.base_thickness, hw, hw, cone.base_yaw)
    return [body, base]


def _body_radius(cone: Cone, z: float) -> float:
    t = (z - cone.base_thickness) / (cone.height - cone.base_thickness)
    return cone.bottom_radius + (cone.top_radius - cone.bottom_radius) * t


def collar_solids(cone: Cone) -> list[np.ndarray]:
    """The cone's white bands, each a slightly proud frustum over the body."""
    x, y = _place(cone.bearing, cone.distance)
    return [np.vstack([_ring(x, y, z0, _body_radius(cone, z0) + 0.002), _ring(x, y, z1, _body_radius(cone, z1) + 0.002)])
            for z0, z1 in cone.collars]


def distractor_solids(d: Distractor) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(orange convex pieces, grey convex pieces such as a sign's pole)."""
    x, y = _place(d.bearing, d.distance)
    s, z0 = d.size, d.lift
    if d.kind == "box":
        return [_box(x, y, z0, z0 + s, 0.5 * s, 0.5 * s, d.yaw)], []
    if d.kind == "ball":
        return [_sphere(x, y, z0 + 0.5 * s, 0.5 * s)], []
    if d.kind == "inverted_cone":
        return [np.vstack([_ring(x, y, z0, 0.03), _ring(x, y, z0 + s, 0.3 * s)])], []
    if d.kind == "pole":
        return [np.vstack([_ring(x, y, z0, 0.03), _ring(x, y, z0 + 2.5 * s, 0.03)])], []
    if d.kind == "bar":
        return [_box(x, y, z0, z0 + 0.1, 0.05, 1.5 * s, d.yaw)], []
    if d.kind == "patch":
        return [_box(x, y, 0.0, 0.005, s, s, d.yaw)], []
    if d.kind == "sign":
        lift = max(z0, 0.6)
        sign = np.vstack([_ring(x, y, lift, 0.3 * s), _ring(x, y, lift + s, 0.02)])
        pole = np.vstack([_ring(x, y, 0.0, 0.025, 8), _ring(x, y, lift, 0.025, 8)])
        return [sign], [pole]
    raise ValueError(f"unknown distractor kind {d.kind!r}")


# Rendering -----------------------------------------------------------------

_GROUND_COLOURS = {
    "grass": ((62, 104, 42), (96, 122, 58)),
    "dirt": ((124, 100, 72), (150, 128, 96)),
    "asphalt": ((78, 78, 82), (110, 108, 106)),
}


class SceneRenderer:
    """Renders ``Scene``s. Keeps the per-camera ray grid and a texture tile."""

    def __init__(self, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        fine = _periodic_blur(rng.random((256, 256)).astype(np.float32), 1.5)
        coarse = _periodic_blur(rng.random((256, 256)).astype(np.float32), 12.0)
        self._fine = (fine - fine.min()) / (np.ptp(fine) + 1e-9)
        self._coarse = (coarse - coarse.min()) / (np.ptp(coarse) + 1e-9)
        self._layouts: dict[SceneCamera, tuple] = {}

    def _layout(self, cam: SceneCamera):
        """Per camera: the sky, where each pixel's ray meets the ground, how far."""
        cached = self._layouts.get(cam)
        if cached is None:
            right, down, forward = cam.axes()
            f = cam.focal
            u = (np.arange(cam.width) + 0.5 - 0.5 * cam.width) / f
            v = (np.arange(cam.height) + 0.5 - 0.5 * cam.height) / f
            uu, vv = np.meshgrid(u, v)
            rays = forward + uu[..., None] * right + vv[..., None] * down
            up = rays[..., 2]
            ground = up < -1e-6
            t = np.where(ground, cam.mount_height / np.where(ground, -up, 1.0), 0.0)
            gx, gy = rays[..., 0] * t, rays[..., 1] * t
            elevation = np.clip(up / np.linalg.norm(rays, axis=2) / 0.5, 0.0, 1.0)[..., None]
            # sky: pale at the horizon, deeper blue above
            sky = ((1.0 - elevation) * np.array([205.0, 218.0, 232.0]) + elevation * np.array([95.0, 140.0, 210.0]))
            cells = lambda a, per_metre: np.floor(a[ground] * per_metre).astype(np.int64)  # noqa: E731
            detail = np.exp(-np.hypot(gx, gy)[ground] / 12.0).astype(np.float32)  # texture averages out far away
            cached = self._layouts[cam] = (sky.astype(np.float32), ground, cells(gx, 20.0), cells(gy, 20.0),
                                           cells(gx, 4.0), cells(gy, 4.0), detail)
        return cached

    def background(self, scene: Scene) -> np.ndarray:
        sky, ground, fx, fy, cx, cy, detail = self._layout(scene.camera)
        img = sky.copy()
        ox, oy = (int(round(o * 20.0)) for o in scene.texture_offset)
        fine = self._fine[(fx + ox) & 255, (fy + oy) & 255]
        coarse = self._coarse[(cx + ox // 5) & 255, (cy + oy // 5) & 255]
        mix = np.clip(0.5 + (coarse - 0.5) * 0.9 + (fine - 0.5) * 0.8 * detail, 0.0, 1.0)[:, None]
        dark, light = (np.array(c, np.float32) for c in _GROUND_COLOURS[scene.ground])
        img[ground] = dark + mix * (light - dark)
        return img

    def render(self, scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, list[ConeTruth]]:
        """The frame (H x W x 3 uint8 RGB) and the truth about every cone in the scene."""
        cam = scene.camera
        img = self.background(scene)
        light = scene.lighting
        items: list[tuple[float, np.ndarray, tuple[int, int, int], str]] = []
        for cone in scene.cones:
            for piece in cone_solids(cone):
                items.append((cone.distance, piece, cone.colour, "round"))
            for piece in collar_solids(cone):
                items.append((cone.distance - 0.005, piece, COLLAR_WHITE, "round"))
        for d in scene.distractors:
            orange, grey = distractor_solids(d)
            for piece in grey:
                items.append((d.distance + 0.01, piece, (120, 120, 120), "round"))
            for piece in orange:
                items.append((d.distance, piece, d.colour, "flat" if d.kind in ("box", "patch", "bar") else "round"))
        for _, piece, colour, shading in sorted(items, key=lambda item: -item[0]):
            _draw_solid(img, cam, piece, colour, shading, light)
        img *= light.brightness * np.array(light.tint, np.float32)
        if light.blur_sigma > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), light.blur_sigma)
        if light.noise_sigma > 0.0:
            img += light.noise_sigma * rng.standard_normal(img.shape, dtype=np.float32)
        frame = np.clip(img + 0.5, 0.0, 255.0).astype(np.uint8)
        return frame, [cone_truth(cam, cone) for cone in scene.cones]


def _periodic_blur(tile: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of a texture tile that still tiles seamlessly."""
    n = tile.shape[0]
    return cv2.GaussianBlur(np.tile(tile, (3, 3)), (0, 0), sigma)[n:2 * n, n:2 * n]


def cone_truth(cam: SceneCamera, cone: Cone) -> ConeTruth:
    pts = np.vstack(cone_solids(cone))
    uv = cam.project(pts)
    if uv is None:
        return ConeTruth(cone.bearing, cone.distance, False, False, None)
    x0, y0 = uv.min(axis=0)
    x1, y1 = uv.max(axis=0)
    inside = x0 >= 0.0 and y0 >= 0.0 and x1 <= cam.width and y1 <= cam.height
    in_view = x1 > 0.0 and y1 > 0.0 and x0 < cam.width and y0 < cam.height
    box = (max(0.0, x0), max(0.0, y0), min(cam.width, x1), min(cam.height, y1)) if in_view else None
    return ConeTruth(cone.bearing, cone.distance, bool(inside), bool(in_view), box)


def _draw_solid(img: np.ndarray, cam: SceneCamera, points: np.ndarray, colour, shading: str, light: Lighting) -> None:
    uv = cam.project(points)
    if uv is None:
        return
    hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2)
    x0, y0 = np.floor(hull.min(axis=0)).astype(int)
    x1, y1 = np.ceil(hull.max(axis=0)).astype(int)
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, cam.width), min(y1, cam.height)
    if x1 <= x0 or y1 <= y0:
        return
    s = _SUPERSAMPLE
    canvas = np.zeros(((y1 - y0) * s, (x1 - x0) * s), np.uint8)
    # pixel (i, j) of the supersampled canvas covers continuous [j/s, (j+1)/s): its centre is at (j + 0.5)/s
    local = (hull - np.array([x0, y0])) * s - 0.5
    shift = 4
    cv2.fillConvexPoly(canvas, np.round(local * (1 << shift)).astype(np.int32), 255, lineType=cv2.LINE_8, shift=shift)
    alpha = cv2.resize(canvas.astype(np.float32) / 255.0, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    if not alpha.any():
        return
    shade = _shade(alpha, shading, light)
    region = img[y0:y1, x0:x1]
    rgb = np.array(colour, np.float32)
    region[:] = region * (1.0 - alpha[..., None]) + (alpha * shade)[..., None] * rgb


def _shade(alpha: np.ndarray, shading: str, light: Lighting) -> np.ndarray:
    """Lambertian shading of a round (cylinder-like) or flat surface, per pixel."""
    diffuse = 1.0 - light.ambient
    if shading == "flat":
        return np.full(alpha.shape, light.ambient + diffuse * max(0.0, math.cos(light.sun_azimuth)) * 0.8, np.float32)
    cols = np.arange(alpha.shape[1], dtype=np.float32) + 0.5
    covered = alpha > 0.5
    out = np.full(alpha.shape, light.ambient, np.float32)
    for r in range(alpha.shape[0]):
        idx = np.flatnonzero(covered[r])
        if idx.size == 0:
            continue
        centre = 0.5 * (idx[0] + idx[-1] + 1)
        half = max(0.5, 0.5 * (idx[-1] + 1 - idx[0]))
        s = np.clip((cols - centre) / half, -1.0, 1.0)
        # the surface normal turns from the camera's left (s=-1, normal + left) to its right
        normal_azimuth = -np.arcsin(s)
        out[r] = light.ambient + diffuse * np.maximum(0.0, np.cos(normal_azimuth - light.sun_azimuth))
    return out


# Data sets -----------------------------------------------------------------


@dataclass(frozen=True)
class LabelledFrame:
    frame: np.ndarray
    horizontal_fov: float
    truth: list[ConeTruth]
    scene: Scene


def random_scene(rng: np.random.Generator, *, camera: SceneCamera, lighting: Lighting, distance: float | None,
                 n_distractors: int = 0, colour: tuple[int, int, int] | None = None) -> Scene:
    """A cone fully in view at ``distance`` (None: no cone), plus distractors."""
    half = 0.5 * camera.horizontal_fov
    cones = []
    if distance is not None:
        # keep the whole cone inside the frame: the margin grows as it comes close
        margin = math.atan2(0.2, distance) + math.radians(2.0)
        bearing = float(rng.uniform(-(half - margin), half - margin))
        cones.append(Cone(bearing, distance, colour or CONE_COLOURS[int(rng.integers(len(CONE_COLOURS)))],
                          base_yaw=float(rng.uniform(0.0, math.pi / 2))))
    distractors = []
    for _ in range(n_distractors):
        kind = DISTRACTOR_KINDS[int(rng.integers(len(DISTRACTOR_KINDS)))]
        bearing = float(rng.uniform(-half * 0.9, half * 0.9))
        dist = float(rng.uniform(1.5, 12.0))
        # keep it clear of the cone in the image (a cone overlapping an orange
        # box is one blob of neither shape): drop it if it would touch
        if any(abs(bearing - c.bearing) < math.atan2(0.5, c.distance) + math.atan2(1.0, dist) for c in cones):
            continue
        distractors.append(Distractor(kind, bearing, dist, size=float(rng.uniform(0.25, 0.6)),
                                      colour=CONE_COLOURS[int(rng.integers(len(CONE_COLOURS)))],
                                      lift=float(rng.uniform(0.3, 1.0)) if kind in ("bar", "sign") else 0.0,
                                      yaw=float(rng.uniform(0.0, math.pi))))
    ground = ("grass", "dirt", "asphalt")[int(rng.integers(3))]
    offset = (float(rng.uniform(0, 100)), float(rng.uniform(0, 100)))
    return Scene(camera, lighting, ground, tuple(cones), tuple(distractors), offset)
