"""The action and condition library: what a behaviour file can call.

An action or a condition is a plain function declared with a decorator that
states its library name, its named parameters (types, defaults, aliases) and a
one-line doc::

    @action("set_velocity", module="velocity",
            params=[Param("linear", ParamType.NUMBER, 0.0, "forward speed, m/s", aliases=("x",)),
                    Param("angular", ParamType.NUMBER, 0.0, "yaw rate, rad/s")],
            doc="Command a constant body velocity while the state runs.")
    def set_velocity(ctx, linear, angular): ...

The decorator only attaches the declaration to the function; a
:class:`Library` collects declared functions from Python modules (the
built-in ones, or a user's plugin file). Nothing is registered globally.

Actions run in the controller's tick and must not block: work that takes
time is requested from a module, and a condition reports when it is done.
Conditions are level-based questions about the world now (reading one never
clears it). Both receive a :class:`CallContext` first and their parameters,
already typed and validated, as keywords.
"""

from __future__ import annotations

import inspect
import types
import unicodedata
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from ..runtime.params import Param, ParamSet, ParamType, did_you_mean

Kind = Literal["action", "condition"]
_ATTR = "__robomagellan_call__"
_VAR_ATTR = "__robomagellan_variable__"


class CallContext(Protocol):
    """What an action or condition sees of the running system."""

    @property
    def runtime(self) -> Any: ...  # the Runtime: .bus, .clock, .module(name)

    @property
    def world(self) -> Any: ...  # the WorldModel: named variables, timers, counters

    def module(self, name: str) -> Any:
        """The running module ``name``; raises ModuleNotRunning with a clear message."""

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


@dataclass(frozen=True)
class CallSpec:
    """A declared action or condition."""

    name: str
    kind: Kind
    params: ParamSet
    doc: str
    func: Callable[..., Any]
    #: the module it drives (None for the controller's own), for docs and diagnostics
    module: str | None = None
    origin: str = "robomagellan"
    #: types some parameters from the others (``compare``'s arg1Type); see :class:`ValueKind`
    refine: Refine | None = None

    def signature(self) -> str:
        parts = []
        for p in self.params:
            names = "/".join(p.names)
            default = "" if p.required else f" = {_show(p.default)}"
            parts.append(f"{names}: {p.describe_type()}{default}")
        return f"{self.name}({', '.join(parts)})"


@dataclass(frozen=True)
class VariableSpec:
    """A world-model variable a module provides (``pose.x``, ``us3``, ...).

    ``read(runtime)`` returns its current value, or None when not available
    yet. Declaring it lets ``check`` accept its name as a parameter value.
    """

    name: str
    type: ParamType
    doc: str
    read: Callable[[Any], Any]
    module: str | None = None


def _show(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    return str(value)


def _declare(kind: Kind, name: str | None, params: Sequence[Param], doc: str | None, module: str | None,
             refine: Refine | None = None):
    def decorate(func: Callable[..., Any]) -> Callable[..., Any]:
        text = doc if doc is not None else (func.__doc__ or "").strip().splitlines()[0:1]
        if isinstance(text, list):
            text = text[0] if text else ""
        spec = CallSpec(unicodedata.normalize("NFC", name or func.__name__), kind, ParamSet(tuple(params)), text, func, module,
                        getattr(func, "__module__", "robomagellan") or "robomagellan", refine)
        setattr(func, _ATTR, spec)
        return func

    return decorate


def action(name: str | None = None, *, params: Sequence[Param] = (), doc: str | None = None,
           module: str | None = None, refine: Refine | None = None):
    """Declare an action: ``func(ctx, **params) -> None``."""
    return _declare("action", name, params, doc, module, refine)


def condition(name: str | None = None, *, params: Sequence[Param] = (), doc: str | None = None,
              module: str | None = None, refine: Refine | None = None):
    """Declare a condition: ``func(ctx, **params) -> bool``."""
    return _declare("condition", name, params, doc, module, refine)


def variable(name: str, type_: ParamType, doc: str, module: str | None = None):
    """Declare a world-model variable read by ``func(runtime) -> value | None``."""

    def decorate(func: Callable[[Any], Any]) -> Callable[[Any], Any]:
        existing = getattr(func, _VAR_ATTR, None)
        if existing is not None:
            # one reader per variable: a second name on the same function would replace the first
            raise LibraryError(f"{func.__qualname__} already reads variable '{existing.name}'; "
                               f"give '{name}' its own function")
        setattr(func, _VAR_ATTR, VariableSpec(unicodedata.normalize("NFC", name), type_, doc, func, module))
        return func

    return decorate


def _declared(obj: Any, attr: str) -> Any:
    """What a decorator attached to ``obj`` as ``attr``, read without running the object's own code: a
    plugin's object may have a ``__getattr__`` that raises or answers anything (a mock), or a metaclass
    that does; the decorators set a plain attribute, and nothing else counts."""
    try:
        return inspect.getattr_static(obj, attr, None)
    except Exception:  # noqa: BLE001 - an object that cannot even be looked at statically is no declaration
        return None


class LibraryError(ValueError):
    """Two declarations with the same name, or a bad declaration."""


class Library:
    """The actions, conditions and variables available to behaviour files."""

    def __init__(self) -> None:
        self._calls: dict[str, CallSpec] = {}
        self._variables: dict[str, VariableSpec] = {}

    def add(self, spec: CallSpec) -> None:
        existing = self._calls.get(spec.name)
        if existing is not None and existing.func is not spec.func:
            raise LibraryError(
                f"{spec.kind} '{spec.name}' from {spec.origin} is already declared by {existing.origin}"
            )
        self._calls[spec.name] = spec

    def add_variable(self, spec: VariableSpec) -> None:
        existing = self._variables.get(spec.name)
        if existing is not None and existing.read is not spec.read:
            raise LibraryError(f"world-model variable '{spec.name}' is declared twice")
        self._variables[spec.name] = spec

    def add_from(self, source: types.ModuleType | Iterable[Any]) -> int:
        """Collect every declared action, condition and variable in ``source``."""
        items = vars(source).values() if isinstance(source, types.ModuleType) else source
        count = 0
        for obj in list(items):
            spec = _declared(obj, _ATTR)
            if isinstance(spec, CallSpec):
                self.add(spec)
                count += 1
            var = _declared(obj, _VAR_ATTR)
            if isinstance(var, VariableSpec):
                self.add_variable(var)
                count += 1
        return count

    def get(self, name: str) -> CallSpec | None:
        return self._calls.get(name)

    def variable(self, name: str) -> VariableSpec | None:
        return self._variables.get(name)

    def actions(self) -> list[CallSpec]:
        return sorted((s for s in self._calls.values() if s.kind == "action"), key=lambda s: s.name)

    def conditions(self) -> list[CallSpec]:
        return sorted((s for s in self._calls.values() if s.kind == "condition"), key=lambda s: s.name)

    def variables(self) -> list[VariableSpec]:
        return sorted(self._variables.values(), key=lambda v: v.name)

    def names(self, kind: Kind | None = None) -> list[str]:
        return [s.name for s in self._calls.values() if kind is None or s.kind == kind]

    def suggest(self, name: str, kind: Kind | None = None) -> str:
        return did_you_mean(name, self.names(kind))
