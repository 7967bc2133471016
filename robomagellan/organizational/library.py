"""The library: the actions, conditions and world-model variables a behaviour file can use.

They are declared where they belong - the controller's own in
:mod:`.builtins`, a module's next to the module - with the decorators of
:mod:`robomagellan.declarations`; a :class:`Library` collects the declared
functions of Python modules (the built-in ones, or a user's plugin file).
Nothing is registered globally.
"""

from __future__ import annotations

import types
from collections.abc import Iterable
from typing import Any

from ..declarations import CallSpec, Kind, LibraryError, VariableSpec, declared_call, declared_variable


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
            spec = declared_call(obj)
            if spec is not None:
                self.add(spec)
                count += 1
            var = declared_variable(obj)
            if var is not None:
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
