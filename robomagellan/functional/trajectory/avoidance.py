"""Reactive avoidance with the sonars: bend or slow the path tracker's command.

The thesis left this unfinished (its simulated robot hit a building). Here:

* :class:`ObstacleMemory` keeps recent echoes in the odometry frame, so a box
  the robot is passing stays known after it leaves the front sonar fan, and
  forgets an echo once a sonar sees through the place it was (people move);
* :func:`free_distance` sweeps the robot's footprint (plus a margin) along
  candidate arcs and says how far each can go before touching an obstacle;
* :class:`ReactiveAvoider` keeps the tracker's arc when it is clear, and
  otherwise picks the clear arc nearest to it, at a speed from which the
  robot can still stop before the obstacle; with no clear arc it turns in
  place toward the more open side, or stops;
* :func:`dodge`: someone walking at the robot (the obstacle layer's movers)
  is not waited for - stopping in their way is being walked into - but
  stepped away from: of a handful of motions (forward arcs, turns, backing
  off), the one that keeps the robot farthest from where they will be over
  the next seconds, among those that keep it clear of everything else;
* :class:`CollisionMonitor` is the last word: forward motion stops when the
  footprint would touch something within ``stop_distance`` along the
  commanded arc, and a turn in place is refused if the swinging corners
  would hit. It applies no matter who computed the command.

Everything here is pure: points in, command and trace out.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...robot.sonar import Sonar


@dataclass(frozen=True, slots=True)
class Footprint:
    """The robot's rectangle around its reference point (x forward, y left)."""

    front: float = 0.215
    rear: float = 0.215
    half_width: float = 0.15

    @classmethod
    def rectangle(cls, length: float, width: float, reference_from_rear: float | None = None) -> "Footprint":
        """A ``length`` x ``width`` box; the reference point in the middle unless told."""
        rear = length / 2 if reference_from_rear is None else reference_from_rear
        return cls(front=length - rear, rear=rear, half_width=width / 2)

    @property
    def radius(self) -> float:
        """Distance from the reference point to the farthest corner (what a turn in place sweeps)."""
        return math.hypot(max(self.front, self.rear), self.half_width)

    def reversed(self) -> "Footprint":
        """The same rectangle seen driving backwards (front and rear swapped)."""
        return Footprint(front=self.rear, rear=self.front, half_width=self.half_width)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each body-frame point (..., 2) to the footprint (0 inside)."""
        return self.distance_xy(points[..., 0], points[..., 1])

    def distance_xy(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """:meth:`distance` for the points' coordinates given apart (no stacking)."""
        dx = np.maximum(np.maximum(px - self.front, -self.rear - px), 0.0)
        dy = np.maximum(np.abs(py) - self.half_width, 0.0)
        return np.hypot(dx, dy)

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which body-frame points (..., 2) lie inside the footprint grown by ``margin``."""
        px, py = points[..., 0], points[..., 1]
        return (px <= self.front + margin) & (px >= -self.rear - margin) & (np.abs(py) <= self.half_width + margin)


def arc_poses(curvatures: np.ndarray, distances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses (x, y, heading), shape (K, M), after ``distances`` along arcs of ``curvatures``."""
    k = curvatures[:, None]
    s = distances[None, :]
    heading = k * s
    small = np.abs(k) < 1e-6
    safe_k = np.where(small, 1.0, k)
    x = np.where(small, s, np.sin(heading) / safe_k)
    y = np.where(small, 0.5 * k * s * s, (1.0 - np.cos(heading)) / safe_k)
    return x, y, heading


#: rounding allowance (m) of the tests that set aside points no arc can bring near (see free_distance)
_REACH_SLACK = 1e-6


