"""The one YAML reader: safe on any bytes, bounded in time and memory, strict about keys.

A YAML file is small and written by hand, but whatever a file holds, reading
it ends quickly with a value or with one :class:`ConfigError` line:

- aliases are bounded: the document as its aliases expand it may hold at
  most :data:`MAX_NODES` values ("billion laughs", 400 bytes that expand to
  10^9 values, is refused at its first alias past the budget);
- nesting is bounded at :data:`MAX_DEPTH` levels (the deepest shipped file
  has 4; 1000 ``[`` would otherwise exhaust Python's recursion);
- numbers are bounded: an integer of more than :data:`MAX_INTEGER_DIGITS`
  digits is no physical quantity (and 5000 digits stop Python's ``int``);
- a key given twice in one mapping is an error naming both lines (YAML
  says keys are unique; PyYAML silently keeps the last one);
- tags are YAML's own safe ones (PyYAML's ``SafeLoader``): no Python objects;
- ``1e-3`` is a number, as in YAML 1.2 (PyYAML's YAML 1.1 reads it as text).

The bounds are checked on libyaml's event stream before any value is built,
in one pass whose cost is linear in the file's size.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from .documents import Document
from .files import ConfigError, read_text

#: values in a document as its aliases expand it; a hand-written file holds a few hundred
MAX_NODES = 250_000
#: levels of nesting (mappings and lists inside one another)
MAX_DEPTH = 64
#: digits of an integer: 2^63 has 19, no field needs more
MAX_INTEGER_DIGITS = 19



class _Refused(Exception):
    """A bound or a rule broken; becomes the file's ConfigError with this line."""

    def __init__(self, message: str, line: int | None) -> None:
        super().__init__(message)
        self.line = line


def _check_events(text: str, parser_type: type) -> None:
    """Walk the events once, checking the nesting and the values as the aliases expand them."""
    loader = parser_type(text)
    try:
        #: for each open collection, the values it holds so far as aliases expand them
        sizes: list[int] = [0]
        anchors: list[str | None] = []
        anchored: dict[str, int] = {}
        total = 0
        while loader.check_event():
            event = loader.get_event()
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                if len(anchors) == MAX_DEPTH:
                    raise _Refused(f"nested more than {MAX_DEPTH} levels deep: no file of this project needs "
                                   "so many", event.start_mark.line + 1)
                sizes.append(1)
                anchors.append(event.anchor)
                added = 1
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                size, anchor = sizes.pop(), anchors.pop()
                if anchor is not None:
                    anchored[anchor] = size
                sizes[-1] += size
                continue
            elif isinstance(event, yaml.ScalarEvent):
                added = 1
                if event.anchor is not None:
                    anchored[event.anchor] = 1
                sizes[-1] += 1
            elif isinstance(event, yaml.AliasEvent):
                added = anchored.get(event.anchor, 1)
                sizes[-1] += added
            else:
                continue
            total += added
            if total > MAX_NODES:
                raise _Refused(f"holds more than {MAX_NODES} values once its aliases (*name) are expanded: "
                               "an alias bomb, or far more data than such a file holds",
                               event.start_mark.line + 1)
    finally:
        loader.dispose()


def _refuse_integer(node: yaml.ScalarNode) -> None:
    """Refuse an integer's text before Python builds it (5000 digits are a ValueError in ``int``)."""
    text = node.value.lstrip("+-")
    if text[:2].lower() in ("0x", "0o", "0b"):
        text = text[2:]
    digits = sum(ch.isalnum() for ch in text)
    if digits > 2 * MAX_INTEGER_DIGITS:
        raise _Refused(f"a number of {digits} digits: more than any field takes ({MAX_INTEGER_DIGITS} at most)",
                       node.start_mark.line + 1)


def integer_too_large(value: int) -> str | None:
    """Why ``value`` is no number a field takes (beyond a signed 64-bit integer), or None."""
    if abs(value) < 2**63:
        return None
    return f"a number of {len(str(abs(value)))} digits: more than any field takes ({MAX_INTEGER_DIGITS} at most)"


def _refuse_large(value: int, node: yaml.ScalarNode) -> int:
    problem = integer_too_large(value)
    if problem:
        raise _Refused(problem, node.start_mark.line + 1)
    return value


