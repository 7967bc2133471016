"""Where a run's wall time goes: milliseconds of wall time per simulated second, by part, on every course.

The real-time factor of a headless run is simulated seconds over wall
seconds; at 50x the whole run - simulator and robot software - has 20 ms for
each simulated second. This splits that time between the simulator (the
camera's renderer apart) and the robot's own software (the code that runs
on the Pi unchanged: vision, localization, trajectory, planner, the state
machine and the rest), and the event loop between them (with the run's own
bookkeeping: the summary's listeners, the settle timer), then says what the
real-time factor would be if one side cost nothing.

How it is measured: every step of every task on the event loop and every
bus listener (the localization's filter runs in its listeners, inside the
simulator's publish) is timed with ``perf_counter``, each charged to its
owner, nested calls charged to theirs (exclusive times). The renderer and
the detector are timed the same way inside their tasks. What the loop does
between steps (its timer heap, the virtual clock) is "event loop". Each run
is a whole ``run`` (the same as ``python -m robomagellan run``) in a fresh
process, one at a time.

    python benchmarks/rtf_budget.py [--seeds 3] [--course NAME ...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEHAVIOUR = ROOT / "behaviours" / "robomagellan_multi.fsm"
#: the table's columns: (heading, parts summed into it)
SIMULATOR = (("camera", ("sim:camera",)), ("sim rest", ("sim",)))
ROBOT = (("vision", ("vision", "vision:detector")), ("localiz.", ("localization",)),
         ("traject.", ("trajectory",)), ("planner", ("planner",)), ("fsm", ("behaviour",)),
         ("robot rest", ("robot",)))
LOOP = (("loop", ("loop",)),)
BUDGET_MS = 1000.0 / 50.0  # per simulated second, at 50x


def _owner(module: str, task: str = "") -> str:
    """The part a task or a listener belongs to, from its task name or its code's module."""
    text = f"{task} {module}"
    for needle, part in (("vision", "vision"), ("localization", "localization"), ("trajectory", "trajectory"),
                         ("planner", "planner"), ("organizational", "behaviour"), ("controller", "behaviour"),
                         ("sim", "sim"), ("hardware", "sim"), ("executive", "sim")):
        if needle in text:
            return part
    return "robot" if ("functional" in text or "module:" in text or "mission" in text) else "loop"


class Ledger:
    """Exclusive wall time per part: a stack of what is running, each charged for itself alone."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._stack: list[list] = []  # [part, started, time spent in nested charges]

    def call(self, part: str, fn, *args, **kwargs):
        started = time.perf_counter()
        self._stack.append([part, started, 0.0])
        try:
            return fn(*args, **kwargs)
        finally:
            _, _, nested = self._stack.pop()
            elapsed = time.perf_counter() - started
            self.seconds[part] = self.seconds.get(part, 0.0) + elapsed - nested
            if self._stack:
                self._stack[-1][2] += elapsed


def run_one(course: str, seed: int) -> dict:
    """One whole run in this process, with every task step and listener charged to its part."""
    sys.path.insert(0, str(ROOT))
    import asyncio.events
    import io
    import logging

    from robomagellan.app import RunConfig, run
    from robomagellan.functional.vision.detector import ConeDetector
    from robomagellan.runtime.bus import Bus
    from robomagellan.sim import SimBackend
    from robomagellan.sim.camera import CameraRenderer

    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)
    ledger = Ledger()
    handle_run = asyncio.events.Handle._run

    def timed_handle(self):
        task = getattr(self._callback, "__self__", None)
        name = task.get_name() if isinstance(task, asyncio.Task) else ""
        code = getattr(getattr(self._callback, "__func__", self._callback), "__module__", "") or ""
        return ledger.call(_owner(code, name), handle_run, self)

    listen = Bus.listen

    def timed_listen(self, name, type_, callback, **kwargs):
        owner = getattr(callback, "__self__", None)
        code = type(owner).__module__ if owner is not None else getattr(callback, "__module__", "") or ""
        part = _owner(code)
        return listen(self, name, type_, lambda message: ledger.call(part, callback, message), **kwargs)

    render, detect = CameraRenderer.render, ConeDetector.detect
    asyncio.events.Handle._run = timed_handle
    Bus.listen = timed_listen
    CameraRenderer.render = lambda self, *a, **k: ledger.call("sim:camera", render, self, *a, **k)
    ConeDetector.detect = lambda self, *a, **k: ledger.call("vision:detector", detect, self, *a, **k)
    backend = SimBackend(course, "bruce")
    report = run(RunConfig(behaviour=str(BEHAVIOUR), seed=seed, time_limit=backend.course.time_limit),
                 backend=backend, out=io.StringIO()).as_dict()
    accounted = sum(ledger.seconds.values())
    parts = dict(ledger.seconds)
    parts["loop"] = parts.get("loop", 0.0) + max(0.0, report["wall_time_s"] - accounted)
    return {"course": course, "seed": seed, "result": report["result"], "sim_time_s": report["sim_time_s"],
            "wall_time_s": report["wall_time_s"], "parts": parts}


def _column(rows: list[dict], parts: tuple[str, ...]) -> float:
    """Mean over the runs of the parts' milliseconds per simulated second."""
    return statistics.fmean(1000.0 * sum(r["parts"].get(p, 0.0) for p in parts) / r["sim_time_s"] for r in rows)


def table(rows: list[dict]) -> str:
    columns = SIMULATOR + ROBOT + LOOP
    head = f"{'course':<32}{'runs':>5}" + "".join(f"{h:>11}" for h, _ in columns)
    head += f"{'total':>8}{'RTF':>6}{'robot':>8}{'no cam':>8}"
    lines = ["ms of wall time per simulated second (50x real time = 20 ms in all).",
             "RTF: as measured here; 'robot': with the simulator costing nothing; "
             "'no cam': with the camera's rendering costing nothing.", head, "-" * len(head)]
    for course in dict.fromkeys(r["course"] for r in rows):
        runs = [r for r in rows if r["course"] == course]
        values = [_column(runs, parts) for _, parts in columns]
        total = sum(values)
        simulator = sum(values[: len(SIMULATOR)])
        line = f"{course:<32}{len(runs):>5}" + "".join(f"{v:>11.2f}" for v in values)
        line += f"{total:>8.2f}{1000 / total:>6.0f}{1000 / (total - simulator):>8.0f}{1000 / (total - values[0]):>8.0f}"
        lines.append(line)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--course", action="append", help="a shipped course (repeatable; default: every one)")
    parser.add_argument("--one", nargs=2, metavar=("COURSE", "SEED"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one[0], int(args.one[1]))))
        return 0
    sys.path.insert(0, str(ROOT))
    from robomagellan.sim.course import list_courses

    courses = args.course or list_courses()
    rows = []
    for course in courses:
        for seed in range(args.seeds):
            out = subprocess.run([sys.executable, __file__, "--one", course, str(seed)], capture_output=True,
                                 text=True, check=True)
            row = json.loads(out.stdout.strip().splitlines()[-1])
            if row["result"] != "finished":
                print(f"note: {course} seed {seed} ended {row['result']}", file=sys.stderr)
            rows.append(row)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
