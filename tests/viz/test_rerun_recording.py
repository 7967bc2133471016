"""A run recorded with ``--rerun save:``: a valid .rrd, read back by ``inspect``, drawn where things really were.

One short run (thesis test 1 on its course, ~12 s simulated) is recorded
through the command line once for the module; the tests read it back with
rerun's own API and compare it with the run's report and ground truth.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from robomagellan.app import RunConfig, run
from robomagellan.mission.report import comparable, format_summary
from robomagellan.sim import SimBackend
from robomagellan.sim.course import load_course
from robomagellan.viz.rerun_viewer import ViewerTarget

ROOT = Path(__file__).resolve().parents[2]
BEHAVIOUR = "behaviours/thesis_fine_approach.fsm"
COURSE = "fine_approach"
#: the rerun CLI prints an analytics banner on its first run unless CI is set (rerun 0.41 honours CI)
ENV = dict(os.environ, PYTHONPATH=str(ROOT), CI="1")


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robomagellan", *args], capture_output=True, text=True, env=ENV,
                          cwd=ROOT, timeout=120)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recorded")
    rrd, report = folder / "run.rrd", folder / "report.json"
    done = cli("run", BEHAVIOUR, "--course", COURSE, "--rerun", f"save:{rrd}", "--report", str(report))
    assert done.returncode == 0, done.stderr
    return {"rrd": rrd, "stdout": done.stdout, "stderr": done.stderr, "report": json.loads(report.read_text())}


def read_back(rrd: Path) -> dict[str, list[tuple[float | None, dict]]]:
    """entity -> [(sim_time or None for static, {component: value})] from the recording."""
    from rerun.chunk import RrdReader

    rows: dict[str, list] = defaultdict(list)
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch().to_pydict()
        times = batch.pop("sim_time", [None] * len(next(iter(batch.values()))))
        batch.pop("rerun.controls.RowId", None)
        for k, t in enumerate(times):
            rows[chunk.entity_path.lstrip("/")].append(
                (None if t is None else t.total_seconds(), {name: values[k] for name, values in batch.items()}))
    for entity in rows:
        rows[entity].sort(key=lambda row: -1.0 if row[0] is None else row[0])
    return rows


@pytest.fixture(scope="module")
def entities(recorded):
    return read_back(recorded["rrd"])


def test_the_recording_passes_rerun_rrd_verify(recorded):
    done = subprocess.run(["rerun", "rrd", "verify", str(recorded["rrd"])], capture_output=True, text=True,
                          env=ENV, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "verified without error" in done.stderr + done.stdout


def test_inspect_prints_exactly_the_summary_run_printed(recorded):
    done = cli("inspect", str(recorded["rrd"]))
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded["stdout"]
    assert done.stdout == format_summary(recorded["report"])  # the --report JSON's table, digit for digit
    assert "agree with its summary (2 transitions, 0 routes (0 replans), 1 cone touches, 0 collisions" in done.stderr


def test_the_recording_holds_the_map_the_robot_the_camera_the_state_and_the_events(recorded, entities):
    expected = {"world/map", "world/robot/truth", "world/robot/estimate", "world/robot/uncertainty",
                "world/robot/sonar", "world/cones", "world/gps/0000", "world/trail/truth/0000",
                "world/trail/estimate/0000", "camera/image", "camera/detection", "fsm/state", "events/fsm",
                "events/cone/final", "events/diagnostics", "plots/speed/commanded", "plots/speed/measured",
                "plots/cone/distance", "run/summary", "run/table"}
    assert expected <= set(entities), sorted(expected - set(entities))
    report = recorded["report"]
    # the state timeline: the initial state, then every transition at its time
    states = [(t, row["StateChange:state"][0]) for t, row in entities["fsm/state"]]
    assert states == [(0.0, "procurar_cone")] + [(pytest.approx(tr["t"], abs=1e-6), tr["to"])
                                                  for tr in report["transitions"]]
    # the camera at 2 Hz as JPEG, with the detections drawn on the frames shown
    images = entities["camera/image"]
    assert all(row["EncodedImage:media_type"] == ["image/jpeg"] for _, row in images)
    assert len(images) == pytest.approx(2 * report["sim_time_s"], abs=2)
    boxes = [row for _, row in entities["camera/detection"] if "Boxes2D:half_sizes" in row]
    assert boxes and all(row["Boxes2D:labels"][0].startswith("cone ") for row in boxes)
    # the stored summary is the report itself
    (_, summary), = entities["run/summary"]
    assert json.loads(summary["TextDocument:text"][0]) == recorded["report"]
    # speeds: every command the wheels got is on the plot (the arbiter sends at least 20 Hz), forward and turn
    commanded = [row["Scalars:scalars"] for t, row in entities["plots/speed/commanded"] if t is not None]
    assert len(commanded) >= 20 * report["sim_time_s"] - 2 and all(len(values) == 2 for values in commanded)
    assert max(forward for forward, _ in commanded) > 0.1  # it drove


def test_the_map_view_draws_the_estimate_gps_and_cones_where_the_truth_is(recorded, entities):
    """The true pose goes through the map's own frame, the estimate and GPS through the local frame and the
    geo corners: all of them land together on the map image, and the robot's centre on a free cell."""
    course = load_course(COURSE)
    costmap = course.site.costmap
    truth = {t: np.array(row["LineStrips2D:strips"][0]) for t, row in entities["world/robot/truth"] if t is not None}
    estimate = {t: np.array(row["LineStrips2D:strips"][0]) for t, row in entities["world/robot/estimate"]
                if t is not None}
    # poses at 10 Hz: the truth from the start, the estimate once the origin is set (~2 s)
    duration = recorded["report"]["sim_time_s"]
    assert len(truth) >= 10 * (duration - 1) and len(estimate) >= 10 * (duration - 3)
    metres = costmap.resolution
    truth_times = np.array(sorted(truth))
    pairs = [(truth_times[np.argmin(abs(truth_times - t))], t) for t in estimate]
    pairs = [(a, b) for a, b in pairs if abs(a - b) < 0.06]
    assert len(pairs) >= 0.9 * len(estimate)
    # point 0 is the centre, point 1 the nose: positions within the localization's error (its origin is a GPS
    # fix, corrected as fixes come in), headings within a few degrees; a frame mistake would be metres off
    # (the robot drives 6 m north: a flipped axis would put the estimate 12 m away)
    gaps = [metres * math.dist(truth[a][0], estimate[b][0]) for a, b in pairs]
    assert np.median(gaps) < 1.5 and max(gaps) < 2.5, (np.median(gaps), max(gaps))

    def heading(outline):
        (x0, y0), (x1, y1) = outline[0], outline[1]
        return math.atan2(y1 - y0, x1 - x0)

    turns = [abs(math.remainder(heading(truth[a]) - heading(estimate[b]), math.tau)) for a, b in pairs]
    assert math.degrees(max(turns)) < 10.0
    image = next(row for t, row in entities["world/map"])
    height = costmap.height
    for t in truth_times[::10]:
        col, row = truth[t][0]
        assert costmap.cost[int(height - row), int(col)] == 0  # free ground under the true robot
    # GPS fixes scatter around the true track (a few metres CEP), not elsewhere
    fixes = np.concatenate([np.array(row["Points2D:positions"]) for t, row in entities["world/gps/0000"][-1:]])
    track = np.array([truth[t][0] for t in sorted(truth)])
    nearest = [metres * np.min(np.hypot(*(track - fix).T)) for fix in fixes]
    assert np.median(nearest) < 3.0
    # the final cone is drawn where the robot touched it: one body half-length and a cone radius ahead
    cones = entities["world/cones"][-1][1]
    (cone,) = np.array(cones["Points2D:positions"])
    touch = recorded["report"]["ground_truth"]["cones"][0]["touched_at"]
    at_touch = truth[min(truth, key=lambda t: abs(t - touch))][0]
    assert metres * math.dist(cone, at_touch) < 0.6
    assert image  # the map image itself is there (checked by name above)


