"""``python -m robomagellan sweep BEHAVIOUR.fsm``: one behaviour over many seeds and courses, summarised.

What a team runs after changing a behaviour: does it still touch the final
cone on most seeds, with no collision, and is the median score better? One
seed says little - the GPS noise, the sonar echoes and the people walking
about all come from it.

Each run is exactly ``run BEHAVIOUR --course C --seed N`` (the same report,
to the last digit), in a process of its own - its peak memory is its own and
nothing of one run leaks into the next - spread over the machine's cores,
or, with ``--scheduler tcp://HOST:8786``, over a Dask cluster's workers with
the run's files sent along (``mission/executors.py``); a process or worker
that dies under a run costs that run a retry, not the sweep. Each site's
planner tables are built first, once per machine, in a short run of their
own (``storage/planner_sites.py``), so that runs starting together do not
all build them.

Per course it prints: runs, success (the final cone touched with no
collision), collisions over all runs, the median, best and worst RoboGames
score, the median run time (to the final cone's touch; the time limit for a
run that did not touch it), the median real-time factor and the largest
peak memory; then, for every run that was not a success, the command that
repeats it. ``--report FILE.json`` holds every run's figures and the
summaries.

``--params FILE.yaml`` gives every run the team's module parameters
(``run --params``). ``--baseline OTHER.fsm`` and/or ``--baseline-params
OLD.yaml`` run another version too - another behaviour, other parameters,
or both - on the same courses and seeds, and compare the two seed by seed
(``compare``): a seed draws the same noise for both, so the pairs show the
change itself, where two medians would also show the luck of the draw.

Bad input - a behaviour that does not check, an unknown course or robot, a
plugin that fails to import, a parameter file with a mistake, an
unwritable report path, a scheduler nobody answers at - is one line and
exit status 2 before any run starts. A run that fails inside (a bug) is a
row with its error, and the sweep goes on.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import multiprocessing
import os
import statistics
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .executors import RunExecutor

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


@dataclass(frozen=True)
class SweepJob:
    """One run of the sweep (picklable: it is sent to a worker process)."""

    behaviour: str
    course: str
    robot: str
    seed: int
    #: simulated seconds; None: the course's own limit
    time_limit: float | None = None
    plugins: tuple[str, ...] = ()
    #: a module parameter file (``run --params``)
    parameters: str | None = None

    @property
    def version(self) -> str:
        """What is compared: the behaviour with its parameters."""
        return version_label(self.behaviour, self.parameters)


def version_label(behaviour: str, parameters: str | None) -> str:
    return behaviour if parameters is None else f"{behaviour} --params {parameters}"


def run_job(job: SweepJob, *, rename: Callable[[dict[str, Any]], dict[str, Any]] = lambda report: report
            ) -> dict[str, Any]:
    """One whole run in this process: the figures a sweep keeps (``error`` set if the run itself failed).

    ``rename`` gets the run's report before anything is taken from it (a run
    done from sent files names them as the machine that sent them does).
    """
    import logging

    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)  # the run's diagnostics are in its report
    row: dict[str, Any] = {"behaviour": job.behaviour, "parameters": job.parameters, "version": job.version,
                           "course": job.course, "seed": job.seed}
    try:
        from robomagellan.app import RunConfig, run
        from robomagellan.sim import SimBackend

        backend = SimBackend(job.course, job.robot)
        limit = job.time_limit or backend.course.time_limit
        report = rename(run(RunConfig(behaviour=job.behaviour, seed=job.seed, time_limit=limit, plugins=job.plugins,
                                      parameters=job.parameters), backend=backend, out=io.StringIO()).as_dict())
    except Exception as exc:  # a bug, not the user's input (checked before the sweep): a row, not a lost sweep
        return {**row, "result": "error", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc()}
    finished = report["result"] == "finished"
    if report["result"] == "error" or report.get("failed_modules"):  # the run went wrong inside: its row says how
        said = [d["message"] for d in report["diagnostics"] if d.get("level") == "error"]
        row = {**row, "error": "; ".join(said) or f"the run ended in an error ({report['end_reason']})",
               "traceback": ""}
    return {**row, "result": report["result"], "end_reason": report["end_reason"],
            "final_state": report["final_state"], "score": report["score"],
            "run_time_s": report["score_detail"]["elapsed_s"] if finished else limit,
            "cones_touched": report["cones_touched"], "collisions": len(report["collisions"]),
            "sim_time_s": report["sim_time_s"], "wall_time_s": report["wall_time_s"],
            "realtime_factor": report["realtime_factor"], "peak_rss_mb": report["peak_rss_mb"],
            "fingerprint": fingerprint(report)}


def fingerprint(report: dict[str, Any]) -> str:
    """A digest of everything in a run's report but the machine's speed and memory: the same run, wherever it
    ran, has the same one (two runs that differ anywhere - a transition, a diagnostic, a pose - do not)."""
    from .report import MACHINE_DEPENDENT

    kept = {k: v for k, v in report.items() if k not in MACHINE_DEPENDENT}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def is_success(row: dict[str, Any]) -> bool:
    return row["result"] == "finished" and row["collisions"] == 0


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per course (in the rows' order): the figures of the table."""
    out = {}
    for course in dict.fromkeys(r["course"] for r in rows):
        runs = [r for r in rows if r["course"] == course]
        ran = [r for r in runs if r["result"] != "error"]
        scores = [r["score"] for r in ran if r["score"] is not None]

        def median(key: str) -> float | None:
            values = [r[key] for r in ran if r[key] is not None]
            return statistics.median(values) if values else None

        out[course] = {
            "runs": len(runs), "successes": sum(map(is_success, runs)),
            "success_rate": sum(map(is_success, runs)) / len(runs),
            "errors": len(runs) - len(ran), "collisions": sum(r["collisions"] for r in ran),
            "median_score": statistics.median(scores) if scores else None,
            "best_score": min(scores) if scores else None, "worst_score": max(scores) if scores else None,
            "median_run_time_s": median("run_time_s"), "median_realtime_factor": median("realtime_factor"),
            "peak_rss_mb": max((r["peak_rss_mb"] for r in ran), default=None),
        }
    return out


