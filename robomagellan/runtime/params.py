"""Declared, typed parameters: one vocabulary for modules and for the library.

A module's ``configure(**params)`` and a behaviour file's ``action(name: value)``
are checked against the same declarations, so a wrong name or type gets the
same clear message wherever it comes from.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any


class ParamType(str, Enum):
    """What a parameter's value is. The behaviour language types raw text by it."""

    NUMBER = "number"  # a float (an integer is accepted); or a world-model variable
    INTEGER = "integer"  # an int; or a world-model variable
    BOOLEAN = "boolean"  # true/false; or a world-model variable
    TEXT = "text"  # free text, quoted or not
    STATE = "state"  # a declared state, or last_state / terminate
    NAME = "name"  # an identifier you choose (a timer, a counter, a variable to create)
    VARIABLE = "variable"  # the name of an existing world-model variable
    CHOICE = "choice"  # one of ``choices``


#: the longest a module that stops the robot on a stale input may be configured to wait (s): a
#: parameter file can tune the robot's safety stops, never switch them off
STALE_LIMIT = 2.0


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()


class ParameterError(ValueError):
    """A parameter is unknown, missing, or of the wrong type."""


class ParameterOrderError(ParameterError):
    """Two parameters out of their order (``ParamSet.ordered``); ``high`` is the one that should be larger."""

    def __init__(self, message: str, high: str) -> None:
        super().__init__(message)
        self.high = high


@dataclass(frozen=True, slots=True)
class Param:
    """One declared parameter."""

    name: str
    type: ParamType
    default: Any = REQUIRED
    doc: str = ""
    aliases: tuple[str, ...] = ()
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name, *self.aliases)

    def describe_type(self) -> str:
        if self.type is ParamType.CHOICE:
            return "one of " + "|".join(self.choices)
        return self.type.value

    def validate(self, value: Any, owner: str) -> Any:
        """Check a Python value against this declaration; return it normalised."""
        t = self.type
        where = f"{owner}: parameter '{self.name}'"
        if t is ParamType.NUMBER:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{where} expects a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f"{where} must be finite, got {value!r}")
        elif t is ParamType.INTEGER:
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    value = int(value)
                else:
                    raise ParameterError(f"{where} expects an integer, got {value!r}")
        elif t is ParamType.BOOLEAN:
            if not isinstance(value, bool):
                raise ParameterError(f"{where} expects true or false, got {value!r}")
        elif t is ParamType.CHOICE:
            if value not in self.choices:
                raise ParameterError(f"{where} must be one of {', '.join(self.choices)}; got {value!r}")
        elif not isinstance(value, str):
            raise ParameterError(f"{where} expects {t.value}, got {value!r}")
        if self.minimum is not None and value < self.minimum:
            raise ParameterError(f"{where} must be >= {self.minimum}, got {value!r}")
        if self.maximum is not None and value > self.maximum:
            raise ParameterError(f"{where} must be <= {self.maximum}, got {value!r}")
        return value


def closest(name: str, candidates: Iterable[str]) -> str | None:
    """The candidate most like ``name`` (for "did you mean ...?"), or None."""
    matches = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return matches[0] if matches else None


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` or an empty string."""
    best = closest(name, candidates)
    return f"; did you mean '{best}'?" if best else ""


@dataclass(frozen=True, slots=True)
class ParamSet:
    """An ordered set of declarations with alias lookup.

    ``ordered`` holds the cross-field rules: each ``(low, high)`` pair of
    parameter names must keep ``low <= high`` (``min_speed`` and
    ``max_speed``). Each value alone may be within its range and the pair
    still make no sense; such a pair is refused where it is given, not
    quietly swapped or clipped by the code that reads it.
    """

    params: tuple[Param, ...] = ()
    ordered: tuple[tuple[str, str], ...] = ()
    _by_name: Mapping[str, Param] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        table: dict[str, Param] = {}
        for p in self.params:
            for n in p.names:
                if n in table:
                    raise ValueError(f"parameter name {n!r} is declared twice")
                table[n] = p
        for pair in self.ordered:
            missing = [n for n in pair if n not in table]
            if missing:
                raise ValueError(f"an ordered pair names undeclared parameters: {missing}")
        object.__setattr__(self, "_by_name", table)

    def __iter__(self):
        return iter(self.params)

    def __len__(self) -> int:
        return len(self.params)

    def lookup(self, name: str) -> Param | None:
        return self._by_name.get(name)

    def all_names(self) -> list[str]:
        return list(self._by_name)

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.params if not p.required}

    def bind(self, values: Mapping[str, Any], owner: str, *, partial: bool = False) -> dict[str, Any]:
        """Validate keyword values (aliases allowed); fill defaults unless ``partial``."""
        bound: dict[str, Any] = {}
        for key, value in values.items():
            p = self.lookup(key)
            if p is None:
                raise ParameterError(
                    f"{owner}: unknown parameter '{key}'" + did_you_mean(key, self.all_names())
                    + (f" (parameters: {', '.join(q.name for q in self.params)})" if self.params
                       else " (it takes none)")
                )
            if p.name in bound:
                raise ParameterError(f"{owner}: parameter '{p.name}' given twice")
            bound[p.name] = p.validate(value, owner)
        if not partial:
            for p in self.params:
                if p.name not in bound:
                    if p.required:
                        raise ParameterError(f"{owner}: missing parameter '{p.name}' ({p.describe_type()})")
                    bound[p.name] = p.default
            self.check_order(bound, owner)
        return bound

    def check_order(self, values: Mapping[str, Any], owner: str) -> None:
        """Raise ``ParameterError`` for the first ``(low, high)`` pair both in ``values`` with ``low > high``."""
        for low, high in self.ordered:
            if low in values and high in values and values[low] > values[high]:
                raise ParameterOrderError(f"{owner}: parameter '{low}' ({values[low]:g}) must be at most "
                                          f"'{high}' ({values[high]:g})", high)
