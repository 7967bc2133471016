"""What the sonars say about the robot's surroundings: echoes, what they saw lately, which lie, who is coming.

Both controllers that move the robot near obstacles - the route follower
and the camera approach - see the world through the same layer, one reading
at a time:

* **Readings** come as what they mean (:func:`robomagellan.robot.sonar_echo`:
  echo, no echo, or blind - none, stale, not a distance).
* **Memory** (:class:`~.avoidance.ObstacleMemory`): each reading enters it
  once, placed with the pose at its stamp, so a box the robot is passing
  stays known after it leaves the fan, and is forgotten once a sonar sees
  through it (people move) or after ``memory_time``.
* **Faults** found whichever value a sensor freezes on. Frozen on an echo
  (:class:`~robomagellan.functional.sonar.StuckSonarDetector`): the same
  range while the robot drives toward it or turns away from it. Frozen on
  *no echo*: as the robot turns, something its neighbour has just heard,
  facing it, comes into its cone well within its range, and it hears
  nothing - again and again, at different places, and never an echo of its
  own for seconds (:class:`SilentSonarDetector`). A faulty sonar is blind
  until it reads plausibly again.
* **People**: an echo that appears where the sonars saw nothing a moment
  ago, and keeps moving over the ground at a walking speed, is someone
  (:class:`~.people.PersonTracker`, whichever sonar sees them, the robot
  driving, turning or standing): the avoider's movers
  (:meth:`SonarObstacleLayer.movers`), to step out of the way of
  (:func:`~.avoidance.dodge`) instead of waiting to be walked into. An
  echo closing in faster than any static surface could
  (:class:`MoverDetector`, the first rule, seen only ahead of a robot
  nearly still and straight) is still told (:attr:`approaching`, the
  module's ``people_coming``).

Pure: readings, poses and stamps in; body-frame points, the blind sonars
and the movers out. No bus, no clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
import numpy as np

from ...robot import EchoKind, Sonar, SonarEcho
from ...runtime.messages import Pose2D
from ..pose_history import PoseHistory
from ..sonar import StuckSonarDetector, echo_points
from .avoidance import Mover, ObstacleMemory, stopping_speed
from .people import PeopleConfig, Person, PersonTracker


@dataclass(frozen=True)
class LayerConfig:
    """Time in s, distances in m, speeds in m/s."""

    memory_time: float = 5.0
    #: frozen on an echo: the same range while the robot drives this far toward it, or turns this much
    stuck_distance: float = 0.5
    stuck_turn: float = math.radians(45.0)
    #: frozen on no echo: this many contradictions (another sonar's echo, at most ``evidence_age`` old,
    #: well inside this one's cone and within ``silent_range`` of its maximum range), none closer together
    #: than ``evidence_spacing``, and not one echo of its own meanwhile (a sensor frozen on no echo stays
    #: frozen for the rest of the run: there is time to be sure)
    silent_contradictions: int = 5
    silent_range: float = 0.6
    evidence_age: float = 1.0
    evidence_spacing: float = 0.2
    #: ... at places at least ``evidence_places`` metres apart (a surface that reflects the sound away at one
    #: place fools it once; a dead sensor is dead everywhere), and none of its own echoes for ``silent_time``
    evidence_places: float = 1.0
    silent_time: float = 10.0
    #: ... and only while the robot turns (this much over ``evidence_age``), and from the sonars next to it:
    #: turning brings what a neighbour saw into this one's cone at the angle the neighbour saw it (a wall
    #: beside a corridor, at a grazing angle for this one, is no evidence)
    evidence_turn: float = math.radians(10.0)
    evidence_neighbour: float = math.radians(25.0)
    #: ... and only where what was heard faces this sonar: the remembered points within ``evidence_size`` of
    #: it spread less than ``evidence_depth`` along this sonar's line of sight (a post, a trunk, a person, a
    #: wall seen square on); a wall seen at a grazing angle lies along the line of sight and reflects the
    #: sound away - a healthy sonar hears nothing from it either
    evidence_size: float = 0.6
    evidence_depth: float = 0.35
    #: an echo closing in faster than this (its own speed, the robot's motion taken out) is someone coming
    mover_speed: float = 0.5
    #: over the readings of the last ``mover_window`` seconds (at least ``mover_readings``), fitted to a
    #: straight approach within ``mover_fit`` (rms)
    mover_window: float = 0.6
    mover_readings: int = 4
    mover_fit: float = 0.05
    mover_turn: float = math.radians(5.0)
    #: the tracker of echoes over the ground that finds people (see people.py)
    people: PeopleConfig = field(default_factory=PeopleConfig)
    #: a point this near a person's centre, where they are or were over their trail, is their echo (their
    #: radius, the range noise and the tracker's error in where they were)
    people_echoes: float = 0.55


@dataclass(frozen=True)
class ApproachingEcho:
    """Something one sonar sees coming at the robot."""

    sonar: str
    range: float
    #: m/s toward the sonar, its own (the robot's motion taken out)
    speed: float


class SilentSonarDetector:
    """Flags a sonar that keeps hearing nothing where the others have just heard something.

    A sonar frozen on "no echo" looks healthy: its readings are fresh and
    plausible, open ground is silent too. What gives it away is the others:
    a thing another sonar echoed a moment ago now stands inside this one's
    cone, well within its range, and it still hears nothing - and that
    again and again, at different places, with never an echo of its own in
    between. (Once is a person who walked away; never an echo at all while
    the others keep finding things in its cone is a dead sensor.) What
    counts as such a contradiction is the layer's to say
    (:meth:`SonarObstacleLayer._contradicted`).
    """

    def __init__(self, config: LayerConfig) -> None:
        self.config = config
        self._count: dict[str, int] = {}
        self._last: dict[str, float] = {}
        #: per sonar: where the robot was at each contradiction, and when it last heard an echo of its own
        self._places: dict[str, list[tuple[float, float]]] = {}
        self._quiet_since: dict[str, float] = {}

    def reset(self) -> None:
        self._count.clear()
        self._last.clear()
        self._places.clear()
        self._quiet_since.clear()

    def observe(self, mount: Sonar, reading: float, now: float, contradicted: bool,
                where: tuple[float, float] = (0.0, 0.0)) -> bool:
        """Take one new reading of ``mount`` (``contradicted``: it heard nothing where another sonar's recent
        echo stands in its cone), the robot at ``where``; True while the sonar counts as frozen on no echo."""
        c = self.config
        name = mount.name
        if math.isfinite(reading):  # an echo of its own: it is alive
            self._count.pop(name, None)
            self._places.pop(name, None)
            self._quiet_since[name] = now
            return False
        quiet = self._quiet_since.setdefault(name, now)
        if contradicted and now - self._last.get(name, -math.inf) >= c.evidence_spacing - 1e-6:
            self._count[name] = self._count.get(name, 0) + 1
            self._last[name] = now
            self._places.setdefault(name, []).append(where)
        places = self._places.get(name, [])
        spread = max((math.dist(a, b) for a in places for b in places), default=0.0)
        return self._count.get(name, 0) >= c.silent_contradictions and spread >= c.evidence_places \
            and now - quiet >= c.silent_time


class MoverDetector:
    """Per sonar, its recent ranges and where it was; a range that closes in faster than the sonar moves is
    someone coming.

    Whatever a static world's surfaces are, the range a sonar reads can
    shrink only as fast as the sonar moves toward them: at its speed for a
    surface square across its path, faster for one it sees obliquely - the
    range along a ray to a wall shrinks at the speed over the cosine of the
    ray's angle to the path, the nearest ray in the cone counting (a side
    sonar driving past a wall can see it "close in" several times faster
    than it moves; echoes beyond ``specular_angle`` are not heard). A range
    that falls steadily faster than the most a static world allows - by more
    than ``mover_speed``, fitted to a straight line over the last readings
    within ``mover_fit`` (a new surface coming into the cone is a jump, not
    a slope) - belongs to something walking at the robot, at the difference
    at least. A robot standing still sees every one coming; driving, its
    front sonars do. Only while the robot keeps its heading (within
    ``mover_turn``): a turning cone sweeps along surfaces.
    """

    def __init__(self, config: LayerConfig) -> None:
        self.config = config
        self._readings: dict[str, deque[tuple[float, float, float, float, float]]] = {}

    def reset(self) -> None:
        self._readings.clear()

    def add(self, mount: Sonar, reading: float, stamp: float, pose: tuple[float, float, float]) -> None:
        """A new reading of ``mount``, taken at ``pose`` (odometry frame); no echo forgets the sonar's past."""
        history = self._readings.setdefault(mount.name, deque(maxlen=12))
        if not math.isfinite(reading):
            history.clear()
            return
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        history.append((stamp, reading, x + c * mount.x - s * mount.y, y + s * mount.x + c * mount.y, th))

    def approaching(self, mount: Sonar, now: float) -> ApproachingEcho | None:
        c = self.config
        history = self._readings.get(mount.name)
        if not history or len(history) < c.mover_readings:
            return None
        recent = [e for e in history if now - e[0] <= c.mover_window]
        n = len(recent)
        if n < c.mover_readings:
            return None
        last = recent[-1]
        span = last[0] - recent[0][0]
        if span <= 0.0 or max(abs(math.remainder(e[4] - last[4], math.tau)) for e in recent) > c.mover_turn:
            return None
        # the least-squares line through (time, range), on floats: a handful of readings
        ts = [e[0] - last[0] for e in recent]
        rs = [e[1] for e in recent]
        mt, mr = sum(ts) / n, sum(rs) / n
        stt = sum((t - mt) ** 2 for t in ts)
        slope = sum((t - mt) * (r - mr) for t, r in zip(ts, rs)) / stt
        residual = math.sqrt(sum((r - (mr + slope * (t - mt))) ** 2 for t, r in zip(ts, rs)) / n)
        dx, dy = last[2] - recent[0][2], last[3] - recent[0][3]
        moved = math.hypot(dx, dy)
        oblique = nearest = 1.0
        if moved > 1e-6:
            # A static surface closes in on a ray psi off the sonar's path at v cos(b) / cos(b - psi), b the angle
            # of its normal to the path; echoing, it is at most _SPECULAR off the ray: at worst (a wall nearly
            # along the path, heard on the cone's edge) cos(psi - _SPECULAR) / cos(_SPECULAR) times the speed -
            # 1.6x on the front sonar's edge, 2.6x on the next one's. Faster than that, it walks.
            off_path = abs(math.remainder(math.atan2(dy, dx) - (last[4] + mount.yaw), math.tau))
            psi = min(off_path + mount.field_of_view / 2, _SPECULAR)
            oblique = math.cos(psi - _SPECULAR) / math.cos(_SPECULAR)
            # the walker's own speed: the sonar's motion along the cone's ray nearest its path taken out
            nearest = 1.0 / math.cos(min(_SPECULAR, max(0.0, off_path - mount.field_of_view / 2)))
        closing = -slope - oblique * moved / span  # what no static surface could do
        if closing > c.mover_speed and residual <= c.mover_fit:
            return ApproachingEcho(mount.name, last[1], -slope - nearest * moved / span)
        return None


