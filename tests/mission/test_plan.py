"""``plan MAP_YAML``: JSON and human output, the picture, and bad input named with exit status 2."""

import argparse
import json

import cv2
import numpy as np
import pytest

from robomagellan.mission import plan as cli


def write_site(tmp_path, yaml_extra="", image=True):
    pixels = np.full((200, 300), 255, np.uint8)  # 60 x 40 m at 0.2 m; image top row = north
    pixels[:, 148:152] = 0  # a wall at x = 30 m ...
    pixels[20:40, 148:152] = 255  # ... with a gap at y = 32..36 m (image rows 20..40 from the top)
    if image:
        cv2.imwrite(str(tmp_path / "site.png"), pixels)
    text = ("image: site.png\nresolution: 0.2\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n" + yaml_extra)
    (tmp_path / "map.yaml").write_text(text)
    return tmp_path / "map.yaml"


def run(argv, capsys):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    status = cli.main(parser.parse_args([str(a) for a in argv]))
    out, err = capsys.readouterr()
    return status, out, err


def test_json_answers_every_query(tmp_path, capsys):
    site = write_site(tmp_path)
    queries = tmp_path / "q.json"
    queries.write_text(json.dumps([{"start": [5, 5], "goal": [55, 5]}, {"start": [5, 35], "goal": [10, 30]}]))
    status, out, err = run([site, "--queries", queries, "--json", "--seed", 3], capsys)
    assert status == 0, err
    entries = json.loads(out)
    assert [e["ok"] for e in entries] == [True, True]
    first = entries[0]
    assert first["path"][0] == [5.0, 5.0] and first["path"][-1] == [55.0, 5.0]
    assert first["length_m"] > 50.0 and first["time_s"] > 0.0
    steps = np.diff(np.array(first["path"]), axis=0)
    assert first["length_m"] == pytest.approx(float(np.hypot(*steps.T).sum()))
    # through the gap: some vertex near the wall is at 32..36 m high
    assert any(28 < x < 32 and 31 < y < 37 for x, y in first["path"])
    again = json.loads(run([site, "--queries", queries, "--json", "--seed", 3], capsys)[1])
    assert again[0]["path"] == first["path"]


def test_human_summary_and_picture(tmp_path, capsys):
    site = write_site(tmp_path)
    status, out, err = run([site, "--start", "5,5", "--goal", "55,5", "--png", tmp_path / "plan.png"], capsys)
    assert status == 0, err
    assert out.startswith("query 1: route of ") and "ms" in out
    picture = cv2.imread(str(tmp_path / "plan.png"))
    assert picture.shape == (200, 300, 3)
    # The route is drawn in red (BGR 0, 0, 220) somewhere, the wall stays dark.
    red = (picture[:, :, 2] > 180) & (picture[:, :, 1] < 60) & (picture[:, :, 0] < 60)
    assert red.sum() > 100
    assert (picture[100, 149] < 80).all()
    # ... and the guide over it, thin, in magenta (BGR 200, 0, 200)
    magenta = (picture[:, :, 0] > 120) & (picture[:, :, 2] > 120) & (picture[:, :, 1] < 100)
    assert magenta.sum() > 50


@pytest.mark.parametrize(
    "yaml_extra, drop_image, words",
    [
        ("", True, "site.png' does not exist"),
        ("resolution: fine\n", False, "field 'resolution': must be a number"),
    ],
)
def test_bad_map_files_are_named_with_exit_2(tmp_path, capsys, yaml_extra, drop_image, words):
    site = write_site(tmp_path, image=not drop_image)
    if yaml_extra:
        site.write_text(site.read_text().replace("resolution: 0.2\n", yaml_extra))
    status, out, err = run([site, "--start", "5,5", "--goal", "55,5", "--json"], capsys)
    assert status == 2
    assert str(site) in err and words in err
    assert json.loads(out)[0]["ok"] is False


def test_a_missing_key_is_named(tmp_path, capsys):
    site = write_site(tmp_path)
    site.write_text(site.read_text().replace("resolution: 0.2\n", ""))
    status, _, err = run([site, "--start", "5,5", "--goal", "55,5"], capsys)
    assert status == 2 and "field 'resolution': is missing" in err and f"{site}:" in err


def test_bad_queries_are_named_and_the_others_still_answered(tmp_path, capsys):
    site = write_site(tmp_path)
    queries = tmp_path / "q.json"
    queries.write_text(json.dumps([
        {"start": [5, 5], "goal": [55, 5]},
        {"start": [5, 5]},
        {"start": [5, 5], "goal": [80, 5]},
        {"start": [30, 10], "goal": [5, 5]},
        {"start": "here", "goal": [5, 5]},
        7,
        {"start": [5, 30], "goal": [20, 30]},
    ]))
    status, out, err = run([site, "--queries", queries, "--json"], capsys)
    assert status == 2
    entries = json.loads(out)
    assert [e["ok"] for e in entries] == [True, False, False, False, False, False, True]
    lines = err.strip().splitlines()
    assert len(lines) == 5
    assert f"{queries}:1: query 2: 'goal' is missing" in lines[0]  # the line where the query starts
    assert "query 3: goal (80, 5) is outside the map" in lines[1] and "x 0..60" in lines[1]
    assert "query 4: start (30, 10) is inside an obstacle" in lines[2]
    assert "query 5: 'start' must be [x, y]" in lines[3]
    assert "query 6: must be" in lines[4]
    assert entries[2]["reason"] in lines[1]


