"""Parsing a behaviour file into :mod:`.syntax` nodes, reporting every syntax error.

The file is cut into logical lines (:mod:`.source`) and each line is parsed
on its own with the lark grammar (``grammar.lark``), using the start symbol
for its kind. A bad line yields one precise message and parsing goes on, so
a file with five mistakes gets five errors, not one and a cascade.
"""

from __future__ import annotations

import re

from lark import Lark, Token, Tree, UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from ..runtime.params import closest
from .diagnostics import Problem, error
from .source import LogicalLine, SourceFile, logical_lines
from .syntax import (SECTIONS, Alias, Argument, Behaviour, BodyLine, Call, Pos, SectionHeader, StateBody, StateDecl,
                     Value)

_PARSER = Lark.open(
    "grammar.lark",
    rel_to=__file__,
    parser="lalr",
    lexer="contextual",
    start=["section_line", "alias_decl", "state_decl", "body_line"],
    propagate_positions=True,
    maybe_placeholders=True,
)

OLD_GRAMMAR_MESSAGE = (
    "this file uses the older bruce_main grammar (@Declarations with 'function_name:' and "
    "'next_state:' entries), which bruce_main_2 and robomagellan do not read; rewrite it with "
    "@Actions, @Conditions, @States and @FSM sections (see docs/behaviour-language.md, "
    "\"The older bruce_main grammar\")"
)

_ESCAPES = {"\\": "\\", '"': '"', "n": "\n", "t": "\t"}
_SECTION_NAME = re.compile(r"\s*@\s*([^\W\d]\w*)?")
_TRAILING_NAME = re.compile(r"([^\W\d]\w*)\s*:?\s*$")


class _LineError(Exception):
    def __init__(self, problem: Problem) -> None:
        super().__init__(problem.message)
        self.problem = problem


class _Line:
    """Maps positions inside one logical line back to the file."""

    def __init__(self, logical: LogicalLine) -> None:
        self.logical = logical
        self.text = logical.text
        self._rows = logical.text.split("\n")

    def pos(self, line: int, column: int) -> Pos:
        return Pos(self.logical.line + line - 1, column)

    def token_pos(self, tok: Token) -> Pos:
        return self.pos(tok.line or 1, tok.column or 1)

    def end_pos(self) -> Pos:
        """Just after the last non-blank character (where 'expected ...' points)."""
        for k in range(len(self._rows) - 1, -1, -1):
            row = self._rows[k].rstrip()
            if row:
                return self.pos(k + 1, len(row) + 1)
        return self.pos(1, 1)

    def before(self, pos: Pos) -> str:
        """The line's text before ``pos``."""
        k = pos.line - self.logical.line
        return "\n".join(self._rows[:k] + [self._rows[k][: pos.column - 1]]) if k < len(self._rows) else self.text

    def error(self, message: str, pos: Pos, length: int = 1) -> _LineError:
        return _LineError(error(message, pos.line, pos.column, length))


def _parse(line: _Line, start: str) -> Tree:
    try:
        return _PARSER.parse(line.text, start=start)
    except UnexpectedInput as exc:
        raise _LineError(_describe(exc, line, start)) from None


