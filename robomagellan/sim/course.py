"""Courses: what one simulated run happens in (``maps/<site>/courses/<course>/world.yaml``).

A course names its start pose, its cones (bonus ones with a score multiplier,
exactly one final), and what the world holds that the site's map does not:
obstacles the robot does not know about, people walking back and forth,
flat orange things that only the camera sees, the light, GPS conditions,
sensor faults and scripted button presses or RF events. The full format is in
``docs/sites.md``.

Positions are WGS84 ``latitude``/``longitude`` by default (``[lat, lon]``
pairs in lists); with ``coordinates: map`` at the top of the file they are
``x``/``y`` metres in the site map's frame (``[x, y]`` pairs). Headings are
compass degrees: 0 = north, 90 = east, clockwise.

Courses are found by :func:`resolve_course`: ``site/course``, a bare course
name if only one site has it, or the path of any ``world.yaml`` (or of its
directory). A ``world.yaml``'s map is its ``map:`` key (relative to the
``world.yaml``), or else the first ``map.yaml`` in its own directory or one of
its three parents - which, for ``maps/<site>/courses/<course>/world.yaml``,
is ``maps/<site>/map.yaml``.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..executive.topics import SONAR_NAMES
from ..fileio import ConfigError, YamlDoc, check_regular_file, read_yaml
from ..geo.costmap import LETHAL
from ..robot.profile import MAX_CEP
from ..runtime.params import did_you_mean
from ..fields import Fields
from .site import Site, load_site

MAPS_ROOT = Path(__file__).resolve().parents[2] / "maps"
DEFAULT_COURSE = "competition_field/default"
CONE_HEIGHT = 0.457  # m: an 18-inch traffic cone
CONE_BASE = 0.28  # m, side of its square base
SENSORS = ("gps", "imu", "camera", "encoders", "bumper", *SONAR_NAMES)
FAULT_MODES = ("ok", "off", "stuck")
#: the longest a course can script anything (s): a day; a run's time limit, a fault's or an outage's end
MAX_TIME = 86400.0
#: the largest a thing in the world may be (m): a building's side, a banner's height
MAX_SIZE = 100.0
#: the variables a course gives a behaviour besides the cones' own names (``cone<k>`` too)
COURSE_NAMES = ("final", "map", "cone_count", "time_limit")


@dataclass(frozen=True)
class Place:
    """A point of the course, in world metres and WGS84."""

    x: float
    y: float
    latitude: float
    longitude: float


@dataclass(frozen=True)
class StartPose:
    place: Place
    theta: float  # world yaw, radians
    heading: float  # compass degrees, as written


@dataclass(frozen=True)
class ConeShape:
    """A kind of traffic cone as the camera and the physics see it."""

    height: float  # m
    base: float  # m, side of its square base
    #: the silhouette from the ground up: (height, radius) pairs, m
    profile: tuple[tuple[float, float], ...]
    #: the white reflective bands its collared version has: (from, to) heights, m
    collars: tuple[tuple[float, float], ...]

    def radius_at(self, z: float) -> float:
        """The silhouette's half width at height ``z`` (linear between the profile's points)."""
        for (h0, r0), (h1, r1) in zip(self.profile, self.profile[1:]):
            if h0 <= z <= h1 and h1 > h0:
                return r0 + (r1 - r0) * (z - h0) / (h1 - h0)
        return self.profile[0][1] if z < self.profile[0][0] else self.profile[-1][1]


#: the cones a course can use. The RoboMagellan cone is the squat 18-inch one; roadworks use slender 28-inch
#: cones (two white bands when collared) and collapsible ones (stacked rings, narrower at each step)
CONE_SHAPES = {
    "traffic": ConeShape(CONE_HEIGHT, CONE_BASE, ((0.0, CONE_BASE / 2), (0.03, CONE_BASE / 2), (0.03, 0.125),
                                                  (CONE_HEIGHT, 0.022)), ((0.22, 0.33),)),
    "slender": ConeShape(0.71, 0.36, ((0.0, 0.18), (0.035, 0.18), (0.035, 0.13), (0.71, 0.02)),
                         ((0.33, 0.43), (0.48, 0.63))),
    "collapsible": ConeShape(0.50, 0.34, ((0.0, 0.17), (0.03, 0.17), (0.03, 0.14), (0.16, 0.115), (0.16, 0.10),
                                          (0.30, 0.075), (0.30, 0.065), (0.50, 0.02)), ((0.20, 0.28),)),
}


@dataclass(frozen=True)
class ConeSpec:
    name: str
    place: Place
    final: bool
    bonus: float | None  # score multiplier for touching it (bonus cones)
    collar: bool = False  # white reflective bands (some cones have them: CONE_SHAPES says where)
    shape: str = "traffic"  # a key of CONE_SHAPES

    @property
    def form(self) -> ConeShape:
        return CONE_SHAPES[self.shape]


@dataclass(frozen=True)
class ObstacleSpec:
    """A static body in the world but not on the map: a ``box`` or a ``cylinder``."""

    name: str
    shape: str
    place: Place
    theta: float
    length: float  # box: along theta; cylinder: diameter
    width: float
    height: float
    color: tuple[int, int, int]


@dataclass(frozen=True)
class MoverSpec:
    """Someone walking a polyline back and forth."""

    name: str
    path: tuple[tuple[float, float], ...]  # world metres
    speed: float
    radius: float
    height: float
    shirt: tuple[int, int, int]
    trousers: tuple[int, int, int]


@dataclass(frozen=True)
class BannerSpec:
    """A flat vertical picture (a sign, a tarp) with no body: only the camera sees it."""

    name: str
    a: tuple[float, float]
    b: tuple[float, float]
    bottom: float
    top: float
    color: tuple[int, int, int]


@dataclass(frozen=True)
class Lighting:
    brightness: float = 1.0
    color_temperature: float = 6500.0  # kelvin; 6500 = neutral daylight
    sun_azimuth: float = 200.0  # compass degrees
    sun_elevation: float = 45.0  # degrees
    shadows: bool = False
    #: the camera's exposure time (s): turning while the shutter is open smears the frame sideways
    #: (0: a frame taken in an instant; a real camera in dim light takes 1/30 s)
    exposure: float = 0.0
    #: the low sun in (or near) the field of view washes the frame out: veiling glare and a flare
    glare: bool = False


@dataclass(frozen=True)
class GpsConditions:
    cep: float | None = None  # overrides the robot profile's
    bias_fraction: float = 0.8  # share of the error variance that wanders slowly
    bias_time: float = 60.0  # s, correlation time of the wandering bias
    outages: tuple[tuple[float, float], ...] = ()  # [from, until) in seconds of run time


@dataclass(frozen=True)
class SensorFault:
    sensor: str
    mode: str = "ok"
    dropout: float = 0.0  # probability of losing each reading
    start: float = 0.0
    until: float = math.inf


@dataclass(frozen=True)
class ButtonPress:
    at: float
    button: str  # green / black
    duration: float


@dataclass(frozen=True)
class RfEvent:
    at: float
    trigger: bool | None
    manual: bool | None


@dataclass(frozen=True, eq=False)
class Course:
    """A parsed, checked ``world.yaml`` with its site."""

    name: str
    path: Path
    site: Site
    description: str
    time_limit: float
    start: StartPose
    cones: tuple[ConeSpec, ...]
    obstacles: tuple[ObstacleSpec, ...] = ()
    movers: tuple[MoverSpec, ...] = ()
    banners: tuple[BannerSpec, ...] = ()
    lighting: Lighting = Lighting()
    #: (time, lighting from then on): clouds, dusk
    lighting_changes: tuple[tuple[float, Lighting], ...] = ()
    gps: GpsConditions = GpsConditions()
    faults: tuple[SensorFault, ...] = ()
    buttons: tuple[ButtonPress, ...] = ()
    rf_events: tuple[RfEvent, ...] = ()
    doc: YamlDoc | None = field(default=None, repr=False)

    @property
    def final_cone(self) -> ConeSpec:
        return next(c for c in self.cones if c.final)

    def announced_variables(self) -> dict[str, Any]:
        """What the course announces to the teams, as world-model variables.

        The cones' coordinates by name and in course order (``final.latitude``,
        ``cone1.latitude``, ...), which of them is the final one
        (``final.number``: the final cone is ``cone<final.number>``), the map's
        bottom-left corner and the run's time limit: the same on the
        simulator and on the real robot.
        """
        out: dict[str, Any] = {}
        for k, cone in enumerate(self.cones, start=1):
            for prefix in (cone.name, f"cone{k}"):
                out[f"{prefix}.latitude"] = cone.place.latitude
                out[f"{prefix}.longitude"] = cone.place.longitude
        final = self.final_cone
        out["final.latitude"], out["final.longitude"] = final.place.latitude, final.place.longitude
        out["final.number"] = self.cones.index(final) + 1
        out["cone_count"] = len(self.cones)
        bl = self.site.costmap.geo.bottom_left  # type: ignore[union-attr]
        out["map.bottom_left.latitude"], out["map.bottom_left.longitude"] = bl
        out["time_limit"] = self.time_limit
        return out

    def error(self, key_path: str, message: str) -> ConfigError:
        """An error about one of this file's fields (with its line)."""
        if self.doc is None:
            return ConfigError(self.path, message, field_name=key_path)
        return self.doc.error(key_path, message)


