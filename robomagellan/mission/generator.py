"""Random but valid courses on any site: what ``python -m robomagellan course generate`` writes.

A team tunes a behaviour on the courses it has; a course it has never seen
is where the behaviour shows what it is worth. Given a site (its map) and a
seed, :func:`generate_course` draws a course the way a RoboMagellan
organiser would lay one out, and checks as it goes that the course is fair:

- the start and the cones stand in open ground of the site's main free
  region (the robot fits all round them; on ``hard`` some cones stand by a
  wall), each cone a leg of tens of metres from the stop before it along
  the shortest collision-free route on the map inflated as the planner
  inflates it (:mod:`robomagellan.functional.planner.reference`);
- the legs are chosen to go through the site's narrow passages - fence and
  hedge gaps, corridors, footbridges, 1.6-3.6 m wide - as often as the
  difficulty says, when the site has any on the way;
- obstacles the map does not show stand by the route (some on it) and
  beside the cones, always with room to pass them on either side (the
  fastest possible run stays what the map says) and a way to touch every
  cone;
- people walk across the route, and (``hard``) along it toward the robot;
- the GPS receiver's CEP, its outages, sensor faults (a sonar stuck or off,
  dropouts) and the light vary with the seed.

Everything here is pure: a site, a robot profile and a seed in, a
:class:`GeneratedCourse` (map-frame metres) out; the same seed gives the same
course. :func:`world_yaml` writes it in the course format of ``docs/sites.md``
(WGS84, like the shipped courses).
"""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..functional.planner.cspace import ConfigurationSpace
from ..functional.planner.passages import samples as _samples
from ..functional.planner.passages import widths_across
from ..functional.planner.reference import ReferenceGraph, ReferenceRoute, ReferenceTree
from ..sim.site import Site

#: a passage narrower than this (m, wall to wall) is a gap the course should lead through
GAP_WIDTH = 3.6
#: how far (m) each side of the route the passage width is looked for
_WIDTH_REACH = GAP_WIDTH / 2 + 0.6
CONE_COLOURS = ((150, 110, 70), (40, 70, 140), (210, 210, 210), (90, 90, 160), (60, 60, 60), (170, 40, 40),
                (200, 190, 60), (30, 110, 60))


@dataclass(frozen=True)
class Difficulty:
    """How hard a generated course is: what it holds besides the map, and how bad the sensors are."""

    name: str
    #: the GPS receiver's CEP (m), drawn uniformly
    cep: tuple[float, float]
    #: chance of each of up to ``outages`` GPS outages of ``outage_length`` seconds
    outage_chance: float
    outages: int
    outage_length: tuple[float, float]
    #: chance that a leg is chosen among the ones through a narrow passage (when there is one)
    gap_chance: float
    #: unmapped obstacles by the route, per 100 m of leg
    obstacles_per_100m: float
    #: chance of an unmapped obstacle beside each cone
    cone_obstacle_chance: float
    #: people walking across the route, per leg
    walkers: tuple[int, int]
    #: chance of someone walking along the route, toward the robot, per leg
    head_on_chance: float
    #: chance of a sonar stuck or off (from some time on), and of camera / GPS dropouts
    sonar_fault_chance: float
    dropout_chance: float
    #: chance that a cone stands within 0.9-1.5 m of the map's obstacles (by a wall, a tree)
    cone_by_wall_chance: float
    #: the light's brightness range, and the chance of a change (a cloud) during the run
    brightness: tuple[float, float]
    light_change_chance: float


DIFFICULTIES = {
    "easy": Difficulty("easy", (1.5, 2.5), 0.0, 0, (0.0, 0.0), 0.3, 1.0, 0.2, (0, 1), 0.0, 0.0, 0.0, 0.0,
                       (0.8, 1.2), 0.0),
    "normal": Difficulty("normal", (2.0, 3.5), 0.3, 1, (5.0, 20.0), 0.6, 2.0, 0.5, (0, 1), 0.2, 0.15, 0.2, 0.15,
                         (0.6, 1.25), 0.2),
    "hard": Difficulty("hard", (3.0, 5.0), 0.5, 2, (5.0, 30.0), 0.9, 3.0, 0.8, (1, 2), 0.4, 0.35, 0.35, 0.35,
                       (0.5, 1.3), 0.35),
}