def _describe(exc: UnexpectedInput, line: _Line, start: str) -> Problem:
    """Turn lark's parser state into a message a behaviour author understands."""
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        expected = set(exc.expected)
        at_end = tok.type == "$END"
        pos = line.end_pos() if at_end else line.token_pos(tok)
        found = "" if at_end else str(tok)
    elif isinstance(exc, UnexpectedCharacters):
        expected = set(exc.allowed or ())
        pos = line.pos(exc.line, exc.column)
        found = exc.char
        at_end = False
        tok = None
    else:  # UnexpectedEOF
        expected = set(getattr(exc, "expected", ()) or ())
        pos, found, at_end, tok = line.end_pos(), "", True, None
    before = line.before(pos).rstrip()
    shown = found.split("\n")[0]
    length = max(1, len(shown))

    def err(message: str, p: Pos = pos, n: int = length) -> Problem:
        return error(message, p.line, p.column, n)

    if found == '"' or (found.startswith('"') and not found.endswith('"')):
        return err("unterminated string: add the closing '\"'", n=1)
    if start == "section_line":
        return err(f"unexpected '{shown}' after the section name (a section line is just '@Name')")
    if start == "alias_decl":
        if "COLON" in expected:
            name = _TRAILING_NAME.search(before)
            local = name.group(1) if name else "local_name"
            if at_end:
                return err(f"expected ':' after '{local}' (write '+ {local} : library_name')")
            return err(f"expected ':' after '{local}', found '{shown}' (write '+ {local} : library_name'; "
                       "names are one word of letters, digits and '_')")
        if at_end:
            return err("expected a library name after ':'" if before.endswith(":") else "expected a name after '+'")
        if expected == {"$END"}:
            return err(f"unexpected '{shown}' after the declaration (write '+ local_name : library_name')")
        return err(f"'{shown}' is not a name (names are letters, digits and '_', not starting with a digit)")
    if start == "state_decl":
        if at_end:
            return err("expected a state name after '+'")
        if found.startswith(":"):
            return err("a state is declared as '+ state_name'; 'local : library_name' belongs in "
                       "@Actions and @Conditions")
        if expected == {"$END"} or _LEADING_NAME.fullmatch(before.rstrip()):
            return err(f"unexpected '{shown}' after the state name (a state name is one word of letters, "
                       "digits and '_'; the state's lines go on the following lines)")
        return err(f"'{shown}' is not a state name (names are letters, digits and '_', not starting with a digit)")
    # body_line
    if found.startswith(">") and ("ARROW" in expected or "NAME" in expected or expected == {"AND", "$END"}):
        return err("only one '>>' per line: 'conditions >> actions' (a third '>' or a second arrow "
                   "is an error)", n=1)
    if expected >= {"RAW", "STRING"}:
        name = _TRAILING_NAME.search(before)
        param = name.group(1) if name else "?"
        return err(f"missing value for parameter '{param}'", n=1)
    if expected == {"COLON"}:
        name = _TRAILING_NAME.search(before)
        param = name.group(1) if name else "?"
        return err(f"expected ':' after parameter name '{param}' (write '{param}: value')")
    if expected == {"COMMA", "RPAR"}:
        if found == "(":
            return err("'(' cannot appear in an unquoted value; put the text in double quotes")
        if before.endswith('"'):
            return err(f"unexpected '{shown}' after the quoted value; expected ',' or ')'")
        return err(f"expected ',' or ')', found '{shown}'")
    if "ARROW" in expected or (tok is not None and tok.type == "ARROW"):
        if found.startswith(">"):
            return err("only one '>>' per line: 'conditions >> actions' (a third '>' or a second arrow "
                       "is an error)", n=1)
        if found == ")":
            return err("unmatched ')'", n=1)
        if found == "(":
            return err("unexpected '(' after a call (calls cannot be nested)", n=1)
        return err(f"unexpected '{shown}' after the call; join calls with '&&' and put conditions "
                   "before '>>'")
    if expected == {"LPAR"}:
        name = _TRAILING_NAME.search(before)
        callee = name.group(1) if name else "name"
        if at_end:
            return err(f"expected '(' after '{callee}': a call is written '{callee}(...)', even "
                       "without parameters")
        return err(f"unexpected '{shown}' after '{callee}': expected '(' (names are letters, digits and '_')")
    if "NAME" in expected:
        if before.endswith(","):
            if found == ")" or at_end:
                return err("expected a parameter after ','; remove the trailing ','")
            return err(f"expected a parameter name, found '{shown}' (parameters are written 'name: value')")
        if before.endswith("("):
            return err(f"expected a parameter name, found '{shown}' (parameters are named: 'name: value')")
        if before.endswith(">"):
            return err("expected an action after '>>'" if at_end else
                       f"expected an action after '>>', found '{shown}'")
        if before.endswith("&"):
            return err("expected a call after '&&'" if at_end else f"expected a call after '&&', found '{shown}'")
        return err(f"expected a call such as 'name(...)', found '{shown}'")
    return err(f"unexpected '{shown}'" if shown else "unexpected end of line")


def _unquote(tok: Token, line: _Line) -> str:
    body = str(tok)[1:-1]
    out: list[str] = []
    i = 0
    while i < len(body):
        ch = body[i]
        if ch == "\\":
            nxt = body[i + 1]
            if nxt not in _ESCAPES:
                p = line.token_pos(tok)
                raise line.error(f"unknown escape '\\{nxt}' in string (use \\\\ \\\" \\n or \\t)",
                                 Pos(p.line, p.column + 1 + i), 2)
            out.append(_ESCAPES[nxt])
            i += 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def _call(tree: Tree, line: _Line) -> Call:
    name_tok: Token = tree.children[0]
    args: list[Argument] = []
    for arg in tree.children[1:]:
        if arg is None:
            continue
        key: Token = arg.children[0]
        vtok: Token = arg.children[1].children[0]
        if vtok.type == "STRING":
            value = Value(_unquote(vtok, line), True, line.token_pos(vtok), len(str(vtok)))
        else:
            value = Value(str(vtok), False, line.token_pos(vtok), len(str(vtok)))
        args.append(Argument(str(key), line.token_pos(key), value))
    return Call(str(name_tok), line.token_pos(name_tok), tuple(args))


