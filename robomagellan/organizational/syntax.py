"""The parsed form of a behaviour file: typed nodes that carry their position.

Positions are 1-based (line, column) in the file, a tab counting as one
column. Values are still raw text here; the checker types them by the
declaration of the parameter they are given to.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

SectionName = Literal["Actions", "Conditions", "States", "FSM"]
SECTIONS: tuple[SectionName, ...] = ("Actions", "Conditions", "States", "FSM")


@dataclass(frozen=True)
class Pos:
    line: int
    column: int


@dataclass(frozen=True)
class Value:
    """A parameter value as written: raw (trimmed) text, or a quoted string."""

    text: str
    quoted: bool
    pos: Pos
    length: int


@dataclass(frozen=True)
class Argument:
    name: str
    pos: Pos
    value: Value


@dataclass(frozen=True)
class Call:
    """``name(arg: value, ...)``: an action or a condition, by its local name."""

    name: str
    pos: Pos
    args: tuple[Argument, ...]

    def source_text(self) -> str:
        inner = ", ".join(f"{a.name}: {_show_value(a.value)}" for a in self.args)
        return f"{self.name}({inner})"


def _show_value(value: Value) -> str:
    if value.quoted:
        escaped = value.text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
        return f'"{escaped}"'
    return value.text


@dataclass(frozen=True)
class BodyLine:
    """One line of a state: ``actions`` alone, or ``conditions >> actions``."""

    pos: Pos
    conditions: tuple[Call, ...]
    actions: tuple[Call, ...]
    #: True when the line has ``>>`` (even with conditions that failed to parse)
    conditional: bool

    def condition_text(self) -> str:
        return " && ".join(c.source_text() for c in self.conditions)


@dataclass(frozen=True)
class Alias:
    """``+ local : library_name`` under @Actions or @Conditions."""

    section: Literal["Actions", "Conditions"]
    local: str
    local_pos: Pos
    target: str
    target_pos: Pos


@dataclass(frozen=True)
class StateDecl:
    name: str
    pos: Pos


@dataclass
class StateBody:
    """``+ state`` in @FSM and the lines under it."""

    name: str
    pos: Pos
    lines: list[BodyLine] = field(default_factory=list)


@dataclass(frozen=True)
class SectionHeader:
    name: str
    pos: Pos


@dataclass
class Behaviour:
    """A parsed file: its sections' contents in file order."""

    path: str
    lines: tuple[str, ...]
    sections: list[SectionHeader] = field(default_factory=list)
    aliases: list[Alias] = field(default_factory=list)
    states: list[StateDecl] = field(default_factory=list)
    bodies: list[StateBody] = field(default_factory=list)
    #: states with a body line that did not parse (where it leads is unknown)
    broken_bodies: set[str] = field(default_factory=set)