@dataclass
class SonarObstacleLayer:
    """The sonars' picture of the surroundings, kept up to date reading by reading (see the module doc)."""

    mounts: tuple[Sonar, ...]
    config: LayerConfig = field(default_factory=LayerConfig)

    def __post_init__(self) -> None:
        self.memory = ObstacleMemory(lifetime=self.config.memory_time)
        self.stuck = StuckSonarDetector(self.config.stuck_distance, self.config.stuck_turn)
        self.silent = SilentSonarDetector(self.config)
        self._movers = MoverDetector(self.config)
        self._people = PersonTracker(self.mounts, self.config.people)
        #: the people the tracker sees, as of the latest update (ground frame), and where people walked lately
        #: (:meth:`~.people.PersonTracker.walked`)
        self.people: tuple[Person, ...] = ()
        self.walked: tuple[tuple[float, float], ...] = ()
        #: the poses the memory's frame had, by their stamps: where the robot was at a reading's stamp
        self._poses = PoseHistory(horizon=1.0, tolerance=0.25)
        #: the poses of the updates (the time they came): how much the robot turned lately
        self._headings = PoseHistory(horizon=2.0, tolerance=0.25)
        #: per sonar, the indices of the sonars next to it (the ones whose echoes can say it is silent)
        self._neighbours = [frozenset(j for j, other in enumerate(self.mounts) if j != k and abs(math.remainder(
            other.yaw - m.yaw, math.tau)) <= self.config.evidence_neighbour) for k, m in enumerate(self.mounts)]
        self._kept_stamp = -math.inf
        self._frame = ""
        #: per sonar, the stamp of its last reading taken in (each goes in once)
        self._taken = [-math.inf] * len(self.mounts)
        self._frozen: dict[str, str] = {}
        #: the latest update's results
        self.ranges: list[float] = [math.nan] * len(self.mounts)
        self.blind: dict[str, str] = {}
        self.approaching: tuple[ApproachingEcho, ...] = ()
        #: when the layer was last brought up to date
        self._now = -math.inf
        self.pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
        #: the last ranges given to echo_points and its points (see echoes)
        self._echo_key: tuple[float, ...] | None = None
        self._echo_points = np.zeros((0, 2))

    def reconfigure(self, config: LayerConfig) -> None:
        self.config = config
        self.memory.lifetime = config.memory_time
        self.stuck.distance, self.stuck.turn = config.stuck_distance, config.stuck_turn
        self.silent.config = self._movers.config = config
        if config.people != self._people.config:  # its arrays are sized and spread by its config: a new one
            self._people = PersonTracker(self.mounts, config.people)

    # Updating --------------------------------------------------------------------

    def update(self, now: float, readings: Sequence[SonarEcho], frame: str, stamp: float, pose: Pose2D) -> None:
        """Take what the sonars' latest readings say (one per sonar) and the robot's pose in ``frame`` (the
        odometry frame, or the estimate's when odometry is stale) at ``stamp``."""
        if frame != self._frame:  # points and poses of another frame mean nothing in this one
            self.memory.clear()
            self._poses.clear()
            self._kept_stamp = -math.inf
            self._movers.reset()
            self._people.reset()
            self._headings.clear()
            self._frame = frame
        if stamp > self._kept_stamp:  # the same message is read again at the next tick
            self._kept_stamp = stamp
            self._poses.add(stamp, pose)
        here = (pose.x, pose.y, pose.theta)
        self.pose = here
        self._now = now
        self._headings.add(now, pose)
        ranges, stamps, blind = [], [], {}
        for mount, echo in zip(self.mounts, readings):
            if echo.kind is EchoKind.BLIND:
                blind[mount.name] = "silent, stale or not a distance"
            ranges.append(echo.range)
            stamps.append(echo.stamp)
        fresh = [stamp_k > seen for stamp_k, seen in zip(stamps, self._taken)]
        for k, mount in enumerate(self.mounts):
            if mount.name in blind:
                continue
            if self.stuck.stuck(mount, ranges[k], here, fresh[k]):
                blind[mount.name] = "stuck (the same echo while the robot moves)"
            elif fresh[k] and self.silent.observe(mount, ranges[k], now, self._contradicted(k, mount, now, here),
                                                  here[:2]):
                self._frozen[mount.name] = "stuck (no echo where the other sonars see something)"
            elif fresh[k] and math.isfinite(ranges[k]):
                self._frozen.pop(mount.name, None)
            if mount.name in self._frozen and mount.name not in blind:
                blind[mount.name] = self._frozen[mount.name]
            if mount.name in blind:
                ranges[k] = math.nan
        self.ranges, self.blind = ranges, blind
        self._take_in(ranges, stamps, fresh, here, now)
        # who is coming changes with a new reading only (the sonars read at half the tick rate)
        by_sonar = {a.sonar: a for a in self.approaching}
        for mount, r, f in zip(self.mounts, ranges, fresh):
            if not math.isfinite(r):
                by_sonar.pop(mount.name, None)
            elif f:
                found = self._movers.approaching(mount, now)
                if found is None:
                    by_sonar.pop(mount.name, None)
                else:
                    by_sonar[mount.name] = found
        self.approaching = tuple(by_sonar[m.name] for m in self.mounts if m.name in by_sonar)
        self.people = tuple(self._people.people(now))
        self.walked = self._people.walked(now)

    def _contradicted(self, k: int, mount: Sonar, now: float, pose: tuple[float, float, float]) -> bool:
        """Turning, a neighbour's echo of the last ``evidence_age`` seconds has come to stand well inside this
        sonar's cone (where the memory forgets what it sees through) and range."""
        c = self.config
        then = self._headings.at(now - c.evidence_age)
        if then is None or abs(math.remainder(pose[2] - then.theta, math.tau)) < c.evidence_turn:
            return False
        points = self.memory.recent_points(pose, now - c.evidence_age, exclude_source=k,
                                           sources=self._neighbours[k])
        if len(points) == 0:
            return False
        dx, dy = points[:, 0] - mount.x, points[:, 1] - mount.y
        distance = np.hypot(dx, dy)
        bearing = np.abs(np.remainder(np.arctan2(dy, dx) - mount.yaw + math.pi, 2 * math.pi) - math.pi)
        inside = (distance > 0.3) & (distance < c.silent_range * mount.max_range) \
            & (bearing <= self.memory.clear_cone * mount.field_of_view / 2)
        if not inside.any():
            return False
        everything = self.memory.body_points(pose)
        for px, py, d in zip(points[inside, 0], points[inside, 1], distance[inside]):
            near = everything[np.hypot(everything[:, 0] - px, everything[:, 1] - py) <= c.evidence_size]
            ux, uy = (px - mount.x) / d, (py - mount.y) / d  # this sonar's line of sight to it
            depth = near[:, 0] * ux + near[:, 1] * uy
            if float(depth.max() - depth.min()) < c.evidence_depth:
                return True
        return False

    def _take_in(self, ranges: list[float], stamps: list[float], fresh: list[bool],
                 pose: tuple[float, float, float], now: float) -> None:
        """The readings not yet taken in, into the memory and the movers' tracks, with the pose at their stamp.

        (One pose for the batch: the simulator's sonars read together, and a board that reads them in
        turn stamps them within a period, a few centimetres of travel.) The others are NaN: they neither
        add nor clear. Without a new reading the old points still expire (silent sonars keep nothing).
        """
        if not any(fresh):
            self.memory.expire(now)
            return
        new = [r if f else math.nan for r, f in zip(ranges, fresh)]
        stamp = max(s for s, f in zip(stamps, fresh) if f)
        self._taken = [max(s, seen) for s, seen in zip(stamps, self._taken)]
        then = self._poses.at(stamp)
        at = pose if then is None else (then.x, then.y, then.theta)
        echoes = echo_points(self.mounts, new)
        echoing = [k for k, (m, r) in enumerate(zip(self.mounts, new)) if math.isfinite(r) and r <= m.max_range]
        per = len(echoes) // max(1, len(echoing))  # echo_points gives as many points for every echo
        self.memory.remember(at, self.mounts, new, echoes, stamp, [k for k in echoing for _ in range(per)])
        for mount, r, f in zip(self.mounts, new, fresh):
            if f and not math.isnan(r):
                self._movers.add(mount, r, stamp, at)
        self._people.add(new, stamp, at)

    # Reading ---------------------------------------------------------------------

    def echoes(self) -> np.ndarray:
        """Body-frame points of the current echoes (kept while the ranges repeat: the sonars read at half the
        tick rate). Read-only: shared between calls."""
        key = tuple(self.ranges)
        if key != self._echo_key:
            points = echo_points(self.mounts, self.ranges)
            points.flags.writeable = False
            self._echo_key, self._echo_points = key, points
        return self._echo_points

    def points(self, leave_trails: bool = False) -> np.ndarray:
        """Body-frame obstacle points at the latest pose: what is remembered, and what echoes now.

        ``leave_trails``: without the remembered echoes people left where they walked, away from where
        anyone is now (:meth:`left_by_people`): what the reactive avoider steers by. What echoes now is
        something there now, and the collision monitor keeps every point."""
        points = self.memory.body_points(self.pose)
        if leave_trails and len(points):
            points = points[~self.left_by_people(points)]
        echoes = self.echoes()
        if not len(echoes):
            return points
        return echoes if not len(points) else np.vstack((points, echoes))

    def without_people(self, points: np.ndarray) -> np.ndarray:
        """``points`` (body frame) but for the people's own echoes: near where each person is, or someone
        walked lately (:attr:`walked`: their tracks lost since too).

        What the dodge steps out of someone's way against: it takes them as walking on
        (:meth:`movers`), and the echoes they left behind - kept for seconds by the memory - are no wall.
        Kept, the way out of their path looked blocked by the person being avoided, and the robot backed off
        slowly into their line instead (competition_field generated-hard-5 seed 2). The collision monitor
        has every point, the avoider all but the echoes left away from where anyone is now
        (:meth:`points` ``leave_trails``).
        """
        if not len(points):
            return points
        return points[~self._near(points, [(p.x, p.y) for p in self.people] + list(self.walked))]

    def echoes_of_people(self, points: np.ndarray) -> np.ndarray:
        """Which of ``points`` (N x 2, body frame) are people's own echoes (a boolean mask): those near where
        each person is, or walked over the last seconds (:attr:`~.people.Person.trail`).

        (Of the people seen now only, for the planner's map: :meth:`without_people` also leaves out where
        people whose tracks are lost walked, :attr:`walked`.)"""
        return self._near(points, [place for p in self.people for place in ((p.x, p.y), *p.trail)])

    def left_by_people(self, points: np.ndarray) -> np.ndarray:
        """Which of ``points`` (N x 2, body frame) lie where someone walked lately (:attr:`walked`) and not
        where a person is now (a boolean mask)."""
        return self._near(points, self.walked) & ~self._near(points, [(p.x, p.y) for p in self.people])

    def _near(self, points: np.ndarray, places: Sequence[tuple[float, float]]) -> np.ndarray:
        """Which of ``points`` (body frame) lie within ``people_echoes`` of one of ``places`` (ground frame)."""
        theirs = np.zeros(len(points), dtype=bool)
        if not len(places) or not len(points):
            return theirs
        x, y, th = self.pose
        c, s = math.cos(th), math.sin(th)
        centres = np.array(places, dtype=float)
        dx, dy = centres[:, 0] - x, centres[:, 1] - y
        bx, by = c * dx + s * dy, -s * dx + c * dy
        reach = self.config.people_echoes
        # only the points by the people's places are looked at closely (most of the memory lies elsewhere)
        maybe = np.flatnonzero((points[:, 0] >= bx.min() - reach) & (points[:, 0] <= bx.max() + reach)
                               & (points[:, 1] >= by.min() - reach) & (points[:, 1] <= by.max() + reach))
        if len(maybe) == 0:
            return theirs
        ex, ey = points[maybe, 0, None] - bx, points[maybe, 1, None] - by
        theirs[maybe[(ex * ex + ey * ey <= reach * reach).any(axis=1)]] = True
        return theirs

    def movers(self) -> list[Mover]:
        """The people about, in the body frame: where the tracker has them and how they walk.

        (The echoes closing in faster than any static surface could - :attr:`approaching` - are not among
        them: every one of those is an echo that moved in, which the tracker sees too, and the rule also
        takes a box seen at a grazing angle for someone; the dodge it set off drove into the box's end.)"""
        x, y, th = self.pose
        c, s = math.cos(th), math.sin(th)
        out = []
        for p in self.people:
            for px, py, vx, vy in ((p.x, p.y, p.vx, p.vy), *p.others):
                px, py = px - x, py - y
                out.append(Mover(c * px + s * py, -s * px + c * py, c * vx + s * vy, -s * vx + c * vy))
        return out