# Finding courses ------------------------------------------------------------


def list_courses(maps_root: Path = MAPS_ROOT) -> list[str]:
    """Every ``site/course`` under ``maps_root``."""
    return sorted(f"{p.parents[2].name}/{p.parent.name}" for p in maps_root.glob("*/courses/*/world.yaml"))


def resolve_course(spec: str | Path, maps_root: Path = MAPS_ROOT) -> Path:
    """The ``world.yaml`` for ``site/course``, a unique bare course name, or a path."""
    text = str(spec)
    path = Path(text)
    if path.is_dir() and os.path.lexists(path / "world.yaml"):
        return check_regular_file(path / "world.yaml", "course file")
    if path.is_file() or text.endswith((".yaml", ".yml")):
        return check_regular_file(path, "course file")
    known = list_courses(maps_root)
    if "/" in text:
        site, _, course = text.partition("/")
        candidate = maps_root / site / "courses" / course / "world.yaml"
        if candidate.is_file():
            return candidate
    else:
        matches = [k for k in known if k.split("/", 1)[1] == text]
        if len(matches) == 1:
            site, course = matches[0].split("/", 1)
            return maps_root / site / "courses" / course / "world.yaml"
        if len(matches) > 1:
            raise ConfigError(f"course '{text}'", f"is in several sites: {', '.join(matches)}; say which")
    if path.is_dir():  # not a shipped course's name either
        raise ConfigError(path, "is a folder without a world.yaml (give a course's world.yaml, or its folder)")
    bare = sorted({k.split("/", 1)[1] for k in known})
    raise ConfigError(f"course '{text}'", f"is not a known course{did_you_mean(text, known + bare)} "
                                          f"(known: {', '.join(known)}; or give the path of a world.yaml)")