def free_distance(points: np.ndarray, curvatures: np.ndarray, footprint: Footprint, margin: float,
                  horizon: float, step: float = 0.05, max_turn: float = math.pi / 2, *,
                  gaps: np.ndarray | None = None) -> np.ndarray:
    """How far (m) the footprint can go along each arc before a point comes within ``margin``.

    ``points`` are body-frame obstacle points (N x 2); ``gaps``, if the caller
    has them, their ``footprint.distance``. Each arc is looked at
    up to ``horizon`` metres or ``max_turn`` radians of heading change,
    whichever comes first; an arc clear that far gets its full length. A
    point already nearer than ``margin`` stops an arc only if the arc brings
    it nearer still (the robot may drive away from what it is close to). A
    point touching the footprint ahead of the reference point blocks every
    forward arc; one touching it behind is left behind.

    The sweep costs (arcs x samples x points); most points are nowhere near
    an arc (a wall passed at the side, echoes beyond the reach), so first it
    pairs each arc with the points within the footprint's radius plus the
    margin of its circle and within that of the origin plus its length, and
    sweeps only those pairs: no sample pose of an arc can bring another point
    within the margin, and the answer is the same bits as sweeping them all.
    """
    curvatures = np.asarray(curvatures, dtype=float)
    limits = np.minimum(horizon, max_turn / np.maximum(np.abs(curvatures), 1e-9))
    if len(points) == 0:
        return limits
    px, py = points[:, 0], points[:, 1]
    # A pose s along an arc is within s of the origin and on the arc's circle; the footprint within
    # its radius of the pose. (A point touching the footprint passes both: the circles pass through
    # the origin.)
    reach = footprint.radius + margin + _REACH_SLACK
    distance = np.hypot(px, py)
    if not np.any(distance <= min(horizon, float(limits.max())) + 1e-9 + reach):
        return limits
    # which points each arc can bring within reach (arcs x points)
    pairs = _near_arcs(px, py, curvatures, horizon, reach) & (distance[None, :] <= limits[:, None] + 1e-9 + reach)
    near = pairs.any(axis=0)
    if not near.all():
        if not near.any():
            return limits
        px, py, pairs = px[near], py[near], pairs[:, near]
        if gaps is not None:
            gaps = gaps[near]
    now = footprint.distance_xy(px, py) if gaps is None else gaps
    if np.any((now <= 0.0) & (px >= 0.0)):
        return np.zeros_like(curvatures)
    keep = now > 0.0
    if not keep.all():
        if not keep.any():
            return limits
        px, py, now, pairs = px[keep], py[keep], now[keep], pairs[:, keep]
    threshold = np.minimum(margin, now - 1e-9)
    s = np.arange(step, horizon + 1e-9, step)
    x, y, h = arc_poses(curvatures, s)  # (K, M)
    c, sn = np.cos(h), np.sin(h)
    if len(curvatures) == 1:
        dx = px[None, None, :] - x[..., None]
        dy = py[None, None, :] - y[..., None]
        c, sn = c[..., None], sn[..., None]
        gap = footprint.distance_xy(c * dx + sn * dy, -sn * dx + c * dy)  # (K, M, N)
        hit = ((gap < threshold) | (gap <= 0.0)).any(axis=2)  # (K, M)
    else:
        # Only the (arc, point) pairs that can meet, each along its arc's samples (pairs x M).
        arc, point = np.nonzero(pairs)  # (by arc)
        dx = px[point][:, None] - x[arc]
        dy = py[point][:, None] - y[arc]
        c, sn = c[arc], sn[arc]
        gap = footprint.distance_xy(c * dx + sn * dy, -sn * dx + c * dy)
        pair_hit = (gap < threshold[point][:, None]) | (gap <= 0.0)
        first_pair = np.flatnonzero(np.concatenate(([True], arc[1:] != arc[:-1])))
        hit = np.zeros(x.shape, dtype=bool)
        hit[arc[first_pair]] = np.logical_or.reduceat(pair_hit, first_pair, axis=0)
    hit &= s[None, :] <= limits[:, None] + 1e-9
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
    free = np.where(first >= 0, s[np.maximum(first, 0)] - step, limits)
    return np.maximum(free, 0.0)

def free_distance_along(points: np.ndarray, curvature: float, footprint: Footprint, margin: float,
                        horizon: float, step: float = 0.05, max_turn: float = math.pi / 2, *,
                        gaps: np.ndarray | None = None) -> float:
    """:func:`free_distance` along one arc, as a float.

    With no points (half the avoider's and the monitor's calls on an open
    course) the answer is the arc's limit, worked out here on floats: the
    same operations, exact in either, without the arrays around them.
    """
    if len(points) == 0 and math.isfinite(curvature):
        return float(min(horizon, max_turn / max(abs(curvature), 1e-9)))
    return float(free_distance(points, np.array([curvature]), footprint, margin, horizon, step, max_turn,
                               gaps=gaps)[0])


def _near_arcs(px: np.ndarray, py: np.ndarray, curvatures: np.ndarray, horizon: float,
               reach: float) -> np.ndarray:
    """Which points (columns) lie within ``reach`` of each arc's (rows) whole circle (a straight
    arc's: its line, bent by arc_poses' small-curvature parabola up to ``horizon``)."""
    if len(curvatures) == 1:  # the common case, with the arc's constants as plain floats
        k = float(curvatures[0])
        if abs(k) < 1e-6:
            return (np.abs(py) - 0.5 * abs(k) * horizon * horizon <= reach)[None, :]
        radius = 1.0 / k
        return (np.abs(np.hypot(px, py - radius) - abs(radius)) <= reach)[None, :]
    straight = np.abs(curvatures) < 1e-6
    radius = 1.0 / np.where(straight, 1.0, curvatures)
    off_circle = np.abs(np.hypot(px[None, :], py[None, :] - radius[:, None]) - np.abs(radius)[:, None])
    off_line = np.abs(py)[None, :] - (0.5 * np.abs(curvatures) * horizon * horizon)[:, None]
    return np.where(straight[:, None], off_line, off_circle) <= reach