#: the most oblique a surface can be and still echo (the sonar model's specular angle)
_SPECULAR = math.radians(75.0)


def blind_speed_limit(mounts: Sequence[Sonar], blind: Sequence[str], max_speed: float, *,
                      smallest: float = 0.2, stop_distance: float = 0.15, reaction_time: float = 0.3,
                      decel: float = 0.8, sector: float = math.radians(60.0)) -> float:
    """The speed from which the robot stops short of a thing ``smallest`` wide that the blind sonars hide.

    A blind sonar's cone is partly covered by its neighbours'. Straight
    ahead of the robot (within ``sector`` of its axis), what a blind cone
    leaves uncovered between the seeing cones' edges - an angle ``2 g`` -
    hides a thing ``smallest`` wide in its middle until it is within
    ``smallest / 2 / tan g`` of the robot; the robot must
    be able to stop from that far. Bruce's fan (20-degree cones, 18 degrees
    apart) with one front sonar blind: 0.7 m, about 0.75 m/s. Every sonar
    blind: 0. Blind sonars looking sideways do not limit the speed (what
    they would see the others see as the robot turns toward it).
    """
    if not blind:
        return max_speed
    if len(blind) >= len(mounts):
        return 0.0
    seen = [m for m in mounts if m.name not in blind]
    worst = 0.0
    for m in mounts:
        if m.name not in blind or abs(m.yaw) > sector:
            continue
        # the uncovered half-angle on either side of the blind cone's axis, from the nearest seeing cone edges
        left = min((_wrap(s.yaw - m.yaw) - s.field_of_view / 2 for s in seen if _wrap(s.yaw - m.yaw) > 0),
                   default=math.pi)
        right = min((_wrap(m.yaw - s.yaw) - s.field_of_view / 2 for s in seen if _wrap(m.yaw - s.yaw) > 0),
                    default=math.pi)
        worst = max(worst, min(max(0.5 * (left + right), 0.0), math.radians(89.0)))
    if worst <= 0.0:
        return max_speed
    reach = smallest / 2 / math.tan(worst)
    return min(max_speed, stopping_speed(reach - stop_distance, reaction_time, decel))


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)
