"""The thesis's route planner: a bidirectional RRT, then path shortcutting and edge smoothing.

Thesis §2.5.2 (algorithm 3, after LaValle): one tree grows from the start,
one from the goal; *both* trees have a goal bias (with that probability a
tree extends toward the other tree's root instead of a random sample); an
extension is limited to a maximum step; a segment is valid when the cost map
is free along it. Then two smoothing stages: path shortcutting (drop the
vertices a straight segment can skip) and edge smoothing (split every edge in
``n`` parts and shortcut between the split points, rounding the corners
toward the shortest route).

What this version adds, and why:

* The robot's footprint: it plans on the inflated C-space
  (:mod:`.cspace`), whose clearance field lets a segment check jump by the
  clearance instead of visiting every cell.
* The other tree *connects* greedily toward each new node (RRT-Connect),
  with long steps: on a 300 m map the thesis's 0.5 m step (for 0.1 m maps)
  would need thousands of iterations for what one free segment does.
* "Which side of the obstacle": an RRT returns the first route it finds,
  often around the wrong side of a building or through the wrong gap of a
  fence, and no smoothing can fix that. So a skeleton roadmap of the free
  space (:mod:`.roadmap`, built once per map) picks the homotopy class and
  the trees *follow* its route: a share of the samples walks each tree along
  it from where it left off (goal bias, passages and random samples go on as
  before, and take over where a new obstacle blocks the guide). Each new
  node hangs from its farthest visible ancestor (the trees stay taut, as in
  Theta*); growth goes on for a while after the first connection; the
  connections between the trees are candidate routes, the cheapest kept.
  Narrow passages (2 m between buildings, a gap in a fence) are sampled on
  purpose: a share of the samples comes from the centre line of the narrow
  free corridors, found once per map.
* The smoothing (:mod:`.smoothing`) ends by tightening each corner onto the
  obstacle it turns round, where the thesis's edge smoothing stalls.
* Starts in the inflation margin (the robot brushed a wall) are planned from
  the nearest free cell; goals in an obstacle are moved to the nearest free
  cell within a tolerance or refused; an end in a pocket cut off from the
  other is moved out within its tolerance, or the query refused at once.
  Whatever happens, the result says so: the planner never raises for a route
  it cannot find.

Seeded by an injected ``numpy.random.Generator`` (same seed, same route) and
bounded by an iteration limit and an optional time limit. The time limit is
read from an injected clock; with ``time_limit_s=None`` only the iteration
limit bounds the search and the result depends on the seed alone.
"""

from __future__ import annotations

import array
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .cspace import ConfigurationSpace
from .roadmap import Roadmap, RoadmapSettings
from .smoothing import route_cost, smooth_path

_SQRT2 = math.sqrt(2.0)
_TWO_PI = 2.0 * math.pi
#: (cos, sin) of the turns tried when an extension is blocked at once: +-30, +-60, +-90 degrees
_DEFLECTIONS = [(math.cos(math.radians(a)), math.sin(math.radians(a))) for a in (30, -30, 60, -60, 90, -90)]


class PlannerSettingsError(ValueError):
    """Planner settings out of range."""