@dataclass(frozen=True)
class GeneratedCone:
    name: str
    x: float
    y: float
    final: bool
    bonus: float | None


@dataclass(frozen=True)
class GeneratedObstacle:
    name: str
    shape: str  # box / cylinder
    x: float
    y: float
    theta: float  # map-frame yaw (rad)
    length: float  # box: along theta; cylinder: diameter
    width: float
    height: float
    color: tuple[int, int, int]

    @property
    def radius(self) -> float:
        """The disc round it (m)."""
        return 0.5 * math.hypot(self.length, self.width) if self.shape == "box" else 0.5 * self.length


@dataclass(frozen=True)
class GeneratedMover:
    name: str
    path: tuple[tuple[float, float], ...]
    speed: float
    #: "crossing" the route or walking "along" it
    kind: str


@dataclass(frozen=True)
class GeneratedFault:
    sensor: str
    mode: str  # ok (dropouts only) / off / stuck
    start: float = 0.0
    until: float = math.inf
    dropout: float = 0.0


@dataclass(frozen=True)
class GeneratedLeg:
    """One leg's route on the inflated map, and the narrowest passage it goes through."""

    start: str
    goal: str
    path: np.ndarray = field(repr=False)
    length_m: float
    #: wall to wall (m); inf when the leg has no passage narrower than GAP_WIDTH
    narrowest_gap: float


@dataclass(frozen=True)
class GeneratedCourse:
    """A course in the site map's frame (metres, yaw radians CCW from the map's x axis)."""

    site: str
    seed: int
    difficulty: str
    start: tuple[float, float, float]
    cones: tuple[GeneratedCone, ...]
    legs: tuple[GeneratedLeg, ...]
    obstacles: tuple[GeneratedObstacle, ...]
    movers: tuple[GeneratedMover, ...]
    cep: float
    bias_time: float
    outages: tuple[tuple[float, float], ...]
    faults: tuple[GeneratedFault, ...]
    lighting: dict[str, float | bool]
    lighting_changes: tuple[tuple[float, dict[str, float]], ...]
    time_limit: float
    #: the route through the cones at the robot's top speed (s)
    fastest_s: float

    @property
    def name(self) -> str:
        return f"{self.site}/generated-{self.difficulty}-{self.seed}"

    @property
    def description(self) -> str:
        gaps = [leg.narrowest_gap for leg in self.legs if math.isfinite(leg.narrowest_gap)]
        through = f", through passages of {', '.join(f'{g:.1f}' for g in gaps)} m" if gaps else ""
        length = sum(leg.length_m for leg in self.legs)
        return (f"Generated ({self.difficulty}, seed {self.seed}): {len(self.cones)} cone(s), {length:.0f} m of "
                f"route{through}; {len(self.obstacles)} obstacle(s) off the map, {len(self.movers)} walker(s), "
                f"GPS CEP {self.cep:.1f} m.")


class GenerationError(ValueError):
    """The site has no room for a course (no open ground, no cone far enough away)."""


def course_rng(site: str, seed: int, difficulty: str, cones: int | None) -> np.random.Generator:
    """The generator's random numbers: the same for the same site name, seed, difficulty and cone count."""
    key = zlib.crc32(f"{site}|{difficulty}|{cones}".encode())
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, key])