def free_rotation(points: np.ndarray, footprint: Footprint, margin: float, direction: float,
                  max_angle: float = math.pi / 2, step: float = math.radians(3.0)) -> float:
    """How far (rad) the robot can turn in place toward ``direction`` (sign) before a point comes
    within ``margin`` (or nearer, for a point already that near)."""
    if len(points) == 0:
        return max_angle
    near = points[np.hypot(points[:, 0], points[:, 1]) <= footprint.radius + margin]
    now = footprint.distance(near)
    near, now = near[now > 0.0], now[now > 0.0]
    if len(near) == 0:
        return max_angle
    threshold = np.minimum(margin, now - 1e-9)
    angles = np.arange(step, max_angle + 1e-9, step) * (1.0 if direction >= 0 else -1.0)
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    local = np.stack((c * near[None, :, 0] + s * near[None, :, 1], -s * near[None, :, 0] + c * near[None, :, 1]),
                     axis=-1)
    gap = footprint.distance(local)
    hit = ((gap < threshold) | (gap <= 0.0)).any(axis=1)
    if not hit.any():
        return max_angle
    return float(abs(angles[int(hit.argmax())]) - step)


def stopping_speed(distance: float, reaction_time: float, decel: float) -> float:
    """The highest speed from which the robot stops within ``distance`` (reaction, then braking)."""
    if distance <= 0.0:
        return 0.0
    return decel * (-reaction_time + math.sqrt(reaction_time**2 + 2.0 * distance / decel))


# Memory ----------------------------------------------------------------------------


