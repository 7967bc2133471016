"""Draw the project's sites: cost maps, the simulator's height/colour layers, and the courses.

No satellite imagery is available here, so the two sites are drawn by hand,
procedurally and deterministically (fixed seeds, no randomness from the
environment): running this script again rewrites byte-identical files.

    python maps/tools/draw_sites.py            # rewrite maps/competition_field and maps/brasilia_block
    python maps/tools/draw_sites.py --out DIR  # draw them elsewhere (the tests compare with maps/)

A site is a directory with

- ``map.yaml`` + ``map.png``: the cost map in the ROS map_server format, with a
  ``geo:`` block giving the ``[lat, lon]`` of the image corners. Black (0) is
  impassable, white (255) free; light greys (>= 230) are free too and only
  show roads and paths to a human reader;
- ``heights.png`` (8-bit, decimetres) and ``colors.png`` (RGB): how tall each
  impassable cell is and what colour the simulated camera sees there;
- ``courses/<course>/world.yaml``: start pose, cones, and what the world holds
  that the map does not.

Everything is drawn in metres in the map frame (x east, y north, origin at the
image's bottom-left corner); the maps are north-aligned, and the corners'
coordinates come from :class:`robomagellan.geo.geodesy.LocalFrame` placed at
the bottom-left corner, so they form an exact rectangle of the image's size.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from robomagellan.geo.geodesy import LocalFrame  # noqa: E402

RESOLUTION = 0.2  # m per cell: the planner benchmarks 300 x 300 m maps at 0.2 m/cell
SHIFT = 3  # sub-pixel bits for OpenCV drawing
FREE = 255


@dataclass(frozen=True)
class Kind:
    """How a kind of thing is painted: map grey level, height (m), camera colour (RGB)."""

    grey: int
    height: float = 0.0
    rgb: tuple[int, int, int] = (128, 128, 128)


BUILDING = Kind(0, 7.0, (196, 186, 170))
HALL = Kind(0, 9.0, (170, 172, 176))
SLAB = Kind(0, 18.0, (226, 222, 210))
KIOSK = Kind(0, 3.0, (150, 120, 96))
FENCE = Kind(0, 1.8, (140, 142, 140))
HEDGE = Kind(0, 1.2, (46, 86, 40))
TRUNK = Kind(0, 4.0, (101, 72, 48))
POLE = Kind(0, 6.0, (70, 70, 74))
BENCH = Kind(0, 0.5, (120, 90, 60))
BIN = Kind(0, 0.9, (60, 80, 60))
POND = Kind(0, 0.3, (70, 110, 150))
CAR_COLOURS = ((200, 200, 205), (30, 30, 34), (160, 20, 24), (40, 60, 130), (230, 230, 226), (90, 95, 100))
ROAD = Kind(232)
PATH = Kind(242)


class Canvas:
    """A site being drawn: the cost-map image plus the simulator's height and colour layers."""

    def __init__(self, width_m: float, height_m: float) -> None:
        self.w = int(round(width_m / RESOLUTION))
        self.h = int(round(height_m / RESOLUTION))
        self.grey = np.full((self.h, self.w), FREE, np.uint8)
        self.height = np.zeros((self.h, self.w), np.uint8)
        self.rgb = np.zeros((self.h, self.w, 3), np.uint8)

    def _px(self, points) -> np.ndarray:
        """Map metres -> fixed-point pixel coordinates (x right, y down)."""
        p = np.asarray(points, float).reshape(-1, 2)
        col = p[:, 0] / RESOLUTION
        row = self.h - p[:, 1] / RESOLUTION
        return np.round(np.stack([col, row], axis=1) * (1 << SHIFT)).astype(np.int32)

    def _layers(self, kind: Kind, rgb: tuple[int, int, int] | None):
        colour = rgb or kind.rgb
        return ((self.grey, kind.grey), (self.height, min(255, int(round(kind.height * 10)))),
                (self.rgb, tuple(int(c) for c in colour)))

    def polygon(self, points, kind: Kind, rgb=None) -> None:
        pts = self._px(points)
        for layer, value in self._layers(kind, rgb):
            if kind.grey != 0 and layer is not self.grey:
                continue  # ground markings have no height or colour
            cv2.fillPoly(layer, [pts], value, cv2.LINE_8, SHIFT)

    def rect(self, x0, y0, x1, y1, kind: Kind, rgb=None) -> None:
        self.polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], kind, rgb)

    def box(self, cx, cy, length, width, heading_deg, kind: Kind, rgb=None) -> None:
        """A rectangle centred at (cx, cy), ``length`` along ``heading_deg`` (CCW from east)."""
        a = math.radians(heading_deg)
        ux, uy = math.cos(a) * length / 2, math.sin(a) * length / 2
        vx, vy = -math.sin(a) * width / 2, math.cos(a) * width / 2
        self.polygon([(cx - ux - vx, cy - uy - vy), (cx + ux - vx, cy + uy - vy),
                      (cx + ux + vx, cy + uy + vy), (cx - ux + vx, cy - uy + vy)], kind, rgb)

    def disc(self, cx, cy, r, kind: Kind, rgb=None) -> None:
        n = max(8, int(2 * math.pi * r / RESOLUTION))
        a = np.linspace(0, 2 * math.pi, n, endpoint=False)
        self.polygon(np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1), kind, rgb)

    def ellipse(self, cx, cy, rx, ry, kind: Kind) -> None:
        a = np.linspace(0, 2 * math.pi, 64, endpoint=False)
        self.polygon(np.stack([cx + rx * np.cos(a), cy + ry * np.sin(a)], axis=1), kind)

    def line(self, points, width: float, kind: Kind, gaps=()) -> None:
        """A thick polyline (fence, hedge, path); ``gaps`` are (from_m, to_m) along it left open."""
        pts = [tuple(map(float, p)) for p in points]
        along = 0.0
        for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
            seg = math.hypot(x1 - x0, y1 - y0)
            cuts = [(max(0.0, a - along), min(seg, b - along)) for a, b in gaps if b > along and a < along + seg]
            open_parts = _subtract((0.0, seg), cuts)
            for s0, s1 in open_parts:
                ax, ay = x0 + (x1 - x0) * s0 / seg, y0 + (y1 - y0) * s0 / seg
                bx, by = x0 + (x1 - x0) * s1 / seg, y0 + (y1 - y0) * s1 / seg
                self.box((ax + bx) / 2, (ay + by) / 2, s1 - s0 + (width if kind.grey == 0 else 0.0), width,
                         math.degrees(math.atan2(by - ay, bx - ax)), kind)
            along += seg