def _number(value: float | None, width: int, digits: int = 1) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:>{width}.{digits}f}"


def format_table(summary: dict[str, dict[str, Any]], heading: str) -> str:
    head = (f"{'course':<32}{'runs':>5}{'success':>9}{'collis.':>8}{'score':>8}{'best':>8}{'worst':>8}"
            f"{'time s':>8}{'RTF':>6}{'peak MB':>9}")
    lines = [heading, head, "-" * len(head)]
    for course, s in summary.items():
        lines.append(f"{course:<32}{s['runs']:>5}{s['success_rate']:>8.0%} {s['collisions']:>7}"
                     f"{_number(s['median_score'], 8)}{_number(s['best_score'], 8)}{_number(s['worst_score'], 8)}"
                     f"{_number(s['median_run_time_s'], 8)}{_number(s['median_realtime_factor'], 6, 0)}"
                     f"{_number(s['peak_rss_mb'], 9, 0)}")
    return "\n".join(lines)


def compare(rows: Sequence[dict[str, Any]], version: str, baseline: str) -> dict[str, dict[str, Any]]:
    """Per course: ``version`` against ``baseline`` (rows' ``version``: a behaviour and its parameters), seed
    by seed.

    The same seed draws the same GPS noise, sonar echoes and walkers for
    both, so the difference on a seed is the versions' own; a few seeds
    compared in pairs say more than the two medians. On a seed, the better
    run is the success over the failure, else the lower score.
    """
    out = {}
    for course in dict.fromkeys(r["course"] for r in rows):
        by_seed: dict[int, dict[str, dict[str, Any]]] = {}
        for r in rows:
            if r["course"] == course:
                by_seed.setdefault(r["seed"], {})[r["version"]] = r
        better = worse = same = 0
        changes = []
        for pair in by_seed.values():
            if version not in pair or baseline not in pair:
                continue  # interrupted before both ran
            new, old = pair[version], pair[baseline]
            new_ok, old_ok = is_success(new), is_success(old)
            if new_ok and old_ok:
                changes.append(new["score"] - old["score"])
                better += new["score"] < old["score"]
                worse += new["score"] > old["score"]
                same += new["score"] == old["score"]
            else:
                better += new_ok and not old_ok
                worse += old_ok and not new_ok
                same += not (new_ok or old_ok)
        out[course] = {"seeds": better + worse + same, "better": better, "worse": worse, "same": same,
                       "median_score_change": statistics.median(changes) if changes else None}
    return out


