"""The RoboMagellan run, measured: ``robomagellan_multi.fsm`` on the shipped courses and on generated ones.

Two sets of courses, each run over several seeds on the simulator (bruce,
camera on, headless, as fast as the CPU allows), each run as ``python -m
robomagellan sweep`` runs them (``robomagellan/mission/sweep.py``: each in
its own process - so that its peak memory is its own - spread over the
machine's cores):

- the shipped courses (every ``maps/*/courses/*/world.yaml``), 20 seeds:
  the ones the behaviour was developed on;
- generated courses (``python -m robomagellan course generate``,
  ``robomagellan/mission/generator.py``): 8 per site on every site under
  ``maps/`` (five: the two with shipped courses and three that have none),
  half ``normal``, half ``hard``, 1-3 cones, 5 seeds each: courses nobody
  tuned anything on - narrow gaps, obstacles by the route and the cones,
  people crossing and walking into the robot, bad GPS, stuck sonars.

Per course it prints:

- success: the final cone touched with zero collisions (ground truth);
- collisions over all runs;
- the median RoboGames score;
- the median run time (to the final cone's touch; the time limit when it was
  not touched) and its ratio to the fastest possible run: the reference
  shortest collision-free path (``mission/course_check.py``, on the
  map inflated as the planner inflates it) from the start through the bonus
  cones in course order to the final cone, at the robot's top speed;
- the median real-time factor (simulated seconds per wall-clock second of
  the run) and the largest peak memory of a run;

then, per set, all its runs together (success, collisions, the median and
the worst run's ratio) against the goals, and every run that was not a
success with what happened.

The planner keeps each site's tables in a cache (``storage/planner_sites.py``):
the benchmark gives it a fresh directory and first builds each site in a short
run of its own, printed apart (a robot's first run on a new map), so that the
runs measured are the ones a team repeats.

    python benchmarks/mission.py [--seeds 20] [--generated 8] [--generated-seeds 5] [--jobs 2]
                                 [--course NAME ...] [--site NAME ...]
                                 [--run SITE/generated-DIFFICULTY-K:SEED ...]

``--run`` measures chosen runs only (repeatable), named as the table and
its failure lines name them - ``parking_plaza/generated-normal-4:1`` is
seed 1 of the fifth generated course on parking_plaza - so that a change is
measured before and after on the same runs (the ones that failed, and a
sample of ones that did not) without the other 200.

Goals: the shipped courses (issue 6): success >= 95 %, zero collisions, run
time <= 1.5x the fastest possible, >= 50x real time headless, peak memory
under 300 MB; the generated courses (issue 16): success >= 98 %, zero
collisions, median run time <= 1.4x the fastest possible, no run over 2.5x.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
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
GENERATED_GOALS = {"success": 0.98, "median_ratio": 1.4, "worst_ratio": 2.5}
DIFFICULTIES = ("normal", "hard")


def fastest_possible(course_name: str) -> tuple[float, float]:
    """(length m, seconds) of the shortest collision-free route through the cones in order at top speed."""
    from robomagellan.mission.course_check import fastest_possible as of_course
    from robomagellan.sim.course import load_course
    from robomagellan.robot import load_robot

    return of_course(load_course(course_name), load_robot(ROBOT))


def generate(site: str, seed: int, difficulty: str, folder: Path) -> str:
    """Write one generated course under ``folder``; returns its world.yaml's path."""
    from robomagellan.mission.course_check import robot_cspace
    from robomagellan.mission.generate_cli import resolve_site
    from robomagellan.mission.generator import generate_course, world_yaml
    from robomagellan.robot import load_robot
    from robomagellan.sim.site import load_site

    map_path = resolve_site(site)
    robot = load_robot(ROBOT)
    course = generate_course(load_site(map_path), robot_cspace(map_path, robot), seed, difficulty=difficulty,
                             top_speed=robot.max_wheel_speed)
    out = folder / f"{site}-{difficulty}-{seed}" / "world.yaml"
    out.parent.mkdir(parents=True)
    out.write_text(world_yaml(course, load_site(map_path), str(map_path.resolve())))
    return str(out)


