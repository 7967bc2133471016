"""Counting a run's routes: a route to a new goal, or a replan to the same one.

The planner publishes every route on ``/route``; whoever reports on a run
(the run's report, the viewer's events) counts them the same way, here.
"""

from __future__ import annotations

import math

from ...runtime.messages import Path as PathMsg


class RouteCounter:
    """Counts the routes published and the goals they went to (a new goal = a new end point)."""

    def __init__(self, new_goal_distance: float = 2.0) -> None:
        self.routes = 0
        self.goals = 0
        self._end: tuple[float, float] | None = None
        self._distance = new_goal_distance

    def __call__(self, route: PathMsg) -> bool:
        """Count a route; True if it goes to a new goal (False: a replan, or no route at all)."""
        if not route.poses:
            return False
        self.routes += 1
        end = (route.poses[-1].x, route.poses[-1].y)
        new_goal = self._end is None or math.dist(end, self._end) > self._distance
        if new_goal:
            self.goals += 1
        self._end = end
        return new_goal
