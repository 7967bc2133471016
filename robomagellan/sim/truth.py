"""The simulated world's ground truth: what really happened, for tests, the report and the viewer only.

No module of the robot may read it; the run hands it (as the executive
level's ``GroundTruth``) to the report, the viewer and the progress line.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from ..runtime.messages import Pose2D
from .camera import FrameTruth
from .course import Course
from .world import Contact, World

#: from the start pose: the robot has started its run
_MOVED, _TURNED = 0.05, math.radians(5.0)


@dataclass
class GroundTruth:
    """What really happened in the simulated world of a course."""

    world: World
    course: Course
    #: (time, x, y, theta) in the world (map) frame, sampled for the report
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    #: the last camera frames' truth (what was in view), newest last
    frames: deque = field(default_factory=lambda: deque(maxlen=64))
    #: when the green (start) button was pressed, in order
    green_presses: list[float] = field(default_factory=list)

    def start_time(self) -> float:
        """When the run's clock started: the green (start) button's first press, as at the competition.

        The robot may stand at the start line before that (its GPS fixing, the
        origin being set); a behaviour that does not wait for the button gets
        no free time: the clock starts when the robot first moves (5 cm) or
        turns (5 degrees), if earlier.
        Neither: 0, the simulation's start.
        """
        pressed = self.green_presses[0] if self.green_presses else math.inf
        moved = math.inf
        if self.trajectory:
            _, x0, y0, th0 = self.trajectory[0]
            moved = next((t for t, x, y, th in self.trajectory
                          if math.hypot(x - x0, y - y0) > _MOVED or abs(math.remainder(th - th0, math.tau)) > _TURNED),
                         math.inf)
        start = min(pressed, moved)
        return 0.0 if start == math.inf else start

    def pose(self) -> Pose2D:
        """True pose of the robot in the world (map) frame."""
        x, y, th = self.world.pose()
        return Pose2D(x=x, y=y, theta=th)

    def lat_lon(self) -> tuple[float, float]:
        x, y, _ = self.world.pose()
        lat, lon = self.course.site.to_lat_lon(x, y)
        return float(lat), float(lon)

    @property
    def contacts(self) -> list[Contact]:
        return list(self.world.contacts)

    @property
    def collisions(self) -> list[Contact]:
        """Contacts with anything but a cone."""
        return [c for c in self.world.contacts if c.is_collision]

    @property
    def distance(self) -> float:
        """Distance driven (m) along the true path."""
        return self.world.distance

    def cone_states(self) -> list[dict[str, Any]]:
        out = []
        for c in self.world.cones:
            x, y = c.position
            out.append({"name": c.name, "final": c.spec.final, "bonus": c.spec.bonus, "x": x, "y": y,
                        "touched_at": c.touched_at, "touched_by": c.touched_by,
                        "moved": round(c.max_displacement, 3), "was_moved": c.moved,
                        "knocked_over": c.knocked_over})
        return out

    def frame_at(self, stamp: float) -> FrameTruth | None:
        """The truth of the frame with that stamp (recent frames only)."""
        for f in reversed(self.frames):
            if abs(f.stamp - stamp) < 1e-9:
                return f
        return None
