"""``course``: a course checked as for a run, its route looked for on the map, what it holds printed."""

import math
from pathlib import Path

import yaml

from robomagellan.cli import main
from robomagellan.mission.course_check import course_route
from robomagellan.sim.course import load_course
from robomagellan.robot import load_robot

from ..sim.simkit import write_course

ROOT = Path(__file__).resolve().parents[2]


def test_without_a_course_every_shipped_course_is_listed_with_its_cones(capsys):
    assert main(["course"]) == 0
    out = capsys.readouterr().out
    worlds = sorted(ROOT.glob("maps/*/courses/*/world.yaml"))
    assert worlds and len(out.splitlines()) == len(worlds)
    for world in worlds:
        doc = yaml.safe_load(world.read_text())
        line = next(li for li in out.splitlines() if li.startswith(f"{world.parents[2].name}/{world.parent.name} "))
        assert f" {len(doc['cones'])} cone(s) " in line


def test_a_shipped_course_shows_its_cones_route_and_variables(capsys):
    assert main(["course", "competition_field/three_cones"]) == 0
    out = capsys.readouterr().out
    doc = yaml.safe_load((ROOT / "maps/competition_field/courses/three_cones/world.yaml").read_text())
    for cone in doc["cones"]:
        assert f"{cone['latitude']:.7f}, {cone['longitude']:.7f}" in out, cone["name"]
    # the route visits the bonus cones in course order, then the final one
    legs = [li.split(":")[0].split()[-3:] for li in out.splitlines() if " -> " in li]
    bonus = [c["name"] for c in doc["cones"] if not c.get("final")]
    final = next(c["name"] for c in doc["cones"] if c.get("final"))
    assert [leg[2] for leg in legs] == bonus + [final] and legs[0][0] == "start"
    assert f"time_limit                = {float(doc['time_limit'])!r}" in out
    assert "fastest possible run:" in out and "warning" not in out


def test_each_leg_is_at_least_the_straight_line_and_goes_round_a_wall(tmp_path):
    # a wall across the field between start and cone, with a gap at its top end
    world = write_course(tmp_path / "site", """
start: {x: 5.0, y: 5.0, heading: 0}
cones:
  - {name: final, x: 35.0, y: 5.0, final: true}
""", walls=((19.0, 0.0, 21.0, 14.0),), width_m=40.0, height_m=20.0)
    course, robot = load_course(world), load_robot("bruce")
    (leg,) = course_route(course, robot)
    assert leg.reachable and not leg.note
    assert math.isclose(leg.straight_m, 30.0, abs_tol=1e-6)
    # round the wall's top (y = 14 m, plus the robot's radius and margin): well over the straight 30 m
    detour = 2 * math.hypot(15.0, 14.0 - 5.0)
    assert detour < leg.length_m < detour + 6.0


def test_a_cone_in_a_closed_yard_is_a_warning_and_exit_1(tmp_path, capsys):
    world = write_course(tmp_path / "site", """
start: {x: 5.0, y: 10.0, heading: 0}
cones:
  - {name: final, x: 30.0, y: 10.0, final: true}
""", walls=((24.0, 4.0, 36.0, 5.0), (24.0, 15.0, 36.0, 16.0), (24.0, 4.0, 25.0, 16.0), (35.0, 4.0, 36.0, 16.0)))
    assert main(["course", str(world)]) == 1
    out = capsys.readouterr().out
    assert "start -> final:" in out and "no route" in out
    assert "warning: final cannot be reached from start" in out
    assert "fastest possible run" not in out