def generate_course(site: Site, cspace: ConfigurationSpace, seed: int, *, cones: int | None = None,
                    difficulty: str = "normal", top_speed: float = 1.2,
                    graph: ReferenceGraph | None = None) -> GeneratedCourse:
    """A random course on ``site`` (see the module's docstring).

    ``cspace`` is the site's map inflated for the robot as its planner
    inflates it (``mission.course_check.site_cspace``); ``top_speed`` the
    robot's (m/s), for the fastest possible run and the time limit;
    ``cones`` how many (the final one included; default 1-3, drawn).
    Raises :class:`GenerationError` when the site has no room for a course.
    """
    if difficulty not in DIFFICULTIES:
        raise ValueError(f"difficulty must be one of {', '.join(DIFFICULTIES)}, got {difficulty!r}")
    if cones is not None and not 1 <= cones <= 9:
        raise ValueError(f"cones must be 1..9, got {cones!r}")
    d = DIFFICULTIES[difficulty]
    rng = course_rng(site.name, seed, difficulty, cones)
    count = int(rng.integers(1, 4)) if cones is None else cones
    layout = _Layout(site, cspace, graph or ReferenceGraph(cspace))
    start = layout.pick_start(rng)
    heading = float(rng.uniform(-math.pi, math.pi))
    stops = [start]
    legs: list[GeneratedLeg] = []
    cone_specs: list[GeneratedCone] = []
    for k in range(count):
        final = k == count - 1
        name = "final" if final else f"bonus_{k + 1}"
        goal, leg = layout.pick_leg(rng, stops, d, cone_name=name, previous="start" if k == 0 else
                                    cone_specs[-1].name)
        stops.append(goal)
        legs.append(leg)
        bonus = None if final else round(float(rng.uniform(0.3, 0.8)) * 20) / 20
        cone_specs.append(GeneratedCone(name, goal[0], goal[1], final, bonus))
    obstacles = layout.place_obstacles(rng, d, start, cone_specs, legs)
    movers = layout.place_movers(rng, d, start, cone_specs, legs, obstacles)
    length = sum(leg.length_m for leg in legs)
    fastest = length / top_speed
    cep = round(float(rng.uniform(*d.cep)), 1)
    outages = []
    for _ in range(d.outages):
        if rng.random() < d.outage_chance:
            at = float(rng.uniform(10.0, max(20.0, 1.5 * fastest)))
            outages.append((round(at, 1), round(at + float(rng.uniform(*d.outage_length)), 1)))
    faults = _faults(rng, d, fastest)
    lighting, changes = _lighting(rng, d, fastest)
    time_limit = 30.0 * math.ceil(max(240.0, 3.0 * fastest + 90.0) / 30.0)
    return GeneratedCourse(site.name, seed, difficulty, (start[0], start[1], heading), tuple(cone_specs),
                           tuple(legs), tuple(obstacles), tuple(movers), cep,
                           round(float(rng.uniform(40.0, 120.0))), tuple(sorted(outages)), tuple(faults), lighting,
                           changes, time_limit, fastest)


def _faults(rng: np.random.Generator, d: Difficulty, fastest: float) -> list[GeneratedFault]:
    faults = []
    if rng.random() < d.sonar_fault_chance:
        # the front sonars matter most to the robot: they are the likelier ones here
        weights = np.array([1, 1, 2, 3, 4, 4, 4, 3, 2, 1, 1], float)
        sonar = f"us{int(rng.choice(11, p=weights / weights.sum())) + 1}"
        start = round(float(rng.uniform(5.0, max(10.0, 0.6 * fastest))), 1)
        until = round(start + float(rng.uniform(30.0, 150.0)), 1) if rng.random() < 0.4 else math.inf
        faults.append(GeneratedFault(sonar, "stuck" if rng.random() < 0.7 else "off", start, until))
    if rng.random() < d.dropout_chance:
        faults.append(GeneratedFault("camera", "ok", dropout=round(float(rng.uniform(0.03, 0.15)), 2)))
    if rng.random() < d.dropout_chance:
        faults.append(GeneratedFault("gps", "ok", dropout=round(float(rng.uniform(0.05, 0.2)), 2)))
    return faults


def _lighting(rng: np.random.Generator, d: Difficulty, fastest: float):
    lighting: dict[str, float | bool] = {
        "brightness": round(float(rng.uniform(*d.brightness)), 2),
        "color_temperature": float(round(float(rng.uniform(3800.0, 8000.0)), -2)),
        "sun_azimuth": float(round(float(rng.uniform(0.0, 360.0)))),
        "sun_elevation": float(round(float(rng.uniform(12.0, 70.0)))),
        "shadows": bool(rng.random() < 0.5),
    }
    changes = []
    if rng.random() < d.light_change_chance:
        at = round(float(rng.uniform(20.0, max(30.0, fastest))), 1)
        changes.append((at, {"brightness": round(float(lighting["brightness"]) * float(rng.uniform(0.55, 0.85)), 2)}))
    return lighting, tuple(changes)


