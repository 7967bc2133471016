"""A short history of stamped poses, to ask "where was the robot when this frame was taken?".

A camera detection arrives tens of milliseconds after its frame; turning at
1 rad/s, the robot has turned 3 degrees by then. Placing the detection with
the pose at the frame's time (interpolated) removes that error.
"""

from __future__ import annotations

import math
from collections import deque

from ..runtime.messages import Pose2D


class PoseHistory:
    """Stamped poses kept for ``horizon`` seconds; ``at(stamp)`` interpolates between them.

    ``tolerance`` is how far outside the kept span a stamp may be and still
    get the nearest pose (beyond it, ``at`` returns None).
    """

    def __init__(self, horizon: float = 3.0, tolerance: float = 0.25) -> None:
        self.horizon = horizon
        self.tolerance = tolerance
        self._stamps: deque[float] = deque()
        self._poses: deque[Pose2D] = deque()

    def __len__(self) -> int:
        return len(self._poses)

    def clear(self) -> None:
        self._stamps.clear()
        self._poses.clear()

    def add(self, stamp: float, pose: Pose2D) -> None:
        """Append a pose (stamps must not go backwards; an older one is ignored)."""
        if self._stamps and stamp < self._stamps[-1]:
            return
        self._stamps.append(stamp)
        self._poses.append(pose)
        while self._stamps and self._stamps[0] < stamp - self.horizon:
            self._stamps.popleft()
            self._poses.popleft()

    @property
    def latest(self) -> Pose2D | None:
        return self._poses[-1] if self._poses else None

    def at(self, stamp: float) -> Pose2D | None:
        """The pose at ``stamp`` (linear in position, shortest way in heading), or None."""
        stamps, poses = self._stamps, self._poses
        if not stamps:
            return None
        if stamp <= stamps[0]:
            return poses[0] if stamps[0] - stamp <= self.tolerance else None
        if stamp >= stamps[-1]:
            return poses[-1] if stamp - stamps[-1] <= self.tolerance else None
        # newest first: the stamps asked about are usually recent
        for k in range(len(stamps) - 1, 0, -1):
            t0, t1 = stamps[k - 1], stamps[k]
            if t0 <= stamp <= t1:
                a, b = poses[k - 1], poses[k]
                t = 0.0 if t1 <= t0 else (stamp - t0) / (t1 - t0)
                theta = math.remainder(a.theta + t * math.remainder(b.theta - a.theta, math.tau), math.tau)
                return Pose2D(x=a.x + t * (b.x - a.x), y=a.y + t * (b.y - a.y), theta=theta)
        return poses[-1]  # unreachable: the stamps are sorted
