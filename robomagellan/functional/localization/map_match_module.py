"""The map-match module: the position the sonars' echoes give against the site's map, on /localization/map_match.

Every sonar reading (but those of sonars ``/sonar/health`` says not to
believe) is kept for ``window`` seconds as an arc across its cone at its
range, placed in the ``/odom`` frame with the wheel odometry at its stamp
(the robot moves on; the echoes stay where they were). Every ``period``
seconds, once the localization has an origin, the arcs are put where the
current estimate (``/odom/filtered``) says they are on the map and matched
to the map's obstacles within the estimate's uncertainty
(:func:`.map_match.match`). A match is published - as a
:class:`~robomagellan.runtime.messages.MapMatch` with its covariance, which
the localization fuses (without the GPS receiver's bias) - once an earlier
one made from none of its echoes agrees with it: carried on by the wheel
odometry, the position the earlier gave is within ``agreement`` of the
new one's (a fence seen where another fence is, a row of trees one tree off,
fits once; the right place fits again; two matches sharing echoes agree
whatever the truth: :class:`.map_match.Confirmation`) - with the covariance
the earlier vouches for (a wall's match pins nothing along it, and a later
match's claim along it stays unconfirmed) - and once the robot
has moved ``travel`` since the last one published (from the same place, the
same error: one fix). Where the estimate explains too few of the echoes and they fit the map clearly beyond
its reach, twice with new echoes (:func:`.map_match.fits_elsewhere`: a wrong fix, locked in by its own small
sigma), a ``withdraw`` MapMatch tells the localization to forget what the map fixes said and go back to the
GPS. Echoes near the end of the route (``/route``: the cone
it leads to, which the map does not have) are not matched. Far from anything the
map shows - an open field - there is nothing to match, and nothing is
published.

The map is the run's (the backend's ``map_path``, or the ``map`` parameter);
its distance field is built once, off the loop, when the origin is first
set. A robot without a map, or a map without a ``geo:`` block, simply gets
no matches (its report says why).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ...executive.backend import SiteMap
from ...executive.topics import MAP_MATCH, ODOM, ODOM_FILTERED, ORIGIN, ROUTE, SONAR_HEALTH, sonar_topic
from ...geo.costmap import LETHAL, CostMap, MapError, Transform2D, load_map
from ...geo.geodesy import GeodesyError, LocalFrame
from ...robot import RobotProfile, Sonar, default_robot, sonar_echo
from ...runtime.messages import MapMatch, NavSatFix, Odometry, Path
from ...runtime.module import Module
from ...runtime.params import Param, ParamType
from ..pose_history import PoseHistory
from .map_match import (Candidate, Confirmation, MatchConfig, MatchResult, ObstacleDistance, away_from,
                        fits_elsewhere, match)

N = ParamType.NUMBER
#: points across a cone an echo is kept as
ARC_POINTS = 3


class MapMatchModule(Module):
    """Matches the sonars' recent echoes to the map's obstacles; publishes the position they give."""

    name = "map_match"
    description = "the position the sonars' echoes give against the site's map (/localization/map_match)"
    enabled_at_start = True
    PARAMETERS = (
        Param("map", ParamType.TEXT, "", "the site's map.yaml (empty: the backend's map)"),
        Param("period", N, 1.0, "a match every this many seconds, s", minimum=0.05, maximum=60.0),
        Param("window", N, 2.0, "echoes of the last this many seconds are matched, s", minimum=0.1,
              maximum=60.0),
        Param("max_range", N, 3.0, "echoes farther than this are not used (the cone is wide there), m",
              minimum=0.1, maximum=10.0),
        Param("max_echoes", ParamType.INTEGER, 60, "at most this many echoes are matched (spread over the window)",
              minimum=1, maximum=1000),
        Param("agreement", N, 0.5, "a match is published when an earlier one from other echoes agrees with it "
              "this well, m", minimum=0.0, maximum=10.0),
        Param("odom_timeout", N, 0.5, "odometry older than this: no echoes are kept, s", minimum=0.01,
              maximum=2.0),
        Param("cone_clearance", N, 1.0, "echoes this near the route's end (the cone: not on the map), plus twice "
              "the position's sigma, are not matched, m", minimum=0.0, maximum=10.0),
        Param("travel", N, 0.5, "a match is published only once the robot has moved this far since the last one "
              "(from the same place it sees the same things the same way), m", minimum=0.0, maximum=10.0),
    )

    def __init__(self, runtime: Any, *, sonars: Sequence[Sonar] | None = None, site: SiteMap = SiteMap(),
                 **params: Any) -> None:
        """``sonars``: the robot's (default the default robot's); ``site``: the backend's map (its ``map``
        parameter, when given, wins)."""
        super().__init__(runtime, **params)
        self._site_map = site
        self.sonars: tuple[Sonar, ...] = tuple(sonars) if sonars is not None else default_robot().sonars
        self._topics = [sonar_topic(m.name) for m in self.sonars]
        self._pub = self.bus.advertise(MAP_MATCH, MapMatch)
        self.listen(ORIGIN, NavSatFix, self._on_origin)
        self.listen(ROUTE, Path, self._on_route)
        #: where the route ends (the local frame): the cone it leads to
        self._goal: tuple[float, float] | None = None
        self._costmap: CostMap | None = None
        self._field: ObstacleDistance | None = None
        self._building = False
        self._map_read = False
        self._problem = ""
        self._frame: LocalFrame | None = None
        self._transform: Transform2D | None = None
        self._odom = PoseHistory(horizon=1.0, tolerance=0.15)
        self._kept_odom = -math.inf
        #: (stamp, arc points in the /odom frame: ARC_POINTS x 2) of each reading kept
        self._echoes: deque[tuple[float, np.ndarray]] = deque()
        self._taken = [-math.inf] * len(self.sonars)
        self.config = MatchConfig()
        self.matches = 0
        self.attempts = 0
        #: the matches that may confirm later ones (from other echoes): those of the last two windows and a period
        self._confirmation = self._fresh_confirmation()
        #: (oldest and newest echo stamps) of the last search that found the echoes fitting the map beyond the
        #: prior's reach (:func:`.map_match.fits_elsewhere`); a second, with new echoes, withdraws the map fixes
        self._elsewhere: tuple[float, float] | None = None
        self.withdrawn = 0
        #: the wheel odometry's position at the last match published
        self._published_from: tuple[float, float] | None = None
        self.last_reason = ""
        offsets = np.linspace(-0.5, 0.5, ARC_POINTS)
        self._arc = [(m, m.yaw + offsets * m.field_of_view) for m in self.sonars]

    @staticmethod
    def parameters_for(profile: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: its sonars."""
        return {"sonars": profile.sonars}

    def _on_origin(self, msg: NavSatFix) -> None:
        try:
            self._frame = LocalFrame(msg.latitude, msg.longitude, msg.altitude)
        except GeodesyError:
            self._frame = None
        self._transform = None

    def _on_route(self, msg: Path) -> None:
        if msg.frame_id == "map" and msg.poses:
            self._goal = (msg.poses[-1].x, msg.poses[-1].y)

    async def run(self) -> None:
        # The map is read when there is something to match (an origin): not at start-up, where its reading
        # (a thread, but the GIL's) would compete with the devices' own start-up on the robot's wall clock.
        if not self.params["map"] and self._site_map.path is None:
            self._problem = "no map: nothing to match the echoes to"
        period = self.params["period"]
        last = -math.inf
        async for now in self.clock.rate(10.0):
            if not self.enabled:
                continue
            self._collect(now)
            if now - last >= period:
                last = now
                await self._match(now)

    async def _read_map(self) -> None:
        given = self.params["map"]
        path = FilePath(given) if given else self._site_map.path
        if path is None:
            self._problem = "no map: nothing to match the echoes to"
            return
        try:
            # the backend's, already read (shared: this module only reads it), or the file given
            self._costmap = self._site_map.already_read(path) or await self.clock.offload(load_map, path)
        except MapError as exc:
            self._problem = f"no map: {exc}"
        if self._costmap is not None and self._costmap.geo is None:
            self._problem = "the map has no geo: block: echoes cannot be placed on it"
            self._costmap = None

    def _collect(self, now: float) -> None:
        """Keep the sonars' new echoes as arcs in the /odom frame, placed with the odometry at their stamp."""
        latest = self.bus.latest(ODOM)
        if latest is None or latest.age > self.params["odom_timeout"]:
            return
        if latest.stamp > self._kept_odom:
            self._kept_odom = latest.stamp
            self._odom.add(latest.stamp, latest.message.pose)
        health = self.bus.latest(SONAR_HEALTH)
        reach = self.params["max_range"]
        for k, ((sonar, angles), topic) in enumerate(zip(self._arc, self._topics)):
            echo = sonar_echo(self.bus.latest(topic), sonar.timeout)
            if echo.stamp <= self._taken[k]:
                continue
            self._taken[k] = echo.stamp
            if not echo.echo or echo.range > reach or (health is not None and health.message.is_blind(sonar.name)):
                continue
            pose = self._odom.at(echo.stamp)
            if pose is None:
                continue
            r = echo.range
            bx, by = sonar.x + r * np.cos(angles), sonar.y + r * np.sin(angles)
            c, s = math.cos(pose.theta), math.sin(pose.theta)
            self._echoes.append((echo.stamp, np.column_stack([pose.x + c * bx - s * by, pose.y + s * bx + c * by])))
        while self._echoes and self._echoes[0][0] < now - self.params["window"]:
            self._echoes.popleft()

    async def _match(self, now: float) -> None:
        if self._problem:
            if self.attempts == 0:  # a robot without a (georeferenced) map: nothing to do, said in the report
                self.report(matching="off", reason=self._problem)
            self.attempts += 1
            return
        if self._costmap is None:
            if self._frame is None or self._map_read:
                return
            self._map_read = True
            await self._read_map()
            if self._costmap is None:
                return
        latest = self.bus.latest(ODOM_FILTERED)
        estimate: Odometry | None = None if latest is None else latest.message
        odom = self._odom.latest
        if self._frame is None or self._costmap is None or estimate is None or estimate.frame_id != "map" \
                or odom is None or len(self._echoes) < self.config.min_inliers:
            return
        if self._transform is None:
            self._transform = self._costmap.local_transform(self._frame)
        if self._field is None:
            if not self._building:
                self._building = True
                obstacle = self._costmap.cost >= LETHAL
                self._field = await self.clock.offload(ObstacleDistance, self._costmap, obstacle)
            return
        self.attempts += 1
        # odom -> the estimate's map frame, now; then -> the map's own frame
        est = estimate.pose
        turn = est.theta - odom.theta
        c, s = math.cos(turn), math.sin(turn)
        arcs = np.stack([points for _, points in self._echoes])
        oldest, newest = self._echoes[0][0], self._echoes[-1][0]
        dx, dy = arcs[..., 0] - odom.x, arcs[..., 1] - odom.y
        lx, ly = est.x + c * dx - s * dy, est.y + s * dx + c * dy
        cov = np.array(estimate.covariance, float).reshape(3, 3)[:2, :2]
        if self._goal is not None:  # the cone's echoes are not the map's (where the estimate puts them, the
            # cone is as far off as the estimate is)
            clear = self.params["cone_clearance"] + 2.0 * math.sqrt(max(cov[0, 0], cov[1, 1], 0.0))
            away = away_from(np.stack([lx, ly], axis=-1), self._goal, clear)
            lx, ly = lx[away], ly[away]
            if len(lx) < self.config.min_inliers:
                self.last_reason = "too few echoes away from the cone to match"
                return
        if len(lx) > self.params["max_echoes"]:  # evenly over the window: the match costs echoes x shifts
            pick = np.linspace(0, len(lx) - 1, self.params["max_echoes"]).round().astype(int)
            lx, ly = lx[pick], ly[pick]
        t = self._transform
        mx, my = t.inverse(lx, ly)
        rotation = np.array([[math.cos(t.theta), -math.sin(t.theta)], [math.sin(t.theta), math.cos(t.theta)]])
        prior = rotation.T @ cov @ rotation  # local -> the map's own frame
        rx, ry = t.inverse(est.x, est.y)
        echoes, robot = np.stack([mx, my], axis=-1), (float(rx), float(ry))
        result = match(self._field, echoes, prior, self.config, robot=robot)
        self.last_reason = result.reason
        if not result.ok:
            self._look_elsewhere(echoes, prior, rotation, result, robot, estimate, oldest, newest)
            return
        shift = rotation @ np.array(result.shift)
        covariance = rotation @ result.covariance @ rotation.T
        found = (est.x + float(shift[0]), est.y + float(shift[1]))
        verdict = self._confirmation.offer(Candidate(found, (odom.x, odom.y), oldest, newest, covariance), turn)
        self.last_reason = verdict.reason
        if not verdict.confirmed or verdict.covariance is None:
            return
        covariance = verdict.covariance  # what the match before vouches for
        here = (odom.x, odom.y)
        if self._published_from is not None and math.dist(here, self._published_from) < self.params["travel"]:
            # Standing (or turning in place) it sees the same surfaces, and whatever the map lacks among them
            # (the cone it is looking for, a bin, a person), the same way: the match's error is the same every
            # time. Fused again and again as if new, it drove the filter's sigma to 0.03 m with the estimate
            # 1 m off (parking_plaza generated-hard-5, searching for a cone): a fix from the same place is not
            # news, so it is fused once.
            self.last_reason = "the robot has not moved since the last match: nothing new to fuse"
            return
        self._published_from = here
        self.matches += 1
        self._elsewhere = None  # the estimate explains the echoes again
        self._pub.publish(MapMatch(x=est.x + float(shift[0]), y=est.y + float(shift[1]),
                                   covariance=tuple(float(v) for v in covariance.ravel()),
                                   echoes=result.points, inliers=result.inliers, stamp=estimate.stamp))
        self.report(matches=self.matches, attempts=self.attempts, shift=(round(float(shift[0]), 3),
                                                                        round(float(shift[1]), 3)))

    def _fresh_confirmation(self) -> Confirmation:
        return Confirmation(self.params["agreement"], 2 * self.params["window"] + self.params["period"])

    def _look_elsewhere(self, echoes: np.ndarray, prior: np.ndarray, rotation: np.ndarray, within: MatchResult,
                        robot: tuple[float, float], estimate: Odometry, oldest: float, newest: float) -> None:
        """Where the estimate explains too few of the echoes, do they fit the map clearly beyond its reach? Twice,
        with new echoes, and no match between: then what the map fixes said is withdrawn (a ``withdraw``
        MapMatch: the localization goes back to the GPS, and the next searches reach as far as it is uncertain).

        A fix is believed only once other echoes agree; a withdrawal asks less (new echoes, not other ones):
        it moves the estimate to nothing the echoes say, only back to what the GPS says, as uncertain - and
        the places that show the truth are brief (a fence's gap passed in 2 s: fenced_campus generated-hard-5
        seed 3). Where they fit need not agree (a fence's posts): the position comes from the matches to
        follow."""
        found = fits_elsewhere(self._field, echoes, prior, within, self.config, robot)
        if found is None:
            return
        far = math.hypot(*found.shift)
        if self._elsewhere is None or self._elsewhere[1] < newest - self._confirmation.keep:
            self._elsewhere = (oldest, newest)
            self.last_reason = f"{within.reason}; they fit {far:.1f} m away: waiting for new echoes to say so too"
            return
        if newest <= self._elsewhere[1]:
            return  # the same echoes again
        self.withdrawn += 1
        self.last_reason = f"{within.reason}; they fit {far:.1f} m away, twice: the map fixes are withdrawn"
        # what the matches so far vouch for, they vouch for in the estimate withdrawn
        self._confirmation, self._elsewhere, self._published_from = self._fresh_confirmation(), None, None
        shift = rotation @ np.array(found.shift)
        spread = np.eye(2) * 1e4 if found.covariance is None else rotation @ found.covariance @ rotation.T
        est = estimate.pose
        self._pub.publish(MapMatch(x=est.x + float(shift[0]), y=est.y + float(shift[1]),
                                   covariance=tuple(float(v) for v in spread.ravel()), echoes=found.points,
                                   inliers=found.inliers, stamp=estimate.stamp, withdraw=True))
        self.report(withdrawn=self.withdrawn, shift_elsewhere=(round(float(shift[0]), 3), round(float(shift[1]), 3)))