@dataclass(frozen=True)
class PlannerSettings:
    """Tuning of the bidirectional RRT and its smoothing. Distances in metres."""

    #: longest extension of a tree toward a random sample
    max_step: float = 20.0
    #: probability (each tree) of extending toward the other tree's root instead of a sample
    goal_bias: float = 0.1
    #: probability of aiming at a narrow passage near the growing tree (and crossing it)
    passage_bias: float = 0.25
    #: corridors whose clearance (from the C-space obstacles) is below this count as narrow
    passage_clearance: float = 1.5
    #: passages are sampled within this distance of a random node of the growing tree
    passage_radius: float = 40.0
    #: a passage is entered from this far before it and left to this far beyond it
    passage_portal: float = 6.0
    #: probability of sampling within one step of a random node of the growing tree
    local_bias: float = 0.3
    #: guide the trees along the skeleton roadmap's route (:mod:`.roadmap`), when it finds one
    guided: bool = True
    #: probability (of the samples that are not the goal bias) of aiming at a point of the guide
    guide_bias: float = 0.8
    #: roadmap routes of different homotopy classes compared (smoothed) to pick the guide; on the
    #: benchmark maps the roadmap's best is the best class already, and 1 spares a second search
    guide_alternatives: int = 1
    #: density of the roadmap (built once per C-space)
    roadmap: RoadmapSettings = RoadmapSettings()
    #: after the first connection, keep growing for this many times the iterations it took ...
    improve_factor: float = 1.0
    #: ... and at least this many iterations, collecting better connections
    improve_min_iterations: int = 10
    max_iterations: int = 20000
    #: wall-clock limit (s) on the search; ``None``: the iteration limit alone (fully deterministic)
    time_limit_s: float | None = 1.0
    #: the cheapest connections (by the trees' costs) smoothed in full; the shortest result wins (an
    #: unguided search; a guided one smooths its cheapest only: the guide has chosen the class)
    smoothed_candidates: int = 3
    #: edge smoothing splits every edge into this many parts ...
    smoothing_parts: int = 4
    #: ... for at most this many rounds (it stops earlier once a round gains less than 0.1 %)
    smoothing_rounds: int = 6
    #: then at most this many rounds of corner tightening (see :mod:`.smoothing`)
    tightening_rounds: int = 3
    #: how far a goal inside an obstacle or the margin may be moved to free space
    goal_tolerance: float = 2.0
    #: how far a start inside the margin (or an obstacle) may be moved to free space
    start_tolerance: float = 2.0
    #: how many ancestors a new node may skip to hang from the farthest visible one
    taut_depth: int = 4

    def __post_init__(self) -> None:
        checks = [
            ("max_step", self.max_step > 0),
            ("goal_bias", 0.0 <= self.goal_bias <= 1.0),
            ("passage_bias", 0.0 <= self.passage_bias <= 1.0 - self.goal_bias),
            ("guide_bias", 0.0 <= self.guide_bias <= 1.0),
            ("guide_alternatives", self.guide_alternatives >= 1),
            ("passage_clearance", self.passage_clearance >= 0),
            ("passage_radius", self.passage_radius > 0),
            ("passage_portal", self.passage_portal > 0),
            ("improve_factor", self.improve_factor >= 0),
            ("improve_min_iterations", self.improve_min_iterations >= 0),
            ("max_iterations", self.max_iterations >= 1),
            ("time_limit_s", self.time_limit_s is None or self.time_limit_s > 0),
            ("smoothed_candidates", self.smoothed_candidates >= 1),
            ("smoothing_parts", self.smoothing_parts >= 1),
            ("smoothing_rounds", self.smoothing_rounds >= 0),
            ("tightening_rounds", self.tightening_rounds >= 0),
            ("goal_tolerance", self.goal_tolerance >= 0),
            ("start_tolerance", self.start_tolerance >= 0),
            ("taut_depth", self.taut_depth >= 0),
        ]
        for name, ok in checks:
            if not ok:
                raise PlannerSettingsError(f"planner setting {name} = {getattr(self, name)!r} is out of range")


@dataclass(frozen=True)
class Tree:
    """A search tree for viewing: node positions (map metres) and each node's parent (-1: the root)."""

    nodes: np.ndarray
    parents: np.ndarray


@dataclass(frozen=True)
class PlanResult:
    """What the planner found. ``ok`` false means no route, and ``reason`` says why."""

    ok: bool
    #: the route's vertices in map-frame metres, start first (empty without a route)
    path: np.ndarray
    length_m: float
    time_s: float
    iterations: int
    reason: str = ""
    #: where the route really starts and ends (start/goal moved off an obstacle, or as asked)
    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    #: what was adjusted on the way ("start was in the inflation margin: ...")
    notes: tuple[str, ...] = ()
    #: the route as the trees gave it, before smoothing (map metres)
    raw_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: how many connections between the trees were compared
    candidates: int = 0
    #: (start tree, goal tree) when asked for
    trees: tuple[Tree, Tree] | None = None
    #: the roadmap's route that guided the trees (map metres; empty when unguided)
    guide: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


class _Tree:
    """A growing tree in grid units: numpy positions for nearest-neighbour, lists for the rest."""

    def __init__(self, x: float, y: float, capacity: int = 1024) -> None:
        self.z = np.empty(capacity, complex)
        self.z[0] = complex(x, y)
        self.xs = [x]
        self.ys = [y]
        self.parent = [-1]
        self.cost = [0.0]

    def __len__(self) -> int:
        return len(self.xs)

    def nearest(self, x: float, y: float) -> int:
        n = len(self.xs)
        if n == 1:
            return 0
        return int(np.abs(self.z[:n] - complex(x, y)).argmin())

    def add(self, x: float, y: float, parent: int, cost: float) -> int:
        n = len(self.xs)
        if n == self.z.size:
            grown = np.empty(2 * n, complex)
            grown[:n] = self.z
            self.z = grown
        self.z[n] = complex(x, y)
        self.xs.append(x)
        self.ys.append(y)
        self.parent.append(parent)
        self.cost.append(cost)
        return n

    def branch(self, k: int) -> list[tuple[float, float]]:
        """Node ``k``'s route back to the root."""
        out = []
        while k >= 0:
            out.append((self.xs[k], self.ys[k]))
            k = self.parent[k]
        return out

    def view(self, cs: ConfigurationSpace) -> Tree:
        x, y = cs.to_map(np.array(self.xs), np.array(self.ys))
        return Tree(np.column_stack([x, y]), np.array(self.parent, np.int64))


