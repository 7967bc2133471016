"""Module parameters from a YAML file (``run --params FILE.yaml``): tuning without code.

A team tunes its robot the way it reprograms it, in a text file: the cruise
speed, the approach's speed, the planner's margin, the vision's thresholds.
The file maps a module's name to its parameters::

    trajectory:
      max_speed: 1.2        # m/s
      goal_tolerance: 0.3
    approach:
      max_speed: 0.9

Every name and value is checked against the module's declarations
(:class:`robomagellan.runtime.params.Param`: type, limits) before the run
starts, and a mistake is one line naming the file, the line and the field.
Values given here win over those the robot profile gives (its size, its
sensor mounts): the file is the team's last word. ``python -m robomagellan
library`` lists every module's parameters.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..fileio import YamlDoc, read_yaml
from .module import Module
from .params import ParameterError, ParameterOrderError, ParamSet, did_you_mean


def read_parameter_file(path: str | Path, modules: Sequence[type[Module]]) -> dict[str, dict[str, Any]]:
    """``{module name: {parameter: value}}`` from ``path``, every value checked against ``modules``.

    Raises :class:`robomagellan.fileio.ConfigError` for anything wrong.
    """
    doc = read_yaml(path, "parameter file")
    out: dict[str, dict[str, Any]] = {}
    for module_name, values in doc.data.items():
        module_name = str(module_name)
        module = module_named(doc, module_name, modules)
        if values is None:  # a module named with nothing under it: nothing to change
            continue
        if not isinstance(values, Mapping):
            raise doc.error(module_name, f"expected the module's parameters as 'name: value' lines, got {values!r}")
        declared = ParamSet(tuple(module.PARAMETERS), tuple(module.PARAMETER_ORDER))
        owner = f"module {module_name}"
        bound: dict[str, Any] = {}
        for key, value in values.items():
            try:
                bound.update(declared.bind({str(key): value}, owner, partial=True))
            except ParameterError as exc:
                raise doc.error(f"{module_name}.{key}", str(exc).removeprefix(f"{owner}: ")) from None
        try:  # a pair both given here is refused at its line (one with a default or the profile's: when made)
            declared.check_order(bound, owner)
        except ParameterOrderError as exc:
            raise doc.error(f"{module_name}.{exc.high}", str(exc).removeprefix(f"{owner}: ")) from None
        out[module_name] = bound
    return out


def module_named(doc: YamlDoc, name: str, modules: Sequence[type[Module]]) -> type[Module]:
    """The module a file's top-level key names (raises ConfigError with did-you-mean)."""
    by_name = {m.name: m for m in modules}
    if name not in by_name:
        raise doc.error(name, f"no module of that name{did_you_mean(name, by_name)} (modules: "
                              f"{', '.join(sorted(by_name))})")
    return by_name[name]


def merged(profile: Mapping[str, Mapping[str, Any]], user: Mapping[str, Mapping[str, Any]]) -> dict[str, dict]:
    """Per-module parameters: the robot profile's, with the user's file over them."""
    return {name: {**profile.get(name, {}), **user.get(name, {})} for name in {*profile, *user}}


__all__ = ["merged", "module_named", "read_parameter_file"]
