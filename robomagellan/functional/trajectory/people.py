"""People among the sonar echoes: small things that move over the ground, with where they are and how they walk.

A sonar echo says only "something at range r, somewhere in my cone". Seen
from a robot that drives and turns, a wall, a post and a person all make
echoes that come and go and whose ranges change; what tells a person apart
is that **an echo appears where the sonars saw nothing a moment ago**. A
static surface's echo is the nearest surface point in the cone, so no
earlier reading can have looked *through* it: every point of an earlier
cone nearer than that reading's range was empty, and a static surface stays
where it is. When the whole arc a new echo can come from - every place
across its cone at its range - lies inside what earlier readings (of any of
the sonars, from wherever the robot then was, over the last second) saw
empty, something has moved in. That holds whichever sonar sees it and
whether the robot drives, turns on the spot or stands, where the old test
("it closes in faster than any static surface could") needed the robot
nearly still and straight, and missed anyone coming from the side.

Such echoes start tracks in the ground (odometry) frame; later echoes that
fall where a track is predicted to be (gated by the cone's width and the
range noise) keep it up. Where someone is and how they walk is the straight
walk over the last second that best explains the track's echoes - each a
range with the bearing free inside its cone - and what every other reading
of then saw empty (a sonar that did not hear them says they were not in its
cone): one sonar alone hears someone only mid-cone, two neighbours only where
their cones meet, and the way they walk across the fan follows. A track is a
**person** once it has moved in ``confirm_hits`` times over at least
``confirm_span`` seconds, at a walking speed, fitted within ``fit_rms``, not
riding along with the robot (an echo that keeps its place in the robot's own
frame - a wall's nearest point slid along as the robot drives past - is not
someone), and not explained as well by one thin thing standing still (a post
slips between what a beam hears until the robot is near, then its echo comes
where earlier readings saw nothing).

What it cannot know: a surface heard at too grazing an angle is silent, so a
reading may look through a wall that a later one hears. Within a metre of a
wall, driving along it, that can make one echo look as if it moved in; the
confirmation over several readings, the walking speed and the not-riding-
along test are what keep a wall from becoming a person.

Pure and light (a Raspberry Pi 3 runs it at the sonars' 10 Hz): fixed
arrays for the readings remembered, a handful of tracks, no bus, no clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...robot import Sonar


@dataclass(frozen=True)
class PeopleConfig:
    """Times in s, distances in m, speeds in m/s."""

    #: earlier readings count as "seen empty" for this long, and from this age on (not the same reading's batch)
    free_window: float = 1.0
    free_min_age: float = 0.05
    #: a place counts as seen empty only if it was this much nearer than the reading (the range noise, and the
    #: pose's drift over a second, with room to spare)
    free_tolerance: float = 0.15
    #: places sampled across a new echo's cone at its range, edge to edge (all must have been seen empty)
    arc_samples: int = 5
    #: the share of the beam's half-width sampled (1: the outermost samples on the cone's edges)
    arc_spread: float = 1.0
    #: a reading taken from elsewhere saw empty only this share of its cone's half-width: a thing at a cone's
    #: edge may go unheard (a box's face seen edge-on, slipping between what the beam hears), and once the
    #: robot has moved, the echo that then comes from the new cone's edge must not look as if it came from
    #: where that reading saw nothing. A reading by the same sonar from the same place (a robot standing)
    #: counts to its cone's edge: what it missed there it misses again, so a thing heard there now moved in.
    free_cone: float = 0.9
    #: "the same place": the sonar within this distance (m) and this angle (radians) of where it is now
    same_place: float = 0.02
    same_turn: float = math.radians(1.0)
    #: a person's radius: their centre lies this far beyond the echo along the ray
    radius: float = 0.25
    #: an echo belongs to a track when a place on its arc lies this near the track's predicted centre, plus
    #: ``gate_speed`` times the time since the track was last seen
    gate: float = 0.5
    gate_speed: float = 1.0
    #: a track is fitted over its echoes of the last ``fit_window`` seconds (see PersonTracker._fit_echoes): the
    #: range noise (m); how sharp a cone's edge is (m: the misfit of a walk outside a cone that heard it, or
    #: inside one that saw nothing there); the smallest radius of someone a reading would have heard at its
    #: cone's edge; the walking speed no fit needs to explain (the scale of a weak pull toward standing still,
    #: for what the echoes leave open: which way along one arc)
    fit_window: float = 1.0
    fit_range: float = 0.05
    fit_bearing: float = 0.05
    heard_radius: float = 0.2
    fit_speed: float = 3.0
    #: ... in at most this many steps, from the walk as it was and a line through the places on the arcs nearest
    #: it, and every ``fit_search``-th fit also from walks every way from there (a wrong start goes wrong)
    fit_iterations: int = 8
    fit_search: int = 3
    #: ... and from this many places across the latest echo's arc (the cone widened by the person's size); after
    #: two steps the ``fit_keep`` best go on
    arc_starts: int = 5
    fit_keep: int = 4
    #: other walks that explain the echoes nearly as well - their misfit (the fit's units: squared residuals
    #: over ``fit_range``) within ``others_misfit`` of the best's, at a walking speed, heading at least
    #: ``others_angle`` (rad) away from it and each other - at most ``others_max`` (see Person.others)
    others_misfit: float = 3.0
    others_angle: float = math.radians(15.0)
    others_max: int = 2
    #: the readings looked at: their cones within this angle (rad) of the track's echoes, reaching to within
    #: this distance (m) of them
    fit_reach_angle: float = 1.0
    fit_reach: float = 2.0
    #: a track whose echoes one thin thing standing still explains this well (rms, m) is no one walking
    static_rms: float = 0.06
    #: a person: moved in this often, over this long, at a walking speed, fitted this well (rms, m)
    confirm_hits: int = 3
    confirm_span: float = 0.3
    min_speed: float = 0.5
    max_speed: float = 3.0
    fit_rms: float = 0.1
    #: ...and not riding along with the robot: the track's velocity differs from the robot's by at least this
    riding_speed: float = 0.35
    #: a track not seen for this long is forgotten (a person kept in mind walks on as they did meanwhile: the
    #: robot stepping out of their way turns, and its sonars - all on the front arc - lose them)
    memory: float = 3.0
    #: at most this many tracks (the nearest are kept)
    max_tracks: int = 8
    #: a person's trail (see Person) reaches this far back, s (the obstacle memory's lifetime), a place every
    #: ``trail_spacing`` metres
    trail_time: float = 5.0
    trail_spacing: float = 0.2


@dataclass(frozen=True, slots=True)
class Person:
    """Someone seen walking: where their centre is and how they walk (ground frame), when last seen."""

    x: float
    y: float
    vx: float
    vy: float
    seen: float
    #: where their centre was over the last ``trail_time`` seconds (ground frame): their echoes of then may still
    #: be remembered as obstacles, and they are no wall to keep clear of
    trail: tuple[tuple[float, float], ...] = ()
    #: other walks (x, y, vx, vy, ground frame, at the same time) that explain their echoes nearly as well
    others: tuple[tuple[float, float, float, float], ...] = ()


@dataclass(slots=True)
class _Track:
    #: (stamp, x, y) of the centre, one per echo taken
    positions: deque = field(default_factory=lambda: deque(maxlen=24))
    #: the stamps of the batches in which an echo of it moved in
    moved_in: deque = field(default_factory=lambda: deque(maxlen=24))
    #: (stamp, x, y) of the centre, further back than ``positions`` (see PeopleConfig.trail_time)
    trail: deque = field(default_factory=lambda: deque(maxlen=64))
    #: the echoes themselves, (stamp, sonar x, y, axis, half-width, range): what the fit explains
    echoes: deque = field(default_factory=lambda: deque(maxlen=24))
    #: whether x, y, vx, vy come from a fit to the echoes (else from the last place, walking on)
    fitted: bool = False
    fits: int = 0
    #: the echoes of the last fit_window are those of a thin thing standing still (see PersonTracker._fit)
    static: bool = False
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    seen: float = -math.inf
    rms: float = math.inf
    #: it has been a person (see PersonTracker.people) at some time
    confirmed: bool = False
    #: other walks (x, y, vx, vy at ``seen``) that explain its echoes nearly as well (see PersonTracker._fit_echoes)
    others: list = field(default_factory=list)

    def predicted(self, t: float) -> tuple[float, float]:
        dt = t - self.seen
        return self.x + self.vx * dt, self.y + self.vy * dt

    def others_at(self, t: float) -> list[tuple[float, float, float, float]]:
        """The other walks (:attr:`others`) walked on to ``t``."""
        dt = t - self.seen
        return [(x + vx * dt, y + vy * dt, vx, vy) for x, y, vx, vy in self.others]


class PersonTracker:
    """Tracks of sonar echoes that move over the ground; the confirmed ones are people (see the module doc)."""

    def __init__(self, mounts: Sequence[Sonar], config: PeopleConfig | None = None) -> None:
        self.mounts = tuple(mounts)
        self.config = config or PeopleConfig()
        c = self.config
        n = len(self.mounts)
        self._mx = np.array([m.x for m in self.mounts], dtype=float)
        self._my = np.array([m.y for m in self.mounts], dtype=float)
        self._yaw = np.array([m.yaw for m in self.mounts], dtype=float)
        half = np.array([m.field_of_view / 2 for m in self.mounts], dtype=float)
        self._half = [float(h) for h in half]
        self._cos_half = np.cos(half) - 1e-9  # the whole cone, its edges included (rounding)
        self._cos_inner = np.cos(half * c.free_cone)
        self._max_range = np.array([m.max_range for m in self.mounts], dtype=float)
        self._min_range = np.array([m.model.min_range for m in self.mounts], dtype=float)
        # offsets across each cone (sonars x samples)
        spread = np.linspace(-1.0, 1.0, c.arc_samples) if c.arc_samples > 1 else np.zeros(1)
        self._offsets = half[:, None] * c.arc_spread * spread[None, :]
        # The readings remembered, a ring: sonar position and axis (ground frame), how far it saw empty, when.
        capacity = n * max(2, int(math.ceil(c.free_window * 12.0)) + 2)
        self._sx, self._sy, self._ax, self._ay, self._reach, self._stamp, self._cos, self._cos_in, self._half_of = (
            np.zeros(capacity) for _ in range(9))
        self._stamp[:] = -math.inf
        self._next = 0
        self._tracks: list[_Track] = []
        #: the robot's recent positions (stamp, x, y): its own velocity, to tell an echo that rides along
        self._robot: deque[tuple[float, float, float]] = deque(maxlen=16)
        #: the trails (stamp, x, y) of people whose tracks are forgotten (see walked)
        self._left: deque[tuple[float, float, float]] = deque(maxlen=256)

    def reset(self) -> None:
        self._stamp[:] = -math.inf
        self._tracks.clear()
        self._robot.clear()
        self._left.clear()

    # Taking readings in --------------------------------------------------------------

    def add(self, ranges: Sequence[float], stamp: float, pose: tuple[float, float, float]) -> None:
        """One batch of readings taken at ``pose`` (ground frame) at ``stamp``: ``ranges[k]`` of ``mounts[k]``,
        finite = an echo, inf = no echo (empty to the maximum range), NaN = no new reading (nothing learnt)."""
        c = self.config
        x, y, th = pose
        self._robot.append((stamp, x, y))
        r = np.asarray(ranges, dtype=float)
        known = ~np.isnan(r)
        if not known.any():
            return
        cos_t, sin_t = math.cos(th), math.sin(th)
        sx = x + cos_t * self._mx - sin_t * self._my
        sy = y + sin_t * self._mx + cos_t * self._my
        yaw = self._yaw + th
        echo = known & (r <= self._max_range)
        touched: list[_Track] = []
        if echo.any():
            touched = self._take_echoes(np.flatnonzero(echo), np.maximum(r[echo], self._min_range[echo]), sx, sy,
                                        yaw, stamp)
        # then remember what each reading saw empty (after: a reading is no evidence about itself)
        reach = np.where(echo, r, self._max_range) - c.free_tolerance
        for k in np.flatnonzero(known):
            i = self._next
            self._next = (i + 1) % len(self._stamp)
            self._sx[i], self._sy[i] = sx[k], sy[k]
            self._ax[i], self._ay[i] = math.cos(yaw[k]), math.sin(yaw[k])
            self._reach[i], self._stamp[i], self._cos[i] = reach[k], stamp, self._cos_half[k]
            self._cos_in[i], self._half_of[i] = self._cos_inner[k], self._half[k]
        for track in touched:  # with this batch's readings among what was seen empty
            self._fit(track, stamp)
            if not track.trail or math.dist(track.trail[-1][1:], (track.x, track.y)) >= c.trail_spacing:
                track.trail.append((stamp, track.x, track.y))
        self._forget(stamp)

    def _take_echoes(self, which: np.ndarray, r: np.ndarray, sx: np.ndarray, sy: np.ndarray, yaw: np.ndarray,
                     stamp: float) -> list[_Track]:
        c = self.config
        # the places each echo can come from (echoes x samples), and the rays to them
        angles = yaw[which][:, None] + self._offsets[which]
        ux, uy = np.cos(angles), np.sin(angles)
        px = sx[which][:, None] + r[:, None] * ux
        py = sy[which][:, None] + r[:, None] * uy
        moved_in = self._seen_empty(px, py, sx[which], sy[which], yaw[which], stamp)
        # a person's centre, behind each place along its ray
        cx, cy = px + c.radius * ux, py + c.radius * uy
        middle = c.arc_samples // 2
        touched: list[_Track] = []
        for e in np.flatnonzero(moved_in):  # the others are static surfaces' echoes: no one's position
            track, sample = self._nearest_track(cx[e], cy[e], stamp)
            if track is None:
                self._tracks.append(track := _Track())
                sample = middle
            track.positions.append((stamp, float(cx[e, sample]), float(cy[e, sample])))
            k = int(which[e])
            track.echoes.append((stamp, float(sx[k]), float(sy[k]), float(yaw[k]), self._half[k], float(r[e])))
            if not track.moved_in or track.moved_in[-1] != stamp:
                track.moved_in.append(stamp)
            if track not in touched:
                touched.append(track)
                self._place(track, stamp)
        return touched

    @staticmethod
    def _place(track: _Track, stamp: float) -> None:
        """The track's estimate brought to ``stamp``: walking on as fitted, or where its last echo put it."""
        if track.fitted:
            track.others = track.others_at(stamp)
            track.x, track.y = track.predicted(stamp)
        else:
            track.x, track.y = track.positions[-1][1], track.positions[-1][2]
        track.seen = stamp

    def _seen_empty(self, px: np.ndarray, py: np.ndarray, sx: np.ndarray, sy: np.ndarray, yaw: np.ndarray,
                    stamp: float) -> np.ndarray:
        """Per echo (from a sonar at ``sx``, ``sy`` looking along ``yaw``): every place across its arc lay inside
        what an earlier reading saw empty (the whole cone of one from the same place, the inner part of others)."""
        c = self.config
        age = stamp - self._stamp
        use = np.flatnonzero((age >= c.free_min_age) & (age <= c.free_window))
        if len(use) == 0:
            return np.zeros(px.shape[0], dtype=bool)
        same = (np.hypot(sx[:, None] - self._sx[use], sy[:, None] - self._sy[use]) <= c.same_place) \
            & (np.cos(yaw)[:, None] * self._ax[use] + np.sin(yaw)[:, None] * self._ay[use] >= math.cos(c.same_turn))
        cos = np.where(same, self._cos[use], self._cos_in[use])[:, None, :]  # (echoes, 1, readings)
        dx = px[..., None] - self._sx[use]  # (echoes, samples, readings)
        dy = py[..., None] - self._sy[use]
        d = np.hypot(dx, dy)
        along = dx * self._ax[use] + dy * self._ay[use]
        empty = (d < self._reach[use]) & (along >= d * cos)
        return empty.any(axis=2).all(axis=1)

    def _nearest_track(self, cx: np.ndarray, cy: np.ndarray, stamp: float) -> tuple[_Track | None, int]:
        """The track whose predicted centre lies nearest a place of the arc (within its gate), and which place."""
        c = self.config
        best, best_d, best_k = None, math.inf, 0
        for track in self._tracks:
            tx, ty = track.predicted(stamp)
            d = np.hypot(cx - tx, cy - ty)
            k = int(np.argmin(d))
            gate = c.gate + c.gate_speed * max(0.0, stamp - track.seen)
            if d[k] <= gate and d[k] < best_d:
                best, best_d, best_k = track, float(d[k]), k
        return best, best_k

    def _fit(self, track: _Track, stamp: float) -> None:
        """The track's centre now, its velocity and how well they explain its echoes (:meth:`_fit_echoes`), from
        the walk as it was and a least-squares line through its recent positions (the places on its echoes' arcs
        nearest where it was predicted); and whether one thin thing standing still explains them as well."""
        c = self.config
        recent = [p for p in track.positions if stamp - p[0] <= c.fit_window]
        n = len(recent)
        track.seen = stamp
        if n < 3 or recent[-1][0] - recent[0][0] < 0.15:
            return  # too few to say how they walk: where _place put them, walking on as before
        ts = [p[0] - stamp for p in recent]
        mt = sum(ts) / n
        stt = sum((t - mt) ** 2 for t in ts)
        line = []
        for j in (1, 2):
            vs = [p[j] for p in recent]
            mv = sum(vs) / n
            slope = sum((t - mt) * (v - mv) for t, v in zip(ts, vs)) / stt
            line += [mv - slope * mt, slope]
        x, vx, y, vy = line
        starts = [(x, y, vx, vy)]
        if track.fitted:
            starts.append((track.x, track.y, track.vx, track.vy))
        if track.fits % c.fit_search == 0:
            starts += [(x, y, 1.2 * math.cos(a), 1.2 * math.sin(a)) for a in np.arange(8) * math.pi / 4]
        track.fits += 1
        echoes = np.array([q for q in track.echoes if stamp - q[0] <= c.fit_window])
        echoes[:, 0] -= stamp
        # and from places across the latest echo's arc, walking as the walk was and as the line goes: where
        # along its arc someone is, the walks started above do not say (a prediction or a line through the
        # places nearest it pins it); from where one of them put them, a fit slides along the arc to the
        # nearest shallow fit, not to the deeper one (brasilia_block generated-hard-1 seed 2, a walker at a
        # turning robot's cone edge: 28 degrees off, the truth's misfit a third smaller)
        _, esx, esy, eyaw, ehalf, er = echoes[-1]
        spread = ehalf + math.asin(min(1.0, c.radius / max(er + c.radius, c.radius)))
        velocities = [(vx, vy)] + ([(track.vx, track.vy)] if track.fitted else [])
        for b in np.linspace(-spread, spread, c.arc_starts) + eyaw:
            px, py = esx + (er + c.radius) * math.cos(b), esy + (er + c.radius) * math.sin(b)
            starts += [(px, py, svx, svy) for svx, svy in velocities]
        track.x, track.y, track.vx, track.vy, track.rms, track.others = self._fit_echoes(echoes, stamp, starts)
        track.static = _thin_and_still(echoes, c)
        track.fitted = True

    def _fit_echoes(self, echoes: np.ndarray, stamp: float, starts: list[tuple[float, float, float, float]]
                    ) -> tuple[float, float, float, float, float, list[tuple[float, float, float, float]]]:
        """The straight walk (centre at ``stamp``, velocity) that best explains ``echoes`` (time before ``stamp``,
        sonar x, y, axis, half-width, range) and the other readings of then, from the best of ``starts``; its
        misfit (rms, m); and the other walks that explain them nearly as well (``others_misfit``).

        An echo says "at this range, somewhere in my cone": its range is the
        walk's distance from the sonar less a person's radius, and its bearing
        anywhere within the cone's half-width (widened by the person's own
        angular size). Every other reading of then says where they were not:
        inside its cone, nearer than it saw. One sonar alone hears them only in
        the middle of its cone; two neighbours together, only where their cones
        meet. (The place on each arc nearest the track's prediction - what the
        positions hold - cannot say which way along the arc they walk: from a
        wrong first guess it confirms itself.)

        Where the echoes leave it open - someone heard at one cone's edge, the
        robot turning, so that walking along with the cone or across its edge
        explain the ranges alike - two walks 25 degrees apart differ in misfit
        by less than the range noise makes (brasilia_block generated-hard-1
        seed 2: the one taken had them pass ahead of the robot, which drove on
        into their side). Whoever steers round people keeps clear of them all.
        """
        c = self.config
        age = stamp - self._stamp
        use = np.flatnonzero((age >= 0.0) & (age <= -echoes[:, 0].min() + 1e-9))
        # only the readings whose cones come near where the track has been (it walks at most a few metres)
        mx, my = float(np.mean(echoes[:, 1] + echoes[:, 5] * np.cos(echoes[:, 3]))), \
            float(np.mean(echoes[:, 2] + echoes[:, 5] * np.sin(echoes[:, 3])))
        dx, dy = mx - self._sx[use], my - self._sy[use]
        dist = np.hypot(dx, dy)
        along = (dx * self._ax[use] + dy * self._ay[use]) / np.maximum(dist, 1e-6)
        use = use[(along >= math.cos(c.fit_reach_angle)) & (self._reach[use] > dist - c.fit_reach)]
        empty = (self._stamp[use] - stamp, self._sx[use], self._sy[use], self._ax[use], self._ay[use],
                 self._reach[use], self._half_of[use])
        walk = _Walk(echoes, empty, c)
        fits, costs, data = walk.solve(np.asarray(starts, dtype=float), c.fit_iterations)
        order = np.argsort(costs)
        k = int(order[0])
        others: list[tuple[float, float, float, float]] = []
        heading = math.atan2(fits[k, 3], fits[k, 2])
        for j in order[1:]:
            if costs[j] > costs[k] + c.others_misfit or len(others) >= c.others_max:
                break
            speed = math.hypot(fits[j, 2], fits[j, 3])
            if not c.min_speed <= speed <= c.max_speed:
                continue
            a = math.atan2(fits[j, 3], fits[j, 2])
            if all(abs(math.remainder(a - h, math.tau)) >= c.others_angle
                   for h in [heading] + [math.atan2(o[3], o[2]) for o in others]):
                others.append(tuple(float(v) for v in fits[j]))
        return (*(float(v) for v in fits[k]), math.sqrt(float(data[k]) / len(echoes)) * c.fit_range, others)

    def _forget(self, now: float) -> None:
        """Drop the tracks not seen for ``memory``, and the younger of two that have come to one place (one person
        seen by two sonars, the second echo outside the first track's gate)."""
        c = self.config
        tracks: list[_Track] = []
        for t in sorted((t for t in self._tracks if now - t.seen <= c.memory), key=lambda t: -len(t.positions)):
            x, y = t.predicted(now)
            if all(math.dist((x, y), kept.predicted(now)) > c.gate for kept in tracks):
                tracks.append(t)
        for t in self._tracks:
            if t.confirmed and t not in tracks:
                self._left.extend(t.trail)
        if len(tracks) > c.max_tracks and self._robot:
            _, x, y = self._robot[-1]
            tracks.sort(key=lambda t: math.hypot(t.x - x, t.y - y))
            tracks = tracks[:c.max_tracks]
        self._tracks = tracks

    # Reading -----------------------------------------------------------------------

    def _robot_velocity(self) -> tuple[float, float]:
        window = [p for p in self._robot if self._robot[-1][0] - p[0] <= self.config.fit_window]
        if len(window) < 2 or window[-1][0] - window[0][0] <= 1e-6:
            return 0.0, 0.0
        (t0, x0, y0), (t1, x1, y1) = window[0], window[-1]
        return (x1 - x0) / (t1 - t0), (y1 - y0) / (t1 - t0)

    def people(self, now: float) -> list[Person]:
        """The confirmed tracks, where they are at ``now`` (walking on as they did since last seen)."""
        c = self.config
        out = []
        rvx, rvy = self._robot_velocity()
        for t in self._tracks:
            if now - t.seen > c.memory or len(t.moved_in) < c.confirm_hits:
                continue
            if t.moved_in[-1] - t.moved_in[0] < c.confirm_span - 1e-9 or t.rms > c.fit_rms or t.static:
                continue
            speed = math.hypot(t.vx, t.vy)
            if not c.min_speed <= speed <= c.max_speed or math.hypot(t.vx - rvx, t.vy - rvy) < c.riding_speed:
                continue
            x, y = t.predicted(now)
            trail = tuple((px, py) for stamp, px, py in t.trail if now - stamp <= c.trail_time)
            out.append(Person(x, y, t.vx, t.vy, t.seen, trail, tuple(t.others_at(now))))
            t.confirmed = True
        return out

    def walked(self, now: float) -> tuple[tuple[float, float], ...]:
        """Where people walked over the last ``trail_time`` seconds (ground frame, a place every
        ``trail_spacing``): the trails of everyone who has been a person, the ones lost since too.

        A walker beside the robot is out of its sonars' sight, or their echoes there fit no walk: the track
        stops being a person, or is forgotten, while the echoes they left all round the robot are remembered
        for seconds. Those are no wall: taken for one, the robot stood "blocked" in the walker's beat for 5 s
        and was walked into by the next (fenced_campus generated-hard-1 seed 1)."""
        c = self.config
        places = [(px, py) for stamp, px, py in self._left if now - stamp <= c.trail_time]
        for t in self._tracks:
            if t.confirmed:
                places += [(px, py) for stamp, px, py in t.trail if now - stamp <= c.trail_time]
        return tuple(places)


