"""The world model: the named, typed variables a behaviour reads and writes.

Three kinds of variables share one namespace:

- *computed* variables, declared by modules with the library's ``@variable``
  (``pose.x``, ``us3``, ``sensor_toque`` ...): read from the bus or a module
  each time they are used;
- *course* variables, announced by the backend (``final.latitude``,
  ``cone1.longitude``, ``map.bottom_left.latitude`` ...): constants of the run;
- *stored* variables, set by actions (``correcao``): whatever was last set.

The controller's timers (runtime-clock seconds) and counters (ints) live
here too. Parameter values that name a variable are resolved every tick
through :meth:`WorldModel.resolver`, built once when a behaviour is loaded.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from ..robot import RobotProfile, default_robot
from ..runtime import Module, Runtime
from ..runtime.params import ParamType, did_you_mean
from .library import Library

M = TypeVar("M", bound=Module)

#: names the backend may announce for a course; accepted by ``check`` before a course is known:
#: ``final.*``, ``start.*``, ``bonus<N>.*``, ``waypoint<N>.*``, ``cone<N>.*``, any cone's
#: ``<name>.latitude`` / ``<name>.longitude``, ``map.bottom_left.*``, ``cone_count``, ``time_limit``
COURSE_VARIABLE = re.compile(r"^(?:(?:final|start|bonus[0-9]+|waypoint[0-9]+|cone[0-9]+)\.[^\W\d]\w*"
                             r"|[^\W\d]\w*\.(?:latitude|longitude)|map\.bottom_left\.(?:latitude|longitude)"
                             r"|cone_count|time_limit)$")


class VariableError(LookupError):
    """A variable is unknown, has no value yet, or holds the wrong type."""


def type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, numbers.Integral):
        return "an integer"
    if isinstance(value, numbers.Real):
        return "a number"
    if isinstance(value, str):
        return "a text"
    return type(value).__name__


def coerce(value: Any, type_: ParamType) -> Any:
    """``value`` as ``type_`` demands it, or raise :class:`VariableError`."""
    kind = type(value)  # fast path for the plain Python types readings come as (every tick)
    if kind is float and type_ is ParamType.NUMBER and math.isfinite(value):
        return value
    if kind is bool and type_ is ParamType.BOOLEAN:
        return value
    if kind is int and type_ is not ParamType.BOOLEAN:
        return float(value) if type_ is ParamType.NUMBER else value
    if type_ is ParamType.NUMBER:
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            f = float(value)
            if math.isfinite(f):
                return f
            raise VariableError(f"holds {f}, not a finite number")
    elif type_ is ParamType.INTEGER:
        if isinstance(value, numbers.Integral) and not isinstance(value, bool):
            return int(value)
        if isinstance(value, numbers.Real) and not isinstance(value, bool) and float(value).is_integer():
            return int(value)
    elif type_ is ParamType.BOOLEAN:
        if isinstance(value, (bool,)) or type(value).__name__ == "bool_":
            return bool(value)
    else:
        return value
    raise VariableError(f"holds {value!r} ({type_name(value)}), not {_article(type_)}")


def _article(type_: ParamType) -> str:
    return {ParamType.NUMBER: "a number", ParamType.INTEGER: "an integer",
            ParamType.BOOLEAN: "a boolean (true/false)"}.get(type_, type_.value)


def is_known_variable(name: str, library: Library) -> bool:
    """True when ``check`` should accept ``name`` as a variable (declared, or a course name)."""
    return library.variable(name) is not None or bool(COURSE_VARIABLE.match(name))


@dataclass(frozen=True)
class _Reading:
    """What a computed variable's reader sees (``declarations.VariableContext``)."""

    runtime: Runtime
    world: WorldModel

    def module(self, kind: type[M]) -> M:
        return self.runtime.module(kind)


class WorldModel:
    """Variables, timers and counters of one run (see the module docstring)."""

    def __init__(self, runtime: Runtime, library: Library, course: Mapping[str, Any] | None = None,
                 robot: RobotProfile | None = None) -> None:
        self.runtime = runtime
        self.library = library
        self.course: dict[str, Any] = dict(course or {})
        #: the robot the behaviour drives: its sensors, and when their readings are stale
        self.robot = default_robot() if robot is None else robot
        self.values: dict[str, Any] = {}
        self.timers: dict[str, float] = {}
        self.counters: dict[str, int] = {}
        self._reading = _Reading(runtime, self)

    # Variables -----------------------------------------------------------------

    def set(self, name: str, value: Any) -> None:
        """Store ``value`` under ``name`` (a stored variable)."""
        self.values[name] = value

    def get(self, name: str) -> Any:
        """The current value of ``name``; raises :class:`VariableError`."""
        return self.resolver(name)()

    def known(self) -> list[str]:
        return sorted({*(v.name for v in self.library.variables()), *self.course, *self.values})

    def resolver(self, name: str) -> Callable[[], Any]:
        """A function returning ``name``'s value now, chosen once (called every tick)."""
        spec = self.library.variable(name)
        if spec is not None:
            read, context = spec.read, self._reading

            def computed() -> Any:
                value = read(context)
                if value is None:
                    raise VariableError(f"variable '{name}' has no value yet")
                return value

            return computed
        if name in self.course:
            value = self.course[name]
            return lambda: value
        values = self.values

        def stored() -> Any:
            try:
                return values[name]
            except KeyError:
                if name in self.course:
                    return self.course[name]
                if COURSE_VARIABLE.match(name):
                    raise VariableError(f"variable '{name}': this course does not announce it") from None
                raise VariableError(f"unknown world-model variable '{name}'"
                                    + did_you_mean(name, self.known())) from None

        return stored

    # Timers and counters -------------------------------------------------------

    def add_timer(self, name: str) -> None:
        """Start timer ``name`` now unless it exists (idempotent, as lines repeat every tick)."""
        if name not in self.timers:
            self.timers[name] = self.runtime.clock.now()

    def reset_timer(self, name: str) -> None:
        self.timers[name] = self.runtime.clock.now()

    def elapsed(self, name: str) -> float | None:
        """Seconds since timer ``name`` started, or None if it does not exist."""
        start = self.timers.get(name)
        return None if start is None else self.runtime.clock.now() - start

    def add_counter(self, name: str) -> None:
        self.counters.setdefault(name, 0)

    def reset_counter(self, name: str) -> None:
        self.counters[name] = 0

    def increment_counter(self, name: str) -> None:
        self.counters[name] = self.counters.get(name, 0) + 1

    def counter(self, name: str) -> int | None:
        return self.counters.get(name)
