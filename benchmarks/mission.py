"""The RoboMagellan run, measured: ``robomagellan_multi.fsm`` on every shipped course, over many seeds.

For each course (every ``maps/*/courses/*/world.yaml``: each has cones) and
each seed, one whole run on the simulator (bruce, camera on, headless, as
fast as the CPU allows), run as ``python -m robomagellan sweep`` runs them
(``robomagellan/mission/sweep.py``: each in its own process - so that its
peak memory is its own - spread over the machine's cores). Per course it
prints:

- success: the final cone touched with zero collisions (ground truth);
- collisions over all runs;
- the median RoboGames score;
- the median run time (to the final cone's touch; the time limit when it was
  not touched) and its ratio to the fastest possible run: the reference
  shortest collision-free path (``mission/course_check.py``, on the
  map inflated as the planner inflates it) from the start through the bonus
  cones in course order to the final cone, at the robot's top speed;
- the median real-time factor (simulated seconds per wall-clock second of
  the run) and the largest peak memory of a run.

The planner keeps each site's tables in a cache (``storage/planner_sites.py``):
the benchmark gives it a fresh directory and first builds each site in a short
run of its own, printed apart (a robot's first run on a new map), so that the
runs measured are the ones a team repeats.

    python benchmarks/mission.py [--seeds 20] [--jobs 2] [--course NAME ...]

Goals (issue 6): success >= 95 %, zero collisions, run time <= 1.5x the
fastest possible, >= 50x real time headless, peak memory under 300 MB.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.mission.sweep import SweepJob, describe, is_success, summarise, sweep  # noqa: E402

BEHAVIOUR = ROOT / "behaviours" / "robomagellan_multi.fsm"
ROBOT = "bruce"
GOALS = {"success": 0.95, "ratio": 1.5, "rtf": 50.0, "peak_mb": 300.0}


def fastest_possible(course_name: str) -> tuple[float, float]:
    """(length m, seconds) of the shortest collision-free route through the cones in order at top speed."""
    from robomagellan.mission.course_check import fastest_possible as of_course
    from robomagellan.sim.course import load_course
    from robomagellan.robot import load_robot

    return of_course(load_course(course_name), load_robot(ROBOT))


def table(rows: list[dict], fastest: dict[str, tuple[float, float]], seeds: int, wall: float) -> str:
    head = (f"{'course':<32}{'runs':>5}{'success':>9}{'collis.':>8}{'score':>8}{'time s':>8}"
            f"{'best s':>8}{'ratio':>7}{'RTF':>6}{'peak MB':>9}")
    lines = [f"robomagellan_multi.fsm, robot {ROBOT}, seeds 0..{seeds - 1}, camera on, headless "
             f"({wall:.0f} s wall in all)", head, "-" * len(head)]
    verdict = {"success": True, "collisions": True, "ratio": True, "rtf": True, "peak_mb": True}
    for course, s in sorted(summarise(rows).items()):
        best_m, best_s = fastest[course]
        ratio = s["median_run_time_s"] / best_s
        score = f"{s['median_score']:8.1f}" if s["median_score"] is not None else f"{'-':>8}"
        lines.append(f"{course:<32}{s['runs']:>5}{s['success_rate']:>8.0%} {s['collisions']:>7}{score}"
                     f"{s['median_run_time_s']:>8.1f}{best_s:>8.1f}{ratio:>7.2f}{s['median_realtime_factor']:>6.0f}"
                     f"{s['peak_rss_mb']:>9.0f}")
        verdict["success"] &= s["success_rate"] >= GOALS["success"]
        verdict["collisions"] &= s["collisions"] == 0 and s["errors"] == 0
        verdict["ratio"] &= ratio <= GOALS["ratio"]
        verdict["rtf"] &= s["median_realtime_factor"] >= GOALS["rtf"]
        verdict["peak_mb"] &= s["peak_rss_mb"] < GOALS["peak_mb"]
    lines.append("")
    lines.append("goals: " + ", ".join(f"{name} {'met' if met else 'NOT met'}" for name, met in verdict.items())
                 + f"  (success >= {GOALS['success']:.0%}, zero collisions, ratio <= {GOALS['ratio']}, "
                   f"RTF >= {GOALS['rtf']:.0f}, peak < {GOALS['peak_mb']:.0f} MB)")
    for r in rows:
        if not is_success(r):
            lines.append(f"  not a success: {r['course']} seed {r['seed']}: {describe(r)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    from robomagellan.sim.course import list_courses

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per course (default 20)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time, each in its own process (default 2)")
    parser.add_argument("--course", action="append", help="only these courses (repeatable; default: all shipped)")
    args = parser.parse_args(argv)
    courses = args.course or list_courses()
    jobs = [SweepJob(str(BEHAVIOUR), c, ROBOT, s) for c in courses for s in range(args.seeds)]
    # The planner's site cache in a directory of the benchmark's own: each site is built once, in a first
    # short run reported on its own line (a robot's first run on a new map), and loaded by the runs measured.
    os.environ["ROBOMAGELLAN_CACHE"] = tempfile.mkdtemp(prefix="robomagellan-bench-cache-")
    started = time.perf_counter()

    def warmed(w: dict) -> None:
        print(f"first run on {w['site']} (builds the planner's site): {w['wall']:.1f} s wall for 5 s, "
              f"peak {w['peak_rss_mb']:.0f} MB")

    done = [0]

    def progress(row: dict) -> None:
        done[0] += 1
        print(f"  [{done[0]}/{len(jobs)}] {row['course']} seed {row['seed']}: {describe(row)}, "
              f"{row.get('realtime_factor') or 0:.0f}x, {row.get('peak_rss_mb') or 0:.0f} MB", file=sys.stderr)

    rows = sweep(jobs, args.jobs, progress, warmed)
    fastest = {c: fastest_possible(c) for c in dict.fromkeys(r["course"] for r in rows)}
    print(table(rows, fastest, args.seeds, time.perf_counter() - started))
    shutil.rmtree(os.environ["ROBOMAGELLAN_CACHE"], ignore_errors=True)


if __name__ == "__main__":
    main()
