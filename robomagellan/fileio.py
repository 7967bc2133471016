"""Reading the user's YAML files with messages that say which file, line and field.

Maps, courses and robot profiles are written by hand; a mistake in one must
come back as ``maps/field/map.yaml:4: field 'resolution': ...``, never as a
traceback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A user's file is missing, unreadable, or has a bad field."""

    def __init__(self, path: str | Path, message: str, *, field_name: str | None = None, line: int | None = None):
        self.path = str(path)
        self.field_name = field_name
        self.line = line
        self.detail = message
        where = self.path + (f":{line}" if line else "")
        what = f"field '{field_name}': " if field_name else ""
        super().__init__(f"{where}: {what}{message}")


@dataclass
class YamlDoc:
    """A parsed YAML mapping that remembers the line of every key."""

    path: Path
    data: dict[str, Any]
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
            raise self.error(key_path, f"must be a number, got {value!r}")
        if positive and not value > 0:
            raise self.error(key_path, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key_path, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.error(key_path, f"must be <= {maximum}, got {value!r}")
        return float(value)

    def text(self, key_path: str, default: Any = ...) -> str:
        value = self._get(key_path, default is ..., default)
        if not isinstance(value, str) or not value.strip():
            raise self.error(key_path, f"must be a non-empty text, got {value!r}")
        return value

    def boolean(self, key_path: str, default: Any = ...) -> bool:
        value = self._get(key_path, default is ..., default)
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):  # map_server writes negate: 0
            return bool(value)
        raise self.error(key_path, f"must be true or false (or 0/1), got {value!r}")

    def numbers(self, key_path: str, count: int, default: Any = ...) -> tuple[float, ...]:
        value = self._get(key_path, default is ..., default)
        if (
            not isinstance(value, (list, tuple))
            or len(value) != count
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in value)
        ):
            raise self.error(key_path, f"must be a list of {count} numbers, got {value!r}")
        return tuple(float(v) for v in value)


def _key_lines(node: yaml.Node, prefix: str, out: dict[str, int]) -> None:
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                name = f"{prefix}{key.value}"
                out[name] = key.start_mark.line + 1
                _key_lines(value, name + ".", out)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            name = f"{prefix.rstrip('.')}[{index}]"
            out[name] = item.start_mark.line + 1
            _key_lines(item, name + ".", out)


#: libyaml's parser where PyYAML was built with it: ~10x faster than the pure-Python one, the same
#: nodes, values and line marks
_FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _parse(text: str, loader_type: type) -> tuple[yaml.Node | None, Any]:
    """The document's node tree (for the keys' lines) and its value, from one parse."""
    loader = loader_type(text)
    try:
        node = loader.get_single_node()
        return node, (loader.construct_document(node) if node is not None else None)
    finally:
        loader.dispose()


def read_yaml(path: str | Path, what: str = "file") -> YamlDoc:
    """Load a YAML mapping; any problem becomes a :class:`ConfigError`."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(p, f"{what} not found")
    if not p.is_file():
        raise ConfigError(p, f"{what} is not a regular file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(p, f"is not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    except OSError as exc:
        raise ConfigError(p, f"cannot be read: {exc.strerror}") from None
    try:
        node, data = _parse(text, _FAST_LOADER)
    except yaml.YAMLError:
        try:  # parsed again by the pure-Python parser, whose messages say more ("found character '\t'")
            node, data = _parse(text, yaml.SafeLoader)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = mark.line + 1 if mark is not None else None
            problem = getattr(exc, "problem", None) or str(exc)
            raise ConfigError(p, f"is not valid YAML: {problem}", line=line) from None
    if not isinstance(data, dict):
        raise ConfigError(p, f"must be a YAML mapping of keys to values, got {type(data).__name__}")
    lines: dict[str, int] = {}
    if node is not None:
        _key_lines(node, "", lines)
    return YamlDoc(p, data, lines)


def write_image(path: str | Path, image: Any) -> None:
    """Write an image (OpenCV's BGR array; the format from the suffix); a failure is a :class:`ConfigError`."""
    import cv2

    try:
        written = cv2.imwrite(str(path), image)
    except cv2.error as exc:
        written, reason = False, str(exc).strip().splitlines()[-1]
    else:
        reason = "unknown image format or folder does not exist"
    if not written:
        raise ConfigError(path, f"cannot write the image: {reason}")