@dataclass
class ObstacleMemory:
    """Recent echo points in the odometry frame, thinned to one per grid cell.

    ``remember`` adds the echoes seen from a pose and forgets remembered
    points that a sonar now sees through (inside the ``clear_cone`` share of
    its cone round its axis, nearer than its current reading by more than
    ``clear_tolerance``).
    """

    lifetime: float = 5.0
    cell: float = 0.1
    radius: float = 6.0
    clear_tolerance: float = 0.15
    clear_cone: float = 1.0
    #: per cell: x, y, stamp and the index of the sonar that saw it
    _points: dict[tuple[int, int], tuple[float, float, float, float]] = field(default_factory=dict)
    # Derived from the above, for speed (not part of what a memory is: no repr, no comparison).
    #: the points as arrays, (keys, N x 4 of x, y, stamp, sonar), made when asked for after a change
    _table: tuple[list[tuple[int, int]], np.ndarray] | None = field(default=None, repr=False, compare=False)
    #: the last mounts seen, and their x, y, yaw, half cone, maximum range, axis and cone cosine as arrays
    _mounts: Sequence[Sonar] = field(default=(), repr=False, compare=False)
    _mount_arrays: tuple[np.ndarray, ...] = field(default=(), repr=False, compare=False)

    def __len__(self) -> int:
        return len(self._points)

    def clear(self) -> None:
        self._points.clear()
        self._table = None

    def _arrays(self) -> tuple[list[tuple[int, int]], np.ndarray]:
        if self._table is None:
            # (x, y, stamp) rows straight from the values: no list of tuples for numpy to inspect first
            values = self._points.values()
            table = np.fromiter(itertools.chain.from_iterable(values), dtype=float, count=4 * len(values))
            self._table = list(self._points), table.reshape(-1, 4)
        return self._table

    def remember(self, pose: tuple[float, float, float], mounts: Sequence[Sonar], ranges: Sequence[float],
                 echoes_body: np.ndarray, now: float, sources: Sequence[int] | None = None) -> None:
        """Forget what ``ranges`` see through, then add ``echoes_body`` (body-frame points seen from ``pose``;
        ``sources``: the index of the sonar each came from, -1 when not said)."""
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        # Forget what the sonars now see through, and what is old or far.
        if self._points:
            keys, table = self._arrays()
            dx, dy = table[:, 0] - x, table[:, 1] - y
            bx, by = c * dx + s * dy, -s * dx + c * dy
            drop = (now - table[:, 2] > self.lifetime) | (np.hypot(bx, by) > self.radius)
            if mounts is not self._mounts:
                self._mounts = mounts
                mx, my, yaw, half, max_range = (np.array(v, dtype=float) for v in zip(*(
                    (m.x, m.y, m.yaw, self.clear_cone * m.field_of_view / 2, m.max_range) for m in mounts)))
                self._mount_arrays = mx, my, yaw, half, max_range, np.cos(yaw), np.sin(yaw), np.cos(half) - 1e-9
            mx, my, yaw, half, max_range, axis_x, axis_y, cos_half = self._mount_arrays
            # every point against every sonar (points x sonars); a NaN range sees nothing (NaN compares false)
            seen = np.minimum(np.asarray(ranges, dtype=float), max_range) - self.clear_tolerance
            rx, ry = bx[:, None] - mx, by[:, None] - my
            distance = np.hypot(rx, ry)
            # In range and not plainly outside the cone (the cosine to the axis, with room for rounding) ...
            maybe = (distance < seen) & (rx * axis_x + ry * axis_y >= distance * cos_half)
            rows, cols = np.nonzero(maybe)
            if len(rows):
                # ... and for those few, the bearing as it always was decides
                bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(ry[rows, cols], rx[rows, cols]) - yaw[cols]))))
                drop[rows[bearing <= half[cols]]] = True
            gone = np.flatnonzero(drop).tolist()
            if gone:
                for k in gone:
                    del self._points[keys[k]]
                self._table = None
        if len(echoes_body):
            ex, ey = echoes_body[:, 0], echoes_body[:, 1]
            wx, wy = x + c * ex - s * ey, y + s * ex + c * ey
            cx, cy = np.floor(wx / self.cell).astype(int).tolist(), np.floor(wy / self.cell).astype(int).tolist()
            seen_by = [-1.0] * len(cx) if sources is None else [float(k) for k in sources]
            points = self._points
            for key, px, py, source in zip(zip(cx, cy), wx.tolist(), wy.tolist(), seen_by):
                points[key] = (px, py, now, source)
            self._table = None

    def expire(self, now: float) -> None:
        """Forget the points older than ``lifetime`` (what ``remember`` does first, without new readings)."""
        if not self._points:
            return
        keys, table = self._arrays()
        old = np.flatnonzero(now - table[:, 2] > self.lifetime).tolist()
        if old:
            for k in old:
                del self._points[keys[k]]
            self._table = None

    def recent_points(self, pose: tuple[float, float, float], since: float, exclude_source: int = -1,
                      sources: frozenset[int] | None = None) -> np.ndarray:
        """The points remembered at ``since`` or later, but for those of sonar ``exclude_source`` (and, given
        ``sources``, only those of these sonars), in the body frame at ``pose`` (N x 2)."""
        if not self._points:
            return np.zeros((0, 2))
        table = self._arrays()[1]
        keep = (table[:, 2] >= since) & (table[:, 3] != exclude_source)
        if sources is not None:
            keep &= np.isin(table[:, 3], list(sources))
        if not keep.any():
            return np.zeros((0, 2))
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        dx, dy = table[keep, 0] - x, table[keep, 1] - y
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)

    def body_points(self, pose: tuple[float, float, float]) -> np.ndarray:
        """The remembered points in the body frame at ``pose`` (N x 2)."""
        if not self._points:
            return np.zeros((0, 2))
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        world = self._arrays()[1]
        dx, dy = world[:, 0] - x, world[:, 1] - y
        body = np.empty((len(world), 2))  # the columns written in place (np.stack's checks cost more than them)
        body[:, 0] = c * dx + s * dy
        body[:, 1] = -s * dx + c * dy
        return body


# Avoider and monitor -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AvoidanceConfig:
    """How the avoider bends and slows. Distances in m, speeds m/s, curvature 1/m."""

    margin: float = 0.12
    horizon: float = 3.0
    step: float = 0.1  # sampling along the arcs; the margin absorbs what falls between samples
    candidate_count: int = 25
    max_curvature: float = 2.0
    #: the tracker's arc clear this far: no bending, just the speed limit
    clear_distance: float = 2.0
    reaction_time: float = 0.3
    decel: float = 0.8
    #: within this free distance the speed also scales down linearly
    slow_distance: float = 1.5
    #: the collision monitor's stop distance along the commanded arc
    stop_distance: float = 0.15
    #: slower than this along the best arc = blocked: turn in place or stop
    min_speed: float = 0.08
    turn_speed: float = 0.6
    turn_weight: float = 0.6
    #: once bending to one side, arcs on the other side are penalised by this
    #: until the tracker's own arc has been clear for ``release_ticks`` calls
    side_penalty: float = 0.5
    release_ticks: int = 10
    #: stay engaged (no turning in place by the tracker) while anything is this close
    engage_distance: float = 0.6
    #: blocked both ways: back off this slowly, this far at most (checked
    #: against the remembered echoes; nothing looks backwards)
    backoff_speed: float = 0.1
    backoff_distance: float = 0.4
    #: blocked this long after a back-off: try another one (things move, the map changes)
    backoff_retry: float = 3.0
    #: echoes within this angle of straight ahead cap the speed wherever the arc goes (see proximity_limit)
    proximity_sector: float = math.radians(45.0)