def format_comparison(comparison: dict[str, dict[str, Any]], heading: str) -> str:
    head = f"{'course':<32}{'seeds':>6}{'better':>8}{'worse':>7}{'same':>6}{'score change':>14}"
    lines = [heading, head, "-" * len(head)]
    for course, c in comparison.items():
        change = c["median_score_change"]
        lines.append(f"{course:<32}{c['seeds']:>6}{c['better']:>8}{c['worse']:>7}{c['same']:>6}"
                     + (f"{'-':>14}" if change is None else f"{change:>+14.1f}"))
    lines.append("(better: a success where the baseline failed, or a lower score; score change: the median "
                 "difference where both succeeded)")
    return "\n".join(lines)


def describe(row: dict[str, Any]) -> str:
    """One run's outcome in a few words (a run that went wrong inside: what it said)."""
    if "score" not in row:  # lost, or raised before it had a report
        return f"error: {row['error']}"
    score = "" if row["score"] is None else f", score {row['score']:.1f}"
    touched = ", ".join(row["cones_touched"]) or "no cone"
    error = f"; error: {row['error']}" if row.get("error") else ""
    return (f"{row['result']} ({row['end_reason']}, state {row['final_state']}){score}, touched {touched}, "
            f"{row['collisions']} collisions{error}")


def sweep(jobs: Sequence[SweepJob], executor: RunExecutor | int, on_row: Callable[[dict[str, Any]], None],
          on_warm_up: Callable[[dict[str, Any]], None] = lambda row: None) -> list[dict[str, Any]]:
    """Every job on ``executor`` (``mission/executors.py``; a number: this machine's pool of that many
    processes), each in a fresh process; rows in job order.

    The first job of each site warms its planner cache first (one short run
    per site and machine). ``on_row`` sees each row as it comes (in finishing
    order). On Ctrl-C the runs are stopped and the rows so far are returned,
    the ``KeyboardInterrupt`` re-raised through ``Interrupted``. An executor
    given is the caller's to close; a pool made here is closed here.
    """
    from .executors import LocalPool

    own = isinstance(executor, int)
    runner = LocalPool(executor) if isinstance(executor, int) else executor
    rows: list[dict[str, Any]] = []
    try:
        for row in runner.warm_up(first_of_each_site(jobs)):
            on_warm_up(row)
        for job in jobs:
            runner.submit(job)
        while runner.pending():
            _, row = runner.next_finished()
            rows.append(row)
            on_row(row)
    except KeyboardInterrupt:
        runner.close()
        raise Interrupted(_in_job_order(rows, jobs)) from None
    finally:
        if own:
            runner.close()
    return _in_job_order(rows, jobs)


def first_of_each_site(jobs: Sequence[SweepJob]) -> list[SweepJob]:
    """One job per site map (the first of its courses), to build the site's planner tables with."""
    from robomagellan.sim.course import load_course

    first_of_site: dict[str, SweepJob] = {}
    for course in dict.fromkeys(job.course for job in jobs):
        first_of_site.setdefault(str(load_course(course).site.map_path), next(j for j in jobs if j.course == course))
    return list(first_of_site.values())


class Interrupted(Exception):
    """Ctrl-C during a sweep; ``rows`` are the runs that finished."""

    def __init__(self, rows: list[dict[str, Any]]) -> None:
        super().__init__("interrupted")
        self.rows = rows


def _in_job_order(rows: Iterable[dict[str, Any]], jobs: Sequence[SweepJob]) -> list[dict[str, Any]]:
    order = {(j.version, j.course, j.seed): k for k, j in enumerate(jobs)}
    return sorted(rows, key=lambda r: order[(r["version"], r["course"], r["seed"])])


# The subcommand ----------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    from robomagellan.arguments import count, duration_s, seed
    from robomagellan.cli import add_executor_options, add_params_option, add_plugin_option
    from robomagellan.sim.course import DEFAULT_COURSE

    p.description = __doc__.split("\n\n")[0].split(": ", 1)[1]
    p.add_argument("file", metavar="FILE.fsm")
    p.add_argument("--course", action="append", metavar="NAME|PATH",
                   help=f"a course as for run (repeatable; 'all': every shipped course; default {DEFAULT_COURSE})")
    p.add_argument("--robot", default="bruce", metavar="NAME|PATH", help="robot profile (default bruce)")
    p.add_argument("--seeds", type=count, default=10, metavar="N", help="seeds 0..N-1 (default 10)")
    p.add_argument("--first-seed", type=seed, default=0, metavar="S", help="start the seeds at S (default 0)")
    add_executor_options(p)
    p.add_argument("--time-limit", type=duration_s, default=None, metavar="S",
                   help="simulated seconds per run (default: each course's time limit)")
    p.add_argument("--report", metavar="FILE.json", help="write every run's figures and the summary as JSON")
    add_plugin_option(p)
    add_params_option(p)
    p.add_argument("--baseline", metavar="OTHER.fsm",
                   help="also run this behaviour on the same courses and seeds, and compare the two seed by seed")
    p.add_argument("--baseline-params", metavar="FILE.yaml|none",
                   help="the baseline's module parameters (default: the same as the sweep's; 'none': the "
                        "defaults); without --baseline, the same behaviour with these parameters is the baseline")


