"""Reading a behaviour file's bytes safely and cutting it into logical lines.

Whatever the bytes - a missing file, a directory, a binary, the wrong
encoding, a file far too large - the result is either the text or one clear
:class:`~.diagnostics.Problem`, never a traceback. UTF-8 with or without a
BOM is accepted, and so are CRLF line endings.

A *logical line* is one declaration or one body line. A call's argument list
may run over several physical lines: the line continues while a ``(`` is
open, unless the next line starts a new declaration (``+``), a section
(``@``) or a new call (``name(``) - then the ``(`` is reported as unclosed.
``#`` starts a comment outside quoted strings. Logical lines keep their
physical lines verbatim (joined by ``\\n``) so a position in a logical line
maps back to the file by adding its first line number.
"""

from __future__ import annotations

import os
import re
import unicodedata
from dataclasses import dataclass
from typing import Literal

from ..fileio import MAX_TEXT_BYTES, ConfigError, read_bytes
from .diagnostics import Problem, error

#: behaviour files are a few kilobytes; refuse what cannot be one
MAX_BYTES = MAX_TEXT_BYTES

LineKind = Literal["section", "plus", "body"]

_NEW_CALL = re.compile(r"^\s*[^\W\d]\w*\s*\(")


@dataclass(frozen=True)
class SourceFile:
    """A behaviour file's text, split into physical lines (without endings)."""

    path: str
    text: str
    lines: tuple[str, ...]


@dataclass(frozen=True)
class LogicalLine:
    """One declaration or body line; ``text`` spans physical lines from ``line``."""

    kind: LineKind
    text: str
    line: int
    #: position of a ``(`` left open at the end, if any (line, column)
    unclosed: tuple[int, int] | None = None

    @property
    def last_line(self) -> int:
        return self.line + self.text.count("\n")


class SourceError(Exception):
    """The file cannot be read as a behaviour text."""

    def __init__(self, path: str, problem: Problem, lines: tuple[str, ...] = ()) -> None:
        super().__init__(problem.message)
        self.path = path
        self.problem = problem
        self.lines = lines


def read_source(path: str | os.PathLike[str]) -> SourceFile:
    """Read and decode ``path``; raises :class:`SourceError` with a clear message."""
    shown = os.fspath(path)
    try:
        data = read_bytes(shown, "behaviour file", MAX_BYTES)
    except ConfigError as exc:
        raise SourceError(shown, error(exc.detail, 1, 1)) from None
    return decode_source(data, shown)


def _position(data: bytes, offset: int) -> tuple[int, int]:
    """1-based (line, column) of byte ``offset``, columns counted in characters."""
    line_start = data.rfind(b"\n", 0, offset) + 1
    line = data.count(b"\n", 0, offset) + 1
    column = len(data[line_start:offset].decode("utf-8", errors="replace")) + 1
    return line, column


def _lossy_lines(data: bytes) -> tuple[str, ...]:
    """The lines of undecodable bytes, for showing the source line under a diagnostic."""
    return tuple(data.decode("utf-8", errors="replace").split("\n"))


def decode_source(data: bytes, path: str = "<text>") -> SourceFile:
    """Decode a behaviour file's bytes; raises :class:`SourceError` when they are not text."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    # one line ending from here on, so byte positions and text lines agree
    data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    nul = data.find(b"\x00")
    if nul >= 0:
        line, column = _position(data, nul)
        raise SourceError(path, error(
            f"this is a binary file, not a behaviour text (NUL byte at line {line}, column {column})",
            line, column), _lossy_lines(data))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, column = _position(data, exc.start)
        lines = _lossy_lines(data)
        raise SourceError(path, error(
            f"the file is not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}, column {column}); "
            "save it as UTF-8", line, column), lines) from None
    # One spelling of every name: 'dançar' typed with a combining cedilla (NFD, as macOS files often
    # are) is the state 'dançar' declared with the precomposed letter (NFC).
    text = unicodedata.normalize("NFC", text)
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return SourceFile(path, text, tuple(lines))


def _code(line: str) -> tuple[list[tuple[int, str]], int, bool]:
    """Scan ``line``: (its characters outside quoted strings with their index, where a ``#``
    comment starts - ``len(line)`` if none - and whether a string is left unterminated)."""
    out: list[tuple[int, str]] = []
    in_string = escaped = False
    for i, ch in enumerate(line):
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch == "#":
            return out, i, False
        else:
            out.append((i, ch))
    return out, len(line), in_string


def strip_comment(line: str) -> tuple[str, int]:
    """(the line without its ``#`` comment, net count of ``(`` minus ``)`` outside strings).

    An unterminated string ends the line with depth 0: the parser reports
    the string, not a ``(`` it happens to enclose.
    """
    code, comment, open_string = _code(line)
    depth = sum(1 if ch == "(" else -1 for _, ch in code if ch in "()")
    return line[:comment], 0 if open_string else depth


def _first_open_paren(lines: list[str], first: int) -> tuple[int, int]:
    """Position of the outermost ``(`` left open in these (comment-stripped) lines."""
    stack: list[tuple[int, int]] = []
    for k, text in enumerate(lines):
        for i, ch in _code(text)[0]:
            if ch == "(":
                stack.append((first + k, i + 1))
            elif ch == ")" and stack:
                stack.pop()
    return stack[0] if stack else (first, 1)


def _kind(stripped: str) -> LineKind:
    head = stripped.lstrip()
    if head.startswith("@"):
        return "section"
    if head.startswith("+"):
        return "plus"
    return "body"


def logical_lines(source: SourceFile) -> tuple[list[LogicalLine], int]:
    """The file's logical lines after the preamble, and the preamble's length in lines.

    Text before the first line that starts with ``@`` is a free comment.
    """
    physical = source.lines
    start = 0
    while start < len(physical) and not physical[start].lstrip().startswith("@"):
        start += 1
    result: list[LogicalLine] = []
    i = start
    n = len(physical)
    while i < n:
        text, depth = strip_comment(physical[i])
        if not text.strip():
            i += 1
            continue
        first = i
        parts = [text]
        i += 1
        while depth > 0 and i < n:
            nxt, d = strip_comment(physical[i])
            head = nxt.lstrip()
            if not head or head[0] in "+@" or _NEW_CALL.match(nxt):
                break
            parts.append(nxt)
            depth += d
            i += 1
        unclosed = _first_open_paren(parts, first + 1) if depth > 0 else None
        result.append(LogicalLine(_kind(parts[0]), "\n".join(parts), first + 1, unclosed))
    return result, start