class RoutePlanner:
    """The planner for one C-space: precomputes its sampling tables once, then answers queries.

    The tables (free cells, narrow passages near each patch of the map) take
    a fraction of a second on a 300 x 300 m map; build the planner once per
    map (and once more when temporary obstacles change the C-space), like
    OMPL's setup, and call :meth:`plan` per query.
    """

    def __init__(self, cspace: ConfigurationSpace, settings: PlannerSettings = PlannerSettings()) -> None:
        self.cspace = cspace
        self.settings = settings
        self.free_cells = FreeCells(cspace.free)
        self.passages = PassagesNearby(cspace, settings.passage_clearance, settings.passage_radius)
        self.roadmap = Roadmap(cspace, settings.roadmap) if settings.guided else None

    def with_cspace(self, cspace: ConfigurationSpace) -> "RoutePlanner":
        """A planner on ``cspace`` - this one's C-space with temporary obstacles - sharing its tables.

        The tables only bias the sampling (a sample in a newly blocked cell is
        harmless: extensions stop short of blocked cells), so they need no
        rebuild for a few sonar hits; every check uses ``cspace``.
        """
        if cspace.free.shape != self.cspace.free.shape:  # the roadmap too is shared: it only guides
            raise ValueError(f"C-space grid {cspace.free.shape} differs from the planner's {self.cspace.free.shape}")
        out = object.__new__(RoutePlanner)
        out.__dict__.update(self.__dict__)
        out.cspace = cspace
        return out

    def plan(self, start: tuple[float, float], goal: tuple[float, float], rng: np.random.Generator, *,
             keep_trees: bool = False, clock: Callable[[], float] = time.perf_counter,
             start_tolerance: float | None = None) -> PlanResult:
        """Plan a collision-free route from ``start`` to ``goal`` (map-frame metres).

        ``rng`` drives every random choice; ``clock`` (seconds) enforces the
        time limit and measures ``time_s``. ``keep_trees`` returns both
        search trees for viewing. ``start_tolerance`` (m) widens the
        settings' for this query: how far from an estimated start not free
        the robot may really be (its position's uncertainty).
        """
        began = clock()
        tolerance = self.settings.start_tolerance if start_tolerance is None else \
            max(self.settings.start_tolerance, start_tolerance)
        return _Planner(self, rng, clock, began, tolerance).run(start, goal, keep_trees)


def plan_route(cspace: ConfigurationSpace, start: tuple[float, float], goal: tuple[float, float],
               rng: np.random.Generator, settings: PlannerSettings = PlannerSettings(), *,
               keep_trees: bool = False, clock: Callable[[], float] = time.perf_counter) -> PlanResult:
    """One query on a fresh :class:`RoutePlanner` (its setup time is not counted in ``time_s``)."""
    return RoutePlanner(cspace, settings).plan(start, goal, rng, keep_trees=keep_trees, clock=clock)