#: what one run may take at its peak (benchmarks/mission.py: 140-216 MB on the shipped courses), with room
RUN_MEMORY_MB = 300


def default_jobs(cpus: int | None = None, free_bytes: int | None = None) -> int:
    """Runs at a time: one per core, but no more than the free memory holds (on the robot's 1 GB Pi, four
    cores would be four runs of ~200 MB each, and the robot's own software besides)."""
    cpus = multiprocessing.cpu_count() if cpus is None else cpus
    free_bytes = _available_memory() if free_bytes is None else free_bytes
    if free_bytes is None:  # not known on this system: the cores decide
        return max(1, cpus)
    return max(1, min(cpus, free_bytes // (RUN_MEMORY_MB << 20)))


def _available_memory() -> int | None:
    """Bytes a new process can have without swapping: Linux's MemAvailable (free memory counts the page
    cache as used), else the free pages."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def versions(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """(behaviour, parameter file) of what is swept, then of the baseline if there is one."""
    swept = (args.file, args.params)
    if not (args.baseline or args.baseline_params):
        return [swept]
    params = args.params if args.baseline_params is None else (
        None if args.baseline_params == "none" else args.baseline_params)
    return [swept, (args.baseline or args.file, params)]


def _same_file(a: str | None, b: str | None) -> bool:
    return a == b or (a is not None and b is not None and Path(a).resolve() == Path(b).resolve())


def _checked_setup(args: argparse.Namespace) -> list[str]:
    """The courses to run; raises SetupError/ConfigError for anything wrong, before any run."""
    from robomagellan.app import SetupError, check_report_path
    from robomagellan.arguments import MAX_SEED

    check_report_path(args.report, (args.file, args.baseline, args.params, args.baseline_params, *args.plugin))
    swept = versions(args)
    if len(swept) == 2 and all(_same_file(a, b) for a, b in zip(*swept)):
        what = f"--baseline {args.baseline}" if args.baseline else f"--baseline-params {args.baseline_params}"
        raise SetupError(f"{what}: the baseline is the version swept itself; give another behaviour (--baseline) "
                         "or other parameters (--baseline-params)")
    for behaviour, parameters in swept:
        check_version(behaviour, parameters, args.plugin)
    if args.first_seed + args.seeds - 1 > MAX_SEED:
        raise SetupError(f"--first-seed {args.first_seed} --seeds {args.seeds}: the last seed would pass "
                         "2^63 - 1, the largest seed")
    return checked_courses(args.course, args.robot)


def check_version(behaviour: str, parameters: str | None, plugin_paths: Sequence[str]) -> list:
    """The plugins, once ``behaviour`` checks with them and ``parameters`` is a good parameter file (raises
    SetupError/ConfigError)."""
    from robomagellan.app import SetupError, module_parameters, prepare
    from robomagellan.organizational.diagnostics import format_report

    _, plugins, result = prepare(behaviour, plugin_paths)
    if result.machine is None:
        raise SetupError(format_report(result.path, result.problems, result.lines).rstrip("\n"))
    module_parameters(parameters, plugins)
    return plugins


def checked_courses(courses: Sequence[str] | None, robot: str) -> list[str]:
    """Each course named as the rows name it ('site/course' for a shipped one), once, in the order given; the
    robot checked too (raises ConfigError)."""
    from robomagellan.sim.course import DEFAULT_COURSE, MAPS_ROOT, list_courses, load_course, resolve_course
    from robomagellan.robot import load_robot

    # 'all' stands for the shipped courses where it is given; every other name is still checked
    courses = [c for given in (courses or [DEFAULT_COURSE]) for c in (list_courses() if given == "all" else [given])]
    load_robot(robot)
    named = []
    for course in courses:
        load_course(course)
        path = resolve_course(course).resolve()
        named.append(f"{path.parents[2].name}/{path.parent.name}" if path.is_relative_to(MAPS_ROOT) else course)
    return list(dict.fromkeys(named))


def main(args: argparse.Namespace) -> int:
    from robomagellan.app import SetupError
    from robomagellan.fileio import ConfigError

    from .executors import ClusterError, open_executor

    try:
        jobs = jobs_of(args, _checked_setup(args))
        executor = open_executor(args.scheduler, args.jobs, jobs, say=lambda line: print(line, file=sys.stderr))
    except (SetupError, ConfigError, ClusterError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"runs on {executor.describe()}", file=sys.stderr)
    try:
        return execute(args, jobs, executor)[0]
    finally:
        executor.close()


def jobs_of(args: argparse.Namespace, courses: Sequence[str]) -> list[SweepJob]:
    """Every run of the sweep ``args`` asks for on ``courses``: per course, per seed, each version."""
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    # a seed's runs of both versions side by side: the machine's ups and downs fall on both alike
    return [SweepJob(b, c, args.robot, s, args.time_limit, tuple(args.plugin), p)
            for c in courses for s in seeds for b, p in versions(args)]


def execute(args: argparse.Namespace, jobs: Sequence[SweepJob], executor: RunExecutor
            ) -> tuple[int, dict[str, Any] | None]:
    """The sweep of ``jobs`` (made from ``args``) on ``executor``: progress, tables, failures, report; the exit
    status and what ``--report`` holds (None if no run finished)."""
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    swept = versions(args)
    labels = [version_label(*v) for v in swept]
    started = time.perf_counter()
    done = [0]

    def progress(row: dict[str, Any]) -> None:
        done[0] += 1
        rtf = "" if row["result"] == "error" else f" ({row['realtime_factor']:.0f}x)"
        which = f"{row['version']} " if len(swept) > 1 else ""
        print(f"[{done[0]}/{len(jobs)}] {which}{row['course']} seed {row['seed']}: {describe(row)}{rtf}",
              file=sys.stderr)

    def warmed(row: dict[str, Any]) -> None:
        print(f"planner tables for site {row['site']} ready ({row['wall']:.1f} s)", file=sys.stderr)

    status = EXIT_OK
    try:
        rows = sweep(jobs, executor, progress, warmed)
    except Interrupted as stop:
        rows, status = stop.rows, EXIT_INTERRUPTED
        print(f"interrupted: {len(rows)} of {len(jobs)} runs finished", file=sys.stderr)
    if not rows:
        return status, None
    wall = time.perf_counter() - started
    summaries = {}
    for label in labels:
        own = [r for r in rows if r["version"] == label]
        summaries[label] = summary = summarise(own)
        heading = (f"{label}, robot {args.robot}, seeds {seeds.start}..{seeds.stop - 1}, {len(own)} runs"
                   + ("" if len(labels) > 1 else f" in {wall:.0f} s wall"))
        print(format_table(summary, heading) + "\n")
    comparison = compare(rows, *labels) if len(labels) > 1 else None
    if comparison is not None:
        heading = f"{labels[0]} against {labels[1]}, seed by seed ({len(rows)} runs in {wall:.0f} s wall)"
        print(format_comparison(comparison, heading) + "\n")
    failed = [r for r in rows if not is_success(r)]
    if failed:
        print("not a success (repeat one with the command after it):")
    for r in failed:
        print(f"  {r['version']} on {r['course']} seed {r['seed']}: {describe(r)}\n"
              f"    python -m robomagellan run {r['behaviour']} --course {r['course']} --robot {args.robot} "
              f"--seed {r['seed']}" + (f" --time-limit {args.time_limit:g}" if args.time_limit else "")
              + "".join(f" --plugin {p}" for p in args.plugin)
              + (f" --params {r['parameters']}" if r["parameters"] else ""))
    outcome = {"behaviour": args.file, "parameters": args.params, "version": labels[0],
               "baseline": labels[1] if len(labels) > 1 else None, "robot": args.robot,
               "seeds": [seeds.start, seeds.stop - 1], "courses": summaries[labels[0]],
               "baseline_courses": summaries[labels[1]] if len(labels) > 1 else None,
               "comparison": comparison, "runs": rows}
    if args.report is not None:
        from robomagellan.fileio import write_json

        try:
            write_json(args.report, outcome)
        except OSError as exc:  # the table is printed above: say where it went wrong, lose nothing else
            print(f"--report {args.report}: the report could not be written ({exc.strerror or exc}); the "
                  "table is above", file=sys.stderr)
            status = EXIT_RUN_FAILED if status == EXIT_OK else status
    if status == EXIT_OK and any(r["result"] == "error" or r.get("error") for r in rows):
        status = EXIT_RUN_FAILED
    return status, outcome
