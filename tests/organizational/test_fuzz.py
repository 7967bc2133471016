"""Property tests: whatever the bytes, ``check`` answers with diagnostics inside the file."""

import os
import subprocess
import sys
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robomagellan.app import build_library
from robomagellan.organizational.checker import CheckResult, check_source
from robomagellan.organizational.source import SourceError, decode_source

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"
VALID = [ROOT / "behaviours" / "square_dance.fsm",
         DATA / "original_fsm" / "bruce_main_2__teste.fsm",
         DATA / "original_fsm" / "bruce_main_2__testeVaiSemNada.fsm"]
SEEDS = [p.read_bytes() for p in VALID]
LIBRARY = build_library()
ALPHABET = "@+:()>&,#\"\\\t \n\r.aç1_-e"


def check_bytes(data: bytes) -> CheckResult:
    try:
        source = decode_source(data, "fuzz.fsm")
    except SourceError as exc:
        return CheckResult(exc.path, exc.lines, [exc.problem], None)
    return check_source(source, LIBRARY)


def assert_inside(result: CheckResult) -> None:
    lines = result.lines or ("",)
    problems = [*result.problems, *(n for p in result.problems for n in p.notes)]
    for p in problems:
        assert 1 <= p.line <= len(lines), (p, len(lines))
        assert 1 <= p.column <= len(lines[p.line - 1]) + 1, (p, lines[p.line - 1])
        assert p.message
    assert (result.machine is None) == any(p.is_error for p in result.problems)


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["delete", "insert", "swap", "delete_line", "swap_lines", "dup_line"]))
        if op in ("delete", "insert", "swap") and data:
            i = draw(st.integers(0, len(data) - 1))
            if op == "delete":
                del data[i:i + draw(st.integers(1, 4))]
            elif op == "insert":
                data[i:i] = draw(st.text(ALPHABET, min_size=1, max_size=4)).encode()
            else:
                j = draw(st.integers(0, len(data) - 1))
                data[i], data[j] = data[j], data[i]
        else:
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            j = draw(st.integers(0, len(lines) - 1))
            if op == "delete_line":
                del lines[i]
            elif op == "swap_lines":
                lines[i], lines[j] = lines[j], lines[i]
            else:
                lines.insert(j, lines[i])
            data = bytearray(b"\n".join(lines))
    return bytes(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_valid_files_never_crash(data):
    assert_inside(check_bytes(data))


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_crash(data):
    assert_inside(check_bytes(data))


@settings(max_examples=200, deadline=None)
@given(st.text(ALPHABET, max_size=200))
def test_random_text_from_the_language_alphabet_never_crashes(text):
    assert_inside(check_bytes(("@FSM\n" + text).encode("utf-8")))


def test_through_the_real_command_line(tmp_path):
    """A few mutants through the real CLI subprocess: exit 0 or 2, never a traceback."""
    import random

    rng = random.Random(20170422)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for k in range(4):
        data = bytearray(SEEDS[k % len(SEEDS)])
        for _ in range(5):
            i = rng.randrange(len(data))
            data[i] = rng.randrange(256)
        path = tmp_path / f"m{k}.fsm"
        path.write_bytes(bytes(data))
        done = subprocess.run([sys.executable, "-m", "robomagellan", "check", str(path)],
                              capture_output=True, text=True, env=env, timeout=60)
        assert done.returncode in (0, 2)
        assert "Traceback" not in done.stderr and done.stdout.rstrip().splitlines()[-1].startswith(str(path))
