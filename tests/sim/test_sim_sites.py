"""The shipped sites: drawn by their script, walled where the map is black, and their courses drivable."""

import filecmp
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from robomagellan.sim.course import MAPS_ROOT, list_courses, load_course
from robomagellan.robot import load_robot
from robomagellan.sim.world import RAY_FILTER, World

SITES = ("competition_field", "brasilia_block")


def test_the_committed_sites_are_what_the_generator_draws(tmp_path):
    subprocess.run([sys.executable, str(MAPS_ROOT / "tools" / "draw_sites.py"), "--out", str(tmp_path)], check=True)
    for site in SITES:
        drawn = sorted(p.relative_to(tmp_path) for p in (tmp_path / site).rglob("*") if p.is_file())
        committed = sorted(p.relative_to(MAPS_ROOT) for p in (MAPS_ROOT / site).rglob("*") if p.is_file())
        assert drawn == committed
        for rel in drawn:
            assert filecmp.cmp(tmp_path / rel, MAPS_ROOT / rel, shallow=False), f"{rel} differs: rerun draw_sites.py"


@pytest.mark.parametrize("site", SITES)
def test_every_obstacle_edge_of_the_map_is_a_wall_of_the_world(site):
    course = load_course(next(c for c in list_courses() if c.startswith(site)))
    world = World(course, load_robot("bruce"))
    lethal = course.site.lethal
    # Every free cell touching an impassable one has a wall of the world within 1.25 cells of its
    # centre: the obstacle's edge is at most 0.7 cell away (diagonally), and the outline's
    # simplification may cut a corner by up to 0.35 cell.
    ring = cv2.dilate(lethal.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~lethal
    j, i = np.nonzero(ring)
    cm = course.site.costmap
    xs, ys = cm.cell_to_world(i, j)
    reach = 1.25 * cm.resolution
    far = [(x, y) for x, y in zip(xs, ys) if world.space.point_query_nearest((x, y), reach, RAY_FILTER) is None]
    assert not far, f"{len(far)} map edges without a wall, e.g. {far[:3]}"


def reachable(course, robot: str) -> dict[str, bool]:
    """Can the robot's footprint get from the start to each cone over the map (a flood fill)?"""
    site = course.site
    radius = 0.5 * math.hypot(load_robot(robot).length, load_robot(robot).width)
    cells = int(math.ceil(radius / site.costmap.resolution))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cells + 1, 2 * cells + 1))
    free = (cv2.dilate(site.lethal.astype(np.uint8), kernel) == 0).astype(np.uint8)
    cm = site.costmap
    si, sj = (int(v) for v in cm.world_to_cell(course.start.place.x, course.start.place.y))
    mask = np.zeros((free.shape[0] + 2, free.shape[1] + 2), np.uint8)
    cv2.floodFill(free, mask, (si, sj), 2)
    out = {}
    for cone in course.cones:
        ci, cj = (int(v) for v in cm.world_to_cell(cone.place.x, cone.place.y))
        # the cone itself is not on the map; the robot must get within its own radius of it
        near = free[max(cj - cells, 0):cj + cells + 1, max(ci - cells, 0):ci + cells + 1]
        out[cone.name] = bool((near == 2).any())
    return out


@pytest.mark.parametrize("name", ["competition_field/default", "competition_field/three_cones",
                                  "competition_field/fine_approach", "brasilia_block/odometry_route"])
@pytest.mark.parametrize("robot", ["bruce", "pioneer3at"])
def test_every_cone_can_be_reached_from_the_start(name, robot):
    course = load_course(name)
    assert all(reachable(course, robot).values()), reachable(course, robot)


def test_a_walled_in_cone_is_found_unreachable(tmp_path):
    from .simkit import write_course

    path = write_course(tmp_path / "box", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                        "cones:\n  - {name: final, x: 30.0, y: 10.0, final: true}\n",
                        walls=((27, 7, 33, 8), (27, 12, 33, 13), (27, 7, 28, 13), (32, 7, 33, 13)))
    assert reachable(load_course(path), "bruce") == {"final": False}


def test_generated_courses_sit_next_to_their_map():
    for site in SITES:
        for world in (MAPS_ROOT / site / "courses").glob("*/world.yaml"):
            assert load_course(world).site.map_path == Path(MAPS_ROOT / site / "map.yaml")