class _Planner:
    """One query's search state."""

    def __init__(self, planner: RoutePlanner, rng: np.random.Generator, clock: Callable[[], float],
                 began: float, start_tolerance: float) -> None:
        self.planner = planner
        self.start_tolerance = start_tolerance
        self.cs = planner.cspace
        self.s = planner.settings
        self.rng = rng
        self.clock = clock
        self.began = began
        self.notes: list[str] = []

    def fail(self, reason: str, iterations: int = 0, **extra) -> PlanResult:
        return PlanResult(False, np.zeros((0, 2)), math.inf, self.clock() - self.began, iterations, reason,
                          notes=tuple(self.notes), **extra)

    # End points ------------------------------------------------------------------

    def place(self, name: str, point: tuple[float, float], tolerance: float) -> tuple[float, float] | str:
        """The free point to plan from/to, or the reason there is none."""
        try:
            x, y = float(point[0]), float(point[1])
        except (TypeError, ValueError, IndexError):
            return f"{name} {point!r} is not a pair of numbers"
        if not (math.isfinite(x) and math.isfinite(y)):
            return f"{name} ({x}, {y}) is not a finite point"
        cs = self.cs
        if not cs.contains(x, y):
            return f"{name} ({x:.2f}, {y:.2f}) is outside the map"
        if cs.is_free(x, y):
            return x, y
        where = cs.why_blocked(x, y)
        moved = cs.nearest_free(x, y, tolerance)
        if moved is None:
            return f"{name} ({x:.2f}, {y:.2f}) is {where}, with no free cell within {tolerance:g} m"
        self.note_moved(name, (x, y), moved, f"was {where}", "free cell")
        return moved

    def note_moved(self, name: str, point: tuple[float, float], moved: tuple[float, float], why: str,
                   what: str) -> None:
        (x, y), d = point, math.dist(point, moved)
        self.notes.append(f"{name} ({x:.2f}, {y:.2f}) {why}: planned from the nearest {what}, "
                          f"{d:.2f} m away at ({moved[0]:.2f}, {moved[1]:.2f})" if name == "start" else
                          f"{name} ({x:.2f}, {y:.2f}) {why}: moved {d:.2f} m to the nearest {what} "
                          f"({moved[0]:.2f}, {moved[1]:.2f})")

    def join(self, start: tuple[float, float],
             goal: tuple[float, float]) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """Start and goal in one free region: as given, or one moved within its tolerance (``None``: refused).

        An end point in a pocket cut off from the other (a few free cells
        behind a diagonal pinch of two inflated obstacles, where the robot
        has brushed a wall, or a goal beside a building) is moved to the
        nearest cell of the other end's region, as an end point in the
        inflation margin is: the end in the smaller region first.
        """
        cs, s = self.cs, self.s
        regions = {"start": cs.region_of(*start), "goal": cs.region_of(*goal)}
        if regions["start"] == regions["goal"]:
            return start, goal
        ends = {"start": (start, self.start_tolerance, "goal"), "goal": (goal, s.goal_tolerance, "start")}
        for name in sorted(ends, key=lambda n: cs.region_sizes[regions[n]]):
            point, tolerance, other = ends[name]
            moved = cs.nearest_free(*point, tolerance, region=regions[other])
            if moved is not None:
                size = int(cs.region_sizes[regions[name]])
                self.note_moved(name, point, moved, f"was cut off from the {other} (in a free pocket of {size} "
                                f"cells)", f"cell connected to the {other}")
                return (moved, goal) if name == "start" else (start, moved)
        return None

    def run(self, start, goal, keep_trees: bool) -> PlanResult:
        cs, s = self.cs, self.s
        placed_start = self.place("start", start, self.start_tolerance)
        if isinstance(placed_start, str):
            return self.fail(placed_start)
        placed_goal = self.place("goal", goal, s.goal_tolerance)
        if isinstance(placed_goal, str):
            return self.fail(placed_goal)
        joined = self.join(placed_start, placed_goal)
        if joined is None:
            return self.fail("no route: the goal is not reachable from the start (they are in separate "
                             "free regions of the inflated map)", start=placed_start, goal=placed_goal)
        placed_start, placed_goal = joined
        sx, sy = (float(v) for v in cs.to_grid(*placed_start))
        gx, gy = (float(v) for v in cs.to_grid(*placed_goal))
        guide = self.guide(sx, sy, gx, gy)
        routes, iterations, candidates, trees = self.search(sx, sy, gx, gy, guide)
        view = (trees[0].view(cs), trees[1].view(cs)) if keep_trees else None
        guide_view = self.to_map(guide) if guide else np.zeros((0, 2))
        if not routes:
            limit = ("time limit" if iterations < s.max_iterations else "iteration limit")
            return self.fail(f"no route found within the {limit} ({iterations} iterations)", iterations,
                             start=placed_start, goal=placed_goal, trees=view, guide=guide_view)
        # The trees' costs rank the candidates only roughly: smooth the cheapest few, keep the best.
        best_cost, route, smoothed = math.inf, routes[0], routes[0]
        for candidate in routes:
            result = smooth_path(cs, candidate, s.smoothing_parts, s.smoothing_rounds, s.tightening_rounds)
            cost = route_cost(cs, result)
            if cost < best_cost:
                best_cost, route, smoothed = cost, candidate, result
        raw = self.to_map(route)
        path = self.to_map(smoothed)
        path[0] = placed_start
        path[-1] = placed_goal
        length = float(np.sum(np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))))
        return PlanResult(True, path, length, self.clock() - self.began, iterations, "", placed_start, placed_goal,
                          tuple(self.notes), raw, candidates, view, guide_view)

    def to_map(self, points: list[tuple[float, float]]) -> np.ndarray:
        arr = np.array(points, float).reshape(-1, 2)
        x, y = self.cs.to_map(arr[:, 0], arr[:, 1])
        return np.column_stack([x, y])

    # The search ----------------------------------------------------------------------

    def guide(self, sx: float, sy: float, gx: float, gy: float) -> list[tuple[float, float]]:
        """The roadmap's best route (grid units) for the trees to follow, or [] (unguided, or none found)."""
        roadmap = self.planner.roadmap
        if roadmap is None or self.cs.grid_segment_free(sx, sy, gx, gy):
            return []
        guides = roadmap.guides(sx, sy, gx, gy, self.s.guide_alternatives)
        return guides[0].points if guides else []

    def search(self, sx: float, sy: float, gx: float, gy: float, guide: list[tuple[float, float]]):
        cs, s = self.cs, self.s
        step = s.max_step / cs.resolution
        portal = s.passage_portal / cs.resolution
        start_tree, goal_tree = _Tree(sx, sy), _Tree(gx, gy)
        trees = (start_tree, goal_tree)
        if cs.grid_segment_free(sx, sy, gx, gy):
            goal_tree.add(sx, sy, 0, math.hypot(gx - sx, gy - sy))
            return [[(sx, sy), (gx, gy)]], 0, 1, trees
        sampler = _Sampler(self.planner, self.rng, guide)
        walks = (_GuideWalk(guide, 0, 1), _GuideWalk(guide, len(guide) - 1, -1)) if guide else None
        best_cost = math.inf
        improving: list[tuple[int, int]] = []  # (start-tree node, goal-tree node) of each cheaper connection
        candidates = 0
        stop_at = s.max_iterations
        deadline = None if s.time_limit_s is None else self.began + s.time_limit_s
        clock = self.clock
        iteration = 0
        while iteration < stop_at:
            if deadline is not None and clock() > deadline:
                break
            side = iteration & 1
            grow, other = trees[side], trees[1 - side]
            iteration += 1
            tx, ty, kind = sampler.target(grow, other)
            if kind == _FOLLOW and walks is not None and walks[side].active:
                new = self.follow(grow, walks[side], step)
            elif kind in (_CROSS_VERTICALLY, _CROSS_HORIZONTALLY):
                new = self.cross(grow, tx, ty, kind, portal)
            else:
                new = self.extend(grow, tx, ty, step)
            if new < 0:
                continue
            joined = self.connect(other, grow.xs[new], grow.ys[new])
            if joined is None:
                continue
            candidates += 1
            cost = grow.cost[new] + other.cost[joined]
            if cost < best_cost:
                best_cost = cost
                improving.append((new, joined) if grow is start_tree else (joined, new))
                sampler.focus(sx, sy, gx, gy, best_cost)
            if candidates == 1:
                stop_at = min(s.max_iterations,
                              iteration + max(s.improve_min_iterations, int(iteration * s.improve_factor)))
        keep = 1 if guide else s.smoothed_candidates
        routes = [start_tree.branch(a)[::-1] + goal_tree.branch(b)[1:] for a, b in reversed(improving[-keep:])]
        return routes, iteration, candidates, trees

    def extend(self, tree: _Tree, tx: float, ty: float, step: float, near: int = -1) -> int:
        """Grow ``tree`` from its node nearest ``(tx, ty)`` (or ``near``) toward it, at most ``step``.

        Stops short of the first blocked cell; returns the new node, or -1
        when the tree cannot move that way.
        """
        if near < 0:
            near = tree.nearest(tx, ty)
        nx, ny = tree.xs[near], tree.ys[near]
        dx, dy = tx - nx, ty - ny
        dist = math.sqrt(dx * dx + dy * dy)
        if dist < 1e-9:
            return -1
        reach = dist if dist < step else step
        ux, uy = dx / dist, dy / dist
        trace = self.cs.trace
        free = trace(nx, ny, nx + ux * reach, ny + uy * reach)
        if free < 1.0:
            # Blocked at once (the node is against an obstacle): slide off it, turning
            # the direction a little more each try, alternately left and right.
            for c, s_ in _DEFLECTIONS:
                vx, vy = ux * c - uy * s_, ux * s_ + uy * c
                free = trace(nx, ny, nx + vx * reach, ny + vy * reach)
                if free >= 1.0:
                    ux, uy = vx, vy
                    break
        if free < reach:
            free -= min(1.0, 0.5 * free)  # stay clear of the blocked cell just hit
        if free < 1.0:
            return -1
        return self.attach(tree, near, nx + ux * free, ny + uy * free)

    def follow(self, tree: _Tree, walk: "_GuideWalk", step: float) -> int:
        """Grow ``tree`` one step along the guide from the node where it left off; -1 when it is blocked.

        The guide's edges are free in the C-space the roadmap was built on;
        a temporary obstacle across one stops the walk, and the tree goes on
        by its other samples.
        """
        tx, ty = walk.points[walk.next]
        nx, ny = tree.xs[walk.node], tree.ys[walk.node]
        dist = math.hypot(tx - nx, ty - ny)
        reach = min(dist, step)
        if reach < 1e-9 or self.cs.trace(nx, ny, tx, ty) < reach - 1e-9:
            walk.active = False
            return -1
        t = reach / dist
        new = self.attach(tree, walk.node, nx + (tx - nx) * t, ny + (ty - ny) * t)
        walk.node = new
        if reach == dist:
            walk.next += walk.direction
            walk.active = 0 <= walk.next < len(walk.points)
        return new

    def cross(self, tree: _Tree, px: float, py: float, crossing: int, portal: float) -> int:
        """Grow ``tree`` into the narrow passage at ``(px, py)`` and out of its far side.

        The passage's walls are left and right (``crossing`` 1) or above and
        below (2): the tree first reaches a point ``portal`` cells before the
        passage on its own side, then goes straight through.
        """
        near = tree.nearest(px, py)
        ux, uy = (0.0, 1.0) if crossing == 1 else (1.0, 0.0)
        side = 1.0 if (px - tree.xs[near]) * ux + (py - tree.ys[near]) * uy >= 0 else -1.0
        ux, uy = ux * side, uy * side
        ax, ay = px - ux * portal, py - uy * portal
        entry = self.extend(tree, ax, ay, math.inf, near)
        if entry < 0:
            return -1
        if abs(tree.xs[entry] - ax) + abs(tree.ys[entry] - ay) > 1.0:
            return entry  # did not reach the passage: the step toward it is the gain
        exit_ = self.extend(tree, px + ux * portal, py + uy * portal, math.inf, entry)
        return entry if exit_ < 0 else exit_

    def attach(self, tree: _Tree, near: int, x: float, y: float) -> int:
        """Add ``(x, y)``, reached in a free line from node ``near``, under its farthest visible ancestor."""
        parent = near
        free = self.cs.grid_segment_free
        xs, ys, parents = tree.xs, tree.ys, tree.parent
        for _ in range(self.s.taut_depth):
            up = parents[parent]
            if up < 0 or not free(x, y, xs[up], ys[up]):
                break
            parent = up
        cost = tree.cost[parent] + math.hypot(x - xs[parent], y - ys[parent])
        return tree.add(x, y, parent, cost)

    def connect(self, tree: _Tree, x: float, y: float) -> int | None:
        """Grow ``tree`` greedily toward ``(x, y)``; the new node there if reached, else ``None``."""
        near = tree.nearest(x, y)
        nx, ny = tree.xs[near], tree.ys[near]
        dx, dy = x - nx, y - ny
        dist = math.sqrt(dx * dx + dy * dy)
        if dist < 1e-9:
            return near
        free = self.cs.trace(nx, ny, x, y)
        if free >= dist:
            return self.attach(tree, near, x, y)
        free -= min(1.0, 0.5 * free)
        if free >= 1.0:
            self.attach(tree, near, nx + dx / dist * free, ny + dy / dist * free)
        return None