def _thin_and_still(echoes: np.ndarray, c: PeopleConfig, iterations: int = 6) -> bool:
    """Whether one thin thing standing still explains ``echoes`` (dt, sonar x, y, axis, half-width, range): each
    range its distance from the sonar, each within its cone, to ``static_rms``.

    What a post is to the readings that saw empty where it stands: nothing. A
    post a few centimetres thick slips between what a beam hears (between a
    simulated sonar's rays, past a real one's weak cone edge) until the robot
    is near, then its echo comes where earlier readings saw nothing - the very
    sign of someone walking in; a walk fitted to those readings makes it one.
    A person heard is no thin thing, but someone whose echoes a still point
    explains walks round the robot at one distance, and comes no nearer.
    """
    _, sx, sy, yaw, half, r = echoes.T
    ax, ay = np.cos(yaw), np.sin(yaw)
    p = np.array([np.mean(sx + r * ax), np.mean(sy + r * ay)])
    for _ in range(iterations):
        dx, dy = p[0] - sx, p[1] - sy
        d = np.maximum(np.hypot(dx, dy), 1e-6)
        off = np.arctan2(ax * dy - ay * dx, ax * dx + ay * dy)
        out = np.maximum(np.abs(off) - half, 0.0)
        ux, uy = dx / d, dy / d
        res = np.concatenate((d - r, out * d))
        s = np.sign(off) * (out > 0.0)
        jac = np.concatenate((np.stack((ux, uy), 1), np.stack((-uy * s + out * ux, ux * s + out * uy), 1)))
        h = jac.T @ jac + 1e-9 * np.eye(2)
        p = p - np.linalg.solve(h, jac.T @ res)
    dx, dy = p[0] - sx, p[1] - sy
    d = np.hypot(dx, dy)
    off = np.arctan2(ax * dy - ay * dx, ax * dx + ay * dy)
    res = np.concatenate((d - r, np.maximum(np.abs(off) - half, 0.0) * d))
    return bool(math.sqrt(float(res @ res) / len(r)) <= c.static_rms)