@dataclass(frozen=True, slots=True)
class AvoidanceResult:
    """The command after avoidance, and why."""

    linear: float
    angular: float
    #: free distance (m) along the chosen arc
    clearance: float
    #: "clear", "slowed", "bending", "turning", "blocked"
    action: str
    curvature: float = 0.0
    #: a dodge's whole motion (see :func:`dodge`), to be kept at the next call; empty otherwise
    motion: tuple[float, ...] = ()


class ReactiveAvoider:
    """Bends or slows a (v, w) command so the footprint keeps clear of the points."""

    def __init__(self, footprint: Footprint, config: AvoidanceConfig | None = None) -> None:
        self.footprint = footprint
        self.config = config or AvoidanceConfig()
        c = self.config
        self.candidates = np.linspace(-c.max_curvature, c.max_curvature, c.candidate_count)
        #: the side chosen (+1 arcs left of the tracker's, -1 right), 0 when not avoiding
        self.reset()

    def reset(self) -> None:
        """Forget the chosen side and the back-off budget (a new route: a fresh start)."""
        self.side = 0.0
        self._clear_ticks = 0
        self._backed = 0.0
        self._blocked_for = 0.0

    @property
    def engaged(self) -> bool:
        """Avoiding an obstacle (committed to a side)."""
        return self.side != 0.0

    def speed_limit(self, free: float, max_speed: float) -> float:
        c = self.config
        v = stopping_speed(free - c.stop_distance, c.reaction_time, c.decel)
        return min(v, max_speed * min(1.0, max(0.0, free - c.stop_distance) / c.slow_distance))

    def proximity_limit(self, points: np.ndarray, max_speed: float, gaps: np.ndarray | None = None) -> float:
        """The speed from which the robot can stop short of the nearest echo ahead, wherever its arc goes.

        The arc checks see a person walking across the route only once they
        are in the arc - at a metre per second, a tenth of a second before the
        bumper. Any echo in the sector ahead is treated as if it were on the
        arc, by its stopping distance alone (no slowing ramp: a wall passed
        at the side of the sector barely slows the robot). ``gaps``: the
        points' ``footprint.distance``, if the caller has them.
        """
        c = self.config
        if len(points) == 0:
            return max_speed
        ahead = (points[:, 0] > 0.0) & (np.abs(np.arctan2(points[:, 1], points[:, 0])) <= c.proximity_sector)
        if not ahead.any():
            return max_speed
        near = float((self.footprint.distance(points) if gaps is None else gaps)[ahead].min())
        return min(max_speed, stopping_speed(near - c.stop_distance, c.reaction_time, c.decel))

    def adjust(self, linear: float, angular: float, points: np.ndarray, max_speed: float,
               dt: float = 0.05) -> AvoidanceResult:
        """The avoided command for the tracker's (``linear``, ``angular``); ``dt`` = the control period."""
        c = self.config
        fp = self.footprint
        gaps = fp.distance(points) if len(points) else None  # once, for every sweep below
        max_speed = self.proximity_limit(points, max_speed, gaps)
        if linear <= 1e-3:
            return self._turn_in_place(angular, points, dt)
        wanted = angular / linear
        free_wanted = free_distance_along(points, wanted, fp, c.margin, c.horizon, c.step, gaps=gaps)
        limit = min(c.horizon, math.pi / 2 / max(abs(wanted), 1e-9))
        if free_wanted >= min(c.clear_distance, limit):
            v = min(linear, self.speed_limit(free_wanted, max_speed))
            near = len(points) > 0 and float(gaps.min()) < c.engage_distance
            self._clear_ticks = 0 if near else self._clear_ticks + 1
            if self._clear_ticks >= c.release_ticks:
                self.side = 0.0
            if v >= c.min_speed:
                self._backed = 0.0
            return AvoidanceResult(v, v * wanted, free_wanted, "clear" if v >= linear else "slowed", wanted)
        self._clear_ticks = 0
        ks = self.candidates
        free = free_distance(points, ks, fp, c.margin, c.horizon, c.step, gaps=gaps)
        limits = np.minimum(c.horizon, math.pi / 2 / np.maximum(np.abs(ks), 1e-9))
        reach = np.minimum(free / np.minimum(limits, c.clear_distance), 1.0)
        score = reach - c.turn_weight * np.abs(ks - wanted) / (2 * c.max_curvature)
        if self.side != 0.0:
            score -= c.side_penalty * (np.sign(ks - wanted) == -self.side)
        wanted_score = min(free_wanted / min(limit, c.clear_distance), 1.0)
        best = int(np.argmax(score))
        if score[best] <= wanted_score or free[best] <= free_wanted:
            k, f = wanted, free_wanted
        else:
            k, f = float(ks[best]), float(free[best])
            if self.side == 0.0:
                self.side = float(np.sign(k - wanted))
        v = min(linear, self.speed_limit(f, max_speed))
        if v < c.min_speed:
            # No arc worth driving: turn toward the chosen side (or the more open one).
            if self.side == 0.0:
                left = float(free[ks > wanted].max(initial=0.0))
                right = float(free[ks < wanted].max(initial=0.0))
                self.side = 1.0 if left >= right else -1.0
            return self._turn_in_place(self.side * c.turn_speed, points, dt, blocked_ahead=True)
        self._backed = 0.0
        return AvoidanceResult(v, v * k, f, "bending" if k != wanted else "slowed", k)

    def _turn_in_place(self, angular: float, points: np.ndarray, dt: float,
                       blocked_ahead: bool = False) -> AvoidanceResult:
        c = self.config
        if abs(angular) < 1e-6:
            return self._back_off(points, dt) if blocked_ahead else AvoidanceResult(0.0, 0.0, 0.0, "clear")
        for direction in (angular, -angular) if blocked_ahead else (angular,):
            if free_rotation(points, self.footprint, c.margin / 2, direction) >= math.radians(10.0):
                if blocked_ahead and direction != angular:
                    self.side = -self.side
                return AvoidanceResult(0.0, direction, 0.0, "turning" if blocked_ahead else "clear")
        return self._back_off(points, dt) if blocked_ahead else AvoidanceResult(0.0, 0.0, 0.0, "blocked")

    def _back_off(self, points: np.ndarray, dt: float) -> AvoidanceResult:
        """Blocked ahead and both ways round: reverse a little, if nothing remembered is behind."""
        c = self.config
        if self._backed >= c.backoff_distance:
            self._blocked_for += dt
            if self._blocked_for < c.backoff_retry:
                return AvoidanceResult(0.0, 0.0, 0.0, "blocked")
            self._backed = self._blocked_for = 0.0
        behind = points * [-1.0, 1.0]
        room = float(free_distance(behind, np.array([0.0]), self.footprint.reversed(), c.margin / 2,
                                   c.backoff_distance, c.step)[0])
        if room < 0.1:
            return AvoidanceResult(0.0, 0.0, 0.0, "blocked")
        self._backed += c.backoff_speed * dt
        return AvoidanceResult(-c.backoff_speed, 0.0, room, "backing")