class _GuideWalk:
    """A tree's progress along the guide: the node it reached last and the guide vertex it heads for."""

    def __init__(self, guide: list[tuple[float, float]], root_vertex: int, direction: int) -> None:
        self.points = guide
        self.node = 0  # the root, at the guide's first (start tree) or last (goal tree) vertex
        self.direction = direction
        self.next = root_vertex + direction
        self.active = 0 <= self.next < len(guide)


#: what a sample asks of the growing tree (besides extending toward it)
_CROSS_VERTICALLY, _CROSS_HORIZONTALLY, _FOLLOW = 1, 2, 3


class _Sampler:
    """Targets for a tree: the other root (goal bias), a point of the guide, a narrow passage near the
    tree, a point near the tree, or any free cell (in the informed ellipse once a route is known)."""

    _BATCH = 256

    def __init__(self, planner: RoutePlanner, rng: np.random.Generator, guide: list[tuple[float, float]]) -> None:
        cs, settings = planner.cspace, planner.settings
        self.rng = rng
        self.goal_bias = settings.goal_bias
        # The guide takes its share of what the goal bias leaves; the others share the rest as set.
        guide_share = (1.0 - settings.goal_bias) * settings.guide_bias if guide else 0.0
        scale = 1.0 - guide_share
        self.guide_share = settings.goal_bias + guide_share
        self.passage_share = self.guide_share + settings.passage_bias * scale
        self.local_share = self.passage_share + settings.local_bias * scale
        if guide:
            points = np.array(guide, float)
            self.guide_points = points
            along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
            self.guide_along = along / along[-1] if along[-1] > 0 else along
        self.local_radius = settings.max_step / cs.resolution
        self.free_cells = planner.free_cells
        self.width = cs.width
        self.nearby = planner.passages
        #: (centre, major semi-axis vector, minor semi-axis vector) once a route is known
        self.ellipse: tuple[float, float, float, float, float, float] | None = None
        self._k = self._BATCH

    def _refill(self) -> None:
        n = self._BATCH
        draws = self.rng.random((n, 4))
        self._draws = draws.tolist()
        self._free = self.free_cells.draw(draws[:, 1], self.rng).tolist()
        self._k = 0

    def target(self, grow: _Tree, other: _Tree) -> tuple[float, float, int]:
        """A target point (grid units) and what to do with it: 0 extend toward it, or cross the passage
        there (_CROSS_VERTICALLY, _CROSS_HORIZONTALLY), or follow the guide (_FOLLOW; the point is on it)."""
        if self._k == self._BATCH:
            self._refill()
        k = self._k
        self._k = k + 1
        u, v, jx, jy = self._draws[k]
        if u < self.goal_bias:
            return other.xs[0], other.ys[0], 0
        if u < self.guide_share:
            # Follow the guide; once a tree cannot (a new obstacle on it), a point of the guide.
            k = min(int(np.searchsorted(self.guide_along, v, side="right")), len(self.guide_along) - 1)
            t = (v - self.guide_along[k - 1]) / max(self.guide_along[k] - self.guide_along[k - 1], 1e-12)
            (x0, y0), (x1, y1) = self.guide_points[k - 1], self.guide_points[k]
            return x0 + t * (x1 - x0), y0 + t * (y1 - y0), _FOLLOW
        if u < self.passage_share:
            node = int(v * len(grow.xs))
            near = self.nearby.pick(grow.xs[node], grow.ys[node],
                                    (u - self.guide_share) / (self.passage_share - self.guide_share))
            if near >= 0:
                cell = near >> 1
                return cell % self.width + 0.5, cell // self.width + 0.5, _CROSS_VERTICALLY + (near & 1)
        elif u < self.local_share:
            node = int(v * len(grow.xs))
            r = self.local_radius
            return grow.xs[node] + (2 * jx - 1) * r, grow.ys[node] + (2 * jy - 1) * r, 0
        if self.ellipse is not None:
            cx, cy, ax, ay, bx, by = self.ellipse
            r = math.sqrt(jx)
            c, s = r * math.cos(_TWO_PI * jy), r * math.sin(_TWO_PI * jy)
            return cx + ax * c + bx * s, cy + ay * c + by * s, 0
        cell = self._free[k]
        return cell % self.width + jx, cell // self.width + jy, 0

    def focus(self, sx: float, sy: float, gx: float, gy: float, cost: float) -> None:
        """Informed sampling: draw the uniform samples from the ellipse where a cheaper route must lie.

        Every point of a route from ``s`` to ``g`` no longer than ``cost`` has
        distances to the two summing to at most ``cost``.
        """
        d = math.hypot(gx - sx, gy - sy)
        if d <= 0.0 or cost <= d:
            return
        a = cost / 2.0
        b = math.sqrt(cost * cost - d * d) / 2.0
        ux, uy = (gx - sx) / d, (gy - sy) / d
        self.ellipse = ((sx + gx) / 2.0, (sy + gy) / 2.0, a * ux, a * uy, -b * uy, b * ux)


