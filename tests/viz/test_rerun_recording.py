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
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import pytest
import rerun as rr

from robomagellan.app import RunConfig, run
from robomagellan.geo.geodesy import geodesic_distance
from robomagellan.mission.report import comparable, format_summary
from robomagellan.sim import SimBackend
from robomagellan.sim.course import load_course
from robomagellan.viz.target import ViewerTarget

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
        times = batch.pop("sim_time", None) or batch.pop("wall_clock", [None] * len(next(iter(batch.values()))))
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


def quaternion_yaw(q) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def poses(rows) -> dict[float, tuple[float, float, float]]:
    """time -> (x, y, yaw) of an entity's Transform3D rows."""
    return {t: (*row["Transform3D:translation"][0][:2], quaternion_yaw(row["Transform3D:quaternion"][0]))
            for t, row in rows if t is not None and row.get("Transform3D:translation")}


def test_the_recording_holds_the_world_the_robot_the_camera_the_state_and_the_events(recorded, entities):
    expected = {"world", "world/map", "world/robot", "world/robot/body", "world/robot/sonar", "world/robot/camera",
                "world/robot/camera/image", "world/robot/camera/detection", "world/trail", "world/local",
                "world/local/estimate", "world/local/estimate/body", "world/local/uncertainty", "world/local/trail",
                "world/gps", "world/cones", "fsm/state", "events/fsm", "events/cone/final", "events/diagnostics",
                "plots/speed/commanded", "plots/speed/measured", "plots/cone/distance", "run/summary", "run/table",
                "run/legend"}
    assert expected <= set(entities), sorted(expected - set(entities))
    assert not [e for e in entities if re.search(r"/\d{4}$", e)]  # nothing numbered: GPS and trails grow in one entity
    report = recorded["report"]
    # the state timeline: the initial state, then every transition at its time; a colour of its own for each
    states = [(t, row["StateChange:state"][0]) for t, row in entities["fsm/state"] if row.get("StateChange:state")]
    assert states == [(0.0, "procurar_cone")] + [(pytest.approx(tr["t"], abs=1e-6), tr["to"])
                                                  for tr in report["transitions"]]
    (_, style), = [(t, row) for t, row in entities["fsm/state"] if row.get("StateConfiguration:values")][-1:]
    assert style["StateConfiguration:values"] == list(dict.fromkeys(s for _, s in states))
    assert len(set(style["StateConfiguration:colors"])) == len(style["StateConfiguration:values"])
    # the camera at 2 Hz as JPEG, with the detections drawn on the frames shown
    images = [row for _, row in entities["world/robot/camera/image"] if "EncodedImage:media_type" in row]
    assert all(row["EncodedImage:media_type"] == ["image/jpeg"] for row in images)
    assert len(images) == pytest.approx(2 * report["sim_time_s"], abs=2)
    boxes = [row for _, row in entities["world/robot/camera/detection"] if "Boxes2D:half_sizes" in row]
    assert boxes and all(row["Boxes2D:labels"][0].startswith("cone ") for row in boxes)
    # the stored summary is the report itself
    (_, summary), = entities["run/summary"]
    assert json.loads(summary["TextDocument:text"][0]) == recorded["report"]
    # speeds: every command the wheels got is on the plot (the arbiter sends at least 20 Hz), forward and turn
    commanded = [row["Scalars:scalars"] for t, row in entities["plots/speed/commanded"] if t is not None]
    assert len(commanded) >= 20 * report["sim_time_s"] - 2 and all(len(values) == 2 for values in commanded)
    assert max(forward for forward, _ in commanded) > 0.1  # it drove


def test_one_row_per_time_in_every_series(entities):
    for entity in ("plots/speed/commanded", "plots/speed/measured", "plots/cone/distance", "world/robot",
                   "world/local/estimate", "world/robot/sonar", "world/gps", "world/trail"):
        times = [t for t, row in entities[entity] if t is not None and "Clear:is_recursive" not in row]
        assert times and len(times) == len(set(times)), entity


def test_the_world_is_in_metres_z_up_with_the_map_placed_by_its_resolution_and_origin(entities):
    costmap = load_course(COURSE).site.costmap
    (_, coordinates), = entities["world"]
    # rerun's ViewDir codes: x Right (3), y Forward (5), z Up (1): right-handed, z up
    assert coordinates["ViewCoordinates:xyz"] == [[3, 5, 1]]
    (_, grid), = entities["world/map"]
    assert grid["GridMap:cell_size"] == [pytest.approx(costmap.resolution)]
    assert grid["GridMap:translation"][0][:2] == pytest.approx(list(costmap.origin[:2]))
    fmt = grid["GridMap:format"][0]
    assert (fmt["height"], fmt["width"]) == costmap.cost.shape
    # rerun reads the buffer as an image, top row first, and puts its lower-left corner at the translation
    # (checked by eye on the viewer: cells -1/0/50/100 in bands); the true robot lies on free cells of it
    cells = np.frombuffer(bytes(grid["GridMap:data"][0]), np.int8).reshape(costmap.cost.shape)
    truth = poses(entities["world/robot"])
    assert len(truth) > 50
    for x, y, _ in list(truth.values())[::10]:
        column, row_from_top = int(x / costmap.resolution), cells.shape[0] - 1 - int(y / costmap.resolution)
        assert cells[row_from_top, column] == 0
    # ... and it is the map's own picture the right way up: lethal exactly where map.png (top row first) is black
    picture = cv2.imread(str(costmap.source.parent / "map.png"), cv2.IMREAD_GRAYSCALE)
    assert not np.array_equal(picture, picture[::-1])  # an upside-down map would not pass
    assert np.array_equal(cells == 100, picture == 0)


