"""A parsed YAML or JSON document that remembers the line of every key, and its typed getters.

Maps, courses, robot profiles and parameter files are written by hand; a
mistake in one must come back as ``maps/field/map.yaml:4: field
'resolution': ...``, never as a traceback. The safe readers
(:mod:`.yaml_reader`, :mod:`.json_reader`) produce a :class:`Document`; its
getters check a field's type and range and name the field and its line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .files import ConfigError


@dataclass
class Document:
    """A parsed document (a mapping for YAML files; any JSON value) with the line of every key."""

    path: Path
    data: Any
    lines: dict[str, int] = field(default_factory=dict)

    def line_of(self, key_path: str) -> int | None:
        """Line (1-based) of a dotted key such as ``geo.bottom_left``, or its nearest parent."""
        parts = key_path.split(".")
        while parts:
            line = self.lines.get(".".join(parts))
            if line is not None:
                return line
            parts.pop()
        return None

    def error(self, key_path: str, message: str) -> ConfigError:
        return ConfigError(self.path, message, field_name=key_path, line=self.line_of(key_path))

    # Typed getters ---------------------------------------------------------

    def _get(self, key_path: str, required: bool, default: Any) -> Any:
        node: Any = self.data
        for part in key_path.split("."):
            if not isinstance(node, dict) or part not in node:
                if required:
                    raise self.error(key_path, "is missing")
                return default
            node = node[part]
        return node

    def get(self, key_path: str, default: Any = None) -> Any:
        return self._get(key_path, False, default)

    def require(self, key_path: str) -> Any:
        return self._get(key_path, True, None)

    def number(self, key_path: str, default: Any = ..., *, positive: bool = False, minimum: float | None = None,
               maximum: float | None = None) -> float:
        value = self._get(key_path, default is ..., default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key_path, f"must be a number, got {shown(value)}")
        if positive and not value > 0:
            raise self.error(key_path, f"must be > 0, got {shown(value)}")
        if minimum is not None and value < minimum:
            raise self.error(key_path, f"must be >= {minimum}, got {shown(value)}")
        if maximum is not None and value > maximum:
            raise self.error(key_path, f"must be <= {maximum}, got {shown(value)}")
        return float(value)

    def text(self, key_path: str, default: Any = ...) -> str:
        value = self._get(key_path, default is ..., default)
        if not isinstance(value, str) or not value.strip():
            raise self.error(key_path, f"must be a non-empty text, got {shown(value)}")
        return value

    def boolean(self, key_path: str, default: Any = ...) -> bool:
        value = self._get(key_path, default is ..., default)
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):  # map_server writes negate: 0
            return bool(value)
        raise self.error(key_path, f"must be true or false (or 0/1), got {shown(value)}")

    def numbers(self, key_path: str, count: int, default: Any = ...) -> tuple[float, ...]:
        value = self._get(key_path, default is ..., default)
        if (
            not isinstance(value, (list, tuple))
            or len(value) != count
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in value)
        ):
            raise self.error(key_path, f"must be a list of {count} numbers, got {shown(value)}")
        return tuple(float(v) for v in value)



#: the name the readers have always used
YamlDoc = Document


def shown(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters: a message quotes what it refuses, not a whole file."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 4] + " ..."
