"""Compiler-style diagnostics for behaviour files: what is wrong, and where.

A :class:`Problem` names a position (1-based line and column; a tab counts as
one column) and is printed the way compilers do::

    square.fsm:12:26: error: 'andar' is not a declared state; did you mean 'andar_5m'?
        mudar_estado(next: andar)
                           ^~~~~

The caret line repeats the source line's tabs, so it lines up in any editor
whatever its tab width.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

from ..fileio import printable

Severity = Literal["error", "warning", "note"]


@dataclass(frozen=True)
class Problem:
    """One diagnostic: severity, message and position (``length`` columns wide)."""

    severity: Severity
    message: str
    line: int
    column: int
    length: int = 1
    #: follow-up notes ("first declared here"), printed after the problem
    notes: tuple["Problem", ...] = field(default=(), compare=False)

    @property
    def is_error(self) -> bool:
        return self.severity == "error"

    def sort_key(self) -> tuple[int, int, int]:
        return (self.line, self.column, 0 if self.is_error else 1)


def error(message: str, line: int, column: int, length: int = 1, notes: Sequence[Problem] = ()) -> Problem:
    return Problem("error", message, line, column, max(1, length), tuple(notes))


def warning(message: str, line: int, column: int, length: int = 1, notes: Sequence[Problem] = ()) -> Problem:
    return Problem("warning", message, line, column, max(1, length), tuple(notes))


def note(message: str, line: int, column: int, length: int = 1) -> Problem:
    return Problem("note", message, line, column, max(1, length))


def caret_line(source_line: str, column: int, length: int = 1) -> str:
    """Spaces (tabs kept) up to ``column``, then ``^~~~`` under ``length`` columns."""
    prefix = "".join("\t" if ch == "\t" else " " for ch in source_line[: max(0, column - 1)])
    width = max(1, min(length, len(source_line) - column + 1)) if column <= len(source_line) else 1
    return prefix + "^" + "~" * (width - 1)


def _printable(text: str) -> str:
    """The source line as it can be shown on a terminal: a control character is one U+FFFD, so the caret
    under it stays in its column (the message above escapes it in full)."""
    return "".join(ch if ch == "\t" or (ch.isprintable() and printable(ch) == ch) else "\ufffd" for ch in text)


def format_problem(path: str, problem: Problem, lines: Sequence[str]) -> str:
    """``path:line:col: severity: message``, the source line and a caret line."""
    out = [printable(f"{path}:{problem.line}:{problem.column}: {problem.severity}: {problem.message}")]
    if 1 <= problem.line <= len(lines):
        text = _printable(lines[problem.line - 1])
        out.append(text)
        out.append(caret_line(text, problem.column, problem.length))
    for n in problem.notes:
        out.append(format_problem(path, n, lines))
    return "\n".join(out)


def summary(path: str, problems: Iterable[Problem]) -> str:
    problems = list(problems)
    errors = sum(p.is_error for p in problems)
    warnings = sum(p.severity == "warning" for p in problems)
    if not errors and not warnings:
        return printable(f"{path}: ok")
    parts = []
    if errors:
        parts.append(f"{errors} error{'s' if errors != 1 else ''}")
    if warnings:
        parts.append(f"{warnings} warning{'s' if warnings != 1 else ''}")
    return printable(f"{path}: {', '.join(parts)}")


def format_report(path: str, problems: Iterable[Problem], lines: Sequence[str]) -> str:
    """Every problem (sorted by position) and the summary line."""
    ordered = sorted(problems, key=Problem.sort_key)
    blocks = [format_problem(path, p, lines) for p in ordered]
    blocks.append(summary(path, ordered))
    return "\n".join(blocks) + "\n"
