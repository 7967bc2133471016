"""A run's rerun recording: where it goes, its timeline, and the entities it holds.

The world is in metres in the map's own frame (``world``: right-handed,
z up, x east and y north on a north-aligned map), as rerun's robotics
examples lay a scene out (``ros_node``, ``nuscenes``): the map as a grid
map placed by its resolution and origin, the robot as a transform (its
pose) with its body, sonar beams and camera as children in its frame, the
robot's local east-north frame (``world/local``) placed on the map by a
transform once localization sets its origin, and the estimate and the route
in that frame. A distance measured in the viewer is in metres, and the data
can be read back and reused as it is.

Time: a simulated run is on ``sim_time`` (seconds of the runtime clock,
as a duration); a run on the robot's wall clock is on ``wall_clock`` (real
timestamps), so the timeline says which it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from .target import ViewerTarget, ViewerTargetError

APPLICATION_ID = "robomagellan"
#: the timeline of a simulated run (the runtime clock's seconds), and of a run on the wall clock
SIM_TIMELINE = "sim_time"
WALL_TIMELINE = "wall_clock"
TIMELINES = (SIM_TIMELINE, WALL_TIMELINE)

#: the entity holding the run's report as JSON (what ``inspect`` reads)
SUMMARY_ENTITY = "run/summary"
#: the same summary as the table ``run`` prints, for reading in the viewer
TABLE_ENTITY = "run/table"
#: a wall-clock run's origin: the Unix time of the runtime clock's zero (``AnyValues``, static)
CLOCK_ENTITY = "run/clock"
LEGEND_ENTITY = "run/legend"
#: the state machine's current state (StateChange), and the event streams: ``inspect`` counts
#: their rows to cross-check the summary (cone touches go to ``events/cone/<cone name>``)
STATE_ENTITY = "fsm/state"
EVENT_TRANSITION = "events/fsm"
EVENT_ROUTE = "events/route"  # a route to a new goal (INFO), or no route (WARN)
EVENT_REPLAN = "events/replan"  # a new route to the same goal
EVENT_CONE = "events/cone"
EVENT_COLLISION = "events/collision"
EVENT_DIAGNOSTIC = "events/diagnostics"
EVENT_BUMPER = "events/bumper"

# The world, in metres. Frames: world (the map's) > robot; world > local (the robot's east-north) > estimate.
WORLD = "world"
MAP = "world/map"
#: where the robot is: the simulator's truth, or on the robot (no truth) its estimate on the map
ROBOT = "world/robot"
ROBOT_BODY = "world/robot/body"
#: a dot of fixed screen size at the robot, so the whole-site view shows where it is
ROBOT_MARKER = "world/robot/marker"
SONAR = "world/robot/sonar"
CAMERA = "world/robot/camera"
CAMERA_IMAGE = "world/robot/camera/image"
DETECTION = "world/robot/camera/detection"
TRAIL = "world/trail"
LOCAL = "world/local"
ESTIMATE = "world/local/estimate"
ESTIMATE_BODY = "world/local/estimate/body"
UNCERTAINTY = "world/local/uncertainty"
ESTIMATE_TRAIL = "world/local/trail"
ROUTE = "world/local/route"
GPS = "world/gps"
CONES = "world/cones"
COLLISIONS = "world/collisions"
TREES = "world/rrt"
#: entities that grow, one row per sample, shown whole up to the time cursor (the blueprint says so)
GROWING = (TRAIL, ESTIMATE_TRAIL, GPS, COLLISIONS)


@dataclass(frozen=True)
class Timeline:
    """The recording's one timeline: runtime seconds as ``sim_time`` durations, or as ``wall_clock`` timestamps."""

    name: str
    #: Unix seconds at the runtime clock's zero (a wall-clock run), None for simulated time
    origin: float | None = None

    @classmethod
    def for_run(cls, simulated: bool, wall_origin: float) -> Timeline:
        return cls(SIM_TIMELINE) if simulated else cls(WALL_TIMELINE, wall_origin)

    @staticmethod
    def name_for(simulated: bool) -> str:
        return SIM_TIMELINE if simulated else WALL_TIMELINE

    def set(self, rec: Any, stamp: float) -> None:
        if self.origin is None:
            rec.set_time(self.name, duration=stamp)
        else:
            rec.set_time(self.name, timestamp=self.origin + stamp)

    def column(self, stamps: list[float]) -> rr.TimeColumn:
        """Runtime seconds as a time column (rounded to the nanosecond, as ``set_time`` does)."""
        nanos = np.round(np.array(stamps) * 1e9).astype(np.int64)
        if self.origin is None:
            return rr.TimeColumn(self.name, duration=nanos.astype("timedelta64[ns]"))
        start = np.int64(round(self.origin * 1e9))
        return rr.TimeColumn(self.name, timestamp=(nanos + start).astype("datetime64[ns]"))


def open_recording(target: ViewerTarget, name: str, default_blueprint: Any = None) -> rr.RecordingStream | None:
    """A rerun RecordingStream going to ``target``, named ``name``; None for ``off``.

    Only the run's own timeline is kept (rerun's ``log_time`` and its call
    counter would offer timelines that mean nothing here).
    """
    if not target.enabled:
        return None
    rec = rr.RecordingStream(APPLICATION_ID)
    rr.set_log_time_enabled(False, recording=rec)
    rr.set_log_tick_enabled(False, recording=rec)
    try:
        if target.kind == "save":
            rec.save(target.where, default_blueprint=default_blueprint)
        elif target.kind == "spawn":
            rec.spawn(default_blueprint=default_blueprint)
        else:
            rec.connect_grpc(target.where, default_blueprint=default_blueprint)
    except (RuntimeError, OSError) as exc:
        raise ViewerTargetError(f"--rerun {target.kind}: {exc}") from None
    rec.send_recording_name(name)
    return rec
