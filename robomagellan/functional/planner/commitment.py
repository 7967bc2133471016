"""Keeping to the route the robot is on: a replan switches only to a clearly better route.

Each replan is a new search, and two routes through different gaps (or
either side of a building) can come out within metres of each other: a
robot that takes whichever the latest search found turns back and forth
between them - in a corridor, a metre from its end, until the time runs
out. So a new route replaces the current one only when the current one is
no longer free (an obstacle the sonars found stands on it; checked on the
C-space the new route was planned on, temporary obstacles included), or
when the new one is clearly shorter (by ``gain`` of the current one's
remaining length, at least ``min_gain`` metres). Otherwise the robot keeps
its current route, as it was - the follower carries on where it is along
it, without a new start that doubles back to it: once committed to a gap or
a corridor, it goes through.

Pure: paths in the map's own frame and a C-space in; the route to follow,
and why, out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .cspace import ConfigurationSpace


@dataclass(frozen=True)
class Commitment:
    """How much better a new route must be to replace the current one."""

    #: shorter by this share of the current route's remaining length ...
    gain: float = 0.1
    #: ... and at least this much (m)
    min_gain: float = 5.0
    #: the robot this far (m) or farther from its current route has left it: take the new one
    max_off: float = 3.0
    #: the ends this far apart (m): a route to another goal
    same_goal: float = 1.0


def remaining(path: np.ndarray, robot: tuple[float, float]) -> tuple[np.ndarray, float]:
    """The rest of ``path`` from the point nearest ``robot`` (that point first), and the robot's distance
    from it."""
    best = (math.inf, 0, np.asarray(robot, float))
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        d = b - a
        length2 = float(d @ d)
        t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, float((np.asarray(robot) - a) @ d) / length2))
        p = a + t * d
        off = math.dist(robot, p)
        if off < best[0]:
            best = (off, k, p)
    off, k, p = best
    return np.vstack([p, path[k + 1:]]), off


def _length(path: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if len(path) > 1 else 0.0


def choose(current: np.ndarray | None, new: np.ndarray, robot: tuple[float, float], cspace: ConfigurationSpace,
           rule: Commitment = Commitment()) -> tuple[np.ndarray, str]:
    """The route to follow (map frame): ``current`` itself when it is kept, with a note saying so, or ``new``
    and ''."""
    if current is None or len(current) < 2 or len(new) < 2:
        return new, ""
    if math.dist(tuple(current[-1]), tuple(new[-1])) > rule.same_goal:
        return new, ""
    rest, off = remaining(current, robot)
    if off > rule.max_off:
        return new, ""
    # the rest must still be free where the new route was planned (the robot's own spot may be in a margin)
    if not all(cspace.segment_free(*rest[k], *rest[k + 1]) for k in range(len(rest) - 1)):
        return new, ""
    left, new_length = off + _length(rest), _length(new)
    if new_length < left - max(rule.min_gain, rule.gain * left):
        return new, ""
    return current, f"kept the current route ({left:.1f} m left; the new one, {new_length:.1f} m, is not clearly shorter)"
