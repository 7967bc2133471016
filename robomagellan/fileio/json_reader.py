"""The one JSON reader: strict JSON, bounded, with the line of every key.

Python's ``json`` module builds the values (its own string scanner and
number grammar are used here), but on a user's file it has three faults
this reader removes: nesting a thousand deep is a ``RecursionError``; an
integer of 5000 digits a ``ValueError`` from ``int``; a key given twice
silently keeps the last. It also accepts ``NaN`` and ``Infinity``, which
are not JSON. Here each of these is one :class:`ConfigError` naming the
file and line, the bounds are the YAML reader's (:mod:`.yaml_reader`), and
the resulting :class:`Document` knows the line of every key
(``[3].start``), so a bad entry is reported where it is.
"""

from __future__ import annotations

import bisect
import json.decoder
import json.scanner
from pathlib import Path
from typing import Any

from .documents import Document
from .files import ConfigError, read_text
from .yaml_reader import MAX_DEPTH, MAX_INTEGER_DIGITS, integer_too_large

_NUMBER = json.scanner.NUMBER_RE
_WHITESPACE = " \t\n\r"
_CONSTANTS = {"true": True, "false": False, "null": None}


class _Parser:
    def __init__(self, text: str, path: Path) -> None:
        self.text = text
        self.path = path
        self.lines: dict[str, int] = {}
        self._newlines = [i for i, ch in enumerate(text) if ch == "\n"]

    def line(self, pos: int) -> int:
        return bisect.bisect_right(self._newlines, pos - 1) + 1

    def fail(self, pos: int, message: str) -> ConfigError:
        line = self.line(pos)
        start = self._newlines[line - 2] + 1 if line > 1 else 0
        return ConfigError(self.path, f"is not valid JSON: {message} (column {pos - start + 1})", line=line)

    def skip(self, pos: int) -> int:
        text = self.text
        while pos < len(text) and text[pos] in _WHITESPACE:
            pos += 1
        return pos

    def value(self, pos: int, name: str, depth: int) -> tuple[Any, int]:
        text = self.text
        pos = self.skip(pos)
        if pos >= len(text):
            raise self.fail(pos, "the text ends where a value was expected")
        ch = text[pos]
        if ch in "{[":
            if depth == MAX_DEPTH:
                raise ConfigError(self.path, f"nested more than {MAX_DEPTH} levels deep: no file of this project "
                                             "needs so many", line=self.line(pos))
            return (self.object if ch == "{" else self.array)(pos + 1, name, depth + 1)
        if ch == '"':
            return self.string(pos)
        match = _NUMBER.match(text, pos)
        if match is not None:
            integer, fraction, exponent = match.groups()
            if not (fraction or exponent):
                digits = len(integer.lstrip("-"))
                if digits > MAX_INTEGER_DIGITS:
                    raise ConfigError(self.path, f"a number of {digits} digits: more than any field takes "
                                                 f"({MAX_INTEGER_DIGITS} at most)", line=self.line(pos))
                problem = integer_too_large(int(integer))
                if problem:
                    raise ConfigError(self.path, problem, line=self.line(pos))
                return int(integer), match.end()
            return float(match.group()), match.end()
        for word, constant in _CONSTANTS.items():
            if text.startswith(word, pos):
                return constant, pos + len(word)
        for word in ("NaN", "Infinity", "-Infinity"):
            if text.startswith(word, pos):
                raise self.fail(pos, f"{word} is not a JSON number (give a finite number)")
        raise self.fail(pos, f"unexpected {text[pos]!r} where a value was expected")

    def string(self, pos: int) -> tuple[str, int]:
        try:
            return json.decoder.scanstring(self.text, pos + 1, True)
        except json.JSONDecodeError as exc:
            raise self.fail(exc.pos, exc.msg) from None

    def object(self, pos: int, name: str, depth: int) -> tuple[dict[str, Any], int]:
        text = self.text
        out: dict[str, Any] = {}
        first: dict[str, int] = {}
        pos = self.skip(pos)
        if pos < len(text) and text[pos] == "}":
            return out, pos + 1
        while True:
            pos = self.skip(pos)
            if pos >= len(text) or text[pos] != '"':
                raise self.fail(pos, "expected a key in double quotes")
            line = self.line(pos)
            key, pos = self.string(pos)
            if key in first:
                raise ConfigError(self.path, f"key '{key}' is given twice, on lines {first[key]} and {line} "
                                             "(which one is meant? remove the other)", line=line)
            first[key] = line
            field = f"{name}{key}"
            self.lines[field] = line
            pos = self.skip(pos)
            if pos >= len(text) or text[pos] != ":":
                raise self.fail(pos, f"expected ':' after the key '{key}'")
            out[key], pos = self.value(pos + 1, field + ".", depth)
            pos = self.skip(pos)
            if pos < len(text) and text[pos] == ",":
                pos += 1
            elif pos < len(text) and text[pos] == "}":
                return out, pos + 1
            else:
                raise self.fail(pos, "expected ',' or '}'")

    def array(self, pos: int, name: str, depth: int) -> tuple[list[Any], int]:
        text = self.text
        out: list[Any] = []
        pos = self.skip(pos)
        if pos < len(text) and text[pos] == "]":
            return out, pos + 1
        while True:
            pos = self.skip(pos)
            field = f"{name.rstrip('.')}[{len(out)}]"
            self.lines[field] = self.line(pos)
            item, pos = self.value(pos, field + ".", depth)
            out.append(item)
            pos = self.skip(pos)
            if pos < len(text) and text[pos] == ",":
                pos += 1
            elif pos < len(text) and text[pos] == "]":
                return out, pos + 1
            else:
                raise self.fail(pos, "expected ',' or ']'")


def parse_json(text: str, path: str | Path = "<text>") -> Document:
    """``text``'s JSON value with the line of every key; any problem is a :class:`ConfigError`."""
    parser = _Parser(text, Path(path))
    data, pos = parser.value(0, "", 0)
    pos = parser.skip(pos)
    if pos < len(text):
        raise parser.fail(pos, "extra text after the JSON value")
    return Document(Path(path), data, parser.lines)


def read_json(path: str | Path, what: str = "file") -> Document:
    """The JSON value of the regular file ``path`` (see :func:`parse_json`)."""
    return parse_json(read_text(path, what), path)