def chosen_runs(names: list[str]) -> list[tuple[str, int, int]]:
    """``--run``'s names as (site, course index, seed); a name that is not one: what it should be, exit 2."""
    out = []
    for name in names:
        course, _, seed = name.partition(":")
        site, _, generated = course.partition("/")
        parts = generated.split("-")
        if (not seed.isdigit() or len(parts) != 3 or parts[0] != "generated" or not parts[2].isdigit()
                or parts[1] != DIFFICULTIES[int(parts[2]) % len(DIFFICULTIES)]):
            print(f"mission.py: --run {name!r}: expected SITE/generated-DIFFICULTY-K:SEED as the table "
                             f"names runs, e.g. parking_plaza/generated-normal-4:1 (course K is "
                             f"{' for even K, '.join(DIFFICULTIES)} for odd K)", file=sys.stderr)
            raise SystemExit(2)
        out.append((site, int(parts[2]), int(seed)))
    return out


def table(title: str, rows: list[dict], fastest: dict[str, tuple[float, float]], names: dict[str, str],
          goals: dict[str, float] | None = None) -> tuple[str, dict[str, bool]]:
    """The per-course table of ``rows``; with ``goals`` (the generated set's) the goals are the whole set's."""
    head = (f"{'course':<36}{'runs':>5}{'success':>9}{'collis.':>8}{'score':>8}{'time s':>8}"
            f"{'best s':>8}{'ratio':>7}{'RTF':>6}{'peak MB':>9}")
    lines = [title, head, "-" * len(head)]
    verdict = {"success": True, "collisions": True, "ratio": True, "rtf": True, "peak_mb": True}
    for course, s in summarise(rows).items():
        best_m, best_s = fastest[course]
        ratio = s["median_run_time_s"] / best_s
        score = f"{s['median_score']:8.1f}" if s["median_score"] is not None else f"{'-':>8}"
        lines.append(f"{names[course]:<36}{s['runs']:>5}{s['success_rate']:>8.0%} {s['collisions']:>7}{score}"
                     f"{s['median_run_time_s']:>8.1f}{best_s:>8.1f}{ratio:>7.2f}{s['median_realtime_factor']:>6.0f}"
                     f"{s['peak_rss_mb']:>9.0f}")
        verdict["success"] &= s["success_rate"] >= GOALS["success"]
        verdict["collisions"] &= s["collisions"] == 0 and s["errors"] == 0
        verdict["ratio"] &= ratio <= GOALS["ratio"]
        verdict["rtf"] &= s["median_realtime_factor"] >= GOALS["rtf"]
        verdict["peak_mb"] &= s["peak_rss_mb"] < GOALS["peak_mb"]
    ran = [r for r in rows if r["result"] != "error"]
    ratios = [r["run_time_s"] / fastest[r["course"]][1] for r in ran]
    successes = sum(map(is_success, rows))
    collisions = sum(r["collisions"] for r in ran)
    lines.append("")
    lines.append(f"all {len(rows)} runs: success {successes / len(rows):.1%} ({successes}), collisions {collisions}, "
                 f"errors {len(rows) - len(ran)}, run time / fastest possible: median "
                 f"{statistics.median(ratios):.2f}, worst {max(ratios):.2f}")
    if goals is not None:
        verdict = {"success": successes / len(rows) >= goals["success"],
                   "collisions": collisions == 0 and len(ran) == len(rows),
                   "median ratio": statistics.median(ratios) <= goals["median_ratio"],
                   "worst ratio": max(ratios) <= goals["worst_ratio"]}
        wanted = (f"success >= {goals['success']:.0%}, zero collisions, median ratio <= {goals['median_ratio']}, "
                  f"no run over {goals['worst_ratio']}x")
    else:
        wanted = (f"success >= {GOALS['success']:.0%}, zero collisions, ratio <= {GOALS['ratio']}, "
                  f"RTF >= {GOALS['rtf']:.0f}, peak < {GOALS['peak_mb']:.0f} MB; per course")
    lines.append("goals: " + ", ".join(f"{name} {'met' if met else 'NOT met'}" for name, met in verdict.items())
                 + f"  ({wanted})")
    for r in rows:
        if not is_success(r):
            ratio = r["run_time_s"] / fastest[r["course"]][1] if r["result"] != "error" else float("nan")
            lines.append(f"  not a success: {names[r['course']]} seed {r['seed']}: {describe(r)} ({ratio:.2f}x)")
    slow = [r for r in ran if is_success(r) and r["run_time_s"] / fastest[r["course"]][1] > 2.0]
    for r in slow:
        lines.append(f"  slow: {names[r['course']]} seed {r['seed']}: {r['run_time_s'] / fastest[r['course']][1]:.2f}x")
    return "\n".join(lines), verdict


