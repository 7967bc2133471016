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
range noise) keep it up, and a least-squares line through its recent
positions gives its velocity. A track is a **person** once it has moved in
``confirm_hits`` times over at least ``confirm_span`` seconds, at a walking
speed, fitted within ``fit_rms``, and not riding along with the robot (an
echo that keeps its place in the robot's own frame - a wall's nearest point
slid along as the robot drives past - is not someone).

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
    #: places sampled across a new echo's cone at its range (all must have been seen empty)
    arc_samples: int = 5
    #: the share of the beam's half-width sampled (the outermost samples just inside the cone's edge)
    arc_spread: float = 0.9
    #: a person's radius: their centre lies this far beyond the echo along the ray
    radius: float = 0.25
    #: an echo belongs to a track when a place on its arc lies this near the track's predicted centre, plus
    #: ``gate_speed`` times the time since the track was last seen
    gate: float = 0.5
    gate_speed: float = 1.0
    #: a track is fitted over its positions of the last ``fit_window`` seconds
    fit_window: float = 1.0
    #: a person: moved in this often, over this long, at a walking speed, fitted this well
    confirm_hits: int = 3
    confirm_span: float = 0.3
    min_speed: float = 0.5
    max_speed: float = 3.0
    fit_rms: float = 0.2
    #: ...and not riding along with the robot: the track's velocity differs from the robot's by at least this
    riding_speed: float = 0.35
    #: a track not seen for this long is forgotten (a person kept in mind walks on as they did meanwhile: the
    #: robot stepping out of their way turns, and its sonars - all on the front arc - lose them)
    memory: float = 3.0
    #: at most this many tracks (the nearest are kept)
    max_tracks: int = 8


@dataclass(frozen=True, slots=True)
class Person:
    """Someone seen walking: where their centre is and how they walk (ground frame), when last seen."""

    x: float
    y: float
    vx: float
    vy: float
    seen: float


