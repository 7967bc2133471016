"""``tune``: an Optuna study over module parameters - its space checked, its study file resumed, its result
checked on fresh seeds."""

from __future__ import annotations

from pathlib import Path

import optuna
import pytest
import yaml

from robomagellan.app import run_modules
from robomagellan.cli import main
from robomagellan.fileio import ConfigError
from robomagellan.mission.search_space import read_search_space
from robomagellan.mission.tune import STUDY_NAME, trial_value

ROOT = Path(__file__).resolve().parents[2]
SINGLE = str(ROOT / "behaviours" / "robomagellan.fsm")
MULTI = str(ROOT / "behaviours" / "robomagellan_multi.fsm")
SPACE = "trajectory:\n  max_speed: [0.8, 1.5]\napproach:\n  touch_speed: {low: 0.25, high: 0.5}\n"


def write(path: Path, text: str) -> str:
    path.write_text(text, encoding="utf-8")
    return str(path)


def tune(tmp_path, *extra: str, behaviour: str = SINGLE) -> int:
    return main(["tune", behaviour, "--space", write(tmp_path / "space.yaml", SPACE), "--course", "fine_approach",
                 "--seeds", "2", "--prune-after", "2", "--jobs", "2", "--study", str(tmp_path / "study.db"),
                 "--write", str(tmp_path / "best.yaml"), *extra])


def trials(tmp_path) -> list[optuna.trial.FrozenTrial]:
    return optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{tmp_path / 'study.db'}").trials


def test_a_tune_stopped_resumes_from_its_study_file_and_ends_with_a_check_on_fresh_seeds(tmp_path, capsys):
    assert tune(tmp_path, "--trials", "2", "--check-seeds", "0") == 0
    first = trials(tmp_path)
    assert [t.state.name for t in first] == ["COMPLETE", "COMPLETE"]
    # A tune killed mid-trial leaves it running in the file: the resumed tune runs its parameters again.
    study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{tmp_path / 'study.db'}")
    cut = study.ask({"trajectory.max_speed": optuna.distributions.FloatDistribution(0.8, 1.5),
                     "approach.touch_speed": optuna.distributions.FloatDistribution(0.25, 0.5)})
    cut_params = {"trajectory.max_speed": cut.suggest_float("trajectory.max_speed", 0.8, 1.5),
                  "approach.touch_speed": cut.suggest_float("approach.touch_speed", 0.25, 0.5)}
    capsys.readouterr()
    assert tune(tmp_path, "--trials", "3", "--check-seeds", "1") == 0
    out = capsys.readouterr()
    assert "resuming" in out.err and "2 trials done, 1 cut short run again" in out.err
    after = trials(tmp_path)
    assert [(t.params, t.value) for t in after[:2]] == [(t.params, t.value) for t in first]  # kept, not redone
    assert after[2].state.name == "FAIL" and after[3].state.name == "COMPLETE"
    assert after[3].params == cut_params and len(after) == 4
    # the best trial's parameters, as a --params file, checked against the defaults on seed 2 (never searched)
    best = min((t for t in after if t.state.name == "COMPLETE"), key=lambda t: t.value)
    written = yaml.safe_load((tmp_path / "best.yaml").read_text())
    assert written == {"approach": {"touch_speed": best.user_attrs["values"]["approach.touch_speed"]},
                       "trajectory": {"max_speed": best.user_attrs["values"]["trajectory.max_speed"]}}
    assert f"--params {tmp_path / 'best.yaml'} --baseline-params none" in out.out
    assert "seed by seed" in out.out and "seeds 2..2" in out.out


def test_trials_are_ranked_by_success_first_then_by_the_median_score():
    def row(course, score, ok=True):
        return {"course": course, "result": "finished" if ok else "timeout", "collisions": 0,
                "score": score if ok else None}

    fast_but_failing = [row("a", 50.0), row("a", 50.0), row("a", None, ok=False)]
    slow_but_sure = [row("a", 90.0), row("a", 95.0), row("a", 99.0)]
    assert trial_value(slow_but_sure, ["a"], 100.0) < trial_value(fast_but_failing, ["a"], 100.0)
    assert trial_value([row("a", 80.0), row("a", 60.0), row("a", 70.0)], ["a"], 100.0) == 70.0
    # a course with no success counts the time limit as its median
    assert trial_value([row("a", 40.0), row("b", None, ok=False)], ["a", "b"], 100.0) == 100.0 + (40.0 + 100.0) / 2


