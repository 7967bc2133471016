"""Declaring what a behaviour file can call: actions, conditions, world-model variables and their parameters.

Both levels import this module and nothing else of each other: a functional
module declares the actions that drive it next to itself, the
organizational level collects them (:class:`robomagellan.organizational.library.Library`)
and calls them. An action or a condition is a plain function declared with
a decorator that states its library name, its named parameters (types,
defaults, aliases) and a one-line doc::

    @action("set_velocity", module=VelocityArbiter,
            params=[Param("linear", ParamType.NUMBER, 0.0, "forward speed, m/s", aliases=("x",)),
                    Param("angular", ParamType.NUMBER, 0.0, "yaw rate, rad/s")],
            doc="Command a constant body velocity while the state runs.")
    def set_velocity(ctx, linear, angular):
        ctx.module(VelocityArbiter).request("manual", linear, angular)

The decorator only attaches the declaration to the function; nothing is
registered globally. Actions run in the controller's tick and must not
block: work that takes time is requested from a module, and a condition
reports when it is done. Conditions are level-based questions about the
world now (reading one never clears it). Both receive a :class:`CallContext`
first and their parameters, already typed and validated, as keywords; a
variable's reader receives a :class:`VariableContext`. Either reaches a
module by its class (``ctx.module(PlannerModule)``), typed.
"""

from __future__ import annotations

import inspect
import unicodedata
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol, TypeVar

from .robot import RobotProfile
from .runtime import Module, Runtime
from .runtime.params import Param, ParamSet, ParamType

__all__ = ["CallContext", "CallSpec", "LibraryError", "Param", "ParamType", "ValueKind", "VariableContext",
           "VariableSpec", "World", "action", "condition", "declared_call", "declared_variable", "variable"]

Kind = Literal["action", "condition"]
M = TypeVar("M", bound=Module)
_ATTR = "__robomagellan_call__"
_VAR_ATTR = "__robomagellan_variable__"


class World(Protocol):
    """What a declaration sees of the run's world model: the robot, the course, stored values, timers."""

    @property
    def robot(self) -> RobotProfile: ...  # the robot the behaviour drives (its sensors' timeouts)

    @property
    def course(self) -> Mapping[str, Any]: ...  # what the course announces (final.latitude ...)

    @property
    def values(self) -> dict[str, Any]: ...  # stored variables, by name

    def set(self, name: str, value: Any) -> None: ...

    def get(self, name: str) -> Any: ...

    def add_timer(self, name: str) -> None: ...

    def reset_timer(self, name: str) -> None: ...

    def elapsed(self, name: str) -> float | None: ...

    def add_counter(self, name: str) -> None: ...

    def reset_counter(self, name: str) -> None: ...

    def increment_counter(self, name: str) -> None: ...

    def counter(self, name: str) -> int | None: ...


class VariableContext(Protocol):
    """What a world-model variable's reader sees: the runtime (bus, clock), the world model, the modules."""

    @property
    def runtime(self) -> Runtime: ...

    @property
    def world(self) -> World: ...

    def module(self, kind: type[M]) -> M:
        """The running module of class ``kind``; raises ModuleNotRunning with what is running."""


class CallContext(VariableContext, Protocol):
    """What an action or condition sees of the running system."""

    def change_state(self, target: str) -> None:
        """Request a transition (the first request in a tick wins)."""

    def warn(self, message: str) -> None:
        """Report a run-time problem at the calling line (deduplicated)."""

    def print(self, text: str) -> None:
        """Write a line on the run's log (``print`` and friends)."""

    @property
    def memory(self) -> dict[str, Any]: ...  # private to this call site, kept across ticks

    @property
    def tick(self) -> int: ...  # the controller's tick counter (1 = first tick)


@dataclass(frozen=True)
class ValueKind:
    """How a parameter's raw text is typed, when a call decides it from its other arguments.

    ``source`` says whether the text must be a literal, the name of a
    world-model variable, or may be either (the default for NUMBER, INTEGER
    and BOOLEAN parameters).
    """

    type: ParamType
    source: Literal["literal", "variable", "either"] = "either"
    #: appended to the error when the text does not fit (what to write instead)
    hint: str = ""


#: ``refine(raw texts by parameter name) -> (kinds by parameter name, [(parameter, error)])``
Refine = Callable[[Mapping[str, str]], tuple[Mapping[str, ValueKind], Sequence[tuple[str, str]]]]