@dataclass(slots=True)
class _Track:
    #: (stamp, x, y) of the centre, one per echo taken
    positions: deque = field(default_factory=lambda: deque(maxlen=24))
    #: the stamps of the batches in which an echo of it moved in
    moved_in: deque = field(default_factory=lambda: deque(maxlen=24))
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    seen: float = -math.inf
    rms: float = math.inf

    def predicted(self, t: float) -> tuple[float, float]:
        dt = t - self.seen
        return self.x + self.vx * dt, self.y + self.vy * dt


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
        self._cos_half = np.cos(half)
        self._max_range = np.array([m.max_range for m in self.mounts], dtype=float)
        self._min_range = np.array([m.model.min_range for m in self.mounts], dtype=float)
        # offsets across each cone (sonars x samples)
        spread = np.linspace(-1.0, 1.0, c.arc_samples) if c.arc_samples > 1 else np.zeros(1)
        self._offsets = half[:, None] * c.arc_spread * spread[None, :]
        # The readings remembered, a ring: sonar position and axis (ground frame), how far it saw empty, when.
        capacity = n * max(2, int(math.ceil(c.free_window * 12.0)) + 2)
        self._sx, self._sy, self._ax, self._ay, self._reach, self._stamp, self._cos = (
            np.zeros(capacity) for _ in range(7))
        self._stamp[:] = -math.inf
        self._next = 0
        self._tracks: list[_Track] = []
        #: the robot's recent positions (stamp, x, y): its own velocity, to tell an echo that rides along
        self._robot: deque[tuple[float, float, float]] = deque(maxlen=16)

    def reset(self) -> None:
        self._stamp[:] = -math.inf
        self._tracks.clear()
        self._robot.clear()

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
        if echo.any():
            self._take_echoes(np.flatnonzero(echo), np.maximum(r[echo], self._min_range[echo]), sx, sy, yaw, stamp)
        # then remember what each reading saw empty (after: a reading is no evidence about itself)
        reach = np.where(echo, r, self._max_range) - c.free_tolerance
        for k in np.flatnonzero(known):
            i = self._next
            self._next = (i + 1) % len(self._stamp)
            self._sx[i], self._sy[i] = sx[k], sy[k]
            self._ax[i], self._ay[i] = math.cos(yaw[k]), math.sin(yaw[k])
            self._reach[i], self._stamp[i], self._cos[i] = reach[k], stamp, self._cos_half[k]
        self._forget(stamp)

    def _take_echoes(self, which: np.ndarray, r: np.ndarray, sx: np.ndarray, sy: np.ndarray, yaw: np.ndarray,
                     stamp: float) -> None:
        c = self.config
        # the places each echo can come from (echoes x samples), and the rays to them
        angles = yaw[which][:, None] + self._offsets[which]
        ux, uy = np.cos(angles), np.sin(angles)
        px = sx[which][:, None] + r[:, None] * ux
        py = sy[which][:, None] + r[:, None] * uy
        moved_in = self._seen_empty(px, py, stamp)
        # a person's centre, behind each place along its ray
        cx, cy = px + c.radius * ux, py + c.radius * uy
        middle = c.arc_samples // 2
        for e in np.flatnonzero(moved_in):  # the others are static surfaces' echoes: no one's position
            track, sample = self._nearest_track(cx[e], cy[e], stamp)
            if track is None:
                self._tracks.append(track := _Track())
                sample = middle
            track.positions.append((stamp, float(cx[e, sample]), float(cy[e, sample])))
            if not track.moved_in or track.moved_in[-1] != stamp:
                track.moved_in.append(stamp)
            self._fit(track, stamp)

    def _seen_empty(self, px: np.ndarray, py: np.ndarray, stamp: float) -> np.ndarray:
        """Per echo: every place across its arc lay inside a cone an earlier reading saw empty."""
        c = self.config
        age = stamp - self._stamp
        use = np.flatnonzero((age >= c.free_min_age) & (age <= c.free_window))
        if len(use) == 0:
            return np.zeros(px.shape[0], dtype=bool)
        dx = px[..., None] - self._sx[use]  # (echoes, samples, readings)
        dy = py[..., None] - self._sy[use]
        d = np.hypot(dx, dy)
        along = dx * self._ax[use] + dy * self._ay[use]
        empty = (d < self._reach[use]) & (along >= d * self._cos[use])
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
        """The track's centre now and its velocity: a least-squares line through its recent positions."""
        c = self.config
        recent = [p for p in track.positions if stamp - p[0] <= c.fit_window]
        n = len(recent)
        track.seen = stamp
        if n < 3 or recent[-1][0] - recent[0][0] < 0.15:
            # too few to say how they walk: where the last echo put them, walking on as before
            track.x, track.y = recent[-1][1], recent[-1][2]
            return
        ts = [p[0] - stamp for p in recent]
        mt = sum(ts) / n
        stt = sum((t - mt) ** 2 for t in ts)
        out = []
        for j in (1, 2):
            vs = [p[j] for p in recent]
            mv = sum(vs) / n
            slope = sum((t - mt) * (v - mv) for t, v in zip(ts, vs)) / stt
            out.append((mv - slope * mt, slope, sum((v - (mv + slope * (t - mt))) ** 2 for t, v in zip(ts, vs))))
        (track.x, track.vx, ex), (track.y, track.vy, ey) = out
        track.rms = math.sqrt((ex + ey) / n)

    def _forget(self, now: float) -> None:
        """Drop the tracks not seen for ``memory``, and the younger of two that have come to one place (one person
        seen by two sonars, the second echo outside the first track's gate)."""
        c = self.config
        tracks: list[_Track] = []
        for t in sorted((t for t in self._tracks if now - t.seen <= c.memory), key=lambda t: -len(t.positions)):
            x, y = t.predicted(now)
            if all(math.dist((x, y), kept.predicted(now)) > c.gate for kept in tracks):
                tracks.append(t)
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
            if t.moved_in[-1] - t.moved_in[0] < c.confirm_span - 1e-9 or t.rms > c.fit_rms:
                continue
            speed = math.hypot(t.vx, t.vy)
            if not c.min_speed <= speed <= c.max_speed or math.hypot(t.vx - rvx, t.vy - rvy) < c.riding_speed:
                continue
            x, y = t.predicted(now)
            out.append(Person(x, y, t.vx, t.vy, t.seen))
        return out