def find_map(world_yaml: Path, doc: YamlDoc) -> Path:
    """The map of a course: its ``map:`` key, or the nearest ``map.yaml`` above it."""
    if doc.get("map") is not None:
        p = Path(doc.text("map"))
        p = p if p.is_absolute() else world_yaml.parent / p
        if not os.path.lexists(p):
            raise doc.error("map", f"map file {str(p)!r} does not exist")
        return p  # a map.yaml that is not a regular file is the map reader's to refuse
    for d in [world_yaml.parent, *list(world_yaml.parents)[1:4]]:
        if os.path.lexists(d / "map.yaml"):
            return d / "map.yaml"
    raise ConfigError(world_yaml, "no map: key and no map.yaml in this directory or the three above it",
                      field_name="map")


# Parsing --------------------------------------------------------------------


class _Reader:
    def __init__(self, doc: YamlDoc, site: Site) -> None:
        self.doc = doc
        self.site = site
        self.gps = doc.get("coordinates", "gps") == "gps"
        self.w, self.h = site.costmap.size_m

    def place(self, f: Fields, what: str, on_free_cell: bool = False) -> Place:
        if self.gps:
            lat = f.number("latitude", minimum=-90.0, maximum=90.0)
            lon = f.number("longitude", minimum=-180.0, maximum=180.0)
            x, y = (float(v) for v in self.site.to_world(lat, lon))
            key = "latitude"
        else:
            x, y = f.number("x"), f.number("y")
            lat, lon = (float(v) for v in self.site.to_lat_lon(x, y))
            key = "x"
        self.check_on_map(f, key, x, y, what)
        if on_free_cell and self.site.costmap.value_at(x, y) != 0:
            raise f.error(key, f"{what} is inside an obstacle of the map ({x:.1f}, {y:.1f} m in the map frame)")
        return Place(x, y, lat, lon)

    def check_on_map(self, f: Fields, key: str, x: float, y: float, what: str) -> None:
        if not self.site.contains(x, y):
            raise f.error(key, f"{what} is off the map: ({x:.1f}, {y:.1f}) m in the map frame, which covers "
                               f"{self.w:.0f} x {self.h:.0f} m ({self.site.map_path})")

    def points(self, f: Fields, key: str, what: str) -> tuple[tuple[float, float], ...]:
        out = []
        for a, b in f.points(key, minimum=2):
            x, y = (float(v) for v in self.site.to_world(a, b)) if self.gps else (a, b)
            self.check_on_map(f, key, x, y, what)
            out.append((x, y))
        return tuple(out)

    def pair(self, f: Fields, key: str, what: str) -> tuple[float, float]:
        a, b = f.numbers(key, 2)
        x, y = (float(v) for v in self.site.to_world(a, b)) if self.gps else (a, b)
        self.check_on_map(f, key, x, y, what)
        return x, y

    def theta(self, f: Fields, key: str = "heading") -> tuple[float, float]:
        heading = f.number(key, 0.0, minimum=-360.0, maximum=360.0)
        return self.site.heading_to_world(heading), heading

    def free_path(self, f: Fields, key: str, points: tuple[tuple[float, float], ...], what: str) -> None:
        """Every leg of ``points`` has a length and crosses no impassable cell of the map."""
        cm = self.site.costmap
        for k, (a, b) in enumerate(zip(points, points[1:]), start=1):
            length = math.dist(a, b)
            if length < 1e-6:
                raise f.error(key, f"{what}: leg {k} has no length ({a[0]:.1f}, {a[1]:.1f}) to itself; "
                                   "remove the repeated point")
            steps = max(2, math.ceil(length / (cm.resolution / 2)) + 1)
            xs = [a[0] + (b[0] - a[0]) * t / (steps - 1) for t in range(steps)]
            ys = [a[1] + (b[1] - a[1]) * t / (steps - 1) for t in range(steps)]
            blocked = cm.value_at(xs, ys) == LETHAL
            if blocked.any():
                at = int(blocked.argmax())
                raise f.error(key, f"{what} walks through an obstacle of the map on leg {k}, at ({xs[at]:.1f}, "
                                   f"{ys[at]:.1f}) m in the map frame: people walk round buildings")


