"""``course generate``: random but valid courses on any site, the same for the same seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robomagellan.cli import main
from robomagellan.mission.course_check import course_route, robot_cspace
from robomagellan.mission.generator import GAP_WIDTH, generate_course, world_yaml
from robomagellan.sim import SimBackend
from robomagellan.sim.course import MAPS_ROOT, load_course
from robomagellan.robot import load_robot
from robomagellan.sim.site import load_site

SITES = ("competition_field", "brasilia_block", "fenced_campus", "forest_park", "parking_plaza")


@pytest.mark.parametrize("site, seed, difficulty", [(s, k, ("normal", "hard")[k % 2]) for k, s in enumerate(SITES)])
def test_a_generated_course_is_one_a_run_accepts_and_a_robot_can_drive(tmp_path, site, seed, difficulty):
    out = tmp_path / "course"
    assert main(["course", "generate", site, "--seed", str(seed), "--difficulty", difficulty,
                 "--out", str(out)]) == 0  # checked as 'course' checks one: every cone reachable
    backend = SimBackend(out / "world.yaml", "bruce", camera=False)  # every check of a run's world
    course, s = backend.course, backend.course.site
    assert course.name == f"{site}/generated-{difficulty}-{seed}" and s.map_path.resolve() == \
        (MAPS_ROOT / site / "map.yaml").resolve()
    clear = _clearance(s)
    # the start and the cones in open ground: the robot fits all round them
    assert clear(course.start.place.x, course.start.place.y) >= 2.4
    assert all(clear(c.place.x, c.place.y) >= 0.85 for c in course.cones)
    legs = course_route(course, backend.robot)
    assert all(leg.reachable for leg in legs) and all(leg.length_m >= 10.0 for leg in legs)
    # what the map does not show leaves room to pass: nothing within a robot's width of the map's obstacles
    # (1 m by a cone), nothing on the start or a cone
    for o in course.obstacles:
        radius = 0.5 * math.hypot(o.length, o.width)
        assert clear(o.place.x, o.place.y) >= radius + 0.95, o.name
        assert math.dist((o.place.x, o.place.y), (course.start.place.x, course.start.place.y)) > radius + 3.5
        assert all(math.dist((o.place.x, o.place.y), (c.place.x, c.place.y)) > radius + 0.55 for c in course.cones)
    for m in course.movers:  # people walk in the open, and not over a cone
        for a, b in zip(m.path, m.path[1:]):
            for t in np.linspace(0.0, 1.0, 40):
                x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
                assert clear(x, y) >= 0.55
                assert all(math.dist((x, y), (c.place.x, c.place.y)) > 3.5 for c in course.cones)
    assert course.time_limit >= 2.5 * sum(leg.length_m for leg in legs) / backend.robot.max_wheel_speed


def _clearance(site):
    """Metres from a map point to the nearest obstacle cell of the map (the test's own distance field)."""
    import cv2

    free = (~site.lethal).astype(np.uint8)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = 0  # the map's edge is a wall
    field = cv2.distanceTransform(free, cv2.DIST_L2, 5) * site.costmap.resolution

    def clear(x: float, y: float) -> float:
        i, j = (int(v) for v in site.costmap.world_to_cell(x, y))
        return float(field[j, i])

    return clear


def test_the_same_seed_gives_the_same_course_and_another_seed_another(tmp_path, capsys):
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        assert main(["course", "generate", "fenced_campus", "--seed", str(seed), "--out",
                     str(tmp_path / name / "world.yaml")]) == 0
    text = {n: (tmp_path / n / "world.yaml").read_text() for n in "abc"}
    assert text["a"] == text["b"] != text["c"]
    capsys.readouterr()
    # without --out the course goes to stdout, its map given by an absolute path; it is the same course
    assert main(["course", "generate", "fenced_campus", "--seed", "5"]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[4:] == text["a"].splitlines()[4:]  # all but the map line
    assert f"map: {(MAPS_ROOT / 'fenced_campus' / 'map.yaml').resolve()}" in printed


def test_hard_courses_lead_through_the_narrow_gaps_of_a_fenced_campus():
    site_path = MAPS_ROOT / "fenced_campus" / "map.yaml"
    site, cspace = load_site(site_path), robot_cspace(site_path, load_robot("bruce"))
    gaps = [leg.narrowest_gap for seed in range(4)
            for leg in generate_course(site, cspace, seed, difficulty="hard", cones=2).legs]
    through = [g for g in gaps if g < GAP_WIDTH]
    assert len(through) >= len(gaps) // 2 and min(through) < 2.6  # fence gaps, corridors of 2-3.5 m


def test_a_course_is_written_with_its_map_and_loads_back_where_it_was_drawn(tmp_path):
    site_path = MAPS_ROOT / "parking_plaza" / "map.yaml"
    site = load_site(site_path)
    course = generate_course(site, robot_cspace(site_path, load_robot("bruce")), 3, cones=3, difficulty="hard")
    (tmp_path / "world.yaml").write_text(world_yaml(course, site, str(site_path)))
    loaded = load_course(tmp_path / "world.yaml")
    assert [c.name for c in loaded.cones] == ["bonus_1", "bonus_2", "final"]
    for drawn, read in zip(course.cones, loaded.cones):
        assert math.dist((drawn.x, drawn.y), (read.place.x, read.place.y)) < 0.01  # through the GPS and back
    assert math.degrees(abs(math.remainder(loaded.start.theta - course.start[2], math.tau))) < 0.1
    assert len(loaded.obstacles) == len(course.obstacles) and len(loaded.movers) == len(course.movers)
    assert loaded.gps.cep == course.cep and loaded.time_limit == course.time_limit


@pytest.mark.parametrize("argv, message", [
    (["course", "generate", "no_such_site"], "is neither a site under"),
    (["course", "generate", "fenced_campus", "--png", "x.png"], "--png draws the course written with --out"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_map_without_a_geo_block_is_refused_with_what_to_do(tmp_path, capsys):
    (tmp_path / "map.yaml").write_text("image: map.png\nresolution: 0.2\norigin: [0, 0, 0]\nnegate: 0\n"
                                       "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    import cv2

    cv2.imwrite(str(tmp_path / "map.png"), np.full((50, 50), 255, np.uint8))
    assert main(["course", "generate", str(tmp_path)]) == 2
    assert "geo" in capsys.readouterr().err