def test_the_distance_from_the_start_to_the_final_cone_measured_in_the_recording_is_the_courses(entities):
    """Read back from the logged transforms, in metres: the robot's first pose and the final cone, against the
    geodesic distance between the course file's two GPS positions (WGS84, no map or frame involved)."""
    course = load_course(COURSE)
    first = min(poses(entities["world/robot"]).items())[1]
    cones = entities["world/cones"][0][1]  # where they stand at the start (the robot pushes the final one)
    (final,) = [p for p, label in zip(cones["Points3D:positions"], cones["Points3D:labels"]) if label == "final"]
    measured = math.dist(first[:2], final[:2])
    start, cone = course.start.place, course.final_cone.place
    known = geodesic_distance(start.latitude, start.longitude, cone.latitude, cone.longitude)
    assert known > 5.0 and measured == pytest.approx(known, abs=0.05)
    assert math.degrees(first[2]) == pytest.approx(90.0 - course.start.heading, abs=1.0)  # facing north: +y


def test_the_estimate_through_its_frames_lands_on_the_truth(recorded, entities):
    """The estimate is logged in the robot's local east-north frame, placed on the map by world/local: composed,
    it lands where the truth is; the truth lies on free cells of the map; the GPS fixes scatter around it."""
    costmap = load_course(COURSE).site.costmap
    (_, local), = [(t, row) for t, row in entities["world/local"] if t is not None][-1:]
    assert local["Transform3D:relation"] == [rr.TransformRelation.ChildFromParent.value]
    (axis, angle), = [(a["axis"], a["angle"]) for a in local["Transform3D:rotation_axis_angle"]]
    assert axis == pytest.approx([0.0, 0.0, 1.0])
    c, s = math.cos(angle), math.sin(angle)
    tx, ty = local["Transform3D:translation"][0][:2]

    def to_map(x, y):  # p_local = R p_map + t  =>  p_map = R^T (p_local - t)
        return c * (x - tx) + s * (y - ty), -s * (x - tx) + c * (y - ty)

    truth = poses(entities["world/robot"])
    estimate = poses(entities["world/local/estimate"])
    duration = recorded["report"]["sim_time_s"]
    assert len(truth) >= 10 * (duration - 1) and len(estimate) >= 10 * (duration - 3)
    times = np.array(sorted(truth))
    pairs = [(times[np.argmin(abs(times - t))], t) for t in estimate]
    pairs = [(a, b) for a, b in pairs if abs(a - b) < 0.06]
    assert len(pairs) >= 0.9 * len(estimate)
    gaps = [math.dist(truth[a][:2], to_map(*estimate[b][:2])) for a, b in pairs]
    assert np.median(gaps) < 1.5 and max(gaps) < 2.5, (np.median(gaps), max(gaps))
    turns = [abs(math.remainder(truth[a][2] - (estimate[b][2] - angle), math.tau)) for a, b in pairs]
    assert math.degrees(max(turns)) < 10.0
    for t in times[::10]:
        i, j = costmap.world_to_cell(*truth[t][:2])
        assert costmap.cost[j, i] == 0  # free ground under the true robot
    fixes = np.array([row["Points3D:positions"][0][:2] for t, row in entities["world/gps"] if t is not None])
    assert len(fixes) >= duration - 2  # one row per fix, in one entity
    track = np.array([truth[t][:2] for t in times])
    assert np.median([np.min(np.hypot(*(track - fix).T)) for fix in fixes]) < 3.0
    # the final cone is drawn where the robot touched it: one body half-length and a cone radius ahead
    cones = entities["world/cones"][-1][1]
    (cone,) = np.array(cones["Points3D:positions"])[:, :2]
    touch = recorded["report"]["ground_truth"]["cones"][0]["touched_at"]
    assert math.dist(cone, truth[times[np.argmin(abs(times - touch))]][:2]) < 0.6


def test_a_recorded_run_is_the_same_run_as_an_unrecorded_one(recorded):
    """The viewer and the progress line only read: the recorded run (through the command line, with its
    progress lines) and a run with neither give the same report, to the last digit."""
    plain = run(RunConfig(behaviour=str(ROOT / BEHAVIOUR)), backend=SimBackend(COURSE), out=io.StringIO())
    recorded_report = dict(recorded["report"], behaviour=plain.behaviour)
    assert comparable(plain.as_dict()) == comparable(recorded_report)


def test_rerun_off_installs_nothing_and_does_not_even_import_rerun():
    code = ("import sys, io\n"
            "from robomagellan.app import RunConfig, run\n"
            "from robomagellan.viz.target import ViewerTarget\n"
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
