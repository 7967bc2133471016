"""What streaming a run to rerun costs: the same runs with ``--rerun off`` and ``--rerun save:``.

    python benchmarks/viewer_overhead.py [--repeat 3]

Each run is done ``repeat`` times both ways, alternating, in this process
(rerun is imported before the first, so its import is not counted; it adds
about 0.4 s and 80 MB once per process). The figure is the wall time of the
run itself (the report's ``wall_time_s``): median with the viewer over
median without. Also printed: the recording's size, how many calls to rerun
the viewer made, and whether the two reports agree (they must: the viewer
only reads). The machine is shared: compare the rows of one run.
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robomagellan.app import RunConfig, run
from robomagellan.mission.report import comparable
from robomagellan.sim import SimBackend
from robomagellan.viz.rerun_viewer import ViewerTarget

ROOT = Path(__file__).resolve().parents[1]
#: (label, behaviour, course, camera rendered)
RUNS = (
    ("fine approach", "behaviours/thesis_fine_approach.fsm", "fine_approach", True),
    ("square dance", "behaviours/square_dance.fsm", "default", True),
    ("square dance, no camera", "behaviours/square_dance.fsm", "default", False),
)


def one_run(behaviour: str, course: str, camera: bool, target: ViewerTarget) -> tuple[dict, int]:
    backend = SimBackend(course, camera=camera)
    seen = {}

    def keep_viewer(rt, _controller):
        seen["viewer"] = rt.module("viewer") if rt.has_module("viewer") else None

    outcome = run(RunConfig(behaviour=str(ROOT / behaviour), rerun=target), backend=backend, out=io.StringIO(),
                  on_start=keep_viewer)
    viewer = seen.get("viewer")
    return outcome.report, (viewer.calls if viewer is not None else 0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    import rerun  # noqa: F401  - imported once, before timing

    print(f"{'run':<26}{'sim s':>7}{'off s':>8}{'save s':>8}{'ratio':>7}{'rrd MB':>8}{'calls':>7}  same report")
    with tempfile.TemporaryDirectory() as tmp:
        for label, behaviour, course, camera in RUNS:
            off, save, same = [], [], True
            size, logs, sim = 0.0, 0, 0.0
            for k in range(args.repeat):
                path = Path(tmp) / f"run{k}.rrd"
                plain, _ = one_run(behaviour, course, camera, ViewerTarget("off"))
                viewed, logs = one_run(behaviour, course, camera, ViewerTarget("save", str(path)))
                off.append(plain["wall_time_s"])
                save.append(viewed["wall_time_s"])
                same = same and comparable(plain) == comparable(viewed)
                size, sim = path.stat().st_size / 1e6, plain["sim_time_s"]
            a, b = statistics.median(off), statistics.median(save)
            print(f"{label:<26}{sim:>7.1f}{a:>8.2f}{b:>8.2f}{b / a:>7.2f}{size:>8.2f}{logs:>7}  {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
