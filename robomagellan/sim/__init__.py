"""The simulated robot: a pymunk world standing in for the hardware (the executive level).

``SimBackend(course, robot)`` builds the world of a course (its site's cost
map, cones, unmapped obstacles, people), the robot of a profile
(:mod:`robomagellan.robot`), and its sensors, and publishes exactly the
executive topics the real boards do.
"""

from typing import TYPE_CHECKING, Any

from .course import DEFAULT_COURSE, MAPS_ROOT, Course, list_courses, load_course, resolve_course

if TYPE_CHECKING:
    from .backend import GroundTruth, SimBackend

#: names of the simulator proper (pymunk, the camera's OpenCV), imported when first used: what reads
#: only the courses (``check``, ``--help``) does not wait for them
_BACKEND_NAMES = frozenset({"GroundTruth", "SimBackend"})


def __getattr__(name: str) -> Any:
    if name in _BACKEND_NAMES:
        from . import backend

        return getattr(backend, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["DEFAULT_COURSE", "MAPS_ROOT", "Course", "GroundTruth", "SimBackend", "list_courses", "load_course",
           "resolve_course"]