def _subtract(span, cuts):
    parts = [span]
    for a, b in sorted(cuts):
        out = []
        for s0, s1 in parts:
            if b <= s0 or a >= s1:
                out.append((s0, s1))
                continue
            if a > s0:
                out.append((s0, a))
            if b < s1:
                out.append((b, s1))
        parts = out
    return [p for p in parts if p[1] - p[0] > 1e-6]


def scatter(rng: np.random.Generator, n: int, x0, y0, x1, y1, spacing: float, avoid=()) -> list[tuple[float, float]]:
    """Up to ``n`` points in a rectangle, at least ``spacing`` apart, outside the ``avoid`` rectangles."""
    points: list[tuple[float, float]] = []
    for _ in range(n * 30):
        if len(points) == n:
            break
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        if any(a <= x <= c and b <= y <= d for a, b, c, d in avoid):
            continue
        if all(math.hypot(x - px, y - py) >= spacing for px, py in points):
            points.append((round(x, 2), round(y, 2)))
    return points


def parking_row(canvas: Canvas, rng, x0, x1, y, facing_north: bool, fill=0.8):
    """Cars 4.6 x 1.9 m parked side by side, noses toward the row's centre line ``y``."""
    x = x0
    while x + 2.5 <= x1:
        if rng.uniform() < fill:
            cy = y + (2.6 if facing_north else -2.6)
            colour = CAR_COLOURS[int(rng.integers(len(CAR_COLOURS)))]
            canvas.box(x + 1.25, cy, 4.6, 1.9, 90, Kind(0, 1.5, colour))
        x += 2.7