class _Layout:
    """The site seen by the generator: open ground, the inflated map's routes, passage widths."""

    def __init__(self, site: Site, cspace: ConfigurationSpace, graph: ReferenceGraph) -> None:
        self.site, self.cspace, self.graph = site, cspace, graph
        self.resolution = cspace.resolution
        obstacle = cspace.obstacle
        padded = np.zeros((obstacle.shape[0] + 2, obstacle.shape[1] + 2), np.uint8)  # the edge: an obstacle
        padded[1:-1, 1:-1] = ~obstacle
        #: metres from each cell's centre to the nearest obstacle cell of the map (or its edge)
        self.clear = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1] * self.resolution
        sizes = cspace.region_sizes.copy()
        sizes[0] = 0
        if cspace.component_count == 0:
            raise GenerationError("the map has no free space for the robot")
        self.main = cspace.component == int(np.argmax(sizes))
        self.diagonal = math.hypot(cspace.width, cspace.height) * self.resolution
        self._trees: dict[tuple[float, float], ReferenceTree] = {}

    # Cells and points ----------------------------------------------------------

    def point(self, j: int, i: int, rng: np.random.Generator) -> tuple[float, float]:
        """A map point inside cell (row j, column i), off its edges."""
        x, y = self.cspace.to_map(i + float(rng.uniform(0.25, 0.75)), j + float(rng.uniform(0.25, 0.75)))
        return float(x), float(y)

    def clearance_at(self, x: float, y: float) -> float:
        cell = self.cspace.cell_of(x, y)
        return 0.0 if cell is None else float(self.clear[cell[1], cell[0]])

    def open_cells(self, low: float, high: float = math.inf) -> np.ndarray:
        """(N, 2) rows/columns of the main region's cells ``low``..``high`` m from the map's obstacles."""
        mask = self.main & (self.clear >= low) & (self.clear < high)
        return np.argwhere(mask)

    def pick_start(self, rng: np.random.Generator) -> tuple[float, float]:
        cells = self.open_cells(2.5)
        if len(cells) == 0:
            cells = self.open_cells(1.2)
        if len(cells) == 0:
            raise GenerationError("no open ground for the start (2.5 m from every obstacle of the map)")
        j, i = cells[int(rng.integers(len(cells)))]
        return self.point(int(j), int(i), rng)

    def tree(self, start: tuple[float, float]) -> ReferenceTree:
        if start not in self._trees:
            self._trees[start] = self.graph.tree(start)
        return self._trees[start]

    # Legs ----------------------------------------------------------------------

    def pick_leg(self, rng: np.random.Generator, stops: list[tuple[float, float]], d: Difficulty, *,
                 cone_name: str, previous: str) -> tuple[tuple[float, float], GeneratedLeg]:
        """The next cone: open ground a leg's length along the map from the last stop, through a gap if wanted."""
        here = stops[-1]
        tree = self.tree(here)
        along = tree.grid_distance()
        by_wall = rng.random() < d.cone_by_wall_chance
        lo, hi = (0.9, 1.5) if by_wall else (1.6, math.inf)
        shortest, longest = max(30.0, 0.15 * self.diagonal), max(45.0, 0.5 * self.diagonal)
        mask = self.main & (self.clear >= lo) & (self.clear < hi) & (along >= shortest) & (along <= longest)
        cells = np.argwhere(mask)
        if len(cells) == 0 and by_wall:
            mask = self.main & (self.clear >= 1.6) & (along >= shortest) & (along <= longest)
            cells = np.argwhere(mask)
        if len(cells) == 0:
            mask = self.main & (self.clear >= 1.0) & np.isfinite(along) & (along >= 10.0)
            cells = np.argwhere(mask)
        if len(cells) == 0:
            raise GenerationError(f"no open ground for cone {cone_name!r} far enough from {previous}")
        candidates = []
        for _ in range(40):
            j, i = cells[int(rng.integers(len(cells)))]
            goal = self.point(int(j), int(i), rng)
            if any(math.dist(goal, s) < 15.0 for s in stops):
                continue
            route = tree.route(goal)
            if not route.ok:
                continue
            candidates.append((goal, route, self.narrowest_gap(route)))
            if len(candidates) >= 12:
                break
        if not candidates:
            raise GenerationError(f"no reachable place for cone {cone_name!r} from {previous}")
        through = [c for c in candidates if math.isfinite(c[2])]
        pool = through if through and rng.random() < d.gap_chance else candidates
        goal, route, gap = pool[int(rng.integers(len(pool)))]
        return goal, GeneratedLeg(previous, cone_name, route.path, route.length_m, gap)

    def narrowest_gap(self, route: ReferenceRoute) -> float:
        """The narrowest passage (m, wall to wall across the route) the route goes through, inf if none under
        GAP_WIDTH. A route round a corner is near a wall on one side only: not a passage."""
        samples, directions = _samples(route.path, 0.4)
        if len(samples) == 0:
            return math.inf
        widths = widths_across(self.cspace.obstacle, self.cspace.to_grid, self.resolution, samples, directions,
                               _WIDTH_REACH)
        narrow = widths[widths < GAP_WIDTH]
        return float(narrow.min()) if len(narrow) else math.inf

    # What the map does not show -------------------------------------------------

    def place_obstacles(self, rng: np.random.Generator, d: Difficulty, start: tuple[float, float],
                        cones: list[GeneratedCone], legs: list[GeneratedLeg]) -> list[GeneratedObstacle]:
        placed: list[GeneratedObstacle] = []
        cone_points = [(c.x, c.y) for c in cones]

        def fits(o: GeneratedObstacle, near_cone: tuple[float, float] | None = None) -> bool:
            # room to pass on either side: 1.6 m from the map's obstacles all round (1.0 m by a cone)
            if self.clearance_at(o.x, o.y) < o.radius + (1.0 if near_cone else 1.6):
                return False
            if math.dist((o.x, o.y), start) < o.radius + 4.0:
                return False
            if any(math.dist((o.x, o.y), (p.x, p.y)) < o.radius + p.radius + 1.5 for p in placed):
                return False
            for c in cone_points:
                gap = math.dist((o.x, o.y), c) - o.radius
                if c == near_cone:
                    if gap < 0.6:
                        return False
                elif gap < 3.0:
                    return False
            return near_cone is None or self._cone_approachable(near_cone, placed + [o])

        for leg in legs:
            count = int(rng.poisson(d.obstacles_per_100m * leg.length_m / 100.0))
            samples, directions = _samples(leg.path, 0.5)
            usable = np.arange(len(samples))[(np.arange(len(samples)) * 0.5 > 8.0)
                                              & ((len(samples) - np.arange(len(samples))) * 0.5 > 6.0)]
            for _ in range(count):
                for _attempt in range(15):
                    if len(usable) == 0:
                        break
                    k = int(usable[int(rng.integers(len(usable)))])
                    offset = float(np.clip(rng.normal(0.0, 0.7), -1.5, 1.5))
                    normal = np.array([-directions[k, 1], directions[k, 0]])
                    x, y = samples[k] + offset * normal
                    o = _obstacle(rng, f"obstacle_{len(placed) + 1}", float(x), float(y))
                    if fits(o):
                        placed.append(o)
                        break
        for cone, leg in zip(cones, legs):
            if rng.random() >= d.cone_obstacle_chance:
                continue
            tail = leg.path[-1] - leg.path[-2] if len(leg.path) >= 2 else np.array([1.0, 0.0])
            approach = math.atan2(-tail[1], -tail[0])  # from the cone back toward where the robot comes from
            for _attempt in range(25):
                if rng.random() < 0.3:  # on the way in, a few metres out: the robot must go round at the end
                    angle, distance = approach + float(rng.normal(0.0, 0.25)), float(rng.uniform(2.2, 4.0))
                else:  # beside or behind the cone
                    angle = approach + float(rng.choice([-1.0, 1.0])) * float(rng.uniform(0.5, 2.6))
                    distance = float(rng.uniform(0.9, 2.2))
                x, y = cone.x + distance * math.cos(angle), cone.y + distance * math.sin(angle)
                o = _obstacle(rng, f"by_{cone.name}", x, y)
                if fits(o, near_cone=(cone.x, cone.y)):
                    placed.append(o)
                    break
        return placed

    def _cone_approachable(self, cone: tuple[float, float], obstacles: list[GeneratedObstacle]) -> bool:
        """At least a sixth of the directions into the cone are open 3 m out for the robot's body."""
        open_count = 0
        for a in np.linspace(0.0, 2 * math.pi, 36, endpoint=False):
            ok = True
            for r in np.arange(0.4, 3.01, 0.2):
                x, y = cone[0] + r * math.cos(a), cone[1] + r * math.sin(a)
                if self.clearance_at(x, y) < 0.55 or any(math.dist((x, y), (o.x, o.y)) < o.radius + 0.55
                                                         for o in obstacles):
                    ok = False
                    break
            open_count += ok
        return open_count >= 6

    def place_movers(self, rng: np.random.Generator, d: Difficulty, start: tuple[float, float],
                     cones: list[GeneratedCone], legs: list[GeneratedLeg],
                     obstacles: list[GeneratedObstacle]) -> list[GeneratedMover]:
        movers: list[GeneratedMover] = []
        keep_off = [start] + [(c.x, c.y) for c in cones]

        def walkable(path: np.ndarray) -> bool:
            pts, _ = _samples(path, 0.2)
            if len(pts) == 0:
                return False
            if any(self.clearance_at(float(x), float(y)) < 0.6 for x, y in pts):
                return False
            if any(np.min(np.hypot(pts[:, 0] - o.x, pts[:, 1] - o.y)) < o.radius + 0.6 for o in obstacles):
                return False
            return all(np.min(np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1])) > 4.0 for p in keep_off)

        for leg in legs:
            samples, directions = _samples(leg.path, 0.5)
            if len(samples) < 30:
                continue
            inner = np.arange(12, len(samples) - 12)
            wanted = int(rng.integers(d.walkers[0], d.walkers[1] + 1))
            for _ in range(wanted):
                for _attempt in range(20):
                    k = int(inner[int(rng.integers(len(inner)))])
                    turn = math.pi / 2 + float(rng.normal(0.0, 0.3))
                    c, s = math.cos(turn), math.sin(turn)
                    across = np.array([c * directions[k, 0] - s * directions[k, 1],
                                       s * directions[k, 0] + c * directions[k, 1]])
                    a, b = float(rng.uniform(3.0, 8.0)), float(rng.uniform(3.0, 8.0))
                    path = np.array([samples[k] - a * across, samples[k] + b * across])
                    if walkable(path):
                        movers.append(GeneratedMover(f"walker_{len(movers) + 1}", _rounded(path),
                                                     round(float(rng.uniform(0.7, 1.6)), 2), "crossing"))
                        break
            if rng.random() < d.head_on_chance:
                for _attempt in range(20):
                    k = int(inner[int(rng.integers(len(inner)))])
                    span = int(rng.integers(20, 40))  # 10-20 m along the route from there
                    if k + span >= len(samples):
                        continue
                    path = samples[[k, k + span]]
                    if abs(float(np.linalg.norm(path[1] - path[0])) - 0.5 * span) > 0.5:
                        continue  # not a straight stretch
                    if walkable(path):
                        movers.append(GeneratedMover(f"walker_{len(movers) + 1}", _rounded(path[::-1]),
                                                     round(float(rng.uniform(0.8, 1.4)), 2), "along"))
                        break
        return movers