@dataclass(frozen=True, slots=True)
class Mover:
    """Someone coming: where (body frame, m) and how fast (body frame, m/s)."""

    x: float
    y: float
    vx: float
    vy: float
    radius: float = 0.3


@dataclass(frozen=True, slots=True)
class DodgeConfig:
    """How the robot steps out of the way of someone walking at it."""

    #: how far ahead (s) where they will be is looked at, in steps of ``step``
    horizon: float = 2.5
    step: float = 0.1
    #: a motion that keeps the robot's body this far (m) from them all the while is safe: no dodge needed
    safe_gap: float = 0.4
    speeds: tuple[float, ...] = (-0.25, 0.0, 0.35, 0.7)
    turn_rates: tuple[float, ...] = (-1.2, -0.6, 0.0, 0.6, 1.2)
    #: ... and the same arcs at the robot's top speed: someone walking head on at 1.4 m/s from 3 m is there in
    #: 2 s, and the slow motions alone leave the robot in their line (beside a wall, walked into: competition_field
    #: generated-hard-5); among motions that keep them all clear, the one nearest the wish is taken, so a fast one
    #: only when the slower ones do not
    top_speed: float = 1.2
    #: and the motions that turn first, at these speeds and rates for ``turn_time``, then drive straight on at
    #: ``then_speed``: out of the path of someone walking straight at the robot (an arc that keeps turning comes
    #: back into it within the horizon)
    turn_speeds: tuple[float, ...] = (0.0, 0.5)
    turn_first_rates: tuple[float, ...] = (-1.2, -0.6, 0.6, 1.2)
    turn_time: float = 0.75
    then_speed: float = 1.0
    #: what is left behind the robot is known only from what the sonars saw: it backs off no farther than this
    backoff_distance: float = 0.6
    #: a motion is judged over the horizon and as many seconds after it, the robot then standing where it left
    #: it while the movers walk on: a step that only puts off their arrival (a slow back-off from someone
    #: closing at 1 m/s, a tight circle) leaves the robot in their line, where it is walked into as soon as it
    #: stops (the dodge ends, a behaviour stops it); one that leaves their line does not
    standing: float = 2.0
    #: the motion chosen at the last call is kept while it keeps them within this much (m) of the best one's
    #: gap: a choice that flips from tick to tick between two nearly as good (ahead left, back right) is none
    keep_margin: float = 0.1


#: a dodge's motion: (speed, turn rate) for ``turn time`` seconds, then straight on at the last speed
Motion = tuple[float, float, float, float]