class _Strict:
    """PyYAML's safe constructor with unique keys and bounded integers (mixed into a loader)."""

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        _refuse_integer(node)
        return _refuse_large(super().construct_yaml_int(node), node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # '<<: *defaults': keys given beside it override, by design
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # unhashable: the base class says so
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise _Refused(f"key '{key}' is given twice, on lines {first} and {line} (which one is "
                                   "meant? remove the other)", line)
                seen[key] = line
        return super().construct_mapping(node, deep)


class _PureLoader(_Strict, yaml.SafeLoader):
    """The pure-Python parser: slower, with better messages for a mistake."""


class _FastLoader(_Strict, getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """libyaml's parser where PyYAML was built with it: ~10x faster, the same events, values and line marks."""


#: ``1e-3`` and ``1.5E6`` are numbers, as YAML 1.2 and every user reads them (YAML 1.1, PyYAML's, wants a dot
#: and a signed exponent, ``1.0e-3``, and takes ``1e-3`` for text)
_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$")

for _loader in (_PureLoader, _FastLoader):
    _loader.add_constructor("tag:yaml.org,2002:int", _Strict.construct_yaml_int)
    _loader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+.0123456789"))

#: the loader every file is read with
_LOADER: type = _FastLoader


def _key_lines(node: yaml.Node, prefix: str, out: dict[str, int], seen: set[int]) -> None:
    """``dotted.key[index] -> line`` for every key; a node an alias repeats is walked once."""
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                name = f"{prefix}{key.value}"
                out[name] = key.start_mark.line + 1
                _key_lines(value, name + ".", out, seen)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            name = f"{prefix.rstrip('.')}[{index}]"
            out[name] = item.start_mark.line + 1
            _key_lines(item, name + ".", out, seen)


def _syntax_error(path: Path, text: str) -> ConfigError:
    """The pure-Python parser's message for a file libyaml refused: it says more ("found character '\\t'")."""
    try:
        _check_events(text, _PureLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        return ConfigError(path, f"is not valid YAML: {exc.problem or exc.context or exc}", line=line)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        return ConfigError(path, f"is not valid YAML: character U+{code:04X} (a control character) cannot appear "
                                 "in a YAML file", line=line)
    except yaml.YAMLError as exc:
        return ConfigError(path, f"is not valid YAML: {exc}")
    except _Refused as exc:
        return ConfigError(path, str(exc), line=exc.line)
    return ConfigError(path, "is not valid YAML")


def parse_yaml(text: str, path: str | Path = "<text>") -> Document:
    """``text``'s one document (any value) with the line of every key; a problem is a :class:`ConfigError`."""
    p = Path(path)
    try:
        _check_events(text, _LOADER)
    except _Refused as exc:
        raise ConfigError(p, str(exc), line=exc.line) from None
    except yaml.YAMLError:
        raise _syntax_error(p, text) from None
    except UnicodeEncodeError as exc:  # a lone surrogate: text no UTF-8 file can hold (a file never gives one)
        raise ConfigError(p, f"is not valid text: character U+{ord(exc.object[exc.start]):04X} at offset "
                             f"{exc.start} is half of a UTF-16 pair") from None
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except _Refused as exc:
        raise ConfigError(p, str(exc), line=exc.line) from None
    except yaml.MarkedYAMLError as exc:  # composing (an undefined alias, two documents) or building a value
        mark = exc.problem_mark or exc.context_mark
        what = exc.problem or exc.context
        if isinstance(exc, yaml.composer.ComposerError) and exc.context and exc.problem:
            what = f"{exc.context}, {exc.problem}"  # "expected a single document in the stream, but found ..."
        raise ConfigError(p, f"is not valid YAML: {what}",
                          line=mark.line + 1 if mark is not None else None) from None
    except (yaml.YAMLError, ValueError, OverflowError) as exc:  # a value YAML cannot build (a date 2024-99-99)
        raise ConfigError(p, f"is not valid YAML: {exc}") from None
    finally:
        loader.dispose()
    lines: dict[str, int] = {}
    if node is not None:
        _key_lines(node, "", lines, set())
    return Document(p, data, lines)


def read_yaml(path: str | Path, what: str = "file") -> Document:
    """Load a YAML mapping from the regular file ``path``; any problem is a :class:`ConfigError`."""
    doc = parse_yaml(read_text(path, what), path)
    if not isinstance(doc.data, dict):
        kind = "nothing" if doc.data is None else type(doc.data).__name__
        raise ConfigError(path, f"must be a YAML mapping of keys to values, got {kind}")
    return doc
