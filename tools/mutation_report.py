"""Mutation testing of the safety- and score-critical code: which small bugs the suite would not notice.

    python tools/mutation_report.py            # both parts (tens of minutes on a 2-core machine)
    python tools/mutation_report.py python     # mutmut over the Python modules only
    python tools/mutation_report.py firmware   # the firmware's logic through its host tests only
    python tools/mutation_report.py results    # the Python part's figures so far (mutmut resumes a run)

Python: mutmut (configured in pyproject.toml's [tool.mutmut]: the modules and the tests that pin them)
mutates the functions below one at a time and runs the tests that reach each; the survivors judged
equivalent (tools/mutation_equivalents.py: each with why) are counted apart; the firmware: this
script applies operator mutations (``<`` for ``<=``, ``||`` for ``&&``, a ``!`` dropped, ``true`` for
``false`` ...) to the gate, RF and setpoint logic of ``firmware/common/``, one at a time, and rebuilds
and runs ``firmware/build/host_tests``. Prints, per module: mutants, killed, survived, equivalent, and
each survivor's change (and each equivalent one's, with why). Not part of the suite.
"""

from __future__ import annotations

import ast
import difflib
import functools
import os
import re
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

from mutation_equivalents import why_equivalent

ROOT = Path(__file__).resolve().parents[1]
#: where mutmut keeps its copy ([tool.mutmut] mutants_dir)
MUTANTS_DIR = "build/mutants"

#: (area, mutmut name patterns): the functions that hold each rule
PYTHON_TARGETS: list[tuple[str, list[str]]] = [
    ("protocol", ["robomagellan.hardware.protocol.*"]),
    ("segment check", [f"robomagellan.functional.planner.cspace.xǁConfigurationSpaceǁ{f}__mutmut_*"
                       for f in ("segment_free", "grid_segment_free", "trace", "grid_point_free")]),
    ("filter gate", [f"robomagellan.functional.localization.filter.{f}__mutmut_*"
                     for f in ("xǁPoseFilterǁ_update", "xǁPoseFilterǁ_update_unit", "xǁPoseFilterǁ_fuse_position",
                               "xǁPoseFilterǁ_fuse_heading", "x__squared_distance_2x2", "x__inverse_2x2")]),
    ("collision monitor", [f"robomagellan.functional.trajectory.avoidance.{f}__mutmut_*"
                           for f in ("xǁCollisionMonitorǁcheck", "x_free_rotation", "x_free_distance_along")]),
    ("command gate", ["robomagellan.executive.drive.*"]),
    ("scoring", ["robomagellan.mission.scoring.*"]),
]

#: (file, the functions mutated in it): the firmware's safety logic
FIRMWARE_TARGETS = [
    ("firmware/common/rf_logic.h", ("fresh", "accept_rc_pulse", "rf_state", "drive_gate")),
    ("firmware/common/motor_board.h", ("setpoint_state", "tick")),
]
_OPERATORS = [(" <= ", " < "), (" < ", " <= "), (" >= ", " > "), (" > ", " >= "), (" == ", " != "),
              (" != ", " == "), (" && ", " || "), (" || ", " && "), ("!fresh(", "fresh("), ("return true", "return false"),
              ("return false", "return true"), (" - ", " + ")]


def _area_of(name: str) -> str:
    from fnmatch import fnmatch

    return next((area for area, patterns in PYTHON_TARGETS if any(fnmatch(name, p) for p in patterns)), "")


def python_part(run: bool = True) -> list[tuple[str, int, int, int, list[str], list[str]]]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the mutants' copy, not the worktree's
    patterns = [p for _, ps in PYTHON_TARGETS for p in ps]
    if run:
        subprocess.run(["mutmut", "run", *patterns], cwd=ROOT, env=env, check=False, stdout=subprocess.DEVNULL)
    listing = subprocess.run(["mutmut", "results", "--all", "true"], cwd=ROOT, env=env, capture_output=True,
                             text=True, check=True).stdout
    by_area: dict[str, Counter] = defaultdict(Counter)
    survivors: dict[str, list[str]] = defaultdict(list)
    equivalent: dict[str, list[str]] = defaultdict(list)
    pending: Counter = Counter()
    for line in listing.splitlines():
        name, _, status = line.strip().rpartition(": ")
        area = _area_of(name)
        if status == "not checked" and area:
            pending[area] += 1
        if not area or status in ("not checked", ""):
            continue
        by_area[area][status] += 1
        if status == "survived":
            short, changed = name.rsplit(".", 1)[-1], _changed_lines(name)
            why = why_equivalent(area, short, changed)
            if why is None:
                survivors[area].append(f"{short}: " + " | ".join(changed))
            else:
                equivalent[area].append(f"{short}: " + " | ".join(changed) + f" -- {why}")
    for area, n in pending.items():
        print(f"{area}: {n} mutants not run yet", file=sys.stderr)
    return [(area, sum(c.values()), c["killed"] + c["timeout"], len(survivors[area]), survivors[area],
             equivalent[area]) for area, c in by_area.items()]


