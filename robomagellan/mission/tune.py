"""``python -m robomagellan tune BEHAVIOUR.fsm --space SPACE.yaml``: search the modules' parameters for a site.

Teams tune a robot by hand - a cruise speed here, a lookahead there - one
sweep at a time. ``tune`` does it as an Optuna study: each trial draws the
parameters of the space file (``mission/search_space.py``: module
parameters with ranges, checked against their declarations as ``--params``
is), writes them as a ``--params`` file and sweeps them over the courses and
seeds, scored by the competition's rules: success first (the final cone
touched with no collision), then the median score. Trials run side by side
on the sweep's executor - this machine's cores or a Dask cluster
(``--scheduler``) - as many as keep it busy.

A trial is first run on its first seeds only (``--prune-after``); one in the
worst quarter of the trials so far at that point is hopeless and pruned, the
others run their remaining seeds. ``--study FILE.db`` keeps the study in a
SQLite file: stopped (Ctrl-C, a machine switched off), the same command
resumes it where it was, the trials cut short run again; ``--trials`` counts
every trial the study holds. The file remembers the behaviour, the space,
the courses and the seeds it was made for, and is refused for any other.

At the end the best trial's parameters (with ``--params``'s, which every
trial starts from) are written as a ``--params`` file (``--write``), then
checked on seeds the search never saw (``--check-seeds``), against the
defaults - or ``--params`` - seed by seed, exactly as ``sweep --params BEST
--baseline-params none`` does: a search over a few seeds also finds the
luck of those seeds, and only fresh seeds tell how much of the gain is real.

Bad input - a behaviour that does not check, a space naming an unknown
parameter or an empty range, a study file made for another behaviour, an
unreachable scheduler - is one line and exit status 2 before anything runs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ..fileio import ConfigError, check_regular_file
from .sweep import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUN_FAILED,
    SweepJob,
    check_version,
    checked_courses,
    execute,
    first_of_each_site,
    is_success,
    jobs_of,
)

if TYPE_CHECKING:
    import optuna

    from .executors import RunExecutor
    from .search_space import SearchSpace

#: the study's name inside its file (one study a file)
STUDY_NAME = "robomagellan-tune"
#: the study's user attribute that says what it was made for
IDENTITY = "robomagellan"
#: the share of the trials so far that a trial must beat after its first seeds not to be pruned
KEEP_PERCENTILE = 75.0
#: trials that complete before any is pruned (there must be something to compare with)
PRUNE_STARTUP_TRIALS = 3


class TuneError(Exception):
    """Bad input found before the tune starts; ``str()`` is what to print."""


# The score ---------------------------------------------------------------------------------


def trial_value(rows: Sequence[dict[str, Any]], courses: Sequence[str], limit: float) -> float:
    """The competition's order as one number to minimise: failures first, then the median score.

    ``failures x limit + mean over courses of the median score of the
    course's successes`` (a course without one counts ``limit``). No score
    exceeds the time limit ``limit``, so one failure more outweighs any
    score: a trial is better when it fails less, and, failing as often, when
    its runs score lower.
    """
    failures = sum(not is_success(r) for r in rows)
    medians = []
    for course in courses:
        scores = [r["score"] for r in rows if r["course"] == course and is_success(r)]
        medians.append(statistics.median(scores) if scores else limit)
    return failures * limit + statistics.fmean(medians)


def describe_runs(rows: Sequence[dict[str, Any]]) -> str:
    scores = [r["score"] for r in rows if is_success(r)]
    median = f", median score {statistics.median(scores):.1f}" if scores else ""
    return f"success {sum(map(is_success, rows))}/{len(rows)}{median}"


# The study file ----------------------------------------------------------------------------


def open_study(path: str | None, identity: dict[str, Any], trials: int) -> optuna.Study:
    """The study in ``path`` (made if new; None: in memory), checked to be one of ``identity`` (raises
    TuneError)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the trials are printed our way
    storage = None
    if path is not None:
        file = Path(path)
        if file.is_dir():
            raise TuneError(f"--study {path}: is a folder; give a file name such as study.db")
        if not file.parent.resolve().is_dir():
            raise TuneError(f"--study {path}: folder {file.parent.resolve()} does not exist")
        if os.path.lexists(file):
            try:
                check_regular_file(file, "study file")  # a FIFO would block the open below for ever
            except ConfigError as exc:
                raise TuneError(f"--study {exc}") from None
            with open(file, "rb") as f:
                if f.read(16) != b"SQLite format 3\x00":
                    raise TuneError(f"--study {path}: is not a study file (not SQLite); give a new file name")
            try:
                names = optuna.study.get_all_study_names(f"sqlite:///{file.resolve()}")
            except Exception as exc:  # an SQLite file of something else
                raise TuneError(f"--study {path}: is not an Optuna study file ({type(exc).__name__})") from None
            if STUDY_NAME not in names:
                raise TuneError(f"--study {path}: holds no robomagellan tune (studies: {', '.join(names) or 'none'})"
                                "; give a new file name")
        storage = f"sqlite:///{file.resolve()}"
    done = 0
    if storage is not None and Path(path).exists():  # type: ignore[arg-type]
        done = len(optuna.load_study(study_name=STUDY_NAME, storage=storage).trials)
    # The sampler's own random draws start from the number of trials so far: a resumed study draws new points.
    sampler = optuna.samplers.TPESampler(n_startup_trials=max(3, min(10, trials // 3)), seed=done)
    pruner = optuna.pruners.PercentilePruner(KEEP_PERCENTILE, n_startup_trials=PRUNE_STARTUP_TRIALS)
    study = optuna.create_study(storage=storage, study_name=STUDY_NAME, direction="minimize", sampler=sampler,
                                pruner=pruner, load_if_exists=True)
    theirs = study.user_attrs.get(IDENTITY)
    if theirs is None:
        study.set_user_attr(IDENTITY, identity)
        return study
    if theirs["behaviour_sha256"] != identity["behaviour_sha256"]:
        raise TuneError(f"--study {path}: a study of another behaviour ({theirs['behaviour']}, not this "
                        f"{identity['behaviour']} - or the file changed since); tune it with its own --study file")
    for key, flag in (("space", "--space"), ("courses", "--courses"), ("robot", "--robot"), ("seeds", "--seeds"),
                      ("prune_after", "--prune-after"), ("time_limit", "--time-limit"),
                      ("plugins_sha256", "--plugin"), ("params_sha256", "--params")):
        if theirs.get(key) != identity[key]:
            shown = "another file's" if key.endswith("sha256") or key == "space" else json.dumps(theirs.get(key))
            raise TuneError(f"--study {path}: was made with {flag} {shown}; resume it with the same, or give a new "
                            "--study file")
    return study


def _digest(paths: Sequence[str | None]) -> str | None:
    h = hashlib.sha256()
    for p in paths:
        if p is not None:
            h.update(Path(p).read_bytes())
    return h.hexdigest() if any(p is not None for p in paths) else None


# The search --------------------------------------------------------------------------------


@dataclass
class TrialInFlight:
    trial: optuna.Trial
    values: dict[str, Any]
    params_file: str
    waiting: int = 0
    rows: list[dict[str, Any]] = field(default_factory=list)
    pruning_done: bool = False


@dataclass
class Tune:
    """One tune: what it varies, where it runs, how it scores."""

    args: argparse.Namespace
    space: SearchSpace
    courses: list[str]
    base: dict[str, dict[str, Any]]
    executor: RunExecutor
    study: optuna.Study
    folder: Path
    limit: float
    prune_after: int

    def jobs(self, params_file: str | None, seeds: range) -> list[SweepJob]:
        return [SweepJob(self.args.file, c, self.args.robot, s, self.args.time_limit, tuple(self.args.plugin),
                         params_file) for s in seeds for c in self.courses]

    def start(self) -> TrialInFlight:
        trial = self.study.ask()
        values = {}
        for d in self.space.dimensions:
            if d.kind == "choice":
                values[d.name] = trial.suggest_categorical(d.name, list(d.choices))
            elif d.kind == "int":
                values[d.name] = trial.suggest_int(d.name, int(d.low), int(d.high), step=d.step or 1, log=d.log)
            else:
                values[d.name] = d.rounded(trial.suggest_float(d.name, d.low, d.high, step=d.step, log=d.log))
        trial.set_user_attr("values", values)
        params_file = self.folder / f"trial-{trial.number:04d}.yaml"
        write_parameters(params_file, merge(self.base, self.space.parameters(values)), [])
        flight = TrialInFlight(trial, values, str(params_file))
        self.submit(flight, range(self.args.first_seed, self.args.first_seed + self.prune_after))
        return flight

    def submit(self, flight: TrialInFlight, seeds: range) -> None:
        for job in self.jobs(flight.params_file, seeds):
            self.executor.submit(job, flight.trial.number)
            flight.waiting += 1

    def search(self, budget: int, say) -> None:
        """Run ``budget`` more trials, side by side as the executor has room."""
        from optuna.trial import TrialState

        flights: dict[int, TrialInFlight] = {}
        started = 0
        seeds = self.args.seeds
        while started < budget or flights:
            while started < budget and self.executor.pending() < self.executor.capacity:
                flight = self.start()
                flights[flight.trial.number] = flight
                started += 1
            number, row = self.executor.next_finished()
            flight = flights[number]
            flight.rows.append(row)
            flight.waiting -= 1
            if flight.waiting:
                continue
            trial = flight.trial
            values = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in flight.values.items())
            if all(r["result"] == "error" for r in flight.rows):
                self.study.tell(trial, state=TrialState.FAIL)
                del flights[number]
                say(f"trial {trial.number}: every run failed to start ({flight.rows[0]['error']}); {values}")
                continue
            value = trial_value(flight.rows, self.courses, self.limit)
            if not flight.pruning_done and self.prune_after < seeds:
                flight.pruning_done = True
                trial.report(value, step=self.prune_after)
                if trial.should_prune():
                    self.study.tell(trial, state=TrialState.PRUNED)
                    del flights[number]
                    say(f"trial {trial.number}: pruned after {self.prune_after} of {seeds} seeds "
                        f"({describe_runs(flight.rows)}); {values}")
                    continue
                self.submit(flight, range(self.args.first_seed + self.prune_after, self.args.first_seed + seeds))
                continue
            self.study.tell(trial, value)
            del flights[number]
            best = self.study.best_trial.number == trial.number
            say(f"trial {trial.number}: {describe_runs(flight.rows)}{' - best so far' if best else ''}; {values}")


def merge(base: dict[str, dict[str, Any]], tried: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {m: {**base.get(m, {}), **tried.get(m, {})} for m in {**base, **tried}}


def write_parameters(path: str | Path, parameters: dict[str, dict[str, Any]], header: Sequence[str]) -> None:
    """A ``--params`` file."""
    text = "".join(f"# {line}\n" for line in header)
    text += yaml.safe_dump({m: dict(v) for m, v in sorted(parameters.items())}, sort_keys=False,
                           default_flow_style=False)
    Path(path).write_text(text, encoding="utf-8")


def resume_cut_short(study: optuna.Study) -> int:
    """Trials left running by a tune that stopped: failed, and their parameters asked again first."""
    from optuna.trial import TrialState

    cut = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]
    for t in cut:
        study.tell(t.number, state=TrialState.FAIL)
        study.enqueue_trial(t.params, skip_if_exists=False)
    return len(cut)


def counted(study: optuna.Study) -> int:
    """Trials that count towards ``--trials``: completed or pruned."""
    from optuna.trial import TrialState

    return sum(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in study.get_trials(deepcopy=False))


# The subcommand ----------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    from robomagellan.arguments import count, count_or_none, duration_s, seed
    from robomagellan.cli import add_executor_options, add_params_option, add_plugin_option

    p.description = __doc__.split("\n\n")[0].split(": ", 1)[1]
    p.add_argument("file", metavar="FILE.fsm")
    p.add_argument("--space", required=True, metavar="SPACE.yaml",
                   help="the module parameters to vary and their ranges ('trajectory: {max_speed: [0.8, 1.6]}')")
    p.add_argument("--courses", "--course", dest="course", action="extend", nargs="+", metavar="NAME|PATH",
                   help="the courses every trial runs on (as for run; default competition_field/default)")
    p.add_argument("--robot", default="bruce", metavar="NAME|PATH", help="robot profile (default bruce)")
    p.add_argument("--seeds", type=count, default=5, metavar="N", help="seeds per course and trial (default 5)")
    p.add_argument("--first-seed", type=seed, default=0, metavar="S",
                   help="the trials' seeds are S..S+N-1 (default 0); the check's come after them")
    p.add_argument("--trials", type=count, default=20, metavar="T",
                   help="trials in the study, those of a resumed one included (default 20)")
    p.add_argument("--prune-after", type=count, default=None, metavar="K",
                   help="seeds a trial runs before it may be pruned (default: a third of --seeds; --seeds: never)")
    p.add_argument("--check-seeds", type=count_or_none, default=None, metavar="M",
                   help="fresh seeds the best parameters are checked on against the defaults (default: --seeds; "
                        "0: no check)")
    p.add_argument("--study", metavar="FILE.db", help="keep the study in this SQLite file, to stop and resume it")
    p.add_argument("--write", default="tuned.yaml", metavar="FILE.yaml",
                   help="where the best parameters go, as a --params file (default tuned.yaml)")
    p.add_argument("--time-limit", type=duration_s, default=None, metavar="S",
                   help="simulated seconds per run (default: each course's time limit)")
    add_plugin_option(p)
    add_params_option(p)
    add_executor_options(p)


def _identity(args: argparse.Namespace, space: SearchSpace, courses: list[str], prune_after: int) -> dict[str, Any]:
    return {"behaviour": Path(args.file).name, "behaviour_sha256": _digest([args.file]), "space": space.canonical(),
            "courses": courses, "robot": args.robot, "seeds": [args.first_seed, args.seeds],
            "prune_after": prune_after, "time_limit": args.time_limit, "plugins_sha256": _digest(args.plugin),
            "params_sha256": _digest([args.params])}


def _check_writable(path: str, inputs: tuple[str | None, ...]) -> None:
    from robomagellan.fileio import ConfigError, check_output_file

    try:
        check_output_file(path, "--write", inputs)
    except ConfigError as exc:
        raise TuneError(str(exc)) from None


def main(args: argparse.Namespace) -> int:
    from robomagellan.app import SetupError, module_parameters, run_modules
    from robomagellan.fileio import ConfigError
    from robomagellan.sim.course import load_course

    from .executors import ClusterError, open_executor
    from .search_space import read_search_space

    say = lambda line: print(line, file=sys.stderr)  # noqa: E731
    try:
        plugins = check_version(args.file, args.params, args.plugin)
        courses = checked_courses(args.course, args.robot)
        space = read_search_space(args.space, run_modules(plugins))
        base = module_parameters(args.params, plugins)
        _check_writable(args.write, (args.file, args.space, args.params, args.study, *args.plugin))
        prune_after = min(args.seeds, args.prune_after or max(1, args.seeds // 3))
        try:
            import optuna  # noqa: F401
        except ImportError:
            raise TuneError("tune needs Optuna, which is not installed: pip install 'robomagellan[cluster]'") from None
        study = open_study(args.study, _identity(args, space, courses, prune_after), args.trials)
        some_jobs = [SweepJob(args.file, c, args.robot, args.first_seed, args.time_limit, tuple(args.plugin),
                              args.params) for c in courses]
        executor = open_executor(args.scheduler, args.jobs, some_jobs, say=say)
    except (SetupError, ConfigError, ClusterError, TuneError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    limit = args.time_limit or max(load_course(c).time_limit for c in courses)
    try:
        with tempfile.TemporaryDirectory(prefix="robomagellan-tune-") as folder:
            tune = Tune(args, space, courses, base, executor, study, Path(folder), limit, prune_after)
            return _tune(tune, say)
    finally:
        executor.close()


def _tune(tune: Tune, say) -> int:
    args, study = tune.args, tune.study
    cut = resume_cut_short(study)
    done = counted(study)
    say(f"runs on {tune.executor.describe()}")
    if done:
        say(f"resuming {args.study}: {done} trials done" + (f", {cut} cut short run again" if cut else ""))
    say("searching " + "; ".join(d.describe() for d in tune.space.dimensions)
        + f" over {len(tune.courses)} course{'s' * (len(tune.courses) > 1)} x {args.seeds} seeds"
        + (f" (pruned after {tune.prune_after})" if tune.prune_after < args.seeds else ""))
    for row in tune.executor.warm_up(first_of_each_site(tune.jobs(args.params, range(args.first_seed,
                                                                                      args.first_seed + 1)))):
        say(f"planner tables for site {row['site']} ready ({row['wall']:.1f} s)")
    started = time.perf_counter()
    try:
        tune.search(max(0, args.trials - done), say)
    except KeyboardInterrupt:
        tune.executor.close()
        print(f"interrupted: {counted(study)} of {args.trials} trials done"
              + (f"; resume with the same command (the study is in {args.study})" if args.study else ""),
              file=sys.stderr)
        return EXIT_INTERRUPTED
    from optuna.trial import TrialState

    complete = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not complete:
        print("no trial completed: nothing to write (every trial was pruned or failed)", file=sys.stderr)
        return EXIT_RUN_FAILED
    best = study.best_trial
    pruned = sum(t.state == TrialState.PRUNED for t in study.get_trials(deepcopy=False))
    print(f"{len(complete) + pruned} trials ({pruned} pruned), {counted(study) - done} of them now in "
          f"{time.perf_counter() - started:.0f} s wall; best: trial {best.number}")
    ranked = sorted(complete, key=lambda t: t.value)[:5]
    width = max(len(d.name) for d in tune.space.dimensions)
    print(f"  {'trial':>5} {'value':>9}  " + "  ".join(f"{d.name:>{width}}" for d in tune.space.dimensions))
    for t in ranked:
        print(f"  {t.number:>5} {t.value:>9.1f}  " + "  ".join(
            f"{_shown(t.user_attrs['values'][d.name]):>{width}}" for d in tune.space.dimensions))
    print("  (value: failures x the time limit + the mean over courses of the median score of the successes)\n")
    values = best.user_attrs["values"]
    write_parameters(args.write, merge(tune.base, tune.space.parameters(values)),
                     [f"tuned by: python -m robomagellan tune {args.file} --space {args.space}",
                      f"courses {', '.join(tune.courses)}, robot {args.robot}, seeds {args.first_seed}.."
                      f"{args.first_seed + args.seeds - 1}: trial {best.number} of {len(complete) + pruned}"])
    print(f"best parameters written to {args.write}")
    check_seeds = args.seeds if args.check_seeds is None else args.check_seeds
    if not check_seeds:
        return EXIT_OK
    first = args.first_seed + args.seeds
    baseline = args.params or "none"
    print(f"checked on fresh seeds {first}..{first + check_seeds - 1} against "
          f"{'the defaults' if args.params is None else args.params}: python -m robomagellan sweep {args.file} "
          f"--params {args.write} --baseline-params {baseline} "
          + " ".join(f"--course {c}" for c in tune.courses) + f" --seeds {check_seeds} --first-seed {first}\n")
    check = argparse.Namespace(file=args.file, params=args.write, baseline=None, baseline_params=baseline,
                               course=tune.courses, robot=args.robot, seeds=check_seeds, first_seed=first,
                               time_limit=args.time_limit, plugin=args.plugin, report=None)
    status, _ = execute(check, jobs_of(check, tune.courses), tune.executor)
    return status


def _shown(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
