"""Regulated pure pursuit: a path tracker for a skid-steer robot.

The original (``robo_virtual``) ran a Kanayama tracker behind a virtual
reference that moved along each segment at a fixed speed: when the robot
fell behind (an obstacle, a slope) the reference ran away and the gains
yanked it back. Pure pursuit has no clock in it — it steers toward a point
a lookahead ahead of the robot's own progress — and regulations after
Macenski et al. (Nav2's RPP: the speed-scaled lookahead, the curvature and
approach slowdowns, rotate-to-heading; the slowdown before a sharp vertex
and the forward-only progress window are this tracker's) make it slow
where it should:

* the lookahead grows with speed (stable at speed, precise when slow);
* speed drops on tight curvature and before sharp vertices of the route;
* speed drops near the goal, down to a minimum, and stops within the goal
  tolerance;
* a large heading error (a route behind the robot, the start of a new
  route) is corrected by turning in place, which a skid-steer robot can do,
  rather than by a wide loop;
* progress along the route only moves forward, searched in a window ahead,
  so a route that doubles back is not short-cut.

:class:`RouteTracker` is pure: a pose in, a command and its progress out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..polyline import Polyline


#: the heading error under which a robot turning in place drives again, at most (rad)
ROTATE_EXIT = math.radians(25.0)


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """Speeds in m/s, rates in rad/s, distances in m."""

    max_speed: float = 1.0
    min_speed: float = 0.15
    max_angular: float = 1.2
    lookahead_time: float = 1.5
    min_lookahead: float = 0.6
    max_lookahead: float = 2.5
    #: a heading error above this turns the robot in place; below ``rotate_exit`` it drives again
    rotate_threshold: float = math.radians(60.0)
    rotate_gain: float = 1.5
    min_rotate_speed: float = 0.3
    #: arcs tighter than this radius are driven proportionally slower
    min_turn_radius: float = 1.0
    #: comfortable deceleration used for corners and the goal, m/s^2
    decel: float = 0.5
    goal_tolerance: float = 0.4
    #: how far ahead of the progress the nearest route point is searched
    search_window: float = 4.0

    @property
    def rotate_exit(self) -> float:
        """The heading error under which a robot turning in place drives again: half the threshold, at most
        ``ROTATE_EXIT`` (the hysteresis that keeps it from toggling)."""
        return min(ROTATE_EXIT, 0.5 * self.rotate_threshold)


@dataclass(frozen=True, slots=True)
class TrackerCommand:
    """A command and where the robot stands on the route."""

    linear: float
    angular: float
    along: float
    remaining: float
    cross_track: float
    heading_error: float
    goal_reached: bool
    rotating: bool
    carrot: tuple[float, float]


class RouteTracker:
    """Follows one route; make a new tracker (or ``reset``) for a new route."""

    def __init__(self, route: Polyline, config: TrackerConfig | None = None) -> None:
        self.route = route
        self.config = config or TrackerConfig()
        self.reset()

    def reset(self) -> None:
        self.along: float | None = None
        self.goal_reached = False
        self.rotating = False
        self._speed = 0.0

    def lookahead(self, speed: float) -> float:
        c = self.config
        return min(c.max_lookahead, max(c.min_lookahead, abs(speed) * c.lookahead_time))

    def progress(self, x: float, y: float) -> tuple[float, float]:
        """Advance and return (along, cross_track) for the robot at (x, y)."""
        route = self.route
        c = self.config
        if self.along is None:
            proj = route.project(x, y)
        else:
            first = route.segment_at(self.along)
            last = route.segment_at(self.along + c.search_window)
            proj = route.project(x, y, first, last)
        along = proj.along if self.along is None else max(self.along, proj.along)
        self.along = along
        return along, proj.cross_track

    def command(self, x: float, y: float, theta: float, speed: float | None = None, *,
                allow_rotation: bool = True) -> TrackerCommand:
        """The command for the robot at pose (x, y, theta); ``speed`` = its current speed.

        ``allow_rotation`` False (the avoider is steering round something)
        replaces a turn in place by the tightest arc toward the carrot.
        """
        c = self.config
        route = self.route
        along, cross = self.progress(x, y)
        remaining = max(0.0, route.length - along)
        ex, ey = route.end
        to_goal = math.hypot(ex - x, ey - y)
        if self.goal_reached or (to_goal <= c.goal_tolerance and remaining <= c.goal_tolerance + c.search_window):
            self.goal_reached = True
            self._speed = 0.0
            return TrackerCommand(0.0, 0.0, along, remaining, cross, 0.0, True, False, (ex, ey))
        current = self._speed if speed is None else speed
        look = self.lookahead(max(current, self._speed))
        carrot = route.point_at(along + look)
        if remaining <= look:
            carrot = (ex, ey)
        dx, dy = carrot[0] - x, carrot[1] - y
        distance = math.hypot(dx, dy)
        error = math.remainder(math.atan2(dy, dx) - theta, 2.0 * math.pi) if distance > 1e-6 else 0.0
        if not allow_rotation:
            self.rotating = False
        elif self.rotating:
            self.rotating = abs(error) > c.rotate_exit
        else:
            self.rotating = abs(error) > c.rotate_threshold
        if self.rotating:
            w = math.copysign(min(c.max_angular, max(c.min_rotate_speed, c.rotate_gain * abs(error))), error)
            self._speed = 0.0
            return TrackerCommand(0.0, w, along, remaining, cross, error, False, True, carrot)
        curvature = 2.0 * math.sin(error) / max(distance, 1e-6)
        v = c.max_speed
        radius = 1.0 / max(abs(curvature), 1e-9)
        if radius < c.min_turn_radius:
            v *= radius / c.min_turn_radius
        # Before a sharp vertex: the speed from which the turn can be entered gently.
        braking = v * v / (2.0 * c.decel) + look
        turn = route.max_turn_within(along, braking)
        if turn > 0.0:
            v = min(v, max(c.min_speed, c.max_speed * math.cos(min(turn, math.pi / 2)) ** 0.5))
        # Near the goal: slow enough to stop within the tolerance.
        v = min(v, max(c.min_speed, math.sqrt(2.0 * c.decel * max(0.0, to_goal - 0.5 * c.goal_tolerance))))
        v = max(v, c.min_speed)
        w = v * curvature
        if abs(w) > c.max_angular:
            w = math.copysign(c.max_angular, w)
            v = abs(w / curvature)
        self._speed = v
        return TrackerCommand(v, w, along, remaining, cross, error, False, False, carrot)
