"""Courses, sites and robot profiles: found by name, and every mistake named with its file and field."""

import math
import re
import shutil

import pytest
from .simkit import OPEN_FIELD, write_course, write_site

from robomagellan.fileio import ConfigError
from robomagellan.geo.costmap import MapError
from robomagellan.sim.backend import SimBackend
from robomagellan.sim.course import DEFAULT_COURSE, MAPS_ROOT, list_courses, load_course, resolve_course
from robomagellan.robot import ROBOTS_DIR, load_robot, robot_names
from robomagellan.sim.site import load_site

SHIPPED = ["competition_field/default", "competition_field/three_cones", "competition_field/fine_approach",
           "competition_field/distractors", "brasilia_block/odometry_route"]


def test_the_shipped_courses_and_robots_are_listed():
    assert set(SHIPPED) <= set(list_courses())
    assert DEFAULT_COURSE == "competition_field/default"
    assert robot_names() == ["bruce", "pioneer3at"]


@pytest.mark.parametrize("course", SHIPPED)
@pytest.mark.parametrize("robot", ["bruce", "pioneer3at"])
def test_every_shipped_course_builds_for_both_robots(course, robot):
    backend = SimBackend(course, robot)
    c = backend.course
    assert c.final_cone.final and c.time_limit > 0
    # The cone's GPS coordinates and its world position agree through the site's georeference.
    cone = c.final_cone.place
    x, y = c.site.to_world(cone.latitude, cone.longitude)
    assert math.hypot(float(x) - cone.x, float(y) - cone.y) < 0.01
    v = backend.course_variables()
    assert v["final.latitude"] == cone.latitude and v["cone_count"] == len(c.cones)
    assert backend.site().path == MAPS_ROOT / course.split("/")[0] / "map.yaml"


def test_course_distances_are_what_the_courses_promise():
    default = load_course("competition_field/default")
    s, f = default.start.place, default.final_cone.place
    assert 150 < math.hypot(f.x - s.x, f.y - s.y) < 250
    fine = load_course("fine_approach")  # a bare name, unique among the sites
    s, f = fine.start.place, fine.final_cone.place
    assert math.hypot(f.x - s.x, f.y - s.y) == pytest.approx(6.0, abs=0.01)
    three = load_course("three_cones")
    assert [c.bonus for c in three.cones] == [0.5, 0.7, None] and three.cones[-1].final


def test_courses_resolve_by_site_and_name_bare_name_and_path(tmp_path):
    expected = MAPS_ROOT / "competition_field" / "courses" / "three_cones" / "world.yaml"
    assert resolve_course("competition_field/three_cones") == expected
    assert resolve_course("three_cones") == expected
    assert resolve_course(expected) == expected
    assert resolve_course(expected.parent) == expected
    # A copied site elsewhere works the same: its map is found above the world.yaml.
    copy = tmp_path / "mysite"
    shutil.copytree(MAPS_ROOT / "brasilia_block", copy)
    course = load_course(copy / "courses" / "odometry_route" / "world.yaml")
    assert course.site.map_path == copy / "map.yaml"


def test_unknown_names_suggest_the_closest():
    with pytest.raises(ConfigError, match=r"did you mean 'pioneer3at'\?.*known: bruce, pioneer3at"):
        load_robot("pionner3at")
    with pytest.raises(ConfigError, match=r"did you mean 'three_cones'\?"):
        resolve_course("three_cone")
    with pytest.raises(ConfigError, match="did you mean 'competition_field/default'"):
        resolve_course("competition_field/defualt")
    with pytest.raises(ConfigError, match="course file not found"):
        resolve_course("nowhere/world.yaml")


def test_a_folder_without_a_world_yaml_is_named_as_such(tmp_path, monkeypatch):
    (tmp_path / "mycourse").mkdir()
    with pytest.raises(ConfigError, match=r"mycourse: is a folder without a world.yaml"):
        resolve_course(tmp_path / "mycourse")
    # a shipped course's name wins over a folder of that name where the user stands
    monkeypatch.chdir(tmp_path)
    (tmp_path / "three_cones").mkdir()
    assert resolve_course("three_cones") == MAPS_ROOT / "competition_field" / "courses" / "three_cones" / "world.yaml"


def _course(tmp_path, body, walls=()):
    return write_course(tmp_path / "site", body, walls=walls)


START = "start: {x: 5.0, y: 10.0, heading: 90}\n"
CONES = "cones:\n  - {name: final, x: 30.0, y: 10.0, final: true}\n"

