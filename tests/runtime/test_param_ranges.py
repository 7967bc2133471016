"""Every number a module takes has a physically sensible range, declared with it, its default inside.

A parameter file reaches every functional module, a robot profile the
backend's: a value that passes the checks must not poison the run (a GPS
sigma of 1e300 is a NaN pose, a rate of 1e9 a run that never ends). The rule
is kept by construction: a module that declares a number without both
bounds fails here.
"""

import importlib
import math
import pkgutil

import pytest

import robomagellan
from robomagellan.runtime.module import Module
from robomagellan.runtime.params import ParamSet, ParamType


def _modules() -> list[type[Module]]:
    for info in pkgutil.walk_packages(robomagellan.__path__, "robomagellan."):
        if not info.name.endswith("__main__"):
            importlib.import_module(info.name)

    def subclasses(cls: type) -> list[type]:
        return [c for s in cls.__subclasses__() for c in (s, *subclasses(s))]

    found = {c for c in subclasses(Module) if c.__module__.startswith("robomagellan.")}
    return sorted(found, key=lambda c: (c.__module__, c.__name__))


MODULES = _modules()


def test_the_modules_are_found():
    names = {m.name for m in MODULES}
    assert {"trajectory", "localization", "planner", "approach", "vision", "boards", "imu", "gps"} <= names


@pytest.mark.parametrize("module", MODULES, ids=lambda m: f"{m.__module__.removeprefix('robomagellan.')}.{m.__name__}")
def test_every_number_has_both_bounds_and_its_default_within_them(module):
    for p in module.PARAMETERS:
        if p.type not in (ParamType.NUMBER, ParamType.INTEGER):
            continue
        assert p.minimum is not None and p.maximum is not None, f"{module.name}.{p.name} has no range"
        assert math.isfinite(p.minimum) and math.isfinite(p.maximum) and p.minimum <= p.maximum, p
        unknown = isinstance(p.default, float) and math.isnan(p.default)  # "leave out if unknown"
        if not p.required and not unknown:
            assert p.minimum <= p.default <= p.maximum, f"{module.name}.{p.name}: default {p.default} out of range"
    declared = ParamSet(tuple(module.PARAMETERS), tuple(module.PARAMETER_ORDER))
    declared.check_order(declared.defaults(), module.name)  # the defaults keep the module's own rules


@pytest.mark.parametrize("module, low, high", [
    ("trajectory", "min_speed", "max_speed"), ("trajectory", "min_lookahead", "max_lookahead"),
    ("approach", "touch_distance", "slow_distance"), ("approach", "touch_speed", "max_speed"),
])
def test_the_cross_field_rules_are_declared(module, low, high):
    (declared,) = [m for m in MODULES if m.name == module and m.__module__.startswith("robomagellan.functional")]
    assert (low, high) in declared.PARAMETER_ORDER
