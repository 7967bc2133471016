"""The semantic pass: is this parsed behaviour a machine that can run?

Every problem is reported at once, sorted by position: unknown or misplaced
library names, duplicate declarations, states without bodies or bodies
without states, calls of undeclared names, conditions used as actions,
unknown, missing, repeated or mistyped parameters, transitions to undeclared
states, unreachable states. A behaviour without errors becomes a
:class:`Machine`: its lines with every parameter typed - a literal, or a
reference to a world-model variable resolved every tick.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..runtime.params import Param, ParamType, closest, did_you_mean
from .diagnostics import Problem, error, note, warning
from ..declarations import CallSpec, ValueKind
from .library import Library
from .parser import parse_source
from .source import SourceError, SourceFile, read_source
from .syntax import SECTIONS, Alias, Behaviour, BodyLine, Call, Pos, StateBody, Value
from .world import COURSE_VARIABLE, is_known_variable

#: change_state's special targets
LAST_STATE = "last_state"
TERMINATE = "terminate"
SPECIAL_TARGETS = (LAST_STATE, TERMINATE)

_IDENTIFIER = re.compile(r"^[^\W\d]\w*$")
_VARIABLE_NAME = re.compile(r"^[^\W\d]\w*(?:\.\w+)*$")


@dataclass(frozen=True)
class Literal:
    """A parameter value known when the file is loaded."""

    value: Any


@dataclass(frozen=True)
class VariableRef:
    """A parameter value read from the world model every tick."""

    name: str
    type: ParamType


Bound = Literal | VariableRef


@dataclass(frozen=True)
class CheckedCall:
    """A call resolved to its library declaration, every parameter typed."""

    call: Call
    spec: CallSpec
    args: Mapping[str, Bound]

    @property
    def label(self) -> str:
        """``alias (library_name)``, or just the name when they are the same."""
        return self.call.name if self.call.name == self.spec.name else f"{self.call.name} ({self.spec.name})"

    def state_targets(self) -> list[str]:
        return [b.value for p in self.spec.params if p.type is ParamType.STATE
                for b in [self.args.get(p.name)] if isinstance(b, Literal)]


@dataclass(frozen=True)
class CheckedLine:
    source: BodyLine
    conditions: tuple[CheckedCall, ...]
    actions: tuple[CheckedCall, ...]

    @property
    def pos(self) -> Pos:
        return self.source.pos


@dataclass
class State:
    name: str
    declared: Pos
    body: Pos | None = None
    lines: list[CheckedLine] = field(default_factory=list)

    def targets(self) -> list[tuple[str, CheckedLine]]:
        return [(t, line) for line in self.lines for c in line.actions for t in c.state_targets()]


@dataclass
class Machine:
    """A checked behaviour, ready for the controller (and for ``graph``)."""

    path: str
    lines: tuple[str, ...]
    states: dict[str, State]
    initial: str

    def can_leave(self, state: str) -> bool:
        """Whether any line of ``state`` can change state (or terminate)."""
        return bool(self.states[state].targets())


@dataclass
class CheckResult:
    path: str
    lines: tuple[str, ...]
    problems: list[Problem]
    machine: Machine | None

    @property
    def ok(self) -> bool:
        return not any(p.is_error for p in self.problems)


def check_file(path: str, library: Library) -> CheckResult:
    """Read, parse and check ``path``; never raises for a bad file."""
    try:
        source = read_source(path)
    except SourceError as exc:
        return CheckResult(exc.path, exc.lines, [exc.problem], None)
    return check_source(source, library)


def check_source(source: SourceFile, library: Library) -> CheckResult:
    behaviour, problems = parse_source(source)
    if any(p.message.startswith("this file uses the older") for p in problems):
        return CheckResult(source.path, source.lines, problems, None)
    checker = _Checker(behaviour, library, problems)
    machine = checker.run()
    problems.sort(key=Problem.sort_key)
    ok = not any(p.is_error for p in problems)
    return CheckResult(source.path, source.lines, problems, machine if ok else None)


def _end_of_file(lines: tuple[str, ...]) -> tuple[int, int]:
    if not lines:
        return 1, 1
    return len(lines), len(lines[-1]) + 1


#: a number as a behaviour file writes it: ASCII digits only (Python's float() also takes Arabic-Indic and
#: full-width digits and '1_000', which no reader of the file would take for the same number)
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_NOT_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
#: integers a parameter can mean: a counter or a count, not a 400-digit number
_MAX_INTEGER_DIGITS = 18


def _number(text: str) -> float | None:
    return float(text) if _NUMBER.fullmatch(text) else None


def _integer(text: str) -> int | None:
    if not _INTEGER.fullmatch(text) or len(text.lstrip("+-")) > _MAX_INTEGER_DIGITS:
        return None
    return int(text)


def _number_like(text: str) -> bool:
    """Text Python would read as a number although the file's rules do not (non-ASCII digits, '1_000')."""
    try:
        float(text)
    except ValueError:
        return False
    return True


