"""Typed access to nested YAML mappings, with errors that name file, line and field.

:class:`robomagellan.fileio.YamlDoc` checks the top-level keys of a file;
courses and robot profiles nest mappings in lists (``cones[2].latitude``).
A :class:`Fields` is one such mapping, remembering its dotted path in the
document, so ``Fields.number("latitude")`` fails with
``maps/x/courses/y/world.yaml:14: field 'cones[2].latitude': must be a number``.
Unknown keys are errors too (a misspelt ``hieght`` must not be silently ignored).
"""

from __future__ import annotations

import math
from typing import Any

from .fileio import ConfigError, YamlDoc
from .runtime.params import did_you_mean

_MISSING = object()


class Fields:
    """A mapping inside a :class:`YamlDoc`, addressed by its dotted ``prefix``."""

    def __init__(self, doc: YamlDoc, prefix: str = "", data: dict[str, Any] | None = None) -> None:
        self.doc = doc
        self.prefix = prefix
        self.data = doc.data if data is None else data

    def path(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, message: str) -> ConfigError:
        return self.doc.error(self.path(key) if key else self.prefix, message)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        if key not in self.data or self.data[key] is None:
            if default is _MISSING:
                raise self.error(key, "is missing")
            return default
        return self.data[key]

    def only(self, *allowed: str) -> None:
        """Reject keys outside ``allowed`` (typos), suggesting the closest."""
        for key in self.data:
            if key not in allowed:
                raise self.error(str(key), f"unknown key{did_you_mean(str(key), allowed)} "
                                           f"(expected one of: {', '.join(allowed)})")

    # Typed getters ---------------------------------------------------------

    def number(self, key: str, default: Any = _MISSING, *, minimum: float | None = None,
               maximum: float | None = None, positive: bool = False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key, f"must be a number, got {value!r}")
        if positive and not value > 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum}, got {value!r}")
        return float(value)

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be a whole number, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum}, got {value!r}")
        return value

    def text(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] = ()) -> str:
        if default is not _MISSING and self.data.get(key) is None:
            return default
        value = self.raw(key)
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"must be a non-empty text, got {value!r}")
        if choices and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}, got {value!r}{did_you_mean(value, choices)}")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {value!r}")
        return value

    def numbers(self, key: str, count: int, default: Any = _MISSING) -> tuple[float, ...]:
        value = self.raw(key, default)
        if (not isinstance(value, (list, tuple)) or len(value) != count
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in value)):
            raise self.error(key, f"must be a list of {count} numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def color(self, key: str, default: Any = _MISSING) -> tuple[int, int, int]:
        """An ``[r, g, b]`` colour, 0..255 each."""
        value = self.raw(key, default)
        if (not isinstance(value, (list, tuple)) or len(value) != 3
                or any(isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 255 for v in value)):
            raise self.error(key, f"must be [r, g, b] with whole numbers 0..255, got {value!r}")
        return int(value[0]), int(value[1]), int(value[2])

    def node(self, key: str, default: Any = _MISSING) -> "Fields":
        value = self.raw(key, {} if default is not _MISSING else _MISSING)
        if not isinstance(value, dict):
            raise self.error(key, f"must be a mapping of keys to values, got {value!r}")
        return Fields(self.doc, self.path(key), value)

    def nodes(self, key: str) -> list["Fields"]:
        """A list of mappings (absent = empty)."""
        value = self.raw(key, [])
        if not isinstance(value, list):
            raise self.error(key, f"must be a list, got {value!r}")
        out = []
        for k, item in enumerate(value):
            path = f"{self.path(key)}[{k}]"
            if not isinstance(item, dict):
                raise self.doc.error(path, f"must be a mapping of keys to values, got {item!r}")
            out.append(Fields(self.doc, path, item))
        return out

    def points(self, key: str, minimum: int = 1) -> list[tuple[float, float]]:
        """A list of ``[a, b]`` pairs (``[lat, lon]`` or ``[x, y]``)."""
        value = self.raw(key)
        if not isinstance(value, list) or len(value) < minimum:
            raise self.error(key, f"must be a list of at least {minimum} [a, b] pairs, got {value!r}")
        out = []
        for k, p in enumerate(value):
            if (not isinstance(p, (list, tuple)) or len(p) != 2
                    or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in p)):
                raise self.doc.error(f"{self.path(key)}[{k}]", f"must be a pair of numbers, got {p!r}")
            out.append((float(p[0]), float(p[1])))
        return out