def motion_after(motion: Motion, elapsed: float, config: DodgeConfig = DodgeConfig()) -> Motion:
    """What is left of a dodge's ``motion`` once it has been followed for ``elapsed`` seconds: a turn then straight
    on has that much less to turn, then is straight on; a constant arc is the same arc."""
    v, w, turn, then = motion
    if turn >= config.horizon or elapsed <= 0.0:
        return motion
    if turn - elapsed > 1e-6:
        return (v, w, turn - elapsed, then)
    return (then, 0.0, config.horizon, then)


class KeptDodge:
    """The dodge's motion a module keeps to from tick to tick, and when it was chosen: :func:`dodge`'s
    ``previous`` and ``elapsed`` (stepping out of someone's way, keep to it while it works)."""

    def __init__(self) -> None:
        self.motion: Motion | None = None
        self._since = 0.0

    def elapsed(self, now: float) -> float:
        """How long the kept motion has been followed at ``now`` (0 when none is kept)."""
        return now - self._since if self.motion is not None else 0.0

    def keep(self, result: AvoidanceResult | None, now: float) -> None:
        """Keep ``result``'s dodge motion from ``now`` (none when it is not dodging)."""
        self.motion = result.motion if result is not None and result.motion else None
        self._since = now


def dodge(wish: tuple[float, float], movers: Sequence[Mover], points: np.ndarray, footprint: Footprint,
          margin: float, config: DodgeConfig = DodgeConfig(), previous: Motion | None = None,
          elapsed: float = 0.0) -> AvoidanceResult | None:
    """The motion that keeps the robot farthest from the ``movers`` over the next seconds, or None when the
    wished-for (linear, angular) already keeps it far enough (``safe_gap``) from every one of them.

    Each mover is taken to keep walking as it does; each motion - a constant
    arc, or a turn then straight on - is followed for ``horizon`` seconds,
    and only if the robot's footprint stays clear of the static ``points``
    (body frame) along it: a forward arc clear for what it drives, a turn in
    place that sweeps nothing, a back-off no longer than ``backoff_distance``
    into what the sonars saw behind. ``previous``: the last call's :attr:`AvoidanceResult.motion`, followed
    since for ``elapsed`` seconds (:func:`motion_after`), kept while it is nearly as good as the best. Kept as
    it was, a turn-then-straight motion never got to its straight part: each tick started its turn again, and
    the robot circled on the spot at 0.5 m/s and 1.2 rad/s for seconds while a walker came round it
    (fenced_campus generated-hard-1 seed 1).
    """
    c = config
    if not movers:
        return None
    times = np.arange(c.step, c.horizon + 1e-9, c.step)
    # the movers over the horizon and, for the motions, the ``standing`` seconds after it
    later = np.arange(c.step, c.horizon + c.standing + 1e-9, c.step)
    mx = np.array([[m.x + m.vx * t for t in later] for m in movers])  # (movers, times)
    my = np.array([[m.y + m.vy * t for t in later] for m in movers])
    radii = np.array([m.radius for m in movers])[:, None]
    reach = footprint.radius

    def path(v: float, w: float, turn: float, then: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.minimum(times, turn)
        if abs(w) < 1e-6:
            px, py = v * t, np.zeros_like(t)
        else:
            px, py = v / w * np.sin(w * t), v / w * (1.0 - np.cos(w * t))
        if turn < c.horizon:
            after = np.maximum(times - turn, 0.0)
            px, py = px + then * after * math.cos(w * turn), py + then * after * math.sin(w * turn)
        return px, py

    def gap(motion: Motion, standing: bool = True) -> float:
        """The smallest gap between the robot's body (a disc round it) and a mover along the motion (and, with
        ``standing``, while the robot then stands where it leaves it)."""
        px, py = path(*motion)
        n = len(later) if standing else len(times)
        if n > len(px):  # standing where the motion left it
            px, py = np.pad(px, (0, n - len(px)), mode="edge"), np.pad(py, (0, n - len(py)), mode="edge")
        return float(np.min(np.hypot(mx[:, :n] - px[None, :], my[:, :n] - py[None, :]) - radii - reach))

    def clear_arc(v: float, w: float, duration: float, pts: np.ndarray) -> bool:
        travel = abs(v) * duration
        if v > 1e-3:  # clear as far as it drives, or as far as the sweep looks (a quarter turn)
            need = min(travel, 3.0, math.pi / 2 / max(abs(w / v), 1e-9))
            return free_distance_along(pts, w / v, footprint, margin, need) >= need - 1e-6
        if v < -1e-3:
            behind = pts * [-1.0, 1.0] if len(pts) else pts
            back = min(travel, c.backoff_distance)
            return free_distance_along(behind, -w / v, footprint.reversed(), margin / 2, back) >= back - 1e-6
        sweep = min(math.radians(30.0), abs(w) * duration)
        return abs(w) < 1e-6 or free_rotation(points, footprint, margin / 2, w, max_angle=sweep) >= sweep - 1e-6

    def clear(motion: Motion) -> bool:
        v, w, turn, then = motion
        if not clear_arc(v, w, min(turn, c.horizon), points):
            return False
        if turn >= c.horizon:
            return True
        # straight on from where the turn leaves it: the points seen from there
        px, py = path(v, w, turn, 0.0)
        h = w * turn
        x0, y0 = float(px[-1]), float(py[-1])
        if len(points):
            dx, dy = points[:, 0] - x0, points[:, 1] - y0
            local = np.stack((math.cos(h) * dx + math.sin(h) * dy, -math.sin(h) * dx + math.cos(h) * dy), axis=1)
        else:
            local = points
        return clear_arc(then, 0.0, c.horizon - turn, local)

    speeds = (*c.speeds, c.top_speed) if c.top_speed > max(c.speeds) else c.speeds
    motions: list[Motion] = [(v, w, c.horizon, v) for v in speeds for w in c.turn_rates]
    motions += [(v, w, c.turn_time, c.then_speed) for v in c.turn_speeds for w in c.turn_first_rates]
    if previous is not None:
        previous = motion_after(previous, elapsed, c)
        if previous not in motions:
            motions.append(previous)
    if gap((wish[0], wish[1], c.horizon, wish[0]), standing=False) >= c.safe_gap:
        return None
    best: tuple[float, float, Motion] | None = None  # (score, closeness to the wish, motion)
    kept: float | None = None
    for motion in motions:
        if not clear(motion):
            continue
        score = min(gap(motion), c.safe_gap)
        if motion == previous:
            kept = score
        closeness = -abs(motion[0] - wish[0]) - 0.3 * abs(motion[1] - wish[1])
        if best is None or (score, closeness) > best[:2]:
            best = (score, closeness, motion)
    if best is None:
        return AvoidanceResult(0.0, 0.0, 0.0, "blocked")
    motion = previous if kept is not None and kept >= best[0] - c.keep_margin else best[2]
    v, w = motion[0], motion[1]
    return AvoidanceResult(v, w, 0.0, "dodging", w / v if abs(v) > 1e-3 else 0.0, motion)


@dataclass(frozen=True, slots=True)
class MonitorResult:
    linear: float
    angular: float
    #: empty when the command passed unchanged, otherwise why it was cut
    reason: str = ""


class CollisionMonitor:
    """The last check before a command leaves: no forward motion into an obstacle.

    Forward motion stops when the footprint grown by ``margin`` would touch a
    point within ``stop_distance`` along the commanded arc; a turn in place
    stops when the swinging corners would. Reverse motion (the avoider's
    back-off) is limited to ``max_reverse`` and checked the same way
    against the points (which, behind the robot, can only be remembered
    ones: no sonar looks backwards).
    """

    def __init__(self, footprint: Footprint, stop_distance: float = 0.15, margin: float = 0.05,
                 max_reverse: float = 0.1) -> None:
        self.footprint = footprint
        self.stop_distance = stop_distance
        self.margin = margin
        self.max_reverse = max_reverse

    def check(self, linear: float, angular: float, points: np.ndarray) -> MonitorResult:
        if linear < -1e-3:
            if linear < -self.max_reverse:
                return MonitorResult(0.0, 0.0, f"reverse faster than {self.max_reverse:.2f} m/s refused")
            behind = points * [-1.0, 1.0] if len(points) else points
            free = free_distance_along(behind, angular / linear, self.footprint.reversed(), self.margin,
                                       self.stop_distance + 0.05, 0.025)
            if free < self.stop_distance:
                return MonitorResult(0.0, 0.0, f"obstacle within {self.stop_distance:.2f} m behind: stopped")
            return MonitorResult(linear, angular)
        if linear > 1e-3:
            k = angular / linear
            free = free_distance_along(points, k, self.footprint, self.margin, self.stop_distance + 0.05, 0.025)
            if free < self.stop_distance:
                room = free_rotation(points, self.footprint, self.margin / 2, angular) if abs(angular) > 1e-6 else 0
                keep = angular if room >= math.radians(10.0) else 0.0
                return MonitorResult(0.0, keep, f"obstacle within {self.stop_distance:.2f} m ahead: stopped")
            return MonitorResult(linear, angular)
        if abs(angular) > 1e-6 and free_rotation(points, self.footprint, self.margin / 2, angular) < math.radians(5.0):
            return MonitorResult(0.0, 0.0, "turning in place would hit an obstacle: stopped")
        return MonitorResult(linear, angular)