@pytest.mark.parametrize("space, says", [
    ("trajectory:\n  max_sped: [0.5, 1.0]\n", "space.yaml:2: field 'trajectory.max_sped': module trajectory has no "
                                             "parameter 'max_sped'; did you mean 'max_speed'?"),
    ("trajectori:\n  max_speed: [0.5, 1.0]\n", "space.yaml:1: field 'trajectori': no module of that name; did you "
                                               "mean 'trajectory'?"),
    ("trajectory:\n  max_speed: [1.0, 1.0]\n", "space.yaml:2: field 'trajectory.max_speed': the range is empty: "
                                               "low (1.0) must be below high (1.0)"),
    ("approach:\n  touch_speed: [0.2, 1.5]\n", "field 'approach.touch_speed': parameter 'touch_speed' must be <= 1"),
    ("planner:\n  map: [a, b]\n", "is a text parameter, which cannot be tuned"),
    ("planner:\n  iterations: {low: 100, high: 900, step: 0.5}\n", "an integer parameter's step is a whole number"),
    ("localization:\n  use_compass: true\n", "expected the values to try as a list, e.g. [true, false]"),
    ("trajectory:\n  max_speed: [0.5, 1.0, 1.5]\n", "a range is [low, high] (to try given values: {choices: [...]})"),
    ("trajectory:\n  margin: {low: 0, high: 1, log: true}\n", "a log range needs low > 0"),
])
def test_a_space_with_a_mistake_is_one_line_with_the_file_line_and_field(space, says, tmp_path):
    with pytest.raises(ConfigError) as caught:
        read_search_space(write(tmp_path / "space.yaml", space), run_modules())
    assert says in str(caught.value)


def test_a_space_is_read_with_its_kinds_of_dimension(tmp_path):
    space = read_search_space(write(tmp_path / "space.yaml", (
        "trajectory:\n  max_speed: [0.8, 1.6]\n  max_accel: {low: 0.4, high: 1.6, log: true}\n"
        "planner:\n  iterations: [5000, 40000]\nlocalization:\n  use_compass: [true, false]\n")), run_modules())
    assert [(d.name, d.kind) for d in space.dimensions] == [
        ("trajectory.max_speed", "float"), ("trajectory.max_accel", "float"), ("planner.iterations", "int"),
        ("localization.use_compass", "choice")]
    assert space.dimensions[1].log and space.dimensions[3].choices == (True, False)
    assert space.parameters({"trajectory.max_speed": 1.0, "trajectory.max_accel": 0.5, "planner.iterations": 9000,
                             "localization.use_compass": False}) == {
        "trajectory": {"max_speed": 1.0, "max_accel": 0.5}, "planner": {"iterations": 9000},
        "localization": {"use_compass": False}}


def test_bad_input_is_one_line_and_status_2_before_anything_runs(tmp_path, capsys):
    space = write(tmp_path / "space.yaml", SPACE)
    base = ["tune", SINGLE, "--space", space, "--course", "fine_approach", "--jobs", "1"]
    cases = [
        (["--space", write(tmp_path / "bad.yaml", "trajectory:\n  max_speed: [2, 1]\n")], "the range is empty"),
        (["--study", write(tmp_path / "notes.db", "my notes\n")], "is not a study file (not SQLite)"),
        (["--study", str(tmp_path / "nowhere" / "s.db")], "does not exist"),
        (["--scheduler", f"tcp://127.0.0.1:{_closed_port()}", "--jobs", "1"], "give --jobs or --scheduler"),
        (["--write", str(tmp_path)], "--write"),
    ]
    for extra, says in cases:
        assert main([*base, *extra]) == 2, extra
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1 and "trial" not in err, (extra, err)


def test_a_study_file_of_another_behaviour_is_refused(tmp_path, capsys):
    from robomagellan.mission.tune import open_study

    study = tmp_path / "study.db"
    open_study(str(study), {"behaviour": "robomagellan_multi.fsm", "behaviour_sha256": "another"}, 5)
    assert tune(tmp_path, "--trials", "1") == 2
    err = capsys.readouterr().err
    assert "a study of another behaviour (robomagellan_multi.fsm" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "best.yaml").exists()


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
