"""The original robot's behaviour files: ``check`` output compared with golden files.

The ``.expected`` files hold the exact output (diagnostics, source lines,
carets, summary). Independently of them, the table below states what
ORIGINAL.md section h says is wrong with each file, and the test checks
each reported position by looking at the file's own text.
"""

import re
from pathlib import Path

import pytest

from robomagellan.cli import main

DATA = Path(__file__).parent / "data" / "original_fsm"
FILES = sorted(p.name for p in DATA.glob("*.fsm"))

#: file -> the names reported in errors (from ORIGINAL.md h, not from our output)
KNOWN_MISTAKES = {
    "bruce_main_2__teste.fsm": [],
    "bruce_main_2__teste2.fsm": ["pose.x"],  # compare(arg2: pose.x, arg2Type: float)
    "bruce_main_2__testeAndar1.fsm": ["esperar_botao"],
    "bruce_main_2__testeCompeticao1.fsm": ["esperar_botao"],
    "bruce_main_2__testeCompleto.fsm": ["esperar_botao"],
    "bruce_main_2__testeCone.fsm": [],
    "bruce_main_2__testeConeCompeticao1.fsm": ["esperar_botao"],
    "bruce_main_2__testeDesesperado.fsm": ["correcao", "correcao", "esperar_botao"],  # compare(arg1Type: bool)
    "bruce_main_2__testeHotel.fsm": ["esperar_botao"],
    "bruce_main_2__testeVaiSemNada.fsm": [],
}

_LOCATION = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<col>\d+): (?P<sev>error|warning): ", re.M)


def _check(name, monkeypatch, capsys):
    monkeypatch.chdir(DATA)
    status = main(["check", name])
    return status, capsys.readouterr().out


def test_every_original_file_has_a_golden_file():
    assert len(FILES) == 12
    for name in FILES:
        assert (DATA / name).with_suffix(".expected").is_file(), name


@pytest.mark.parametrize("name", FILES)
def test_check_output_matches_golden(name, monkeypatch, capsys):
    status, out = _check(name, monkeypatch, capsys)
    expected = (DATA / name).with_suffix(".expected").read_text(encoding="utf-8")
    assert out == expected
    has_errors = bool(KNOWN_MISTAKES.get(name, [True]))
    assert status == (2 if has_errors else 0)


@pytest.mark.parametrize("name", sorted(KNOWN_MISTAKES))
def test_errors_point_at_the_mistake_in_the_text(name, monkeypatch, capsys):
    _, out = _check(name, monkeypatch, capsys)
    lines = (DATA / name).read_text(encoding="utf-8").split("\n")
    found = []
    for m in _LOCATION.finditer(out):
        if m["sev"] != "error":
            continue
        text = lines[int(m["line"]) - 1][int(m["col"]) - 1:]
        word = re.match(r"[\w.]+", text).group(0)
        found.append(word)
    assert found == KNOWN_MISTAKES[name]


def test_esperar_botao_reported_in_the_six_files_that_jump_to_it(monkeypatch, capsys):
    # SPEC 3.1 says "8 of 10"; the files themselves: 6 jump to it undeclared,
    # teste and teste2 declare it.
    jumping = [n for n in FILES if "esperar_botao)" in (DATA / n).read_text()]
    undeclared = [n for n in jumping if "+ esperar_botao\n" not in (DATA / n).read_text()]
    assert len(undeclared) == 6
    for name in undeclared:
        _, out = _check(name, monkeypatch, capsys)
        assert "'esperar_botao' is not a declared state" in out


@pytest.mark.parametrize("name", ["bruce_main__backup.fsm", "bruce_main__teste.fsm"])
def test_older_grammar_is_one_clear_error(name, monkeypatch, capsys):
    status, out = _check(name, monkeypatch, capsys)
    assert status == 2
    assert out.count("error:") == 1
    assert "older bruce_main grammar" in out and "@Declarations" in out
    assert out.endswith(f"{name}: 1 error\n")