def test_unparseable_queries_file_and_conflicting_arguments(tmp_path, capsys):
    site = write_site(tmp_path)
    broken = tmp_path / "q.json"
    broken.write_text('[{"start": [1, 2], "goal": [3, 4]}\n {"start": }]')
    status, _, err = run([site, "--queries", broken], capsys)
    assert status == 2 and f"{broken}:2:" in err and "not valid JSON" in err
    status, _, err = run([site, "--queries", tmp_path / "none.json"], capsys)
    assert status == 2 and "not found" in err
    status, _, err = run([site, "--queries", broken, "--start", "1,1"], capsys)
    assert status == 2 and "either --queries or --start" in err
    status, _, err = run([site, "--start", "1,1"], capsys)
    assert status == 2 and "--goal" in err


def test_a_malformed_point_is_an_argument_error(tmp_path, capsys):
    site = write_site(tmp_path)
    with pytest.raises(SystemExit) as info:
        run([site, "--start", "5;5", "--goal", "1,1"], capsys)
    assert info.value.code == 2
    assert "expected X,Y" in capsys.readouterr().err


def test_no_route_is_exit_1(tmp_path, capsys):
    site = write_site(tmp_path)
    pixels = cv2.imread(str(tmp_path / "site.png"), cv2.IMREAD_GRAYSCALE)
    pixels[:, 148:152] = 0  # close the gap
    cv2.imwrite(str(tmp_path / "site.png"), pixels)
    status, out, _ = run([site, "--start", "5,5", "--goal", "55,5", "--json"], capsys)
    assert status == 1
    entry = json.loads(out)[0]
    assert entry["ok"] is False and entry["length_m"] is None and "not reachable" in entry["reason"]


def test_a_reader_that_stops_early_ends_the_command_quietly(tmp_path):
    # `python -m robomagellan plan ... | head -1`: once head exits, the next line written hits a
    # closed pipe; the command stops with the shell's SIGPIPE status and no traceback.
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    site = write_site(tmp_path)
    queries = tmp_path / "q.json"
    queries.write_text(json.dumps([{"start": [5, 5], "goal": [55, 5]}] * 300))
    child = subprocess.Popen([sys.executable, "-m", "robomagellan", "plan", str(site), "--queries", str(queries)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=root,
                             env=dict(os.environ, PYTHONPATH=str(root)))
    assert child.stdout.readline().startswith(b"query 1: route of")
    child.stdout.close()
    err = child.stderr.read().decode()
    assert child.wait(timeout=60) == 141
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_negative_points_of_a_map_with_a_negative_origin(tmp_path, capsys):
    # a ROS map whose origin is south-west of the map frame's zero, as SLAM maps are: points are negative
    pixels = np.full((100, 150), 255, np.uint8)
    cv2.imwrite(str(tmp_path / "site.png"), pixels)
    (tmp_path / "map.yaml").write_text("image: site.png\nresolution: 0.2\norigin: [-20.0, -25.0, 0.0]\nnegate: 0\n"
                                       "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    from robomagellan import cli as main_cli

    status = main_cli.main(["plan", str(tmp_path / "map.yaml"), "--start", "-13.97,-23.93", "--goal", "-1.5,-6",
                            "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    (entry,) = json.loads(out)
    assert entry["ok"] and entry["path"][0] == [-13.97, -23.93] and entry["path"][-1] == [-1.5, -6.0]


def test_attached_negative_values_leave_the_rest_of_the_command_line_alone():
    from robomagellan.cli import attach_negative_values

    assert attach_negative_values(["plan", "m.yaml", "--start", "-1,-2", "--goal", "3,-4", "--seed", "-5"]) == [
        "plan", "m.yaml", "--start=-1,-2", "--goal", "3,-4", "--seed", "-5"]
    assert attach_negative_values(["run", "x.fsm", "--quiet", "--start=-1,2"]) == ["run", "x.fsm", "--quiet",
                                                                                  "--start=-1,2"]


def test_a_start_on_an_unknown_cell_is_said_unknown_not_an_obstacle(tmp_path, capsys):
    pixels = np.full((200, 300), 255, np.uint8)
    pixels[100:140, 20:60] = 128  # a grey patch (unknown in trinary mode) at x 4..12, y 12..20 m
    pixels[100:140, 200:240] = 0  # a black one at x 40..48
    cv2.imwrite(str(tmp_path / "site.png"), pixels)
    (tmp_path / "map.yaml").write_text("image: site.png\nresolution: 0.2\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                       "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    status, _, err = run([tmp_path / "map.yaml", "--start", "8,16", "--goal", "30,5"], capsys)
    assert status == 2
    assert err == ("plan: query: start (8, 16) is on an unknown cell of the map (a grey between free_thresh and "
                   "occupied_thresh, which the planner takes for an obstacle) (cell column 40, row 80)\n")
    status, _, err = run([tmp_path / "map.yaml", "--start", "44,16", "--goal", "30,5"], capsys)
    assert status == 2 and "start (44, 16) is inside an obstacle" in err