def _body_line(tree: Tree, line: _Line) -> BodyLine:
    groups = [c for c in tree.children if isinstance(c, Tree)]
    calls = [tuple(_call(c, line) for c in g.children if isinstance(c, Tree)) for g in groups]
    first = calls[0][0].pos
    if len(calls) == 2:
        return BodyLine(first, calls[0], calls[1], True)
    return BodyLine(first, (), calls[0], False)


_LEADING_NAME = re.compile(r"(\s*\+\s*)([^\W\d]\w*)")


def _leading_name(logical: LogicalLine) -> tuple[str, Pos] | None:
    """The name right after ``+`` in a declaration that failed to parse, if any."""
    m = _LEADING_NAME.match(logical.text)
    if m is None:
        return None
    return m.group(2), Pos(logical.line, len(m.group(1)) + 1)


def section_name(logical: LogicalLine) -> str | None:
    m = _SECTION_NAME.match(logical.text)
    return m.group(1) if m else None


def parse_source(source: SourceFile) -> tuple[Behaviour, list[Problem]]:
    """Parse every logical line; returns the behaviour and the syntax problems."""
    behaviour = Behaviour(source.path, source.lines)
    problems: list[Problem] = []
    logical, _ = logical_lines(source)
    for ll in logical:
        if ll.kind == "section" and section_name(ll) == "Declarations":
            col = ll.text.index("@") + 1
            return behaviour, [error(OLD_GRAMMAR_MESSAGE, ll.line, col, len("@Declarations"))]
    if not logical:
        what = "the file is empty" if not source.text.strip() else "the file has no sections"
        line = max(1, len(source.lines))
        return behaviour, [error(f"{what}: a behaviour needs @States and @FSM sections "
                                 "(see docs/behaviour-language.md)", line, 1)]
    section: str | None = None
    body: StateBody | None = None
    for ll in logical:
        line = _Line(ll)
        try:
            if ll.unclosed is not None:
                open_line, open_col = ll.unclosed
                raise line.error("missing ')': this '(' is never closed", Pos(open_line, open_col))
            if ll.kind == "section":
                at = Pos(ll.line, ll.text.index("@") + 1)
                name = section_name(ll)
                body = None
                if name is None:
                    section = "?"
                    raise line.error("missing section name after '@' (one of @Actions, @Conditions, "
                                     "@States, @FSM)", at)
                behaviour.sections.append(SectionHeader(name, at))
                # A misspelt section (reported by the checker) is read as the one it resembles,
                # so its declarations do not turn into a cascade of "not declared" errors.
                section = name if name in SECTIONS else (closest(name, SECTIONS) or "?")
                _parse(line, "section_line")
                continue
            if section == "?":
                continue  # lines of an unknown section: reported once, at its header
            if ll.kind == "plus":
                if section in ("Actions", "Conditions"):
                    try:
                        tree = _parse(line, "alias_decl")
                    except _LineError:
                        # keep the name declared (unusable), so its calls are not reported again
                        local_name = _leading_name(ll)
                        if local_name is not None:
                            behaviour.aliases.append(Alias(section, local_name[0], local_name[1], "", local_name[1]))
                        raise
                    local, target = tree.children
                    behaviour.aliases.append(Alias(section, str(local), line.token_pos(local),
                                                   str(target), line.token_pos(target)))
                    continue
                try:
                    tok = _parse(line, "state_decl").children[0]
                    name, pos = str(tok), line.token_pos(tok)
                    failure = None
                except _LineError as exc:
                    # still declare the name it starts with: one mistake, one error
                    leading = _leading_name(ll)
                    if leading is None:
                        raise
                    (name, pos), failure = leading, exc
                if section == "States":
                    behaviour.states.append(StateDecl(name, pos))
                else:
                    body = StateBody(name, pos)
                    behaviour.bodies.append(body)
                if failure is not None:
                    raise failure
                continue
            first_col = len(ll.text) - len(ll.text.lstrip()) + 1
            here = Pos(ll.line, first_col)
            if section != "FSM":
                raise line.error(f"unexpected text in @{section}: declarations start with '+' "
                                 f"(only @FSM has state bodies)", here)
            if body is None:
                raise line.error("this line belongs to no state: start a state's body with '+ state_name'", here)
            try:
                body.lines.append(_body_line(_parse(line, "body_line"), line))
            except _LineError:
                behaviour.broken_bodies.add(body.name)
                raise
        except _LineError as exc:
            problems.append(exc.problem)
    return behaviour, problems
