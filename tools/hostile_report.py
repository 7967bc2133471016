"""The hostile corpus, measured: how many bad inputs of each class get exactly the promised outcome.

    python tools/hostile_report.py          # every case (a few minutes on a 2-core machine)
    python tools/hostile_report.py -v       # ... and each case that breaks the promise, with why

Runs each case of ``tests/hostile/corpus.py`` as ``tests/hostile/test_corpus.py``
does (in this process, with its memory and time bounded) and prints, per class
of the issue's list, the cases and how many got their exact outcome: exit
status 2, one line naming the file (and line and field), no traceback, no
hang, no wrong accept. Not part of the suite (the suite runs every case as a
test of its own); this is the figure for the closing note.
"""

from __future__ import annotations

import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.hostile.corpus import CASES, SPECIAL
from tests.hostile.harness import judge, prepare, run_in_process

_SPECIAL = tuple(f"-{sid}" for sid, _, _ in SPECIAL)

#: the class of a case, from its id (the issue's list of classes)
_CLASSES = [
    ("special files (FIFO, directory, device, link loop)", lambda i: i.endswith(_SPECIAL)),
    ("YAML/JSON readers", lambda i: i.startswith(("yaml-", "json-"))),
    ("images", lambda i: i.startswith("image-")),
    ("module parameters (--params)", lambda i: i.startswith("params-")),
    ("robot profiles", lambda i: i.startswith("robot-")),
    ("courses and maps", lambda i: i.startswith(("course-", "map-"))),
    ("behaviour files", lambda i: i.startswith("behaviour-")),
    ("plugins", lambda i: i.startswith("plugin-")),
    ("command-line values", lambda i: i.startswith("args-")),
    ("output paths", lambda i: i.startswith("output-")),
    ("recordings, bags, gps logs, tune files", lambda i: i.startswith(("inspect-", "replay-", "record-", "gps-",
                                                                      "tune-"))),
]


def class_of(case_id: str) -> str:
    return next((name for name, test in _CLASSES if test(case_id)), "other")


def main(argv: list[str]) -> int:
    verbose = "-v" in argv
    total, kept = Counter(), Counter()
    broken: list[str] = []
    for case in CASES:
        with tempfile.TemporaryDirectory(prefix="hostile-") as folder:
            prepare(case, Path(folder))
            outcome = run_in_process(case.argv, Path(folder))
        problems = judge(case, outcome)
        cls = class_of(case.id)
        total[cls] += 1
        kept[cls] += not problems
        if problems:
            broken.append(f"{case.id}: {'; '.join(problems)}")
    width = max(len(name) for name, _ in _CLASSES) + 2
    print(f"{'class':<{width}}{'cases':>7}{'kept':>7}{'broken':>8}")
    for name in [n for n, _ in _CLASSES] + ["other"]:
        if total[name]:
            print(f"{name:<{width}}{total[name]:>7}{kept[name]:>7}{total[name] - kept[name]:>8}")
    print(f"{'all':<{width}}{sum(total.values()):>7}{sum(kept.values()):>7}{len(broken):>8}")
    if verbose:
        for line in broken:
            print("broken:", line)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