def show_value(value: Any) -> str:
    """A parameter's value as a behaviour file writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    return str(value)


@dataclass(frozen=True)
class CallSpec:
    """A declared action or condition."""

    name: str
    kind: Kind
    params: ParamSet
    doc: str
    func: Callable[..., Any]
    #: the name of the module it drives (None for the controller's own), for docs and diagnostics
    module: str | None = None
    origin: str = "robomagellan"
    #: types some parameters from the others (``compare``'s arg1Type); see :class:`ValueKind`
    refine: Refine | None = None

    def signature(self) -> str:
        parts = []
        for p in self.params:
            names = "/".join(p.names)
            default = "" if p.required else f" = {show_value(p.default)}"
            parts.append(f"{names}: {p.describe_type()}{default}")
        return f"{self.name}({', '.join(parts)})"


@dataclass(frozen=True)
class VariableSpec:
    """A world-model variable a module provides (``pose.x``, ``us3``, ...).

    ``read(ctx)`` returns its current value, or None when it has none now
    (not yet, or its reading is stale). Declaring it lets ``check`` accept
    its name as a parameter value.
    """

    name: str
    type: ParamType
    doc: str
    read: Callable[[VariableContext], Any]
    module: str | None = None


class LibraryError(ValueError):
    """Two declarations with the same name, or a bad declaration."""


def _module_name(module: type[Module] | str | None) -> str | None:
    return module if module is None or isinstance(module, str) else module.name


def _declare(kind: Kind, name: str | None, params: Sequence[Param], doc: str | None,
             module: type[Module] | str | None, refine: Refine | None = None):
    def decorate(func: Callable[..., Any]) -> Callable[..., Any]:
        text = doc if doc is not None else (func.__doc__ or "").strip().splitlines()[0:1]
        if isinstance(text, list):
            text = text[0] if text else ""
        spec = CallSpec(unicodedata.normalize("NFC", name or func.__name__), kind, ParamSet(tuple(params)), text,
                        func, _module_name(module),
                        func.__module__ or "robomagellan", refine)
        setattr(func, _ATTR, spec)
        return func

    return decorate


def action(name: str | None = None, *, params: Sequence[Param] = (), doc: str | None = None,
           module: type[Module] | str | None = None, refine: Refine | None = None):
    """Declare an action: ``func(ctx, **params) -> None``; ``module`` is the one it drives (for the docs)."""
    return _declare("action", name, params, doc, module, refine)


def condition(name: str | None = None, *, params: Sequence[Param] = (), doc: str | None = None,
              module: type[Module] | str | None = None, refine: Refine | None = None):
    """Declare a condition: ``func(ctx, **params) -> bool``; ``module`` is the one it asks (for the docs)."""
    return _declare("condition", name, params, doc, module, refine)


def variable(name: str, type_: ParamType, doc: str, module: type[Module] | str | None = None):
    """Declare a world-model variable read by ``func(ctx) -> value | None``."""

    def decorate(func: Callable[[VariableContext], Any]) -> Callable[[VariableContext], Any]:
        existing = declared_variable(func)
        if existing is not None:
            # one reader per variable: a second name on the same function would replace the first
            raise LibraryError(f"{func.__qualname__} already reads variable '{existing.name}'; "
                               f"give '{name}' its own function")
        setattr(func, _VAR_ATTR, VariableSpec(unicodedata.normalize("NFC", name), type_, doc, func,
                                              _module_name(module)))
        return func

    return decorate


def _declared(obj: object, attr: str) -> Any:
    """What a decorator attached to ``obj`` as ``attr``, read without running the object's own code: a
    plugin's object may have a ``__getattr__`` that raises or answers anything (a mock), or a metaclass
    that does; the decorators set a plain attribute, and nothing else counts."""
    try:
        return inspect.getattr_static(obj, attr, None)
    except Exception:  # noqa: BLE001 - an object that cannot even be looked at statically is no declaration
        return None


def declared_call(obj: object) -> CallSpec | None:
    """The action or condition ``obj`` was declared as, if any."""
    spec = _declared(obj, _ATTR)
    return spec if isinstance(spec, CallSpec) else None


def declared_variable(obj: object) -> VariableSpec | None:
    """The world-model variable ``obj`` reads, if it was declared as one."""
    spec = _declared(obj, _VAR_ATTR)
    return spec if isinstance(spec, VariableSpec) else None
