"""Messages: built through their direct ``__init__``, exactly as the dataclass's own would build them."""

import dataclasses
import inspect
import math

import numpy as np
import pytest

from robomagellan.runtime import messages

MESSAGE_TYPES = [cls for cls in vars(messages).values()
                 if isinstance(cls, type) and dataclasses.is_dataclass(cls) and cls.__module__ == messages.__name__]


def _sample_value(f: dataclasses.Field, k: int):
    """A value for field ``f`` other than its default."""
    if f.name == "pose":
        return messages.Pose2D(x=1.0 + k, y=-2.0, theta=0.5)
    if f.name == "data":
        return np.full((2, 3, 3), k, np.uint8) if "ndarray" in str(f.type) else bool(k % 2)
    if f.name in ("covariance", "position_covariance"):
        return tuple(float(i + k) for i in range(9))
    if f.name == "poses":
        return (messages.Pose2D(x=float(k)),)
    if f.name == "values":
        return (("a", k),)
    if f.name == "box":
        return (k, 2, 3, 4)
    if "str" in str(f.type):
        return f"name{k}"
    if "bool" in str(f.type):
        return bool(k % 2)
    if "int" in str(f.type) or "Level" in str(f.type) or "Mode" in str(f.type) or "Type" in str(f.type) \
            or "Status" in str(f.type):
        default = f.default if f.default is not dataclasses.MISSING else None
        return type(default)(1) if default is not None and not isinstance(default, bool) else 1
    return 0.25 * (k + 1)


def _general(cls, **kwargs):
    """Build with the dataclass's own ``__init__`` (the general path)."""
    obj = object.__new__(cls)
    cls.__init__.__dataclass_init__(obj, **kwargs)
    return obj


def _fields(obj):
    return tuple(getattr(obj, f.name) for f in dataclasses.fields(obj))


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a is b
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.__name__)
def test_a_message_built_directly_equals_the_dataclass_built_one(cls):
    fields = dataclasses.fields(cls)
    required = {f.name: _sample_value(f, 0) for f in fields
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    every = {f.name: _sample_value(f, 3) for f in fields}
    for kwargs in (required, every):
        fast, general = cls(**kwargs), _general(cls, **kwargs)
        assert all(_same(a, b) for a, b in zip(_fields(fast), _fields(general))), (fast, general)
    # A default made by a factory is a fresh object each time, as with the dataclass.
    for f in fields:
        if f.default_factory is not dataclasses.MISSING:
            a, b = cls(**required), cls(**required)
            assert getattr(a, f.name) == f.default_factory()
            assert getattr(a, f.name) is not getattr(b, f.name)


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.__name__)
def test_the_direct_init_keeps_the_signature_and_the_immutability(cls):
    fast = inspect.signature(cls.__init__)
    general = inspect.signature(cls.__init__.__dataclass_init__)
    assert str(fast) == str(general)
    fields = dataclasses.fields(cls)
    required = {f.name: _sample_value(f, 0) for f in fields
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    msg = cls(**required)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(msg, fields[0].name, _sample_value(fields[0], 5))
    with pytest.raises(TypeError):
        cls(**required, no_such_field=1)
    with pytest.raises(TypeError):
        cls(*[_sample_value(f, 0) for f in fields])  # keyword-only, as before
    if required:
        with pytest.raises(TypeError):
            cls()
    if "stamp" in {f.name for f in fields}:
        assert dataclasses.replace(msg, stamp=7.0).stamp == 7.0