class FreeCells:
    """Uniform free cells for the sampler, from the C-space's free mask, without a table of them.

    A table of every free cell would take 4 bytes a cell (millions of them).
    :meth:`draw` picks by rejection from the mask where most cells are free;
    on a mostly blocked map it finds the k-th free cell (``cells[ranks]``)
    from a count of free cells per block of ``_BLOCK`` cells.
    """

    _BLOCK = 64

    def __init__(self, free: np.ndarray) -> None:
        self._mask = free.ravel()  # shared with the C-space, not copied
        full = self._mask.size // self._BLOCK * self._BLOCK
        counts = self._mask[:full].reshape(-1, self._BLOCK).sum(axis=1, dtype=np.int64)
        if full < self._mask.size:
            counts = np.append(counts, np.count_nonzero(self._mask[full:]))
        #: free cells before each block (and in all, last)
        self._before = np.concatenate([[0], np.cumsum(counts)])
        self.size = int(self._before[-1])

    def draw(self, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Free cells drawn uniformly, one per value of ``u`` (uniform in [0, 1)).

        Where free cells are most of the map, by rejection: ``u`` picks a cell
        of the whole grid and a blocked pick is drawn again from ``rng`` - a
        mask lookup per pick, where finding the k-th free cell costs a scan of
        its block (25x slower). On a mostly blocked map, by rank.
        """
        n = self._mask.size
        if self.size < 0.25 * n:
            return self[(u * self.size).astype(np.int64)]
        cells = (u * n).astype(np.int64)
        bad = np.flatnonzero(~self._mask[cells])
        while bad.size:
            cells[bad] = (rng.random(bad.size) * n).astype(np.int64)
            bad = bad[~self._mask[cells[bad]]]
        return cells

    def __getitem__(self, ranks: np.ndarray) -> np.ndarray:
        """The flat indices (int64) of the free cells of these ranks (0 <= rank < size)."""
        ranks = np.asarray(ranks, np.int64)
        block = np.searchsorted(self._before, ranks, side="right") - 1
        within = ranks - self._before[block]  # this many free cells of the block come before it
        cells = block[..., None] * self._BLOCK + np.arange(self._BLOCK)
        n = self._mask.size
        seen = np.cumsum(self._mask[np.minimum(cells, n - 1)] & (cells < n), axis=-1)
        return block * self._BLOCK + np.argmax(seen > within[..., None], axis=-1)


class PassagesNearby:
    """For each patch of the map, the narrow-passage cells within a radius: local passage sampling.

    A tree stuck in a fenced field finds the field's gaps by sampling
    passages near its own nodes; passages anywhere on the map would mostly be
    out of its reach.
    """

    _PATCH = 32  # cells

    def __init__(self, cs: ConfigurationSpace, max_clearance: float, radius: float) -> None:
        cells, crossing = passage_cell_index(cs, max_clearance)
        cells = (cells * 2 + crossing).astype(np.int32)  # one list: the cell and, in the low bit, its crossing axis
        self.width = cs.width
        p = self._PATCH
        self.columns = -(-cs.width // p)
        rows = -(-cs.height // p)
        reach = int(math.ceil(radius / cs.resolution / p))
        patch_of = (cells // 2 // cs.width // p) * self.columns + (cells // 2 % cs.width) // p
        order = np.argsort(patch_of, kind="stable")
        cells, patch_of = cells[order], patch_of[order]
        counts = np.bincount(patch_of, minlength=self.columns * rows).reshape(rows, self.columns)
        starts = np.concatenate([[0], np.cumsum(counts.ravel())])
        # Each patch's list: its rows of patches within reach, each one run of ``cells`` (sorted by patch).
        starts = starts.tolist()
        runs: list[tuple[int, int]] = []
        self.start, self.count = [], []
        offset = 0
        for r in range(rows):
            for c in range(self.columns):
                first, last = max(c - reach, 0), min(c + reach, self.columns - 1)
                self.start.append(offset)
                for rr in range(max(r - reach, 0), min(r + reach + 1, rows)):
                    runs.append((starts[rr * self.columns + first], starts[rr * self.columns + last + 1]))
                    offset += runs[-1][1] - runs[-1][0]
                self.count.append(offset - self.start[-1])
        flat = np.empty(offset, np.int32)
        at = 0
        for a, b in runs:
            flat[at:at + b - a] = cells[a:b]
            at += b - a
        # A typed array, not a list: Python indexing as fast, 4 bytes a cell instead of ~40 (a million cells)
        self.cells = array.array("i")
        self.cells.frombytes(memoryview(flat).cast("B"))  # one copy, no bytes object in between

    def pick(self, gx: float, gy: float, u: float) -> int:
        """A passage near grid point ``(gx, gy)`` chosen by ``u`` in [0, 1): ``cell * 2 + crossing``, -1 if none."""
        patch = (int(gy) // self._PATCH) * self.columns + int(gx) // self._PATCH
        n = self.count[patch]
        if n == 0:
            return -1
        return self.cells[self.start[patch] + min(int(u * n), n - 1)]


def passage_cell_index(cs: ConfigurationSpace, max_clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the cells on the centre line of narrow passages, and how to cross each.

    The second array is 0 for a passage between walls on its left and right
    (it is crossed vertically) and 1 for walls above and below.

    A cell is in a narrow passage when its clearance is below
    ``max_clearance`` m, is a ridge (no lower than both neighbours across
    it and higher than one: a plateau along a wall is no ridge), and the
    C-space is blocked on *both* sides of it in opposite directions - a gap
    in a fence or a corridor between buildings, not the inside of a corner
    (whose nearest walls are at right angles).
    """
    c = cs.clearance
    h, w = c.shape
    p = np.pad(c, 1, constant_values=0.0)
    mid = p[1:-1, 1:-1]
    ridge = np.zeros(c.shape, bool)
    for (a0, a1), (b0, b1) in [((1, 0), (1, 2)), ((0, 1), (2, 1)), ((0, 0), (2, 2)), ((0, 2), (2, 0))]:
        first = p[a0:a0 + h, a1:a1 + w]
        second = p[b0:b0 + h, b1:b1 + w]
        ridge |= (mid >= first) & (mid >= second) & ((mid > first) | (mid > second))
    jj, ii = np.nonzero(ridge & cs.free & (c < max_clearance))
    # Probing along the axes only, a little past the clearance times sqrt 2: far
    # enough to meet the walls of a diagonal passage, and in a corner one probe
    # always runs off into the open.
    reach = c[jj, ii] / cs.resolution * _SQRT2 + 1.5
    between = np.zeros(ii.size, bool)
    crossing = np.zeros(ii.size, np.int64)  # 0: walls left and right, cross vertically; 1: cross horizontally
    for axis, (ux, uy) in enumerate([(1.0, 0.0), (0.0, 1.0)]):
        sides = []
        for sign in (1.0, -1.0):
            pi = np.floor(ii + 0.5 + sign * ux * reach).astype(np.int64)
            pj = np.floor(jj + 0.5 + sign * uy * reach).astype(np.int64)
            inside = (pi >= 0) & (pi < w) & (pj >= 0) & (pj < h)
            blocked = np.ones(ii.size, bool)
            blocked[inside] = cs.blocked[pj[inside], pi[inside]]
            sides.append(blocked)
        walls = sides[0] & sides[1]
        crossing[walls & ~between] = axis
        between |= walls
    return jj[between] * w + ii[between], crossing[between]