BAD_COURSES = [
    # (what, world.yaml text, the field named, a phrase of the message)
    ("missing key", CONES, "start", "is missing"),
    ("missing coordinate", "start: {x: 5.0, heading: 90}\n" + CONES, "start.y", "is missing"),
    ("wrong type", "start: {x: five, y: 10.0, heading: 90}\n" + CONES, "start.x", "must be a number"),
    ("typo", "start: {x: 5.0, y: 10.0, hedaing: 90}\n" + CONES, "start.hedaing", "did you mean 'heading'"),
    ("cone off the map", START + "cones:\n  - {name: final, x: 55.0, y: 10.0, final: true}\n",
     "cones[0].x", "is off the map"),
    ("cone in an obstacle", START + "cones:\n  - {name: final, x: 20.5, y: 10.0, final: true}\n",
     "cones[0].x", "inside an obstacle"),
    ("start in an obstacle", "start: {x: 20.5, y: 10.0, heading: 90}\n" + CONES, "start.x", "inside an obstacle"),
    ("no final cone", START + "cones:\n  - {name: b, x: 30.0, y: 10.0, bonus: 0.5}\n", "cones",
     "exactly one cone must be final"),
    ("bonus out of range", START + "cones:\n  - {name: b, x: 30.0, y: 10.0, bonus: 2}\n"
     "  - {name: final, x: 31.0, y: 10.0, final: true}\n", "cones[0].bonus", "must be <= 0.9"),
    ("duplicate names", START + "cones:\n  - {name: a, x: 30.0, y: 10.0, final: true}\n"
     "  - {name: a, x: 31.0, y: 10.0, bonus: 0.5}\n", "cones[1].name", "two cones are called"),
    ("bad obstacle shape", START + CONES + "obstacles:\n  - {name: o, shape: sphere, x: 9, y: 9}\n",
     "obstacles[0].shape", "must be one of box, cylinder"),
    ("bad colour", START + CONES + "obstacles:\n  - {name: o, shape: box, x: 9, y: 9, size: [1, 1], "
     "color: orange}\n", "obstacles[0].color", "[r, g, b]"),
    ("mover off the map", START + CONES + "movers:\n  - {name: m, path: [[1, 1], [1, 90]]}\n",
     "movers[0].path", "is off the map"),
    ("bad outage", START + CONES + "gps: {outages: [[5, 2]]}\n", "gps.outages[0]", "from < until"),
    ("unknown sensor", START + CONES + "sensors:\n  sonar9: {mode: off}\n", "sensors.sonar9", "unknown key"),
]


@pytest.mark.parametrize("what, body, field_name, phrase", BAD_COURSES, ids=[c[0] for c in BAD_COURSES])
def test_bad_course_files_name_the_file_and_the_field(tmp_path, what, body, field_name, phrase):
    path = _course(tmp_path, body, walls=((20.0, 5.0, 21.0, 15.0),))
    with pytest.raises(ConfigError) as info:
        load_course(path)
    err = info.value
    assert err.path == str(path)
    assert err.field_name == field_name
    assert phrase in str(err)
    assert re.match(rf"{re.escape(str(path))}(:\d+)?: field '{re.escape(field_name)}'", str(err)), str(err)


def test_a_start_where_the_robot_does_not_fit_is_refused_before_anything_runs(tmp_path):
    # The centre is free but the 0.5 m wide Pioneer would overlap the wall 0.15 m to its left.
    path = _course(tmp_path, "start: {x: 5.0, y: 14.85, heading: 90}\n" + CONES, walls=((0.0, 15.0, 40.0, 16.0),))
    load_course(path)  # fine as a course...
    with pytest.raises(ConfigError, match=r"does not fit at the start pose") as info:
        SimBackend(path, "pioneer3at")  # ...but not for this robot
    assert info.value.field_name == "start" and info.value.path == str(path)


def test_a_start_on_a_cone_or_an_obstacle_is_refused(tmp_path):
    on_cone = _course(tmp_path, START + "cones:\n  - {name: final, x: 5.2, y: 10.0, final: true}\n")
    with pytest.raises(ConfigError, match="would start touching cone 'final'"):
        SimBackend(on_cone)
    in_box = write_course(tmp_path / "other", START + CONES +
                          "obstacles:\n  - {name: crate, shape: box, x: 5.3, y: 10, size: [1, 1]}\n")
    with pytest.raises(ConfigError, match="would start touching obstacle 'crate'"):
        SimBackend(in_box)
    # A long trailer half a metre beside the robot is fine: the test is on their outlines.
    beside = write_course(tmp_path / "beside", START + CONES +
                          "obstacles:\n  - {name: trailer, shape: box, x: 5, y: 11, size: [6, 0.4], heading: 90}\n")
    SimBackend(beside)


def test_map_problems_name_the_map_file(tmp_path):
    path = _course(tmp_path, START + CONES)
    site = path.parents[2]
    (site / "map.png").unlink()
    with pytest.raises(MapError, match=r"image .* does not exist") as info:
        load_course(path)
    assert info.value.field_name == "image" and info.value.path.endswith("map.yaml")
    write_site(site)
    text = (site / "map.yaml").read_text()
    (site / "map.yaml").write_text(re.sub(r"top_right: \[[^]]*\]", "top_right: [37.6590, -121.8870]", text))
    with pytest.raises(MapError, match="do not form the image's rectangle") as info:
        load_course(path)
    assert info.value.field_name == "geo"
    (site / "map.yaml").write_text(re.sub(r"geo:\n(  .*\n)*", "", text))
    with pytest.raises(MapError, match="needs the geo: block"):
        load_course(path)


def test_a_simulator_layer_of_the_wrong_size_is_refused(tmp_path):
    import cv2
    import numpy as np

    yaml = write_site(tmp_path / "s")
    cv2.imwrite(str(tmp_path / "s" / "heights.png"), np.zeros((10, 10), np.uint8))
    with pytest.raises(MapError, match=r"heights.png.*must match the map"):
        load_site(yaml)


def test_bad_robot_profiles_name_the_field(tmp_path):
    text = (ROBOTS_DIR / "bruce.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("  mass: 5.5", "  mass: heavy"))
    with pytest.raises(ConfigError, match=r"bad.yaml:\d+: field 'body.mass': must be a number"):
        load_robot(bad)
    bad.write_text(text.replace("    us7: [0.210, 0.046, 18]\n", ""))
    with pytest.raises(ConfigError, match="missing us7"):
        load_robot(bad)
    bad.write_text(text.replace("model: hc_sr04", "model: hcsr04"))
    with pytest.raises(ConfigError, match="did you mean 'hc_sr04'"):
        load_robot(bad)


def test_open_field_fixture_is_a_valid_course(open_field):
    assert load_course(open_field).start.place.x == pytest.approx(5.0)
    assert "final" in OPEN_FIELD