_BOOLEANS = {"true": True, "false": False, "1": True, "0": False}
_WANT = {ParamType.NUMBER: "a number", ParamType.INTEGER: "an integer", ParamType.BOOLEAN: "true or false"}
_COMPATIBLE_VARIABLES = {
    ParamType.NUMBER: (ParamType.NUMBER, ParamType.INTEGER),
    ParamType.INTEGER: (ParamType.INTEGER, ParamType.NUMBER),
    ParamType.BOOLEAN: (ParamType.BOOLEAN,),
}


class _Checker:
    def __init__(self, behaviour: Behaviour, library: Library, problems: list[Problem]) -> None:
        self.b = behaviour
        self.library = library
        self.problems = problems
        #: local name -> (alias, spec or None when its library name is unknown)
        self.aliases: dict[str, tuple[Alias, CallSpec | None]] = {}
        self.state_names: list[str] = []
        self.states: dict[str, State] = {}

    def err(self, message: str, pos: Pos, length: int = 1, notes: Iterable[Problem] = ()) -> None:
        self.problems.append(error(message, pos.line, pos.column, length, tuple(notes)))

    def run(self) -> Machine | None:
        self._sections()
        self._aliases()
        self._states()
        bodies = self._bodies()
        self.guessed_targets: dict[str, set[str]] = {}
        for body in self.b.bodies:
            checked = [self._line(line) for line in body.lines]
            if body is bodies.get(body.name) and body.name in self.states:
                self.states[body.name].lines = [c for c in checked if c is not None]
                # a line with an error still shows where it meant to go (for reachability)
                self.guessed_targets[body.name] = {
                    a.value.text for line, c in zip(body.lines, checked) if c is None
                    for call in line.actions for a in call.args if a.value.text in self.states}
        if not self.states:
            if not any(p.is_error for p in self.problems):
                at = next((h.pos for h in self.b.sections if h.name == "States"), None)
                line, column = (at.line, at.column) if at else _end_of_file(self.b.lines)
                self.problems.append(error("the behaviour has no states: declare at least one under @States "
                                           "('+ name') and give it its lines under @FSM", line, column,
                                           len("@States") if at else 1))
            return None
        initial = self.state_names[0]
        self._reachability(initial)
        return Machine(self.b.path, self.b.lines, self.states, initial)

    # Sections ------------------------------------------------------------------

    def _sections(self) -> None:
        seen: dict[str, Pos] = {}
        resembled: set[str] = set()  # misspelt sections, read as the one they resemble
        for header in self.b.sections:
            if header.name not in SECTIONS:
                resembled.add(closest(header.name, SECTIONS) or "")
                self.err(f"unknown section '@{header.name}'"
                         + did_you_mean("@" + header.name, [f"@{s}" for s in SECTIONS])
                         + " (sections: @Actions, @Conditions, @States, @FSM)",
                         header.pos, len(header.name) + 1)
            elif header.name in seen:
                first = seen[header.name]
                self.err(f"section '@{header.name}' appears twice (each section at most once; its "
                         "declarations are still read)", header.pos, len(header.name) + 1,
                         [note("first here", first.line, first.column, len(header.name) + 1)])
            else:
                seen[header.name] = header.pos
        line, column = _end_of_file(self.b.lines)
        for required, what in (("States", "declares the states"), ("FSM", "holds the state bodies")):
            if required not in seen and required not in resembled and self.b.sections:
                self.problems.append(error(f"missing section '@{required}' (it {what})", line, column))
        self.has_states_section = "States" in seen or "States" in resembled

    # Declarations ----------------------------------------------------------------

    def _aliases(self) -> None:
        for alias in self.b.aliases:
            kind = "action" if alias.section == "Actions" else "condition"
            spec = self.library.get(alias.target) if alias.target else None
            if not alias.target:
                pass  # a declaration that did not parse: already reported
            elif spec is None:
                self.err(f"unknown {kind} '{alias.target}'"
                         + (did_you_mean(alias.target, self.library.names(kind))
                            or did_you_mean(alias.target, self.library.names()))
                         + " (python -m robomagellan library lists them)", alias.target_pos, len(alias.target))
            elif spec.kind != kind:
                other = "@Conditions" if spec.kind == "condition" else "@Actions"
                self.err(f"'{alias.target}' is {'a condition' if spec.kind == 'condition' else 'an action'}, "
                         f"not {'an action' if kind == 'action' else 'a condition'}: declare it under {other}",
                         alias.target_pos, len(alias.target))
                spec = None
            previous = self.aliases.get(alias.local)
            if previous is not None:
                first = previous[0]
                where = "" if first.section == alias.section else f" under @{first.section}"
                self.err(f"'{alias.local}' is already declared{where} (line {first.local_pos.line})",
                         alias.local_pos, len(alias.local),
                         [note(f"'{alias.local}' first declared here", first.local_pos.line,
                               first.local_pos.column, len(alias.local))])
                continue
            self.aliases[alias.local] = (alias, spec)

    def _states(self) -> None:
        first: dict[str, Pos] = {}
        for decl in self.b.states:
            if decl.name in SPECIAL_TARGETS:
                self.err(f"'{decl.name}' is a reserved target of change_state; choose another state name",
                         decl.pos, len(decl.name))
                continue
            if decl.name in first:
                f = first[decl.name]
                self.err(f"state '{decl.name}' is declared twice", decl.pos, len(decl.name),
                         [note("first declared here", f.line, f.column, len(decl.name))])
                continue
            first[decl.name] = decl.pos
            self.state_names.append(decl.name)
            self.states[decl.name] = State(decl.name, decl.pos)

    def _bodies(self) -> dict[str, StateBody]:
        firsts: dict[str, StateBody] = {}
        for body in self.b.bodies:
            if body.name in firsts:
                f = firsts[body.name]
                self.err(f"state '{body.name}' already has a body (line {f.pos.line}); put all its lines "
                         "under one '+ " + body.name + "'", body.pos, len(body.name),
                         [note("first body here", f.pos.line, f.pos.column, len(body.name))])
                continue
            firsts[body.name] = body
            if body.name in self.states:
                self.states[body.name].body = body.pos
            elif self.has_states_section:
                self.err(f"body for undeclared state '{body.name}'"
                         + (did_you_mean(body.name, self.state_names)
                            or f" (declare it under @States: '+ {body.name}')"),
                         body.pos, len(body.name))
            elif body.name not in SPECIAL_TARGETS:
                # no @States section (reported once): take the bodies as the declarations
                self.state_names.append(body.name)
                self.states[body.name] = State(body.name, body.pos, body.pos)
        for name, state in self.states.items():
            if state.body is None:
                self.problems.append(warning(f"state '{name}' is declared but has no body", state.declared.line,
                                             state.declared.column, len(name)))
        return firsts

    # Lines -------------------------------------------------------------------------

    def _resolve(self, call: Call, role: str, line: BodyLine) -> CallSpec | None:
        entry = self.aliases.get(call.name)
        n = len(call.name)
        if entry is None:
            kind = "action" if role == "action" else "condition"
            section = "@Actions" if kind == "action" else "@Conditions"
            pool = [a for a, (al, _) in self.aliases.items() if al.section == section[1:]]
            hint = did_you_mean(call.name, pool)
            if not hint:
                spec = self.library.get(call.name)
                if spec is not None:
                    hint = (f" (to use the library's {spec.kind} declare it under "
                            f"{'@Actions' if spec.kind == 'action' else '@Conditions'}: "
                            f"'+ {call.name} : {call.name}')")
            self.err(f"'{call.name}' is not declared in {section}{hint}", call.pos, n)
            return None
        alias, spec = entry
        if spec is None:
            return None  # its declaration is already reported
        if role == "condition" and spec.kind == "action":
            self.err(f"'{call.name}' is an action: only conditions go before '>>'", call.pos, n)
            return None
        if role == "action" and spec.kind == "condition":
            if line.conditional:
                self.err(f"'{call.name}' is a condition: only actions go after '>>' (join conditions with "
                         "'&&' before '>>')", call.pos, n)
            else:
                self.err(f"'{call.name}' is a condition: alone on a line it does nothing; write "
                         f"'{call.name}(...) >> action(...)'", call.pos, n)
            return None
        return spec

    def _line(self, line: BodyLine) -> CheckedLine | None:
        conditions = [self._call(c, "condition", line) for c in line.conditions]
        actions = [self._call(c, "action", line) for c in line.actions]
        if any(c is None for c in conditions) or any(a is None for a in actions):
            return None
        return CheckedLine(line, tuple(conditions), tuple(actions))  # type: ignore[arg-type]

    def _call(self, call: Call, role: str, line: BodyLine) -> CheckedCall | None:
        spec = self._resolve(call, role, line)
        if spec is None:
            return None
        label = call.name if call.name == spec.name else f"{call.name} ({spec.name})"
        given: dict[str, tuple[Param, Value, Pos, str]] = {}
        misspelt: set[str] = set()  # parameters an unknown name was probably meant to be
        ok = True
        for arg in call.args:
            p = spec.params.lookup(arg.name)
            if p is None:
                meant = closest(arg.name, spec.params.all_names())
                if meant is not None:
                    misspelt.add(spec.params.lookup(meant).name)
                names = [q.name for q in spec.params]
                listing = f" (parameters: {', '.join(names)})" if names else " (it takes none)"
                self.err(f"{label} has no parameter '{arg.name}'" + did_you_mean(arg.name, spec.params.all_names())
                         + listing, arg.pos, len(arg.name))
                ok = False
                continue
            if p.name in given:
                _, _, first_pos, first_name = given[p.name]
                same = "" if first_name == arg.name else f" ('{first_name}' and '{arg.name}' are the same parameter)"
                self.err(f"parameter '{p.name}' of {label} is given twice{same}", arg.pos, len(arg.name),
                         [note("first given here", first_pos.line, first_pos.column, len(first_name))])
                ok = False
                continue
            given[p.name] = (p, arg.value, arg.pos, arg.name)
        for p in spec.params:
            if p.required and p.name not in given and p.name not in misspelt:
                alias = f" (or '{p.aliases[0]}')" if p.aliases else ""
                self.err(f"{label} needs parameter '{p.name}'{alias}: {p.describe_type()}"
                         + (f" ({p.doc})" if p.doc else ""), call.pos, len(call.name))
                ok = False
        kinds: Mapping[str, ValueKind] = {}
        if spec.refine is not None:
            raw = {name: v.text for name, (_, v, _, _) in given.items()}
            kinds, refine_errors = spec.refine(raw)
            for pname, message in refine_errors:
                if pname in given:
                    v = given[pname][1]
                    self.err(message, v.pos, v.length)
                    ok = False
        bound: dict[str, Bound] = {}
        for name, (p, value, _, _) in given.items():
            b = self._value(p, value, kinds.get(name), label)
            if b is None:
                ok = False
            else:
                bound[name] = b
        for p in spec.params:
            if p.name not in bound and not p.required:
                bound[p.name] = Literal(p.default)
        return CheckedCall(call, spec, bound) if ok else None

    # Values ------------------------------------------------------------------------

    def _value(self, p: Param, value: Value, kind: ValueKind | None, label: str) -> Bound | None:
        text = value.text
        where = f"parameter '{p.name}' of {label}"

        def fail(message: str) -> None:
            self.err(message, value.pos, value.length)

        type_ = kind.type if kind is not None else p.type
        source = kind.source if kind is not None else "either"
        hint = kind.hint if kind is not None else ""
        if type_ in (ParamType.NUMBER, ParamType.INTEGER, ParamType.BOOLEAN):
            literal: Any = None
            if not value.quoted:
                if type_ is ParamType.NUMBER:
                    literal = _number(text)
                    if (literal is not None and not math.isfinite(literal)) or _NOT_FINITE.fullmatch(text):
                        fail(f"{where} must be a finite number, got '{text}'")
                        return None
                elif type_ is ParamType.INTEGER:
                    literal = _integer(text)
                else:
                    literal = _BOOLEANS.get(text)
            if literal is not None:
                if source == "variable":
                    fail(f"'{text}' is not a world-model variable{hint}")
                    return None
                return self._bounded(p, literal, value, where)
            if not value.quoted and _VARIABLE_NAME.match(text) and text not in _BOOLEANS:
                if source == "literal":
                    fail(f"{where}: '{text}' is not {_WANT[type_]}{hint}")
                    return None
                return self._variable(text, type_, value, where)
            if type_ is ParamType.INTEGER and not value.quoted and _number(text) is not None:
                fail(f"{where} expects an integer, got '{text}'"
                     + (f" (at most {_MAX_INTEGER_DIGITS} digits)" if _INTEGER.fullmatch(text) else ""))
            elif not value.quoted and type_ is not ParamType.BOOLEAN and _number_like(text):
                fail(f"{where} expects {_WANT[type_]}, got '{text}': write numbers with the digits 0-9, "
                     "a '.' and an exponent (e.g. 1500 or 1.5e3), nothing else")
            else:
                shown = f'"{text}"' if value.quoted else f"'{text}'"
                fail(f"{where} expects {_WANT[type_]}"
                     + ("" if source == "literal" else " or a world-model variable") + f", got {shown}"
                     + (" (true and false are written without quotes)" if type_ is ParamType.BOOLEAN
                        and value.quoted else ""))
            return None
        if type_ is ParamType.STATE:
            if text in self.states or text in SPECIAL_TARGETS:
                return Literal(text)
            if not self.has_states_section and any(b.name == text for b in self.b.bodies):
                return Literal(text)
            suggestion = did_you_mean(text, [*self.state_names, *SPECIAL_TARGETS])
            fail(f"'{text}' is not a declared state"
                 + (suggestion or f" (declare it under @States, or use {LAST_STATE} or {TERMINATE})"))
            return None
        if type_ is ParamType.NAME:
            if value.quoted or not _IDENTIFIER.match(text):
                fail(f"{where} expects a name (letters, digits and '_', not starting with a digit), got '{text}'")
                return None
            return Literal(text)
        if type_ is ParamType.VARIABLE:
            if is_known_variable(text, self.library):
                return Literal(text)
            fail(f"unknown world-model variable '{text}'" + self._variable_hint(text))
            return None
        if type_ is ParamType.CHOICE:
            if text in p.choices:
                return Literal(text)
            fail(f"{where} must be one of {', '.join(p.choices)}; got '{text}'" + did_you_mean(text, p.choices))
            return None
        return Literal(text)  # TEXT

    def _bounded(self, p: Param, literal: Any, value: Value, where: str) -> Bound | None:
        low, high = p.minimum, p.maximum
        if (low is not None and literal < low) or (high is not None and literal > high):
            if low is not None and high is not None:
                rule = f"between {low:g} and {high:g}"
            elif low is not None:
                rule = f">= {low:g}"
            else:
                rule = f"<= {high:g}"
            self.err(f"{where} must be {rule}, got {value.text}" + (f" ({p.doc})" if p.doc else ""),
                     value.pos, value.length)
            return None
        return Literal(literal)

    def _variable_hint(self, name: str) -> str:
        return did_you_mean(name, [v.name for v in self.library.variables()]) or \
            " (python -m robomagellan library lists the variables)"

    def _variable(self, name: str, type_: ParamType, value: Value, where: str) -> Bound | None:
        spec = self.library.variable(name)
        if spec is None and not COURSE_VARIABLE.match(name):
            self.err(f"{where} expects {_WANT[type_]} or a world-model variable; '{name}' is neither"
                     + self._variable_hint(name), value.pos, value.length)
            return None
        if spec is not None and spec.type not in _COMPATIBLE_VARIABLES[type_]:
            self.err(f"{where} expects {_WANT[type_]}; variable '{name}' is {spec.type.value}",
                     value.pos, value.length)
            return None
        return VariableRef(name, type_)

    # Reachability ---------------------------------------------------------------------

    def _reachability(self, initial: str) -> None:
        # last_state only ever returns to a state already visited, so it adds no edge.
        seen = {initial}
        todo = [initial]
        while todo:
            name = todo.pop()
            if name in self.b.broken_bodies:
                return  # a line of a reached state did not parse: it may lead anywhere
            targets = {t for t, _ in self.states[name].targets()} | self.guessed_targets.get(name, set())
            for target in sorted(targets):
                if target in self.states and target not in seen:
                    seen.add(target)
                    todo.append(target)
        for name, state in self.states.items():
            if name not in seen and state.body is not None:
                self.problems.append(warning(
                    f"state '{name}' is unreachable: no change_state leads to it from the initial state "
                    f"'{initial}'", state.body.line, state.body.column, len(name)))