class _Walk:
    """Straight walks' misfit to a track's echoes and to what the other readings saw empty (see
    PersonTracker._fit_echoes): a small Levenberg-Marquardt fit of (x, y, vx, vy) - the centre at the latest
    stamp, the velocity - from several starts at once (the arrays are small: numpy's cost is per operation, so
    ten starts cost about what one does). The echoes come first in the arrays, the readings after."""

    def __init__(self, echoes: np.ndarray, empty: tuple[np.ndarray, ...], config: PeopleConfig) -> None:
        c = self.c = config
        n = len(echoes)
        dt, sx, sy, yaw, half, r = echoes.T
        ndt, nsx, nsy, nax, nay, nreach, nhalf = empty
        self.dt, self.sx, self.sy = np.concatenate((dt, ndt)), np.concatenate((sx, nsx)), np.concatenate((sy, nsy))
        self.ax, self.ay = np.concatenate((np.cos(yaw), nax)), np.concatenate((np.sin(yaw), nay))
        self.half, self.r = np.concatenate((half, nhalf)), np.concatenate((r, nreach))
        #: how far off its axis a person is heard: an echo's cone widened by their whole radius, a reading that
        #: saw empty by ``heard_radius``
        self.grow = np.concatenate((np.full(n, c.radius), np.full(len(ndt), c.heard_radius)))
        self.echo = np.arange(len(self.dt)) < n

    def _misfit(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The misfit (sum of squares) of each walk of ``p`` (K x 4), and its Gauss-Newton matrix and gradient
        (K x 4 x 4, K x 4)."""
        c = self.c
        echo = self.echo
        x, y, vx, vy = (p[:, j, None] for j in range(4))
        dx = x + vx * self.dt - self.sx
        dy = y + vy * self.dt - self.sy
        d = np.maximum(np.hypot(dx, dy), 1e-6)
        off = np.arctan2(self.ax * dy - self.ay * dx, self.ax * dx + self.ay * dy)
        beyond = np.abs(off) - self.half - np.arcsin(np.minimum(1.0, self.grow / np.maximum(d, self.grow)))
        deep = self.r - (d - c.radius)  # a reading: how far nearer than it saw
        side = -beyond * d  # a reading: how far inside its cone
        inside = np.minimum(deep, side)
        # an echo: the range to the nearest point of them its cone holds - along the cone's edge when their
        # centre lies outside it (a person at the edge is heard farther off than their nearest point)
        edge = np.maximum(np.abs(off) - self.half, 0.0)
        cos_e, sin_e = np.cos(edge), np.sin(edge)
        q = np.sqrt(np.maximum(c.radius ** 2 - (d * sin_e) ** 2, 4e-4))
        r1 = np.where(echo, d * cos_e - q - self.r, 0.0) / c.fit_range  # the echoes' ranges
        r2 = np.where(echo, np.maximum(beyond, 0.0) * d, np.maximum(inside, 0.0)) / c.fit_bearing  # cones
        cost = (r1 * r1).sum(axis=1) + (r2 * r2).sum(axis=1)  # the walking speed's below (see solve)
        ux, uy = dx / d, dy / d  # d(distance)/d(x, y); times dt: /d(vx, vy)
        sign = np.sign(off) / d
        bx, by = -uy * sign, ux * sign  # d|bearing|/d(x, y)
        gx, gy = bx * d + beyond * ux, by * d + beyond * uy  # d(beyond * d)/d(x, y)
        deep_side = deep <= side
        w2 = np.where(echo, (beyond > 0.0) * 1.0, (inside > 0.0) * -1.0) / c.fit_bearing
        j2x = w2 * np.where(echo | ~deep_side, gx, ux)
        j2y = w2 * np.where(echo | ~deep_side, gy, uy)
        along_d = np.where(echo, cos_e + d * sin_e ** 2 / q, 0.0) / c.fit_range  # d(range)/d(distance)
        along_e = np.where(echo & (edge > 0.0), d * sin_e * (d * cos_e / q - 1.0), 0.0) / c.fit_range  # /d(edge)
        j1x, j1y = along_d * ux + along_e * bx, along_d * uy + along_e * by
        jac = np.stack((np.concatenate((j1x, j2x), 1), np.concatenate((j1y, j2y), 1)), axis=2)  # (K, 2M, 2)
        t2 = np.concatenate((self.dt, self.dt))
        jac = np.concatenate((jac, jac * t2[None, :, None]), axis=2)  # (K, 2M, 4)
        res = np.concatenate((r1, r2), 1)
        h = np.matmul(jac.transpose(0, 2, 1), jac)
        g = np.matmul(jac.transpose(0, 2, 1), res[..., None])[..., 0]
        h[:, 2, 2] += 1.0 / c.fit_speed ** 2
        h[:, 3, 3] += 1.0 / c.fit_speed ** 2
        g[:, 2:] += p[:, 2:] / c.fit_speed ** 2
        return cost, h, g

    def solve(self, starts: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each start fitted: their walks, their costs (the speed's pull included) and their misfits (the
        echoes' and readings' alone)."""
        p = np.array(starts, dtype=float)
        lam = np.full(len(p), 1e-3)
        speed = 1.0 / self.c.fit_speed ** 2
        data, h, g = self._misfit(p)
        cost = data + speed * (p[:, 2] ** 2 + p[:, 3] ** 2)
        eye = np.eye(4)
        moving = np.ones(len(p), dtype=bool)
        for k in range(iterations):
            if k == 2 and len(p) > self.c.fit_keep:  # the best go on (a start far off stays far off)
                keep = np.argsort(cost)[:self.c.fit_keep]
                p, cost, data, h, g = p[keep], cost[keep], data[keep], h[keep], g[keep]
                lam, moving = lam[keep], moving[keep]
            damped = h + lam[:, None, None] * (h * eye + 1e-9 * eye)
            q = p - np.linalg.solve(damped, g[..., None])[..., 0]
            dq, hq, gq = self._misfit(q)
            cq = dq + speed * (q[:, 2] ** 2 + q[:, 3] ** 2)
            better = cq < cost
            # a start has come to rest once a step gains little; a step that fails is no rest (its damping grows:
            # the next is shorter), and the others' rest is not its own - stopped when one start failed a step
            # and the rest had settled, the fit kept a shallow minimum beside a deeper one it was sliding to
            moving = np.where(better, cost - cq >= 1e-3 * (1.0 + cq), moving)
            p, cost, data = np.where(better[:, None], q, p), np.where(better, cq, cost), np.where(better, dq, data)
            h, g = np.where(better[:, None, None], hq, h), np.where(better[:, None], gq, g)
            lam = np.where(better, lam * 0.3, lam * 10.0)
            if k >= 2 and not moving.any():
                break
        return p, cost, data