LIGHT_KEYS = ("brightness", "color_temperature", "sun_azimuth", "sun_elevation", "shadows", "exposure", "glare")


def _lighting(f: Fields, base: Lighting) -> Lighting:
    """Lighting from ``f``'s keys, the others from ``base``."""
    return Lighting(f.number("brightness", base.brightness, minimum=0.05, maximum=3.0),
                    f.number("color_temperature", base.color_temperature, minimum=1500.0, maximum=15000.0),
                    f.number("sun_azimuth", base.sun_azimuth, minimum=-360.0, maximum=360.0),
                    f.number("sun_elevation", base.sun_elevation, minimum=1.0, maximum=90.0),
                    f.boolean("shadows", base.shadows),
                    f.number("exposure", base.exposure, minimum=0.0, maximum=0.25),
                    f.boolean("glare", base.glare))


def _inside(obstacle: ObstacleSpec, x: float, y: float, margin: float) -> bool:
    """Whether (x, y) is within ``margin`` of the obstacle's footprint."""
    dx, dy = x - obstacle.place.x, y - obstacle.place.y
    if obstacle.shape == "cylinder":
        return math.hypot(dx, dy) <= obstacle.length / 2 + margin
    c, s = math.cos(obstacle.theta), math.sin(obstacle.theta)
    u, v = c * dx + s * dy, -s * dx + c * dy
    return abs(u) <= obstacle.length / 2 + margin and abs(v) <= obstacle.width / 2 + margin


def _check_cone_names(cones: list[tuple[str, Fields, ConeSpec]]) -> None:
    """A cone's name becomes variables (``<name>.latitude``): none may be one the course gives itself."""
    for name, f, cone in cones:
        if re.fullmatch(r"cone[0-9]+", name):
            raise f.error("name", f"'{name}' is a name the course gives a cone by its number (cone1 is the first "
                                  "in the file); give this one a name of its own")
        if name == "final" and not cone.final:
            raise f.error("name", "'final' names the final cone among the course's variables; give this bonus "
                                  "cone another name")
        head = name.split(".", 1)[0]
        if head in COURSE_NAMES[1:] or (head == "final" and name != "final"):
            raise f.error("name", f"'{name}' would hide the course's own variables {head}.* (the course gives "
                                  "final.*, map.*, cone_count and time_limit): give the cone another name")


def _unique(names: list[tuple[str, Fields]], kind: str) -> None:
    seen: set[str] = set()
    for name, f in names:
        if name in seen:
            raise f.error("name", f"two {kind} are called {name!r}")
        seen.add(name)