@functools.cache
def _mutated_functions(module: str) -> dict[str, list[str]]:
    """Every function of mutmut's copy of ``module`` (its original and each mutant), by name: its lines."""
    path = ROOT / MUTANTS_DIR / (module.replace(".", "/") + ".py")
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    return {node.name: lines[node.lineno:node.end_lineno] for node in ast.walk(ast.parse(text))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}


def _changed_lines(name: str) -> list[str]:
    """What a mutant changed: its body against the original's (``mutmut show`` does the same, one process
    for each mutant - minutes for a hundred survivors on a loaded machine)."""
    module, function = name.rsplit(".", 1)
    functions = _mutated_functions(module)
    original = functions.get(function.rsplit("__mutmut_", 1)[0] + "__mutmut_orig", [])
    diff = difflib.unified_diff(original, functions.get(function, []), lineterm="", n=0)
    return [d.strip() for d in diff if d[:1] in "+-" and not d.startswith(("+++", "---"))]


def _functions(text: str, names: tuple[str, ...]) -> list[tuple[int, int]]:
    """Line spans (start, end) of the named C++ functions: from the signature to its closing brace."""
    lines = text.splitlines()
    spans = []
    for name in names:
        signature = re.compile(rf"^\s*(?:static\s+|inline\s+)*[\w:<>&*]+\s+{name}\([^;]*\)\s*(?:const\s*)?\{{")
        start = next(k for k, line in enumerate(lines) if signature.search(line))
        depth, opened, k = 0, False, start
        while True:
            depth += lines[k].count("{") - lines[k].count("}")
            opened = opened or "{" in lines[k]
            if opened and depth <= 0:
                break
            k += 1
        spans.append((start, k))
    return spans


def firmware_part() -> list[tuple[str, int, int, int, list[str], list[str]]]:
    runner = ROOT / "firmware" / "build" / "host_tests"
    vectors = ROOT / "firmware" / "tests" / "protocol_vectors.txt"

    def tests_pass() -> bool | None:
        made = subprocess.run(["make", "-C", str(ROOT / "firmware"), "build/host_tests"], capture_output=True)
        if made.returncode != 0:
            return None  # does not compile: not a mutant the tests see
        done = subprocess.run([str(runner), str(vectors)], capture_output=True, text=True, timeout=120)
        return done.returncode == 0 and " 0 failed" in done.stdout

    assert tests_pass(), "the host tests fail before any mutation"
    rows = []
    for relative, names in FIRMWARE_TARGETS:
        path = ROOT / relative
        original = path.read_text()
        lines = original.splitlines(keepends=True)
        mutants = killed = 0
        survivors = []
        try:
            for start, end in _functions(original, names):
                for k in range(start, end + 1):
                    if lines[k].lstrip().startswith("//"):
                        continue
                    for old, new in _OPERATORS:
                        at = lines[k].find(old)
                        while at >= 0:
                            mutated = lines[:k] + [lines[k][:at] + new + lines[k][at + len(old):]] + lines[k + 1:]
                            path.write_text("".join(mutated))
                            os.utime(path)
                            passed = tests_pass()
                            if passed is not None:
                                mutants += 1
                                killed += not passed
                                if passed:
                                    survivors.append(f"line {k + 1}: {lines[k].strip()} -> "
                                                     f"{mutated[k].strip()}")
                            at = lines[k].find(old, at + 1)
        finally:
            path.write_text(original)
            os.utime(path)
            tests_pass()
        rows.append((relative, mutants, killed, mutants - killed, survivors, []))
    return rows


def main(argv: list[str]) -> None:
    parts = argv or ["python", "firmware"]
    rows = []
    if "python" in parts or "results" in parts:
        rows += python_part(run="python" in parts)
    if "firmware" in parts:
        rows += firmware_part()
    # "no test": mutmut found no test of the selection ([tool.mutmut]) that reaches the mutated function
    print(f"{'module':<34}{'mutants':>8}{'killed':>8}{'survived':>9}{'equivalent':>11}{'no test':>9}")
    for area, total, killed, survived, _, equivalent in rows:
        rest = total - killed - survived - len(equivalent)
        print(f"{area:<34}{total:>8}{killed:>8}{survived:>9}{len(equivalent):>11}{rest:>9}")
    for area, _, _, _, survivors, _ in rows:
        for s in survivors:
            print(f"survived in {area}: {s}")
    for area, _, _, _, _, equivalent in rows:
        for s in equivalent:
            print(f"equivalent in {area}: {s}")


if __name__ == "__main__":
    main(sys.argv[1:])
