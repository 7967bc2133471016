"""What streaming a run to rerun costs: the same runs with ``--rerun off`` and ``--rerun save:``.

    python benchmarks/viewer_overhead.py [--repeat 3]

Each run is done ``repeat`` times both ways, alternating, in this process
(rerun is imported before the first, so its import is not counted; it adds
about 0.4 s and 80 MB once per process). The figure is the wall time of the
run itself (the report's ``wall_time_s``) and the CPU time the process used
for it, all threads counted (rerun compresses and writes in its own
threads): medians with the viewer over medians without. Also printed: the
recording's size, how many calls to rerun the viewer made, and whether the
two reports agree (they must: the viewer only reads). The machine is
shared, and wall times on it are noisy: the CPU ratio is the steadier one.
"""

from __future__ import annotations

import argparse
import io
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robomagellan.app import RunConfig, run
from robomagellan.mission.report import comparable
from robomagellan.sim import SimBackend
from robomagellan.viz.target import ViewerTarget

ROOT = Path(__file__).resolve().parents[1]
#: two minutes of driving in circles: the viewer's cost per simulated second, its fixed cost spread thin
CIRCLES = """@Actions
+ drive : set_velocity
@Conditions
@States
+ circle
@FSM
+ circle
    drive(linear: 0.8, angular: 0.25)
"""
#: (label, behaviour, course, camera rendered, time limit)
RUNS = (
    ("fine approach", "behaviours/thesis_fine_approach.fsm", "fine_approach", True, None),
    ("square dance", "behaviours/square_dance.fsm", "default", True, None),
    ("square dance, no camera", "behaviours/square_dance.fsm", "default", False, None),
    ("circles 120 s", CIRCLES, "fine_approach", True, 120.0),
    ("circles 120 s, no camera", CIRCLES, "fine_approach", False, 120.0),
)


def one_run(behaviour: str, course: str, camera: bool, limit: float | None,
            target: ViewerTarget) -> tuple[dict, float, int]:
    backend = SimBackend(course, camera=camera)
    seen = {}

    def keep_viewer(rt, _controller):
        seen["viewer"] = rt.module_named("viewer") if rt.has_module("viewer") else None

    cpu = time.process_time()
    config = RunConfig(behaviour=behaviour, rerun=target, **({} if limit is None else {"time_limit": limit}))
    outcome = run(config, backend=backend, out=io.StringIO(), on_start=keep_viewer)
    cpu = time.process_time() - cpu
    viewer = seen.get("viewer")
    return outcome.as_dict(), cpu, (viewer.calls if viewer is not None else 0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)  # as run does: diagnostics are not the point
    import rerun  # noqa: F401  - imported once, before timing

    print(f"{'run':<26}{'sim s':>7}{'wall off':>9}{'save':>7}{'ratio':>7}{'cpu off':>9}{'save':>7}{'ratio':>7}"
          f"{'rrd MB':>8}{'calls':>7}  same report")
    with tempfile.TemporaryDirectory() as tmp:
        for label, behaviour, course, camera, limit in RUNS:
            if "@FSM" in behaviour:
                (Path(tmp) / "circles.fsm").write_text(behaviour)
                behaviour = str(Path(tmp) / "circles.fsm")
            else:
                behaviour = str(ROOT / behaviour)
            wall, cpu, same = {"off": [], "save": []}, {"off": [], "save": []}, True
            for k in range(args.repeat):
                path = Path(tmp) / f"run{k}.rrd"
                plain, cpu_off, _ = one_run(behaviour, course, camera, limit, ViewerTarget("off"))
                viewed, cpu_save, calls = one_run(behaviour, course, camera, limit, ViewerTarget("save", str(path)))
                wall["off"].append(plain["wall_time_s"])
                wall["save"].append(viewed["wall_time_s"])
                cpu["off"].append(cpu_off)
                cpu["save"].append(cpu_save)
                same = same and comparable(plain) == comparable(viewed)
            w0, w1 = statistics.median(wall["off"]), statistics.median(wall["save"])
            c0, c1 = statistics.median(cpu["off"]), statistics.median(cpu["save"])
            print(f"{label:<26}{plain['sim_time_s']:>7.1f}{w0:>9.2f}{w1:>7.2f}{w1 / w0:>7.2f}{c0:>9.2f}{c1:>7.2f}"
                  f"{c1 / c0:>7.2f}{path.stat().st_size / 1e6:>8.2f}{calls:>7}  {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