def _obstacle(rng: np.random.Generator, name: str, x: float, y: float) -> GeneratedObstacle:
    colour = CONE_COLOURS[int(rng.integers(len(CONE_COLOURS)))]
    if rng.random() < 0.5:
        length, width = float(rng.uniform(0.5, 1.6)), float(rng.uniform(0.4, 1.0))
        return GeneratedObstacle(name, "box", round(x, 2), round(y, 2), float(rng.uniform(0.0, math.pi)),
                                 round(length, 2), round(width, 2), round(float(rng.uniform(0.5, 1.5)), 2), colour)
    diameter = 2 * float(rng.uniform(0.15, 0.5))
    return GeneratedObstacle(name, "cylinder", round(x, 2), round(y, 2), 0.0, round(diameter, 2), round(diameter, 2),
                             round(float(rng.uniform(0.6, 1.5)), 2), colour)


def _rounded(path: np.ndarray) -> tuple[tuple[float, float], ...]:
    return tuple((round(float(x), 2), round(float(y), 2)) for x, y in path)


# Writing ----------------------------------------------------------------------------


def world_yaml(course: GeneratedCourse, site: Site, map_reference: str) -> str:
    """The course as a ``world.yaml`` (WGS84 positions, compass headings), its map at ``map_reference``."""

    def ll(x: float, y: float) -> str:
        lat, lon = site.to_lat_lon(x, y)
        return f"latitude: {float(lat):.8f}, longitude: {float(lon):.8f}"

    def pair(x: float, y: float) -> str:
        lat, lon = site.to_lat_lon(x, y)
        return f"[{float(lat):.8f}, {float(lon):.8f}]"

    def compass(theta: float) -> float:
        return round((90.0 - math.degrees(site.world_to_enu_yaw(theta))) % 360.0, 1)

    x, y, theta = course.start
    lines = [f"# Course {course.name}: written by 'python -m robomagellan course generate {course.site} --seed "
             f"{course.seed} --cones {len(course.cones)} --difficulty {course.difficulty}'.",
             "# The format is in docs/sites.md; positions are WGS84 degrees, headings compass degrees.",
             f"name: {course.name}",
             f"map: {map_reference}",
             f"description: {json.dumps(course.description)}",
             f"time_limit: {course.time_limit:g}",
             f"start: {{{ll(x, y)}, heading: {compass(theta):g}}}",
             "cones:"]
    for c in course.cones:
        kind = "final: true" if c.final else f"bonus: {c.bonus:g}"
        lines.append(f"  - {{name: {c.name}, {ll(c.x, c.y)}, {kind}}}")
    if course.obstacles:
        lines.append("obstacles:  # in the world but not on the map: the robot's sonars must find them")
    for o in course.obstacles:
        size = f"size: [{o.length:g}, {o.width:g}], heading: {compass(o.theta):g}" if o.shape == "box" \
            else f"radius: {o.length / 2:g}"
        lines.append(f"  - {{name: {o.name}, shape: {o.shape}, {ll(o.x, o.y)}, {size}, height: {o.height:g}, "
                     f"color: [{o.color[0]}, {o.color[1]}, {o.color[2]}]}}")
    if course.movers:
        lines.append("movers:  # people walking back and forth")
    for m in course.movers:
        lines.append(f"  - {{name: {m.name}, path: [{', '.join(pair(px, py) for px, py in m.path)}], "
                     f"speed: {m.speed:g}}}  # {m.kind} the route")
    lines.append(f"gps: {{cep: {course.cep:g}, bias_time: {course.bias_time:g}"
                 + (f", outages: [{', '.join(f'[{a:g}, {b:g}]' for a, b in course.outages)}]" if course.outages
                    else "") + "}")
    if course.faults:
        lines.append("sensors:")
    for f in course.faults:
        keys = [f"mode: {f.mode}"] if f.mode != "ok" else []
        if f.dropout:
            keys.append(f"dropout: {f.dropout:g}")
        if f.start:
            keys.append(f"from: {f.start:g}")
        if math.isfinite(f.until):
            keys.append(f"until: {f.until:g}")
        lines.append(f"  {f.sensor}: {{{', '.join(keys)}}}")
    light = course.lighting
    text = ", ".join(f"{k}: {str(v).lower() if isinstance(v, bool) else f'{v:g}'}" for k, v in light.items())
    if course.lighting_changes:
        text += ", changes: [" + ", ".join(
            "{at: " + f"{at:g}, " + ", ".join(f"{k}: {v:g}" for k, v in change.items()) + "}"
            for at, change in course.lighting_changes) + "]"
    lines.append(f"lighting: {{{text}}}")
    lines += ["buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, "
              "starts the run", "  - {at: 0.5, press: black}", "  - {at: 3.0, press: green}"]
    return "\n".join(lines) + "\n"
