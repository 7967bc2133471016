"""A tune's search space (``tune --space SPACE.yaml``): which module parameters to vary, over what.

The file names module parameters as a ``--params`` file does, with a range
or the values to try instead of one value::

    trajectory:
      max_speed: [0.8, 1.6]                 # a number between 0.8 and 1.6 m/s
      max_accel: {low: 0.4, high: 1.6, log: true}
      lookahead_time: {low: 1.0, high: 2.5, step: 0.25}
    planner:
      iterations: [5000, 40000]             # an integer parameter: whole numbers
    localization:
      use_compass: [true, false]            # a boolean (or a choice parameter): the values to try
    approach:
      touch_speed: {choices: [0.25, 0.35, 0.45]}

Every name is checked against the module's declarations (the same as
``--params``: a misspelt module or parameter gets did-you-mean), and every
bound against the parameter's type and limits, before anything runs; a
mistake is one line with the file, the line and the field. A range must not
be empty (low below high). Parameters that are text or names cannot be
tuned.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..fileio import ConfigError, YamlDoc, read_yaml
from ..runtime.module import Module
from ..runtime.param_file import module_named
from ..runtime.params import Param, ParameterError, ParamSet, ParamType, did_you_mean

#: significant digits a tried number keeps: a parameter file a person reads, values a robot cannot tell apart
DIGITS = 4


@dataclass(frozen=True)
class Dimension:
    """One parameter varied: a number or integer range, or values to choose from."""

    module: str
    parameter: str
    #: "float", "int" or "choice"
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple[Any, ...] = ()

    @property
    def name(self) -> str:
        return f"{self.module}.{self.parameter}"

    def rounded(self, value: Any) -> Any:
        """A drawn number with :data:`DIGITS` significant digits, kept in the range."""
        if self.kind != "float" or self.step is not None:
            return value
        return min(max(float(f"{value:.{DIGITS}g}"), self.low), self.high)  # type: ignore[type-var]

    def describe(self) -> str:
        if self.kind == "choice":
            return f"{self.name} in {{{', '.join(map(str, self.choices))}}}"
        extra = (", log" if self.log else "") + (f", step {self.step:g}" if self.step else "")
        return f"{self.name} in [{self.low:g}, {self.high:g}]{extra}"


@dataclass(frozen=True)
class SearchSpace:
    path: Path
    dimensions: tuple[Dimension, ...]

    def parameters(self, values: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
        """``{module: {parameter: value}}`` (a ``--params`` file's shape) from ``{module.parameter: value}``."""
        out: dict[str, dict[str, Any]] = {}
        for d in self.dimensions:
            out.setdefault(d.module, {})[d.parameter] = values[d.name]
        return out

    def canonical(self) -> str:
        """The space as one line of text (a study remembers what it searched)."""
        return json.dumps([[d.name, d.kind, d.low, d.high, d.log, d.step, list(d.choices)] for d in self.dimensions])


def read_search_space(path: str | Path, modules: Sequence[type[Module]]) -> SearchSpace:
    """The space in ``path``, checked against ``modules``' declarations (raises ConfigError)."""
    doc = read_yaml(path, "search space")
    dimensions = []
    for module_name, entries in doc.data.items():
        module_name = str(module_name)
        module = module_named(doc, module_name, modules)
        if not isinstance(entries, Mapping) or not entries:
            raise doc.error(module_name, "expected the module's parameters with their ranges as 'name: [low, high]' "
                                         f"lines, got {entries!r}")
        declared = ParamSet(tuple(module.PARAMETERS))
        for key, spec in entries.items():
            where = f"{module_name}.{key}"
            param = declared.lookup(str(key))
            if param is None:
                names = [p.name for p in declared]
                raise doc.error(where, f"module {module_name} has no parameter '{key}'{did_you_mean(str(key), names)}"
                                       f" (parameters: {', '.join(names)})")
            dimensions.append(_dimension(doc, where, module_name, param, spec))
    if not dimensions:
        raise ConfigError(doc.path, "names no parameter to tune (write 'module: {parameter: [low, high]}')")
    return SearchSpace(doc.path, tuple(dimensions))


def _dimension(doc: YamlDoc, where: str, module: str, param: Param, spec: Any) -> Dimension:
    owner = f"module {module}"

    def valid(value: Any, field: str = where) -> Any:
        try:
            return param.validate(value, owner)
        except ParameterError as exc:
            raise doc.error(field, str(exc).removeprefix(f"{owner}: ")) from None

    numeric = param.type in (ParamType.NUMBER, ParamType.INTEGER)
    if param.type not in (ParamType.NUMBER, ParamType.INTEGER, ParamType.BOOLEAN, ParamType.CHOICE):
        raise doc.error(where, f"is a {param.type.value} parameter, which cannot be tuned (numbers, integers, "
                               "booleans and choices can)")
    if isinstance(spec, Mapping) and "choices" in spec:
        if set(spec) != {"choices"}:
            raise doc.error(where, "give either choices or a range (low, high), not both")
        spec = spec["choices"]
        numeric = False
    elif not numeric:
        if not isinstance(spec, list):
            raise doc.error(where, f"expected the values to try as a list, e.g. "
                                   f"{'[true, false]' if param.type is ParamType.BOOLEAN else list(param.choices)}; "
                                   f"got {spec!r}")
    if not numeric:
        if not isinstance(spec, list) or len(spec) < 2:
            raise doc.error(where, f"expected at least two values to try, got {spec!r}")
        values = tuple(valid(v) for v in spec)
        if len(set(values)) != len(values):
            raise doc.error(where, f"names a value twice: {list(spec)}")
        return Dimension(module, param.name, "choice", choices=values)
    if isinstance(spec, list):
        if len(spec) != 2:
            raise doc.error(where, f"a range is [low, high] (to try given values: {{choices: [...]}}); got {spec!r}")
        low, high, log, step = spec[0], spec[1], False, None
    elif isinstance(spec, Mapping):
        unknown = sorted(set(map(str, spec)) - {"low", "high", "log", "step"})
        if unknown:
            raise doc.error(f"{where}.{unknown[0]}", "unknown key (expected low, high, log, step or choices)")
        if "low" not in spec or "high" not in spec:
            raise doc.error(where, "a range needs both low and high")
        low, high, log, step = spec["low"], spec["high"], spec.get("log", False), spec.get("step")
    else:
        raise doc.error(where, f"expected a range [low, high], {{low: .., high: ..}} or {{choices: [...]}}; "
                               f"got {spec!r}")
    low, high = valid(low, where), valid(high, where)
    if not low < high:
        raise doc.error(where, f"the range is empty: low ({low}) must be below high ({high})")
    if not isinstance(log, bool):
        raise doc.error(f"{where}.log", f"expected true or false, got {log!r}")
    if log and low <= 0:
        raise doc.error(f"{where}.log", f"a log range needs low > 0, got {low}")
    if step is not None:
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0 < step <= high - low:
            raise doc.error(f"{where}.step", f"expected a number above 0 and at most high - low ({high - low}), "
                                             f"got {step!r}")
        if log:
            raise doc.error(f"{where}.step", "a range is either log or stepped, not both")
        if param.type is ParamType.INTEGER and step != int(step):
            raise doc.error(f"{where}.step", f"an integer parameter's step is a whole number, got {step!r}")
    kind = "int" if param.type is ParamType.INTEGER else "float"
    return Dimension(module, param.name, kind, low=low, high=high, log=log,
                     step=None if step is None else (int(step) if kind == "int" else float(step)))
