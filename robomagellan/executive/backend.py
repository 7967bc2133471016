"""What an executive level offers to a run: the one choice made at start-up, as a typed protocol.

``run`` without ``--hardware`` installs a simulated executive level, with it
the serial boards (a replay of a recording is a third); the upper levels
cannot tell them apart because all publish the topics of
:mod:`robomagellan.executive.topics`. A backend also tells the run, typed
and without probing, everything the run needs from it: whether it keeps
simulated time, which robot it drives (the upper levels take its footprint
and sensors from it), whether it gives camera frames, the course's name and
what it announces to the teams (cone coordinates, as world-model
variables), the site's map, and what only a simulator knows - the ground
truth, for the report, the viewer and the progress line, never for a module.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from ..geo.costmap import CostMap
from ..robot import RobotProfile
from ..runtime import Runtime
from ..runtime.messages import Pose2D


@dataclass(frozen=True)
class SiteMap:
    """The site's map: its ``map.yaml`` (None: no map), and the map itself if the backend has read it already.

    The planner and the viewer use ``costmap`` rather than reading and
    decoding the file again (~15 ms each); it is shared: copy it to change it.
    """

    path: Path | None = None
    costmap: CostMap | None = None

    def already_read(self, path: str | Path) -> CostMap | None:
        """The map the backend has read when ``path`` is its file (shared: copy it to change it), else None:
        a module given another map reads that one itself."""
        known = self.costmap
        if known is not None and known.source is not None and Path(known.source).resolve() == Path(path).resolve():
            return known
        return None


class Contact(Protocol):
    """A touch of the true robot: a cone's or a collision, when and where (ground truth)."""

    @property
    def time(self) -> float: ...

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...

    @property
    def what(self) -> str: ...  # "cone:<name>", "building", "person:<name>" ...

    @property
    def part(self) -> str: ...  # the robot's part that touched (bumper, side ...)

    @property
    def speed(self) -> float: ...

    @property
    def is_collision(self) -> bool: ...  # anything but a cone


class GroundTruth(Protocol):
    """What really happens in a simulated world: for tests, the report, the viewer and the progress line only."""

    def pose(self) -> Pose2D:
        """The robot's true pose in the map's own frame."""

    def lat_lon(self) -> tuple[float, float]:
        """The robot's true position, WGS84 degrees."""

    @property
    def contacts(self) -> Sequence[Contact]: ...

    def cone_states(self) -> list[dict[str, Any]]:
        """Each cone: name, final, bonus, x, y, touched_at, touched_by, moved, was_moved, knocked_over."""


class Backend(Protocol):
    """An executive level: the simulator, the kinematic stand-in, the real boards (or a replay)."""

    #: short name for logs and reports ("sim", "kinematic", "hardware")
    name: str
    #: True: the run keeps simulated time (a virtual-time loop); False: the wall clock (the boards keep real time)
    simulated: bool
    #: the robot driven: the upper levels take its footprint, sensor mounts and readings' timeouts from it;
    #: None for a bare stand-in that describes no robot (the modules keep their own defaults, Bruce's)
    robot: RobotProfile | None
    #: whether ``/camera/image`` is published (the viewer lays out a camera view)
    camera: bool
    #: the course's name (``site/course``), None without a course
    course_name: str | None
    #: the course's ``world.yaml`` (a recording keeps it), None without a course file
    course_file: Path | None

    def install(self, runtime: Runtime) -> None:
        """Add the executive modules and tasks to ``runtime`` (before it runs)."""

    def course_variables(self) -> dict[str, Any]:
        """World-model variables the course announces (e.g. ``final.latitude``)."""

    def site(self) -> SiteMap:
        """The site's map for the planner and the viewer."""

    def ground_truth(self) -> GroundTruth | None:
        """What only a simulator knows (None on the robot)."""

    def summary(self) -> dict[str, Any]:
        """Figures for the run report: ground truth where there is any (true distance, collisions, ...)."""