# Sites ----------------------------------------------------------------------


def competition_field() -> Canvas:
    """~300 x 300 m fairground: halls, a grandstand, a parking lot, a park, fences with gaps."""
    rng = np.random.default_rng(2017)
    c = Canvas(300.0, 300.0)
    # Ground markings first (free cells, visible to a human only).
    c.rect(140, 0, 148, 300, PATH)  # the boulevard from the south gate to the halls
    c.rect(0, 106, 300, 114, PATH)
    c.rect(15, 10, 125, 90, ROAD)  # parking lot asphalt
    # Perimeter fence with four gates.
    c.line([(3, 3), (297, 3), (297, 297), (3, 297), (3, 3)], 0.3, FENCE,
           gaps=[(137, 151), (394, 404), (740, 760), (1060, 1070)])
    # Exhibition halls and buildings in the north.
    c.rect(30, 220, 110, 265, HALL)
    c.rect(130, 232, 190, 276, HALL)
    c.polygon([(210, 200), (240, 200), (240, 232), (272, 232), (272, 272), (210, 272)], BUILDING)
    c.rect(250, 120, 285, 175, Kind(0, 12.0, (180, 176, 168)))  # grandstand
    for x, y in ((60, 195), (120, 190), (175, 200), (25, 170), (230, 95)):
        c.rect(x, y, x + 6, y + 4, KIOSK)
    # Internal fences with gaps: an east-west line and a north-south one.
    c.line([(5, 150), (200, 150)], 0.3, FENCE, gaps=[(35, 41), (90, 96), (136, 152)])
    c.line([(200, 90), (200, 190)], 0.3, FENCE, gaps=[(14, 26), (40, 46)])
    # Parking lot: four rows of cars, light poles on the islands, a planter edge with gaps.
    for y in (22, 47, 72):
        parking_row(c, rng, 20, 120, y, facing_north=False)
        parking_row(c, rng, 20, 120, y, facing_north=True)
        for x in (20, 70, 120):
            c.disc(x, y, 0.25, POLE)
    c.line([(15, 92), (125, 92)], 1.0, HEDGE, gaps=[(20, 28), (60, 68), (100, 108)])
    # Boulevard trees, benches, bins.
    for y in np.arange(20, 215, 12.0):
        if 140 < y < 160 or 100 < y < 120:
            continue
        c.disc(135.5, float(y), 0.35, TRUNK)
        c.disc(152.5, float(y), 0.35, TRUNK)
        if int(y) % 24 == 8:
            c.box(138.0, float(y) + 5, 1.6, 0.5, 90, BENCH)
            c.disc(150.5, float(y) + 6, 0.3, BIN)
    # A park with a pond in the south-east.
    c.ellipse(205, 55, 14, 8, POND)
    park = scatter(rng, 45, 158, 15, 240, 100, 7.0, avoid=[(187, 43, 223, 67), (225, 90, 240, 100)])
    for x, y in park:
        c.disc(x, y, float(rng.uniform(0.25, 0.45)), TRUNK)
    # Scattered trees west of the boulevard between the fence and the halls.
    clear = [(20, 166, 34, 178), (55, 190, 70, 203), (114, 185, 130, 198),
             (86, 164, 106, 192)]  # kiosks, and the default course's final cone and cart
    for x, y in scatter(rng, 25, 10, 160, 128, 212, 9.0, avoid=clear):
        c.disc(x, y, float(rng.uniform(0.25, 0.4)), TRUNK)
    # Light poles along the east-west path.
    for x in range(20, 290, 30):
        c.disc(float(x), 116.0, 0.2, POLE)
    return c


