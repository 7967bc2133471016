"""The progress of a running run: one self-updating line on a terminal, plain lines in a log.

On a terminal the line shows the simulation time, the real-time factor,
the state machine's state and the distance to the current goal, redrawn a
few times per wall-clock second. Anywhere else (a CI log, a pipe) it is a
plain line every ``every`` simulated seconds, so a log stays readable.

It only reads: it hangs on a bus listener of ``/cmd_vel`` (sent at a fixed
rate whatever the behaviour does), starts no task and sets no timer, so a
run with it is the same run as one without. The wall clock it reads
decides only when the line is redrawn.

Other output of the run (diagnostics, ``print``) goes through
:meth:`ProgressLine.write`, which clears the line first and redraws it
after, so the two never end up on one line.
"""

from __future__ import annotations

import io
import math
import shutil
import time
from collections import deque
from collections.abc import Callable
from typing import TextIO

from ..executive import topics
from ..executive.backend import GroundTruth
from ..functional.planner.module import PlannerModule
from ..geo.geodesy import GeodesyError, LocalFrame, geodesic_distance
from ..runtime import Runtime
from ..runtime.messages import NavSatFix, Odometry, Twist

#: ANSI: erase from the cursor to the end of the line
_ERASE = "\x1b[K"


def goal_distance(runtime: Runtime, truth: GroundTruth | None = None) -> float | None:
    """Metres from the robot to its current goal, or None when that is not known.

    The goal is the planner's (a GPS point) if there is a planner with a
    goal, else, on the simulator, the nearest cone not touched yet. The
    robot is where the ground ``truth`` puts it if there is any, else where
    it believes it is (the real robot).
    """
    goal = runtime.module(PlannerModule).goal if runtime.has_module(PlannerModule) else None
    if goal is not None:
        here = _robot_lat_lon(runtime, truth)
        return None if here is None else geodesic_distance(here[0], here[1], goal[0], goal[1])
    if truth is None:
        return None
    pose = truth.pose()
    cones = [c for c in truth.cone_states() if c["touched_at"] is None]
    return min((math.hypot(c["x"] - pose.x, c["y"] - pose.y) for c in cones), default=None)


def _robot_lat_lon(runtime: Runtime, truth: GroundTruth | None) -> tuple[float, float] | None:
    if truth is not None:
        return truth.lat_lon()
    latest_estimate, latest_origin = runtime.bus.latest(topics.ODOM_FILTERED), runtime.bus.latest(topics.ORIGIN)
    if latest_estimate is None or latest_origin is None or latest_estimate.message.frame_id != "map":
        return None
    estimate: Odometry = latest_estimate.message
    origin: NavSatFix = latest_origin.message
    try:
        lat, lon = LocalFrame(origin.latitude, origin.longitude).to_lat_lon(estimate.pose.x, estimate.pose.y)
    except GeodesyError:
        return None
    return float(lat), float(lon)


class ProgressLine(io.TextIOBase):
    """Shows how a run is going on ``out`` (a text stream; the run's stderr).

    ``terminal`` chooses the self-updating line (redrawn every ``refresh``
    wall-clock seconds) or plain lines (every ``every`` simulated seconds).
    Write the run's other output through this object.
    """

    def __init__(self, runtime: Runtime, state: Callable[[], str], out: TextIO, *, terminal: bool,
                 truth: GroundTruth | None = None, refresh: float = 0.25, every: float = 10.0,
                 wall_clock: Callable[[], float] = time.perf_counter) -> None:
        """``truth``: the backend's ground truth, if it has any (the goal's distance is then the true one)."""
        super().__init__()
        self.runtime = runtime
        self.truth = truth
        self.state = state
        self.out = out
        self.terminal = terminal
        self.refresh = refresh
        self.every = every
        self.wall_clock = wall_clock
        #: (sim, wall) at the last few draws: the real-time factor is over them (about 2 s of wall clock on a
        #: terminal, since the previous line in a log), so it says how fast the run goes now
        self._marks: deque[tuple[float, float]] = deque(maxlen=9 if terminal else 2)
        self._next_draw = -math.inf  # wall clock (terminal) or sim time (plain lines)
        self._shown = ""
        self._unlisten: Callable[[], None] | None = None
        self.lines = 0

    def install(self) -> None:
        self._unlisten = self.runtime.bus.listen(topics.CMD_VEL, Twist, self._on_tick)

    # What the line says --------------------------------------------------------------

    def status(self, sim_time: float, wall: float) -> str:
        """``t 12.3 s | 41x real time | state seguir_cone | goal 3.2 m`` (goal left out when unknown)."""
        parts = [f"t {sim_time:6.1f} s"]
        self._marks.append((sim_time, wall))
        (sim0, wall0), (sim1, wall1) = self._marks[0], self._marks[-1]
        if wall1 > wall0:
            rtf = (sim1 - sim0) / (wall1 - wall0)
            parts.append(f"{rtf:.0f}x real time" if rtf >= 10 else f"{rtf:.1f}x real time")
        parts.append(f"state {self.state()}")
        distance = goal_distance(self.runtime, self.truth)
        if distance is not None:
            parts.append(f"goal {distance:.1f} m")
        return " | ".join(parts)

    # Drawing ------------------------------------------------------------------------------

    def _on_tick(self, msg: Twist) -> None:
        wall = self.wall_clock()
        if self.terminal:
            if wall >= self._next_draw:
                self._next_draw = wall + self.refresh
                self._draw(self.status(msg.stamp, wall))
        elif msg.stamp >= self._next_draw:
            if self._next_draw > -math.inf:
                self.out.write(f"[{msg.stamp:8.2f} s] progress: {self.status(msg.stamp, wall)}\n")
                self.out.flush()
                self.lines += 1
            else:  # the start: nothing to say yet, but the rate is measured from here
                self._marks.append((msg.stamp, wall))
            self._next_draw = (math.floor(msg.stamp / self.every + 1e-9) + 1) * self.every

    def _draw(self, text: str) -> None:
        width = max(20, shutil.get_terminal_size((100, 24)).columns - 1)
        self._shown = text[:width]
        self.out.write(f"\r{self._shown}{_ERASE}")
        self.out.flush()
        self.lines += 1

    def _clear(self) -> None:
        if self._shown:
            self.out.write(f"\r{_ERASE}")

    # A text stream for the run's other output ---------------------------------------------------

    def write(self, text: str) -> int:
        """Write ``text`` above the progress line (which is redrawn after it)."""
        if not self.terminal:
            return self.out.write(text)
        shown = self._shown
        self._clear()
        self.out.write(text)
        if shown and text.endswith("\n"):
            self.out.write(f"\r{shown}{_ERASE}")
        self.out.flush()
        return len(text)

    def flush(self) -> None:
        self.out.flush()

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        return self.terminal

    def close(self) -> None:
        """Stop listening and leave no progress line behind (the summary follows)."""
        if self._unlisten is not None:
            self._unlisten()
            self._unlisten = None
        if self.terminal:
            self._clear()
            self._shown = ""
            self.out.flush()
        super().close()