def main(argv: list[str] | None = None) -> None:
    from robomagellan.sim.course import MAPS_ROOT, list_courses, load_course

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per shipped course (default 20)")
    parser.add_argument("--generated", type=int, default=8, help="generated courses per site (default 8; 0: none)")
    parser.add_argument("--generated-seeds", type=int, default=5,
                        help="seeds 0..N-1 per generated course (default 5)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time, each in its own process (default 2)")
    parser.add_argument("--course", action="append",
                        help="only these shipped courses (repeatable; default: all; 'none': no shipped course)")
    parser.add_argument("--site", action="append", help="generate on these sites only (repeatable; default: all)")
    parser.add_argument("--run", action="append", default=[],
                        help="only this generated run, e.g. parking_plaza/generated-normal-4:1 (repeatable; "
                             "no shipped course unless --course names one)")
    args = parser.parse_args(argv)
    runs = chosen_runs(args.run)
    shipped = [] if args.course == ["none"] or (runs and not args.course) else (args.course or list_courses())
    folder = Path(tempfile.mkdtemp(prefix="robomagellan-bench-courses-"))
    if runs:
        sites = list(dict.fromkeys(site for site, _, _ in runs))
        courses = {(site, k): generate(site, k, DIFFICULTIES[k % len(DIFFICULTIES)], folder)
                   for site, k in dict.fromkeys((site, k) for site, k, _ in runs)}
        generated = list(courses.values())
        chosen = [(courses[site, k], seed) for site, k, seed in runs]
    else:
        sites = args.site or sorted(p.parent.name for p in MAPS_ROOT.glob("*/map.yaml"))
        generated = [generate(site, k, DIFFICULTIES[k % len(DIFFICULTIES)], folder)
                     for site in sites for k in range(args.generated)]
        chosen = [(c, s) for c in generated for s in range(args.generated_seeds)]
    jobs = [SweepJob(str(BEHAVIOUR), c, ROBOT, s) for c in shipped for s in range(args.seeds)]
    jobs += [SweepJob(str(BEHAVIOUR), c, ROBOT, s) for c, s in chosen]
    # The planner's site cache in a directory of the benchmark's own: each site is built once, in a first
    # short run reported on its own line (a robot's first run on a new map), and loaded by the runs measured.
    os.environ["ROBOMAGELLAN_CACHE"] = tempfile.mkdtemp(prefix="robomagellan-bench-cache-")
    started = time.perf_counter()
    names = {c: c for c in shipped} | {c: load_course(c).name for c in generated}

    def warmed(w: dict) -> None:
        print(f"first run on {w['site']} (builds the planner's site): {w['wall']:.1f} s wall for 5 s, "
              f"peak {w['peak_rss_mb']:.0f} MB")

    done = [0]

    def progress(row: dict) -> None:
        done[0] += 1
        print(f"  [{done[0]}/{len(jobs)}] {names[row['course']]} seed {row['seed']}: {describe(row)}, "
              f"{row.get('realtime_factor') or 0:.0f}x, {row.get('peak_rss_mb') or 0:.0f} MB", file=sys.stderr)

    rows = sweep(jobs, args.jobs, progress, warmed)
    fastest = {c: fastest_possible(c) for c in dict.fromkeys(r["course"] for r in rows)}
    wall = time.perf_counter() - started
    print(f"robomagellan_multi.fsm, robot {ROBOT}, camera on, headless ({wall:.0f} s wall in all)")
    if shipped:
        text, _ = table(f"\nshipped courses, seeds 0..{args.seeds - 1}",
                        [r for r in rows if r["course"] in shipped], fastest, names)
        print(text)
    if generated:
        text, _ = table(f"\ngenerated courses ({len(generated)} on {len(sites)} sites: {', '.join(sites)}; "
                        f"{'/'.join(DIFFICULTIES)} alternately), "
                        + (f"{len(chosen)} chosen runs" if runs else f"seeds 0..{args.generated_seeds - 1}"),
                        [r for r in rows if r["course"] in generated], fastest, names, GENERATED_GOALS)
        print(text)
    shutil.rmtree(os.environ["ROBOMAGELLAN_CACHE"], ignore_errors=True)
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