def brasilia_block() -> Canvas:
    """~250 x 180 m superquadra: slabs on pilotis, an access road with parking, hedges, trees."""
    rng = np.random.default_rng(1960)
    c = Canvas(250.0, 180.0)
    c.rect(0, 0, 250, 6, ROAD)  # surrounding streets
    c.rect(0, 174, 250, 180, ROAD)
    c.rect(6, 85, 244, 95, ROAD)  # internal access road
    c.rect(112, 6, 138, 174, PATH)  # pedestrian axis between the slabs
    # Hedges along the block's edge, with entrances.
    c.line([(6, 8), (244, 8), (244, 172), (6, 172), (6, 8)], 0.9, HEDGE,
           gaps=[(100, 150), (238, 248), (313, 327), (420, 470), (560, 575), (715, 729)])
    # Four slabs on pilotis (their footprints are blocked), a local shopping building.
    for x0, y0 in ((25, 125), (145, 125), (25, 42), (145, 42)):
        c.rect(x0, y0, x0 + 80, y0 + 12.5, SLAB)
    c.rect(185, 150, 235, 163, BUILDING)
    # Parking bays along the access road.
    for x0, x1 in ((12, 105), (145, 238)):
        parking_row(c, rng, x0, x1, 85.1, facing_north=False, fill=0.7)
        parking_row(c, rng, x0, x1, 94.9, facing_north=True, fill=0.7)
    # A fenced playground with one gate.
    c.line([(120, 104), (134, 104), (134, 118), (120, 118), (120, 104)], 0.3, FENCE, gaps=[(4, 9)])
    # Trees in the green areas (avoiding roads, slabs, the playground and the axis).
    avoid = [(6, 70, 244, 110), (110, 6, 140, 174), (20, 38, 110, 58), (140, 38, 230, 58),
             (20, 120, 110, 141), (140, 120, 230, 141), (180, 145, 240, 168), (160, 140, 180, 160)]
    for x, y in scatter(rng, 90, 10, 10, 240, 170, 6.5, avoid=avoid):
        c.disc(x, y, float(rng.uniform(0.25, 0.5)), TRUNK)
    # A bus shelter on the south street's edge.
    c.rect(60, 10, 66, 11.5, KIOSK)
    return c


# Writing --------------------------------------------------------------------


def corners(canvas: Canvas, bottom_left: tuple[float, float]) -> dict[str, tuple[float, float]]:
    frame = LocalFrame(*bottom_left)
    w, h = canvas.w * RESOLUTION, canvas.h * RESOLUTION
    return {"bottom_left": bottom_left, "bottom_right": frame.to_lat_lon(w, 0.0),
            "top_left": frame.to_lat_lon(0.0, h), "top_right": frame.to_lat_lon(w, h)}


def write_site(directory: Path, canvas: Canvas, bottom_left: tuple[float, float], title: str,
               declination: float) -> LocalFrame:
    """The site's files; ``declination``: its magnetic declination, degrees east (for the robot's compass)."""
    directory.mkdir(parents=True, exist_ok=True)
    png = [cv2.IMWRITE_PNG_COMPRESSION, 9]
    cv2.imwrite(str(directory / "map.png"), canvas.grey, png)
    cv2.imwrite(str(directory / "heights.png"), canvas.height, png)
    cv2.imwrite(str(directory / "colors.png"), cv2.cvtColor(canvas.rgb, cv2.COLOR_RGB2BGR), png)
    geo = corners(canvas, bottom_left)
    lines = [
        f"# {title}",
        "# Drawn by maps/tools/draw_sites.py (edit that script, not this file).",
        f"# {canvas.w} x {canvas.h} cells at {RESOLUTION} m = {canvas.w * RESOLUTION:.0f} x "
        f"{canvas.h * RESOLUTION:.0f} m, north-aligned; heights.png / colors.png are the simulator's layers.",
        "image: map.png",
        f"resolution: {RESOLUTION}",
        "origin: [0.0, 0.0, 0.0]",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
        "mode: trinary",
        "geo:",
        *(f"  {name}: [{lat:.8f}, {lon:.8f}]" for name, (lat, lon) in geo.items()),
        f"  magnetic_declination: {declination}  # degrees east of true north, approximate for 2026 (WMM): "
        "check NOAA's calculator for the day of a run",
        "",
    ]
    (directory / "map.yaml").write_text("\n".join(lines))
    return LocalFrame(*bottom_left)


