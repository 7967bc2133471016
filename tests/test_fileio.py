"""Reading YAML: libyaml's fast parser and the pure-Python one give the same documents; mistakes get the
pure-Python parser's message, with the line."""

from pathlib import Path

import pytest
import yaml

from robomagellan import fileio

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted([*ROOT.glob("maps/**/*.yaml"), *ROOT.glob("robomagellan/data/**/*.yaml")])


def test_there_are_shipped_files_to_compare():
    assert len(SHIPPED) >= 8 and hasattr(yaml, "CSafeLoader")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_fast_parser_reads_every_shipped_file_as_the_pure_python_one(path, monkeypatch):
    fast = fileio.read_yaml(path)
    monkeypatch.setattr(fileio, "_FAST_LOADER", yaml.SafeLoader)
    slow = fileio.read_yaml(path)
    assert fast.data == slow.data and fast.lines == slow.lines and fast.lines


@pytest.mark.parametrize("text, line, says", [
    ("a: 1\n b: 2\n", 2, "mapping values are not allowed here"),
    ("a: [1, 2\n", 2, "expected ',' or ']', but got '<stream end>'"),
    ("\t a: 1\n", 1, "found character '\\t' that cannot start any token"),
])
def test_a_yaml_mistake_says_what_and_where(tmp_path, text, line, says):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(fileio.ConfigError) as caught:
        fileio.read_yaml(path)
    assert caught.value.line == line and says in str(caught.value)
