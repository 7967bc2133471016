"""The planner module: routes on the site's map, on the bus, for the behaviour's planner actions.

Two frames meet here. The *map's own* frame is the one of ``map.yaml``
(map_server metres from its ``origin``), where the C-space lives. The
robot's ``map`` frame is the local east-north plane at
``/localization/origin``: ``/odom/filtered`` and ``/route`` are in it. The
map's GPS corners (its ``geo:`` block, or the bottom-left corner a behaviour
gives with ``publish_map_bottom_left_corner`` for a north-aligned map) tie
the two: the rigid transform between them is fitted once per origin
(:meth:`~robomagellan.geo.costmap.CostMap.local_transform`).

The cycle, as the original's behaviour files use it::

    set_map_path_goal_gps(latitude: .., longitude: ..)   # the goal (ignored while calculating)
    request_route_calculation()                          # plan from the current pose (ditto)
    set_calculating_route(value: true)                   # the guard: later requests are ignored
    route_calculated() >> set_calculating_route(value: false) & change_state(next_state: go)

A request plans from the latest ``/odom/filtered`` pose. The search runs
off the event loop (``Clock.offload``): in simulation with an iteration
budget only and a modelled ``latency``, so a run is reproducible to the
bit; on the robot with a wall-clock ``time_limit``. ``route_calculated`` is
level-based: true from the moment the latest request's route is published
on ``/route`` until a new request (or a new origin) supersedes it. A request
repeated while its plan is being computed, with the same goal and no new
obstacles, is the same request (it does not restart the search). No route:
``route_calculated`` stays false, a diagnostic and the report say why, and
an empty ``/route`` tells the follower to stop rather than follow a route to
somewhere else.

``insert_us_obstacles_in_map`` turns the current sonar echoes into temporary
obstacles (:mod:`.obstacles`) for the next plan; that plan delivered, they are
removed and new insertions are refused for ``obstacle_cooldown`` seconds, so
a state that inserts and replans on every visit cannot wall the robot in
with its own echoes.

The map is read when the module starts (a bad file is reported then) and
inflated, with its roadmap, once, off the loop, when the planner is first
used (a run that never plans never pays for it); a plan with temporary
obstacles shares its tables and roadmap. The last plan -
its trees, candidates and the obstacles it saw - is kept in
:attr:`PlannerModule.last_trace` for a viewer; nothing is logged.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any, Protocol, TypeVar

import numpy as np

from ...executive.backend import SiteMap
from ...executive.topics import ODOM_FILTERED, ORIGIN, ROUTE, SONAR_HEALTH, sonar_topic
from ...geo.costmap import CostMap, MapError, Transform2D, load_map
from ...geo.geodesy import GeodesyError, LocalFrame, geodesic_distance
from ...robot import RobotProfile, Sonar, default_robot, sonar_echo
from ...runtime.messages import Level, NavSatFix, Path, Pose2D
from ...runtime.module import Module
from ...runtime.params import Param, ParamType
from .cspace import ConfigurationSpace, InflationSettings
from .commitment import choose
from .obstacles import (Echo, disc_cells, echo_obstacle_centres, echo_points_of, echo_tolerance, explained_by_map,
                        north_aligned_corners)
from .passages import samples, widths_across
from .roadmap import import_graph_kernels
from .rrt import PlannerSettings, PlanResult, RoutePlanner

N = ParamType.NUMBER
T = TypeVar("T")
#: the defaults the planner's parameters take (declared once, in the settings they configure)
_INFLATION, _SEARCH = InflationSettings(), PlannerSettings()
#: the parameters the C-space and planner are built with
_SITE_PARAMETERS = {"robot_radius", "margin", "unknown_is_free", "cost_weight", "iterations", "time_limit"}


class SiteStore(Protocol):
    """Where a site's planner tables are kept between runs (the disk: ``robomagellan.storage.planner_sites``).

    What it gives back must be what ``build()`` would have built, so a run is
    the same run with or without it.
    """

    def load_or_build(self, costmap: CostMap, inflation: InflationSettings, settings: PlannerSettings,
                      build: Callable[[], T]) -> T: ...


@dataclass(frozen=True)
class PlanTrace:
    """The last plan, for a viewer: the result with both trees, and how to draw it in the ``map`` frame."""

    request: int
    result: PlanResult
    #: map's own frame -> the robot's ``map`` frame (local ENU at the origin)
    to_local: Transform2D
    #: the temporary obstacle discs the plan saw: (centres in the map's own frame, radius) per insertion
    obstacles: tuple[tuple[np.ndarray, float], ...]

    @property
    def trees(self) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        """Both search trees as ``(nodes, parents)`` in the robot's ``map`` frame (what a viewer draws)."""
        out = []
        for tree in self.result.trees or ():
            x, y = self.to_local.apply(tree.nodes[:, 0], tree.nodes[:, 1])
            out.append((np.column_stack([x, y]), tree.parents))
        return tuple(out)