class CourseWriter:
    """Writes ``world.yaml`` files with positions given in map metres, stored as lat/lon."""

    def __init__(self, site: Path, frame: LocalFrame) -> None:
        self.site = site
        self.frame = frame

    def ll(self, x: float, y: float) -> str:
        lat, lon = self.frame.to_lat_lon(x, y)
        return f"latitude: {lat:.8f}, longitude: {lon:.8f}"

    def pt(self, x: float, y: float) -> str:
        lat, lon = self.frame.to_lat_lon(x, y)
        return f"[{lat:.8f}, {lon:.8f}]"

    def write(self, name: str, text: str) -> None:
        # As at the competition: the robot stands at the start line with its GPS fixed; the team sets
        # the origin there (black button, the thesis's state b) and starts the run on the judge's
        # signal (green). The run's clock starts at the green press.
        text = text.rstrip("\n") + ("\nbuttons:  # at the start line: black sets the GPS origin there; green, on the "
                                     "judge's signal, starts the run\n  - {at: 0.5, press: black}\n  - {at: 3.0, press: green}\n")
        d = self.site / "courses" / name
        d.mkdir(parents=True, exist_ok=True)
        header = (f"# Course {self.site.name}/{name}. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.\n"
                  "# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).\n")
        (d / "world.yaml").write_text(header + text.lstrip("\n"))


def competition_courses(w: CourseWriter) -> None:
    w.write("default", f"""
description: Start in the south-east park, final cone by the west hall, ~215 m away through a fence gap.
time_limit: 600
start: {{{w.ll(250, 30)}, heading: 315}}
cones:
  - {{name: final, {w.ll(95, 182)}, final: true}}
obstacles:  # in the world but not on the map: the robot's sonars must find them
  - {{name: crate, shape: box, {w.ll(222, 62)}, size: [1.2, 0.8], heading: 20, height: 0.8, color: [150, 110, 70]}}
  - {{name: barrel, shape: cylinder, {w.ll(176, 112)}, radius: 0.3, height: 0.9, color: [40, 70, 140]}}
  - {{name: trailer, shape: box, {w.ll(125, 140)}, size: [4.0, 2.0], heading: 90, height: 2.2, color: [210, 210, 210]}}
  - {{name: cart, shape: box, {w.ll(100, 170)}, size: [1.6, 1.0], heading: 0, height: 1.1, color: [90, 90, 160]}}
movers:
  - {{name: walker, path: [{w.pt(144, 100)}, {w.pt(144, 140)}], speed: 1.2}}
  - {{name: jogger, path: [{w.pt(60, 108)}, {w.pt(200, 108)}], speed: 2.5}}
""")
    w.write("three_cones", f"""
description: Thesis test 3 - two bonus cones, then the final one near the halls (a simulated Pioneer 3-AT).
time_limit: 1200
start: {{{w.ll(144, 12)}, heading: 0}}
cones:
  - {{name: bonus_1, {w.ll(60, 100)}, bonus: 0.5}}
  - {{name: bonus_2, {w.ll(232, 104)}, bonus: 0.7}}
  - {{name: final, {w.ll(200, 215)}, final: true}}
obstacles:
  - {{name: crate, shape: box, {w.ll(100, 104)}, size: [1.0, 1.0], heading: 0, height: 0.8, color: [150, 110, 70]}}
  - {{name: barrel, shape: cylinder, {w.ll(215, 160)}, radius: 0.3, height: 0.9, color: [40, 70, 140]}}
movers:
  - {{name: walker, path: [{w.pt(160, 108)}, {w.pt(190, 108)}], speed: 1.0}}
""")
    w.write("fine_approach", f"""
description: Thesis test 1 - the robot starts 6 m from the cone, which it sees 20 degrees to its right.
time_limit: 60
start: {{{w.ll(120, 120)}, heading: 0}}
cones:
  - {{name: final, {w.ll(120 + 6 * math.sin(math.radians(20)), 120 + 6 * math.cos(math.radians(20)))}, final: true}}
""")
    w.write("distractors", f"""
description: A cone among orange things a detector must reject, in warm evening light with shadows.
time_limit: 120
start: {{{w.ll(60, 121)}, heading: 90}}
cones:
  - {{name: final, {w.ll(68, 121.5)}, final: true}}
obstacles:
  - {{name: orange_bin, shape: box, {w.ll(66, 117.5)}, size: [0.7, 0.6], heading: 0, height: 1.0, color: [235, 110, 20]}}
  - {{name: site_fence, shape: box, {w.ll(73, 126)}, size: [5.0, 0.08], heading: 0, height: 1.0, color: [240, 100, 30]}}
movers:
  - {{name: person, path: [{w.pt(62, 128)}, {w.pt(72, 128)}], speed: 0.8, shirt: [240, 110, 30]}}
banners:  # flat pictures without a body: a sign on a pole, not on the ground
  - {{name: sign, from: {w.pt(66, 124)}, to: {w.pt(67, 124.3)}, bottom: 1.8, top: 2.4, color: [245, 120, 20]}}
lighting: {{brightness: 0.75, color_temperature: 3800, sun_azimuth: 250, sun_elevation: 15, shadows: true}}
""")


    w.write("real_conditions", f"""
description: What real photos show and the other courses lack - a collared cone before an orange construction fence, a slender 28-inch cone against a red brick wall, a collapsible cone, all into a low sun with glare, motion blur when turning.
time_limit: 300
start: {{{w.ll(20, 130)}, heading: 90}}
cones:
  - {{name: bonus_1, {w.ll(45, 128)}, bonus: 0.5, collar: true}}
  - {{name: bonus_2, {w.ll(75, 140)}, bonus: 0.7, collar: true, shape: slender}}
  - {{name: final, {w.ll(110, 126)}, final: true, collar: true, shape: collapsible}}
obstacles:
  - {{name: brick_wall, shape: box, {w.ll(77.2, 140)}, size: [0.3, 5.0], heading: 90, height: 2.0, color: [160, 62, 42]}}
  - {{name: barrier, shape: box, {w.ll(112.0, 128.2)}, size: [0.5, 2.0], heading: 90, height: 0.9, color: [225, 60, 40]}}
banners:  # flat pictures without a body: the construction fence's mesh right behind the first cone
  - {{name: construction_fence, from: {w.pt(45.6, 125.5)}, to: {w.pt(45.6, 131)}, bottom: 0.0, top: 1.1, color: [245, 110, 25]}}
lighting: {{brightness: 0.85, color_temperature: 3600, sun_azimuth: 95, sun_elevation: 9, shadows: true, exposure: 0.033, glare: true}}
""")


