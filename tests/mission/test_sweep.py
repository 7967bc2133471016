"""``sweep``: a behaviour over seeds and courses - each run the run ``run --seed N`` makes, summarised."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from robomagellan.app import RunConfig, run
from robomagellan.cli import main
from robomagellan.mission.sweep import SweepJob, run_job, summarise
from robomagellan.sim import SimBackend

ROOT = Path(__file__).resolve().parents[2]
SINGLE = str(ROOT / "behaviours" / "robomagellan.fsm")


def test_each_row_is_the_run_that_run_makes_with_that_seed(tmp_path, capsys):
    out = tmp_path / "sweep.json"
    status = main(["sweep", SINGLE, "--course", "fine_approach", "--seeds", "2", "--first-seed", "3",
                   "--jobs", "2", "--report", str(out)])
    assert status == 0
    data = json.loads(out.read_text())
    assert [(r["course"], r["seed"]) for r in data["runs"]] == [("competition_field/fine_approach", 3),
                                                                  ("competition_field/fine_approach", 4)]
    for row in data["runs"]:
        backend = SimBackend("fine_approach", "bruce")
        alone = run(RunConfig(behaviour=SINGLE, seed=row["seed"], time_limit=backend.course.time_limit),
                    backend=backend, out=io.StringIO()).as_dict()
        assert (row["result"], row["score"], row["cones_touched"], row["sim_time_s"], row["collisions"]) == (
            alone["result"], alone["score"], alone["cones_touched"], alone["sim_time_s"], len(alone["collisions"]))
    summary = data["courses"]["competition_field/fine_approach"]
    assert summary["runs"] == 2 and summary["successes"] == 2 and summary["errors"] == 0
    assert summary["median_score"] == pytest.approx(sum(r["score"] for r in data["runs"]) / 2)
    table = capsys.readouterr().out
    assert "competition_field/fine_approach" in table and "100%" in table and "not a success" not in table


def test_a_run_that_is_not_a_success_is_listed_with_the_command_that_repeats_it(capsys):
    status = main(["sweep", SINGLE, "--course", "fine_approach", "--seeds", "1", "--time-limit", "2",
                   "--jobs", "1"])
    assert status == 0
    out = capsys.readouterr().out
    assert "  0%" in out
    assert "competition_field/fine_approach seed 0: timeout" in out
    assert (f"python -m robomagellan run {SINGLE} --course competition_field/fine_approach --robot bruce "
            f"--seed 0 --time-limit 2") in out


def test_a_run_that_fails_inside_is_a_row_with_its_error_not_a_lost_sweep():
    row = run_job(SweepJob(SINGLE, "no_such_course", "bruce", 5))
    assert row["result"] == "error" and row["seed"] == 5 and "no_such_course" in row["error"]
    ok = {"course": "c", "seed": 1, "result": "finished", "score": 10.0, "collisions": 0, "run_time_s": 10.0,
          "realtime_factor": 40.0, "peak_rss_mb": 150.0}
    summary = summarise([{**row, "course": "c"}, ok])["c"]
    assert (summary["runs"], summary["errors"], summary["successes"], summary["median_score"]) == (2, 1, 1, 10.0)


def test_summary_counts_success_only_with_the_final_cone_and_no_collision():
    def row(seed, result, score, collisions, time):
        return {"course": "c", "seed": seed, "result": result, "score": score, "collisions": collisions,
                "run_time_s": time, "realtime_factor": 30.0 + seed, "peak_rss_mb": 100.0 + seed}

    rows = [row(0, "finished", 100.0, 0, 100.0), row(1, "finished", 80.0, 1, 80.0),
            row(2, "timeout", None, 0, 300.0), row(3, "finished", 120.0, 0, 120.0)]
    s = summarise(rows)["c"]
    assert s["successes"] == 2 and s["success_rate"] == 0.5 and s["collisions"] == 1
    assert (s["median_score"], s["best_score"], s["worst_score"]) == (100.0, 80.0, 120.0)
    assert s["median_run_time_s"] == 110.0  # of 80, 100, 120 and the 300 s limit
    assert s["median_realtime_factor"] == 31.5 and s["peak_rss_mb"] == 103.0


@pytest.mark.parametrize("args, says", [
    (["nothere.fsm"], "behaviour file not found"),
    ([SINGLE, "--course", "nowhere"], "is not a known course"),
    ([SINGLE, "--robot", "r2d2"], "is not a known robot"),
    ([SINGLE, "--report", "/no/such/folder/x.json"], "does not exist"),
    ([SINGLE, "--plugin", "/no/such/plugin.py"], "no such plugin file"),
    ([SINGLE, "--params", "/no/such/tuning.yaml"], "parameter file not found"),
    ([SINGLE, "--baseline-params", "/no/such/old.yaml"], "parameter file not found"),
])
def test_bad_input_is_one_message_and_status_2_before_any_run(args, says, capsys):
    assert main(["sweep", *args]) == 2
    captured = capsys.readouterr()
    assert says in captured.err and captured.out == "" and "seed" not in captured.err


def test_seed_by_seed_a_success_beats_a_failure_and_a_lower_score_a_higher_one():
    from robomagellan.mission.sweep import compare

    def row(behaviour, seed, result, score, collisions=0):
        return {"behaviour": behaviour, "version": behaviour, "course": "c", "seed": seed, "result": result,
                "score": score, "collisions": collisions}

    rows = [row("new", 0, "finished", 100.0), row("old", 0, "finished", 110.0),  # better by 10
            row("new", 1, "finished", 90.0), row("old", 1, "finished", 86.0),  # worse by 4
            row("new", 2, "finished", 95.0), row("old", 2, "timeout", None),  # better: the old one failed
            row("new", 3, "finished", 80.0, collisions=1), row("old", 3, "finished", 99.0),  # worse: a collision
            row("new", 4, "timeout", None), row("old", 4, "stopped", None),  # same: neither
            row("new", 5, "finished", 70.0)]  # the old run never came (interrupted): not compared
    c = compare(rows, "new", "old")["c"]
    assert (c["seeds"], c["better"], c["worse"], c["same"]) == (5, 2, 2, 1)
    assert c["median_score_change"] == pytest.approx(-3.0)  # of -10 and +4


def test_a_baseline_runs_on_the_same_courses_and_seeds_and_is_compared(tmp_path, capsys):
    multi = str(ROOT / "behaviours" / "robomagellan_multi.fsm")
    out = tmp_path / "ab.json"
    assert main(["sweep", SINGLE, "--baseline", multi, "--course", "fine_approach", "--seeds", "2",
                 "--report", str(out)]) == 0
    data = json.loads(out.read_text())
    assert sorted((r["behaviour"], r["seed"]) for r in data["runs"]) == [(SINGLE, 0), (SINGLE, 1), (multi, 0),
                                                                         (multi, 1)]
    c = data["comparison"]["competition_field/fine_approach"]
    assert c["seeds"] == 2 and c["better"] + c["worse"] + c["same"] == 2
    text = capsys.readouterr().out
    assert f"{SINGLE} against {multi}, seed by seed" in text and text.count("competition_field/fine_approach") >= 3


def test_a_baseline_that_is_the_behaviour_itself_is_refused(capsys):
    assert main(["sweep", SINGLE, "--baseline", SINGLE]) == 2
    assert "the baseline is the version swept itself" in capsys.readouterr().err


def test_runs_at_a_time_are_one_per_core_as_far_as_the_free_memory_goes():
    from robomagellan.mission.sweep import RUN_MEMORY_MB, default_jobs

    mb = 1 << 20
    assert default_jobs(cpus=8, free_bytes=64 * 1024 * mb) == 8
    assert default_jobs(cpus=4, free_bytes=700 * mb) == 700 // RUN_MEMORY_MB  # a 1 GB Pi with 700 MB free: 2
    assert default_jobs(cpus=4, free_bytes=100 * mb) == 1  # never none


def test_other_parameters_are_a_baseline_of_their_own(tmp_path, capsys):
    slow = tmp_path / "slow.yaml"
    slow.write_text("approach:\n  max_speed: 0.4\n")
    out = tmp_path / "params.json"
    assert main(["sweep", SINGLE, "--params", str(slow), "--baseline-params", "none", "--course", "fine_approach",
                 "--seeds", "1", "--report", str(out)]) == 0
    data = json.loads(out.read_text())
    assert sorted((r["parameters"] or "") for r in data["runs"]) == ["", str(slow)]
    slow_run = next(r for r in data["runs"] if r["parameters"])
    default_run = next(r for r in data["runs"] if not r["parameters"])
    assert slow_run["score"] > default_run["score"]  # the approach at 0.4 m/s takes longer
    c = data["comparison"]["competition_field/fine_approach"]
    assert (c["seeds"], c["worse"]) == (1, 1) and c["median_score_change"] > 0
    assert f"{SINGLE} --params {slow} against {SINGLE}, seed by seed" in capsys.readouterr().out


def test_a_baseline_with_the_same_behaviour_and_parameters_is_refused(tmp_path, capsys):
    tuning = tmp_path / "t.yaml"
    tuning.write_text("approach:\n  max_speed: 0.4\n")
    assert main(["sweep", SINGLE, "--params", str(tuning), "--baseline-params", str(tuning)]) == 2
    assert "the baseline is the version swept itself" in capsys.readouterr().err