def load_course(spec: str | Path, maps_root: Path = MAPS_ROOT) -> Course:
    """Resolve, read and check a course; every mistake is a ``ConfigError`` naming file and field."""
    path = resolve_course(spec, maps_root)
    doc = read_yaml(path, "course file")
    top = Fields(doc)
    top.only("map", "coordinates", "name", "description", "time_limit", "start", "cones", "obstacles", "movers",
             "banners", "lighting", "gps", "sensors", "buttons", "rf")
    top.text("coordinates", "gps", choices=("gps", "map"))
    site = load_site(find_map(path, doc))
    r = _Reader(doc, site)
    coord_keys = ("latitude", "longitude") if r.gps else ("x", "y")

    start_f = top.node("start")
    start_f.only(*coord_keys, "heading")
    theta, heading = r.theta(start_f)
    start = StartPose(r.place(start_f, "the start", on_free_cell=True), theta, heading)

    cones = []
    for f in top.nodes("cones"):
        f.only("name", *coord_keys, "final", "bonus", "collar", "shape")
        name = f.text("name")
        final = f.boolean("final", False)
        bonus = f.number("bonus", minimum=0.1, maximum=0.9) if f.has("bonus") else None
        if final == (bonus is not None):
            raise f.error("final" if final else "name", "a cone is either final (final: true) or a bonus cone "
                                                        "(bonus: <score multiplier 0.1-0.9>), not both or neither")
        cones.append((name, f, ConeSpec(name, r.place(f, f"cone {name!r}", on_free_cell=True), final, bonus,
                                        f.boolean("collar", False),
                                        f.text("shape", "traffic", choices=tuple(CONE_SHAPES)))))
    if not cones:
        raise top.error("cones", "a course needs at least its final cone")
    finals = [c for _, _, c in cones if c.final]
    if len(finals) != 1:
        raise top.error("cones", f"exactly one cone must be final (final: true); found {len(finals)}")
    _unique([(n, f) for n, f, _ in cones], "cones")
    _check_cone_names(cones)

    obstacles = []
    for f in top.nodes("obstacles"):
        f.only("name", "shape", *coord_keys, "heading", "size", "radius", "height", "color")
        name = f.text("name")
        shape = f.text("shape", choices=("box", "cylinder"))
        if shape == "box":
            length, width = f.numbers("size", 2)
            if not (0 < length <= MAX_SIZE and 0 < width <= MAX_SIZE):
                raise f.error("size", f"must be [length, width] in metres, each > 0 and <= {MAX_SIZE:g}, "
                                      f"got {[length, width]}")
        else:
            length = width = 2 * f.number("radius", positive=True, maximum=MAX_SIZE / 2)
        theta_o, _ = r.theta(f)
        obstacles.append((name, f, ObstacleSpec(name, shape, r.place(f, f"obstacle {name!r}"), theta_o, length,
                                                width, f.number("height", 1.0, positive=True, maximum=MAX_SIZE),
                                                f.color("color", (150, 110, 70)))))
    _unique([(n, f) for n, f, _ in obstacles], "obstacles")
    # (the start is checked against the robot's whole footprint when the world is built: sim/backend.py)
    for cone_name, f, cone in cones:
        for name, _, o in obstacles:
            if _inside(o, cone.place.x, cone.place.y, CONE_BASE / 2):
                raise f.error(coord_keys[0], f"cone {cone_name!r} is inside obstacle {name!r} of the course "
                                             f"({cone.place.x:.1f}, {cone.place.y:.1f} m in the map frame)")

    movers = []
    for f in top.nodes("movers"):
        f.only("name", "path", "speed", "radius", "height", "shirt", "trousers")
        name = f.text("name")
        path_m = r.points(f, "path", f"mover {name!r}")
        r.free_path(f, "path", path_m, f"mover {name!r}")
        movers.append((name, f, MoverSpec(name, path_m,
                                          f.number("speed", 1.2, positive=True, maximum=10.0),
                                          f.number("radius", 0.25, positive=True, maximum=2.0),
                                          f.number("height", 1.75, positive=True, maximum=3.0),
                                          f.color("shirt", (60, 90, 150)), f.color("trousers", (40, 40, 60)))))
    _unique([(n, f) for n, f, _ in movers], "movers")

    banners = []
    for f in top.nodes("banners"):
        f.only("name", "from", "to", "bottom", "top", "color")
        name = f.text("name")
        ends = r.pair(f, "from", f"banner {name!r}"), r.pair(f, "to", f"banner {name!r}")
        if math.dist(*ends) < 1e-6:
            raise f.error("", f"banner {name!r} has no length: from and to are the same point")
        bottom = f.number("bottom", 0.0, minimum=0.0, maximum=MAX_SIZE)
        top_h = f.number("top", positive=True, maximum=MAX_SIZE)
        if not top_h > bottom:
            raise f.error("top", f"must be above bottom ({bottom} m)")
        banners.append((name, f, BannerSpec(name, ends[0], ends[1], bottom, top_h, f.color("color", (240, 110, 20)))))
    _unique([(n, f) for n, f, _ in banners], "banners")

    light_f = top.node("lighting", {})
    light_f.only(*LIGHT_KEYS, "changes")
    lighting = _lighting(light_f, Lighting())
    light_changes = []
    for f in light_f.nodes("changes"):
        f.only("at", *LIGHT_KEYS)
        light_changes.append((f.number("at", minimum=0.0, maximum=MAX_TIME), _lighting(f, lighting)))

    gps_f = top.node("gps", {})
    gps_f.only("cep", "bias_fraction", "bias_time", "outages")
    outages = []
    for k, (a, b) in enumerate(gps_f.points("outages", minimum=1) if gps_f.has("outages") else []):
        if not 0 <= a < b <= MAX_TIME:
            raise doc.error(f"{gps_f.path('outages')}[{k}]", f"must be [from, until] seconds with 0 <= from < until "
                                                               f"<= {MAX_TIME:g}, got {[a, b]}")
        outages.append((a, b))
    gps = GpsConditions(gps_f.number("cep", positive=True, maximum=MAX_CEP) if gps_f.has("cep") else None,
                        gps_f.number("bias_fraction", 0.8, minimum=0.0, maximum=1.0),
                        gps_f.number("bias_time", 60.0, positive=True, maximum=MAX_TIME), tuple(outages))

    faults = []
    sensors_f = top.node("sensors", {})
    sensors_f.only(*SENSORS)
    for name in sensors_f.data:
        f = sensors_f.node(name)
        f.only("mode", "dropout", "from", "until")
        if isinstance(f.data.get("mode"), bool):  # YAML 1.1 reads a bare off / on as a boolean
            f.data["mode"] = "ok" if f.data["mode"] else "off"
        start_s = f.number("from", 0.0, minimum=0.0, maximum=MAX_TIME)
        until = f.number("until", minimum=0.0, maximum=MAX_TIME) if f.has("until") else math.inf
        if until < start_s:
            raise f.error("until", f"must be at least from ({start_s:g} s): a fault ends after it begins")
        faults.append(SensorFault(name, f.text("mode", "ok", choices=FAULT_MODES),
                                  f.number("dropout", 0.0, minimum=0.0, maximum=1.0), start_s, until))

    buttons = []
    for f in top.nodes("buttons"):
        f.only("at", "press", "duration")
        buttons.append(ButtonPress(f.number("at", minimum=0.0, maximum=MAX_TIME),
                                   f.text("press", choices=("green", "black")),
                                   f.number("duration", 0.5, positive=True, maximum=60.0)))
    rf = []
    for f in top.nodes("rf"):
        f.only("at", "trigger", "mode")
        mode = f.text("mode", choices=("manual", "autonomous")) if f.has("mode") else None
        trigger = f.boolean("trigger") if f.has("trigger") else None
        if mode is None and trigger is None:
            raise f.error("at", "an RF event changes the trigger (trigger: true/false) or the mode (mode: manual)")
        rf.append(RfEvent(f.number("at", minimum=0.0, maximum=MAX_TIME), trigger,
                          None if mode is None else mode == "manual"))

    name = top.text("name", f"{site.name}/{path.parent.name}")
    return Course(
        name=name, path=path, site=site, description=top.text("description", ""),
        time_limit=top.number("time_limit", 600.0, positive=True, maximum=MAX_TIME), start=start,
        cones=tuple(c for _, _, c in cones), obstacles=tuple(o for _, _, o in obstacles),
        movers=tuple(m for _, _, m in movers), banners=tuple(b for _, _, b in banners), lighting=lighting,
        lighting_changes=tuple(sorted(light_changes, key=lambda c: c[0])), gps=gps,
        faults=tuple(faults), buttons=tuple(buttons), rf_events=tuple(rf), doc=doc,
    )