def brasilia_courses(w: CourseWriter) -> None:
    w.write("odometry_route", f"""
description: Thesis test 2 - start and goal given as GPS on a Brasilia block; the route goes around a slab.
time_limit: 600
start: {{{w.ll(20, 90)}, heading: 90}}
cones:
  - {{name: final, {w.ll(170, 150)}, final: true}}
movers:
  - {{name: resident, path: [{w.pt(137, 20)}, {w.pt(137, 160)}], speed: 1.1}}  # east of the fenced playground
""")


def main(argv: list[str] | None = None) -> None:
    import argparse

    parser = argparse.ArgumentParser(description="Draw the project's sites and courses (deterministic).")
    parser.add_argument("--out", type=Path, default=ROOT / "maps", help="directory to write the sites into")
    maps = parser.parse_args(argv).out
    field = write_site(maps / "competition_field", competition_field(), (37.6583, -121.888),
                       "RoboMagellan competition field (drawn), next to the RoboGames venue in Pleasanton, CA",
                       declination=12.9)
    competition_courses(CourseWriter(maps / "competition_field", field))
    block = write_site(maps / "brasilia_block", brasilia_block(), (-15.7654, -47.8726),
                       "A superquadra-like city block in Brasilia (drawn), at the thesis's IDA map corner",
                       declination=-22.4)
    brasilia_courses(CourseWriter(maps / "brasilia_block", block))


if __name__ == "__main__":
    main()