def test_a_mistake_in_the_course_is_one_line_naming_the_file_and_field_and_exit_2(tmp_path, capsys):
    world = write_course(tmp_path / "site", """
start: {x: 5.0, y: 10.0, heading: 0}
cones:
  - {name: final, x: 300.0, y: 10.0, final: true}
""")
    assert main(["course", str(world)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.strip().splitlines()
    assert str(world) in line and "cones" in line and "Traceback" not in line


def test_what_the_world_holds_besides_the_map_is_listed(tmp_path, capsys):
    world = write_course(tmp_path / "site", """
start: {x: 5.0, y: 5.0, heading: 0}
cones:
  - {name: final, x: 35.0, y: 5.0, final: true}
movers:
  - {name: walker, path: [[10.0, 15.0], [30.0, 15.0]], speed: 1.2}
gps: {cep: 4.0, outages: [[30, 45]]}
sensors:
  us3: {mode: stuck, from: 20}
  camera: {dropout: 0.1}
rf:
  - {at: 120, trigger: false}
buttons:
  - {at: 3.0, press: green}
""")
    assert main(["course", str(world)]) == 0
    out = capsys.readouterr().out
    for shown in ("1 person(s) walking", "walker (1.2 m/s)", "CEP 4 m, outages 30-45 s",
                  "us3 stuck from 20 s", "camera dropout 0.1", "green button at 3 s, RF trigger off at 120 s"):
        assert shown in out, shown


def _pixels_of(image, bgr, tolerance=30):
    """(rows, columns) of the pixels within ``tolerance`` of a colour."""
    import numpy as np

    near = np.abs(image.astype(int) - np.array(bgr)).max(axis=2) <= tolerance
    return np.nonzero(near)


def test_the_picture_is_north_up_with_the_cone_where_the_course_puts_it(tmp_path, capsys):
    import cv2

    from robomagellan.mission.course_check import _CONE, _ROUTE, _START

    # the cone 20 m east and 12 m north of the start
    world = write_course(tmp_path / "site", """
start: {x: 8.0, y: 4.0, heading: 0}
cones:
  - {name: final, x: 28.0, y: 16.0, final: true}
""", width_m=40.0, height_m=20.0)
    out = tmp_path / "course.png"
    assert main(["course", str(world), "--png", str(out)]) == 0
    image = cv2.imread(str(out))
    assert max(image.shape[:2]) >= 800  # a small course scaled up to be read
    cone_rows, cone_cols = _pixels_of(image, _CONE)
    start_rows, start_cols = _pixels_of(image, _START)
    assert len(cone_rows) and len(start_rows) and len(_pixels_of(image, _ROUTE)[0])
    assert cone_cols.mean() > start_cols.mean()  # east is to the right
    assert cone_rows.mean() < start_rows.mean()  # north is up
    # 20 m east against 12 m north, as drawn (the picture is to scale)
    ratio = (cone_cols.mean() - start_cols.mean()) / (start_rows.mean() - cone_rows.mean())
    assert abs(ratio - 20.0 / 12.0) < 0.25


def test_an_unreachable_cone_is_drawn_with_the_no_route_line(tmp_path):
    import cv2

    from robomagellan.mission.course_check import _NO_ROUTE, _ROUTE

    world = write_course(tmp_path / "site", """
start: {x: 5.0, y: 10.0, heading: 0}
cones:
  - {name: final, x: 30.0, y: 10.0, final: true}
""", walls=((24.0, 4.0, 36.0, 5.0), (24.0, 15.0, 36.0, 16.0), (24.0, 4.0, 25.0, 16.0), (35.0, 4.0, 36.0, 16.0)))
    out = tmp_path / "course.png"
    assert main(["course", str(world), "--png", str(out)]) == 1
    image = cv2.imread(str(out))
    assert len(_pixels_of(image, _NO_ROUTE, 20)[0]) > 100 and len(_pixels_of(image, _ROUTE, 20)[0]) == 0


def test_a_picture_that_cannot_be_written_is_one_line_and_exit_2(tmp_path, capsys):
    picture = tmp_path / "no" / "such" / "x.png"
    assert main(["course", "fine_approach", "--png", str(picture)]) == 2  # refused before the course is loaded
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == f"--png {picture}: folder {picture.parent} does not exist"
    assert main(["course", "fine_approach", "--png", str(tmp_path / "x.svg")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "OpenCV writes no image with this suffix" in line
    assert main(["course", "--png", str(tmp_path / "x.png")]) == 2
    assert "give the course too" in capsys.readouterr().err