def test_a_recorded_run_is_the_same_run_as_an_unrecorded_one(recorded):
    """The viewer and the progress line only read: the recorded run (through the command line, with its
    progress lines) and a run with neither give the same report, to the last digit."""
    plain = run(RunConfig(behaviour=str(ROOT / BEHAVIOUR)), backend=SimBackend(COURSE), out=io.StringIO())
    recorded_report = dict(recorded["report"], behaviour=plain.behaviour)
    assert comparable(plain.as_dict()) == comparable(recorded_report)


def test_rerun_off_installs_nothing_and_does_not_even_import_rerun():
    code = ("import sys, io\n"
            "from robomagellan.app import RunConfig, run\n"
            "from robomagellan.viz.rerun_viewer import ViewerTarget\n"
            "seen = {}\n"
            "out = run(RunConfig(behaviour='behaviours/square_dance.fsm', time_limit=3, rerun=ViewerTarget.parse('off'),"
            " progress=True), out=io.StringIO(), on_start=lambda rt, c: seen.update(modules=sorted(rt.modules)))\n"
            "print(seen['modules'], 'rerun' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, cwd=ROOT,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    modules, imported = done.stdout.rsplit(" ", 1)
    assert "viewer" not in modules and "dance" in modules
    assert imported.strip() == "False"


@pytest.mark.parametrize("value, message", [
    ("bogus", "--rerun 'bogus': expected off, spawn, save:FILE.rrd or connect[:URL]"),
    ("save:run.txt", "--rerun save:run.txt: a recording is a file ending in .rrd"),
    ("save:/no/such/folder/run.rrd", "--rerun save:/no/such/folder/run.rrd: folder /no/such/folder does not exist"),
    ("connect:http://127.0.0.1:9876", "expected a viewer's URL such as rerun+http://127.0.0.1:9876/proxy"),
    ("connect:rerun+http://127.0.0.1:9/proxy", "no rerun viewer answers there"),
])
def test_a_bad_rerun_target_is_one_clear_line_and_exit_2_before_the_run(value, message, capsys, tmp_path):
    from robomagellan.cli import main

    report = tmp_path / "report.json"
    assert main(["run", BEHAVIOUR, "--course", COURSE, "--rerun", value, "--report", str(report)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not report.exists()  # nothing ran


def test_rerun_trees_without_rerun_is_refused(capsys):
    from robomagellan.cli import main

    assert main(["run", BEHAVIOUR, "--rerun-trees"]) == 2
    assert "--rerun-trees draws the planner's trees in rerun: give --rerun too" in capsys.readouterr().err


def test_viewer_target_parse():
    assert ViewerTarget.parse("off") == ViewerTarget("off") and not ViewerTarget.parse("off").enabled
    assert ViewerTarget.parse("spawn").kind == "spawn"
    assert ViewerTarget.parse("save:a/b.rrd") == ViewerTarget("save", "a/b.rrd")
    assert ViewerTarget.parse("connect") == ViewerTarget("connect", "rerun+http://127.0.0.1:9876/proxy")
    assert ViewerTarget.parse("connect:rerun+http://10.0.0.2:9876/proxy").where == "rerun+http://10.0.0.2:9876/proxy"