@dataclass(frozen=True)
class _Request:
    number: int
    goal: tuple[float, float]
    #: which set of temporary obstacles it wants planned around
    obstacles_version: int


@dataclass(frozen=True)
class _Site:
    """The map's C-space and planner (tables, roadmap): built once, when the planner is first used."""

    cspace: ConfigurationSpace
    planner: RoutePlanner


#: a start boxed in by inserted obstacles is looked for a free place within this many position sigmas of it;
#: one inside the map's obstacles (or a start anywhere) at most this far (m)
START_SIGMAS, MAX_START_TOLERANCE = 3.0, 8.0


@dataclass(frozen=True)
class _Job:
    """Everything one plan needs, handed to the worker thread."""

    planner: RoutePlanner
    #: the robot's position in its ``map`` frame, and the start and goal in the map's own frame
    robot: tuple[float, float]
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[tuple[np.ndarray, float], ...]
    seed: int
    #: the route the robot follows now (map's own frame), kept unless the new one is clearly better
    current: np.ndarray | None = None
    #: how far from a start that is not free the robot may really be (m): its position's uncertainty
    start_tolerance: float | None = None


class PlannerModule(Module):
    """Plans routes from the current pose to a GPS goal on the site's map and publishes them on /route."""

    name = "planner"
    description = "routes on the site's cost map (bidirectional RRT), published on /route"
    enabled_at_start = True
    PARAMETERS = (
        Param("map", ParamType.TEXT, "", "the site's map.yaml (empty: the backend's map)"),
        Param("robot_radius", N, _INFLATION.robot_radius, "obstacles grow by this (m)", minimum=0.0, maximum=5.0),
        Param("margin", N, _INFLATION.margin, "extra clearance on top of the radius (m)", minimum=0.0, maximum=5.0),
        Param("unknown_is_free", ParamType.BOOLEAN, _INFLATION.unknown_is_free, "plan through unknown map cells"),
        Param("cost_weight", N, _INFLATION.cost_weight, "extra cost per metre through a cell of cost 100", minimum=0.0, maximum=1000.0),
        Param("latency", N, 0.2, "modelled planning time in simulation (s): the route comes this much later",
              minimum=0.0, maximum=10.0),
        Param("iterations", ParamType.INTEGER, _SEARCH.max_iterations, "search budget per plan (iterations)", minimum=1,
              maximum=1_000_000),
        Param("time_limit", N, _SEARCH.time_limit_s, "wall-clock limit per plan on the real robot (s)", minimum=0.01, maximum=60.0),
        Param("pose_timeout", N, 1.0, "a pose older than this is not planned from (s)", minimum=0.01, maximum=10.0),
        Param("corner_tolerance", N, 5.0,
              "a bottom-left corner farther than this from the map's geo block is reported (m)", minimum=0.0,
              maximum=1000.0),
        Param("sonar_obstacle_range", N, 1.9, "echoes nearer than this become obstacles (m)", minimum=0.0,
              maximum=10.0),
        Param("obstacle_cooldown", N, 5.0,
              "after a plan with sonar obstacles, new insertions are refused for this long (s)", minimum=0.0,
              maximum=600.0),
    )

    def __init__(self, runtime, *, sonars: Sequence[Sonar] | None = None, site: SiteMap = SiteMap(),
                 sites: SiteStore | None = None, **params: Any) -> None:
        """``sonars``: the robot's (default the default robot's); ``site``: the backend's map (its ``map``
        parameter, when given, wins); ``sites``: where the site's tables are kept between runs (None: built in
        every run)."""
        super().__init__(runtime, **params)
        self._site_map = site
        self._sites = sites
        import_graph_kernels()  # now, before the clock starts, not at the first route
        self.sonars: tuple[Sonar, ...] = tuple(sonars) if sonars is not None else default_robot().sonars
        self._route_pub = self.bus.advertise(ROUTE, Path)
        self.listen(ORIGIN, NavSatFix, self._on_origin)
        self._costmap: CostMap | None = None
        self._site: _Site | None = None
        self._site_problem = ""
        self._needed = False
        self._bottom_left: tuple[float, float] | None = None
        self._corners_problem = ""
        self._frame: LocalFrame | None = None
        self._transform: Transform2D | None = None
        #: the original's calculating_route guard
        self.calculating = False
        self.goal: tuple[float, float] | None = None
        self._requested = 0  # number of the latest request (0: none yet)
        self._ready = 0  # number of the request whose route is on /route
        self._failed = 0  # number of the latest request that ended without a route
        self._pending: _Request | None = None
        self._computing: _Request | None = None
        self._wake = asyncio.Event()
        # temporary obstacles: disc centres (map's own frame) of each insertion, and their radius
        self._obstacles: list[tuple[np.ndarray, float]] = []
        self._obstacles_version = 0
        self._cooldown_until = -math.inf
        self.refused_insertions = 0
        self._refused_at_cooldown = 0
        self.superseded = 0
        #: why the latest finished request has no route ('' when it has one)
        self.problem = ""
        self.last_trace: PlanTrace | None = None
        #: the route on /route, in the map's own frame (None: none, or planned in another frame), and its message
        self._current_path: np.ndarray | None = None
        self._current_route: Path | None = None
        #: echoes left out of the last insertions because the map explains them
        self.explained_echoes = 0
        #: echoes left out of the insertions because they are of people walking (see leave_out_people)
        self.people_echoes = 0
        self._echoes_of_people: Callable[[np.ndarray], np.ndarray] | None = None

    @staticmethod
    def parameters_for(profile: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: the radius of the disc round its body, and its sonars."""
        return {"robot_radius": math.hypot(profile.length / 2, profile.width / 2), "sonars": profile.sonars}

    # The library's interface ------------------------------------------------------------

    @property
    def route_calculated(self) -> bool:
        """The latest request's route is on /route (level-based: reading it changes nothing)."""
        return self._ready != 0 and self._ready == self._requested

    @property
    def route_failed(self) -> bool:
        """The latest request ended without a route (``problem`` says why); false again at the next request."""
        return self._failed != 0 and self._failed == self._requested

    @property
    def route_pending(self) -> bool:
        """A route was asked for and is still being planned (neither on /route nor failed yet)."""
        return self._requested != 0 and not self.route_calculated and not self.route_failed

    def set_calculating(self, value: bool) -> None:
        self.calculating = bool(value)

    def set_goal_gps(self, latitude: float, longitude: float) -> None:
        """The goal of the next request (ignored while calculating, as on the original robot)."""
        self._need()
        if not self.calculating:
            self.goal = (float(latitude), float(longitude))

    def set_map_bottom_left(self, latitude: float, longitude: float) -> str:
        """Georeference a map without a geo block by its bottom-left corner, or check the block's.

        Returns a warning for the calling line ('' when all agrees). A
        behaviour repeats this line every tick: the same corner again
        changes nothing.
        """
        self._need()
        corner = (float(latitude), float(longitude))
        if corner == self._bottom_left:
            return self._corners_problem
        self._bottom_left = corner
        if self._costmap is not None:
            self._georeference()
        return self._corners_problem

    def request_route(self) -> str:
        """Ask for a route from the current pose to the goal; returns why not at once ('' if asked).

        Ignored while calculating. The same request again while its plan
        is being computed (same goal, no new obstacles) changes nothing.
        """
        self._need()
        if self.calculating:
            return ""
        if not self.enabled:
            return "the planner is disabled: no route requested"
        if self.goal is None:
            return "no goal: set one with set_map_path_goal_gps before requesting a route"
        for queued in (self._pending, self._computing):
            if queued is not None and queued.number == self._requested and queued.goal == self.goal \
                    and queued.obstacles_version == self._obstacles_version:
                return ""
        self._requested += 1
        self._pending = _Request(self._requested, self.goal, self._obstacles_version)
        self._wake.set()
        return ""

    def leave_out_people(self, echoes_of_people: Callable[[np.ndarray], np.ndarray]) -> None:
        """From now on ``echoes_of_people(points)`` tells which sonar echoes are of people walking: ``points``
        are the echoes' surfaces (N x 2, the robot's body frame), the answer a boolean mask (the route
        follower's people tracker: :meth:`~..trajectory.obstacle_layer.SonarObstacleLayer.echoes_of_people`)."""
        self._echoes_of_people = echoes_of_people

    def insert_sonar_obstacles(self, inflation: float, all_echoes: bool = False) -> str:
        """The current sonar echoes become temporary obstacles for the next plan; returns a warning or ''.

        Echoes the map may explain - within their own uncertainty, the
        robot's position error included, of an obstacle of the map - are
        left out (:func:`.obstacles.explained_by_map`), and so are people's
        (:meth:`leave_out_people`): someone walking past is gone in seconds,
        the route planned round them is kept for minutes (a plan is replaced
        only when blocked or clearly shorter), and the dodge and the
        slow-down near people answer them - unless ``all_echoes`` (the robot
        is blocked: whatever is in the way goes in; a robot turning in a gap
        makes the tracker see people in the gap's own echoes, and left out,
        the blocked route was planned again as it was: fenced_campus
        generated-hard-7 seed 1, then a 100 s detour).
        Ignored while calculating, refused during the cool-down after a plan
        that used obstacles.
        """
        self._need()
        if self.calculating:
            return ""
        now = self.clock.now()
        if now < self._cooldown_until:
            if self.refused_insertions == self._refused_at_cooldown:  # reported once per cool-down
                self.report(obstacles_refused_until=round(self._cooldown_until, 3))
            self.refused_insertions += 1
            return ""
        pose = self._pose()
        if isinstance(pose, str):
            return f"sonar obstacles not inserted: {pose}"
        if self._transform is None:
            return f"sonar obstacles not inserted: {self._frames_problem()}"
        echoes = self._echoes()
        if echoes and not all_echoes and self._echoes_of_people is not None:
            theirs = self._echoes_of_people(echo_points_of((0.0, 0.0, 0.0), echoes))
            self.people_echoes += int(theirs.sum())
            echoes = [e for e, t in zip(echoes, theirs) if not t]
        if echoes and not all_echoes and self._site is not None:
            surfaces = echo_points_of((pose.x, pose.y, pose.theta), echoes)
            sx, sy = self._transform.inverse(surfaces[:, 0], surfaces[:, 1])
            known = explained_by_map(self._site.cspace.obstacle, self._site.cspace.costmap, np.column_stack([sx, sy]),
                                     echo_tolerance(echoes, self._position_sigma()))
            self.explained_echoes += int(known.sum())
            echoes = [e for e, k in zip(echoes, known) if not k]
        if not echoes:
            return ""
        local = echo_obstacle_centres((pose.x, pose.y, pose.theta), echoes, float(inflation))
        mx, my = self._transform.inverse(local[:, 0], local[:, 1])
        self._obstacles.append((np.column_stack([mx, my]), float(inflation)))
        self._obstacles_version += 1
        self.report(obstacles=sum(len(c) for c, _ in self._obstacles), explained_echoes=self.explained_echoes,
                    people_echoes=self.people_echoes)
        return ""

    def _position_sigma(self) -> float:
        """The localization's position 1-sigma (m) from the latest /odom/filtered's covariance."""
        latest = self.bus.latest(ODOM_FILTERED)
        if latest is None:
            return 0.0
        c = latest.message.covariance
        variance = 0.5 * (c[0] + c[4]) if len(c) >= 5 else 0.0
        return math.sqrt(variance) if math.isfinite(variance) and variance > 0 else 0.0

    def route_leeway(self, ahead: float) -> float:
        """How far (m) the robot may be off the route over its next ``ahead`` metres from where it is now
        before it touches the map's obstacles: the free width across the route, wall to wall, halved, less
        the robot's radius, at the narrowest; inf where the route never runs between walls on both sides
        (a route round a corner may be off it the other way). NaN without a route or a pose."""
        trace, site, transform = self.last_trace, self._site, self._transform
        pose = self._pose()
        if trace is None or site is None or transform is None or isinstance(pose, str) or not trace.result.ok \
                or not self.route_calculated:
            return math.nan
        path = trace.result.path
        x, y = transform.inverse(pose.x, pose.y)
        points, directions = samples(path, 0.5)
        if len(points) == 0:
            return math.inf
        nearest = int(np.argmin(np.hypot(points[:, 0] - x, points[:, 1] - y)))
        stretch = slice(nearest, nearest + int(ahead / 0.5) + 1)
        cs = site.cspace
        widths = widths_across(cs.obstacle, cs.to_grid, cs.resolution, points[stretch], directions[stretch], 5.0)
        return max(0.0, float(widths.min()) / 2 - self.params["robot_radius"]) if len(widths) else math.inf

    def mapped_obstacles_near(self, x: float, y: float, radius: float) -> np.ndarray | None:
        """The map's obstacle cells within ``radius`` (m) of ``(x, y)`` in the robot's ``map`` frame, each as
        its point nearest ``(x, y)`` (N x 2, that frame); None until the map is read and placed (its C-space
        built, an origin).

        What no sonar shows: the sonars look ahead, and what stands behind
        the robot or beside its rear corners is known only from the map
        (:meth:`TrajectoryModule.check_command`).
        """
        site, transform = self._site, self._transform
        if site is None or transform is None:
            return None
        cs = site.cspace
        mx, my = transform.inverse(x, y)
        gx, gy = (float(v) for v in cs.to_grid(mx, my))
        span = radius / cs.resolution + 1.0
        i0, i1 = max(int(math.floor(gx - span)), 0), min(int(math.floor(gx + span)) + 1, cs.width)
        j0, j1 = max(int(math.floor(gy - span)), 0), min(int(math.floor(gy + span)) + 1, cs.height)
        if i0 >= i1 or j0 >= j1:
            return np.zeros((0, 2))
        rows, cols = np.nonzero(cs.obstacle[j0:j1, i0:i1])
        cols, rows = cols + i0, rows + j0
        # the point of each cell (a unit square in grid units) nearest the query
        near_x, near_y = cs.to_map(np.clip(gx, cols, cols + 1), np.clip(gy, rows, rows + 1))
        lx, ly = transform.apply(near_x, near_y)
        points = np.column_stack([np.asarray(lx, float), np.asarray(ly, float)])
        return points[np.hypot(points[:, 0] - x, points[:, 1] - y) <= radius]

    # Inputs ------------------------------------------------------------------------------

    def _on_origin(self, msg: NavSatFix) -> None:
        origin = (msg.latitude, msg.longitude, msg.altitude)
        if self._frame is not None and (self._frame.latitude, self._frame.longitude, self._frame.altitude) == origin:
            return
        try:
            self._frame = LocalFrame(*origin)
        except GeodesyError as exc:
            self.runtime.diagnose(self.name, Level.ERROR, f"/localization/origin ignored: {exc}")
            return
        if self._ready:
            self._ready = 0  # the route was planned in the old frame: void
        self._current_path = self._current_route = None
        self._fit()

    def _need(self) -> None:
        """The planner is in use: build its C-space and roadmap (once; a run that never plans never pays)."""
        if not self._needed:
            self._needed = True
            self._wake.set()

    def _georeference(self) -> None:
        """The map's GPS corners from its geo block or the behaviour's bottom-left corner."""
        costmap = self._costmap
        if costmap is None or self._bottom_left is None:
            self._fit()
            return
        geo = costmap.geo
        problem = ""
        if geo is None:
            try:
                corners = north_aligned_corners(costmap, self._bottom_left)
            except GeodesyError as exc:
                problem = f"bottom-left corner refused: {exc}"
            else:
                self._costmap = dataclasses.replace(costmap, geo=corners)
        else:
            off = geodesic_distance(*self._bottom_left, *geo.bottom_left)
            if off > self.params["corner_tolerance"]:
                problem = (f"the bottom-left corner given ({self._bottom_left[0]:.7f}, {self._bottom_left[1]:.7f}) "
                           f"is {off:.1f} m from the map's geo block ({geo.bottom_left[0]:.7f}, "
                           f"{geo.bottom_left[1]:.7f}); planning with the map's")
        if problem and problem != self._corners_problem:
            self.runtime.diagnose(self.name, Level.WARN, problem)
        self._corners_problem = problem
        self._fit()

    def _fit(self) -> None:
        """The map -> local transform, once per origin (and per georeference)."""
        costmap, frame = self._costmap, self._frame
        if costmap is None or frame is None or costmap.geo is None:
            self._transform = None
            return
        self._transform = costmap.local_transform(frame)

    def _frames_problem(self) -> str:
        if self._costmap is None or self._site_problem:
            return self._site_problem or "the map is still being loaded"
        if self._frame is None:
            return "no localization origin yet (/localization/origin)"
        return ("the map is not georeferenced: give its bottom-left corner with publish_map_bottom_left_corner, "
                "or a geo: block in its map.yaml")

    def _pose(self) -> Pose2D | str:
        latest = self.bus.latest(ODOM_FILTERED)
        if latest is None:
            return "no pose on /odom/filtered yet"
        if latest.message.frame_id != "map":
            return f"the pose is in frame '{latest.message.frame_id}', not 'map' (no localization origin yet?)"
        if latest.age > self.params["pose_timeout"]:
            return f"the latest pose is {latest.age:.1f} s old"
        return latest.message.pose

    def _echoes(self) -> list[Echo]:
        """The sonars' fresh echoes nearer than ``sonar_obstacle_range`` (no echo and blind sonars add nothing)."""
        out = []
        health = self.bus.latest(SONAR_HEALTH)
        for sonar in self.sonars:
            if health is not None and health.message.is_blind(sonar.name):
                continue  # stuck, or silent: what it says is not there
            echo = sonar_echo(self.bus.latest(sonar_topic(sonar.name)), sonar.timeout)
            if echo.echo and echo.range < self.params["sonar_obstacle_range"]:
                out.append(Echo(sonar, echo.range))
        return out

    # Planning ----------------------------------------------------------------------------

    def _map_path(self) -> FilePath | None:
        given = self.params["map"]
        return FilePath(given) if given else self._site_map.path

    def _read_map(self, path: FilePath) -> CostMap:
        """The map at ``path``: the backend's, already read, when it is that one (copied: the planner's own)."""
        known = self._site_map.already_read(path)
        if known is not None:
            return dataclasses.replace(known, cost=known.cost.copy(), extra=dict(known.extra))
        return load_map(path)

    def _build_site(self, costmap: CostMap) -> _Site:
        inflation = InflationSettings(
            robot_radius=self.params["robot_radius"], margin=self.params["margin"],
            unknown_is_free=self.params["unknown_is_free"], cost_weight=self.params["cost_weight"])
        settings = self._settings()

        def build() -> _Site:
            cspace = ConfigurationSpace(costmap, inflation)
            return _Site(cspace, RoutePlanner(cspace, settings))

        site = build() if self._sites is None else self._sites.load_or_build(costmap, inflation, settings, build)
        site.cspace.costmap = costmap  # the same cells (the key says so); the run's own object
        return site

    def _settings(self) -> PlannerSettings:
        simulated = self.runtime.simulated
        return PlannerSettings(max_iterations=self.params["iterations"],
                               time_limit_s=None if simulated else self.params["time_limit"])

    async def run(self) -> None:
        # The map is read at once (a bad file is reported at the start), off the loop like all heavy
        # work; its C-space and roadmap wait until the planner is first used.
        path = self._map_path()
        if path is None:
            self._site_problem = "no map: the backend has none and the planner's 'map' parameter is empty"
        else:
            try:
                self._costmap = await self.clock.offload(self._read_map, path)
            except MapError as exc:
                self._site_problem = f"no map: {exc}"
                self.runtime.diagnose(self.name, Level.ERROR, self._site_problem)
            else:
                self._georeference()
        while True:
            await self._wake.wait()
            self._wake.clear()
            if self._needed and self._site is None and self._costmap is not None and not self._site_problem:
                try:
                    self._site = await self.clock.offload(self._build_site, self._costmap)
                except Exception as exc:  # not the user's file: a bug, with its trace; the run goes on
                    self._site_problem = f"no map: building the planner failed ({type(exc).__name__}: {exc})"
                    self.runtime.diagnose(self.name, Level.ERROR, self._site_problem, traceback.format_exc())
            while self._pending is not None:
                request, self._pending = self._pending, None
                self._computing = request
                try:
                    await self._serve(request)
                finally:
                    self._computing = None

    async def _serve(self, request: _Request) -> None:
        job = self._job(request)
        if isinstance(job, str):
            self._deliver(request, None, f"no route: {job}")
            return
        try:
            result = await self.clock.offload(_plan, job, latency=self.params["latency"])
        except Exception as exc:  # a bug in the planner: a diagnostic, never the controller's problem
            self.runtime.diagnose(self.name, Level.ERROR, f"planning failed: {type(exc).__name__}: {exc}",
                                  traceback.format_exc())
            self._deliver(request, None, f"no route: planning failed ({type(exc).__name__}: {exc})")
            return
        self.last_trace = PlanTrace(request.number, result, self._transform, job.obstacles)
        self._deliver(request, result, "" if result.ok else f"no route: {result.reason}", job)

    def _job(self, request: _Request) -> _Job | str:
        """The inputs of a plan, or why it cannot be made."""
        if self._site is None or self._transform is None:
            return self._frames_problem()  # (the site is built before any request is served)
        pose = self._pose()
        if isinstance(pose, str):
            return pose
        transform = self._transform
        try:
            goal_local = self._frame.to_xy(*request.goal)  # type: ignore[union-attr]
        except GeodesyError as exc:
            return f"goal refused: {exc}"
        sx, sy = transform.inverse(pose.x, pose.y)
        gx, gy = transform.inverse(*goal_local)
        seed = int(self.rng.integers(2**63))
        # The robot cannot be where it could not have driven: an estimate there is off, and the nearest free
        # place is where it most likely is - not a reason to refuse every plan while it stands still (its
        # estimate does not move while it waits: parking_plaza generated-hard-5 stood 740 s in sem_rota, its
        # estimate 5 m off, inside a row of parked cars, after a map match aliased by the rows). Inside the
        # map's own obstacles, the nearest free place up to MAX_START_TOLERANCE; boxed in by echoes inserted
        # round it, within its uncertainty (those echoes may be right).
        in_map_obstacle = not self._site.cspace.is_free(float(sx), float(sy))
        reach = MAX_START_TOLERANCE if in_map_obstacle else \
            min(START_SIGMAS * self._position_sigma(), MAX_START_TOLERANCE)
        return _Job(self._site.planner, (pose.x, pose.y), (float(sx), float(sy)), (float(gx), float(gy)),
                    tuple(self._obstacles), seed, self._current_path, reach)

    def _deliver(self, request: _Request, result: PlanResult | None, problem: str, job: _Job | None = None) -> None:
        now = self.clock.now()
        if request.number != self._requested:
            self.superseded += 1  # its obstacles stay for the request that superseded it
            return
        if job is not None and job.obstacles:
            # Planned around: those obstacles are done with (any inserted since stay for the next plan).
            del self._obstacles[:len(job.obstacles)]
            self._cooldown_until = now + self.params["obstacle_cooldown"]
            self._refused_at_cooldown = self.refused_insertions
        if problem or result is None:
            # Said once while it lasts (a behaviour may ask again every tick); the follower told to stop.
            if problem != self.problem:
                self.runtime.diagnose(self.name, Level.WARN, problem)
                self._route_pub.publish(Path(poses=(), frame_id="map", stamp=now))
            self.problem = problem
            self._failed = request.number
            self.report(route="none", reason=problem, request=request.number)
            return
        assert job is not None and self._transform is not None
        kept = self._current_route is not None and result.path is job.current
        # a kept route goes out as it was: the follower carries on where it is along it
        route = self._current_route if kept else route_message(result, job.robot, self._transform, now)
        self._current_path, self._current_route = result.path, route
        self._route_pub.publish(route)
        self._ready = request.number
        self.problem = ""
        self.report(route="ready", request=request.number, length_m=round(result.length_m, 3),
                    waypoints=len(route.poses), iterations=result.iterations, notes=" / ".join(result.notes))

    def on_configure(self, changed) -> None:
        if _SITE_PARAMETERS & set(changed):
            self._site = None  # built again, with the new settings, when next needed


def route_message(result: PlanResult, robot: tuple[float, float], to_local: Transform2D, stamp: float) -> Path:
    """A route as a ``Path`` in the robot's ``map`` frame, from the robot's position.

    Each pose heads along its segment (the last along the last segment).
    A route planned from a nearby free cell (the robot brushed a wall)
    starts at the robot all the same.
    """
    x, y = to_local.apply(result.path[:, 0], result.path[:, 1])
    points = np.column_stack([x, y])
    if math.dist(robot, tuple(points[0])) > 1e-6:
        points = np.vstack([robot, points])
    d = np.diff(points, axis=0)
    headings = np.arctan2(d[:, 1], d[:, 0])
    headings = np.append(headings, headings[-1])
    poses = tuple(Pose2D(x=float(px), y=float(py), theta=float(t)) for (px, py), t in zip(points, headings))
    return Path(poses=poses, frame_id="map", stamp=stamp)


def _plan(job: _Job) -> PlanResult:
    """One plan, in the worker thread: temporary obstacles into the C-space, the search, then the route to
    follow - the new one, or the rest of the current one if it is still free and the new one is not clearly
    better (:mod:`.commitment`)."""
    planner = job.planner
    if job.obstacles:
        costmap = planner.cspace.costmap
        cells = np.zeros(costmap.cost.shape, bool)
        for centres, radius in job.obstacles:
            cells |= disc_cells(costmap, centres, radius)
        planner = planner.with_cspace(planner.cspace.with_obstacles(cells))
    result = planner.plan(job.start, job.goal, np.random.default_rng(job.seed), keep_trees=True,
                          start_tolerance=job.start_tolerance)
    if not result.ok:
        return result
    path, note = choose(job.current, result.path, job.start, planner.cspace)
    if not note:
        return result
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    return dataclasses.replace(result, path=path, length_m=length, notes=result.notes + (note,))
