"""The wall field's tiles give the whole grid's answers, cell for cell.

The camera renderer reads, for the cells its rays land on, the nearest
impassable cell and the face shading; :class:`WallField` computes them tile
by tile from a window around each tile. Each test compares it with the
whole-grid computation it replaces (one distance transform over the whole
map), on every cell, and checks that the tiles - not the whole-grid fallback
- answered the cells near walls, where rays land.
"""

import math

import cv2
import numpy as np
import pytest

from robomagellan.sim.course import load_course
from robomagellan.sim.wall_field import MARGIN, TILE, WallField, distances, face_shading, nearest_blocked


def whole_grid(lethal: np.ndarray, sun: tuple[float, float], k: float) -> tuple[np.ndarray, np.ndarray]:
    """The renderer's former start-up: nearest impassable cell and face shading of every cell."""
    dist, labels = distances(np.logical_not(lethal).astype(np.uint8))
    return nearest_blocked(lethal, labels), face_shading(dist, sun, k).ravel()


def near_walls(lethal: np.ndarray, cells: int) -> np.ndarray:
    """Flat indices of the cells within ``cells`` (Chebyshev) of an impassable cell: where rays land."""
    size = 2 * cells + 1
    return np.flatnonzero(cv2.dilate(lethal.astype(np.uint8), np.ones((size, size), np.uint8)).ravel())


def random_grid(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Scattered single cells (ties between equidistant walls everywhere), blobs and lines."""
    lethal = rng.random((h, w)) < rng.uniform(0.0005, 0.02)
    img = lethal.astype(np.uint8)
    for _ in range(rng.integers(0, 12)):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), int(rng.integers(1, 12)), 1, -1)
        else:
            cv2.line(img, (x, y), (int(rng.integers(0, w)), int(rng.integers(0, h))), 1, int(rng.integers(1, 3)))
    return img.astype(bool)


def sun_of(rng: np.random.Generator) -> tuple[tuple[float, float], float]:
    a = rng.uniform(0.0, 2.0 * math.pi)
    return (math.cos(a), math.sin(a)), 0.45 * math.cos(rng.uniform(0.0, 1.2) * 0.5)


def assert_same_as_whole_grid(lethal: np.ndarray, sun, k, order: np.ndarray) -> WallField:
    field = WallField(lethal, sun, k)
    nearest, shade = whole_grid(lethal, sun, k)
    # asked in pieces, in the given order (tiles computed as rays would meet them)
    for chunk in np.array_split(order, 37):
        np.testing.assert_array_equal(field.nearest(chunk), nearest[chunk])
        np.testing.assert_array_equal(field.shade(chunk), shade[chunk])
    return field


@pytest.mark.parametrize("seed", range(12))
def test_random_grids_get_the_whole_grids_answers_on_every_cell(seed):
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(20, 300)), int(rng.integers(20, 300))  # partial tiles at the far edges
    lethal = random_grid(rng, h, w)
    sun, k = sun_of(rng)
    order = rng.permutation(h * w)
    assert_same_as_whole_grid(lethal, sun, k, order)
    # and the cells near walls alone are answered by the tiles, without the whole grid
    field = WallField(lethal, sun, k)
    cells = near_walls(lethal, 4)
    nearest, shade = whole_grid(lethal, sun, k)
    np.testing.assert_array_equal(field.nearest(cells), nearest[cells])
    np.testing.assert_array_equal(field.shade(cells), shade[cells])
    assert field._whole is None


@pytest.mark.parametrize("course", ["fine_approach", "distractors", "odometry_route"])
def test_shipped_sites_cells_near_walls_come_from_the_tiles_and_equal_the_whole_grids(course):
    site = load_course(course).site
    lethal = site.lethal
    rng = np.random.default_rng(1)
    sun, k = sun_of(rng)
    nearest, shade = whole_grid(lethal, sun, k)
    field = WallField(lethal, sun, k)
    cells = near_walls(lethal, 4)
    assert len(cells) > 1000
    np.testing.assert_array_equal(field.nearest(cells), nearest[cells])
    np.testing.assert_array_equal(field.shade(cells), shade[cells])
    assert field._whole is None  # the tiles answered every one
    # every other cell too (there the whole grid may answer)
    rest = np.setdiff1d(np.arange(lethal.size), cells)
    np.testing.assert_array_equal(field.nearest(rest), nearest[rest])
    np.testing.assert_array_equal(field.shade(rest), shade[rest])


def test_a_new_sun_reshades_the_tiles_already_computed():
    rng = np.random.default_rng(5)
    lethal = random_grid(rng, 200, 230)
    sun, k = sun_of(rng)
    field = WallField(lethal, sun, k)
    cells = near_walls(lethal, 3)
    field.shade(cells)
    sun2, k2 = sun_of(rng)
    field.set_light(sun2, k2)
    nearest, shade = whole_grid(lethal, sun2, k2)
    np.testing.assert_array_equal(field.shade(cells), shade[cells])
    np.testing.assert_array_equal(field.nearest(cells), nearest[cells])


def test_cells_out_of_the_grid_are_clipped_to_it_and_a_grid_without_walls_answers_like_the_whole_grid():
    rng = np.random.default_rng(9)
    lethal = random_grid(rng, 90, 150)
    sun, k = sun_of(rng)
    nearest, shade = whole_grid(lethal, sun, k)
    field = WallField(lethal, sun, k)
    outside = np.array([-5, -1, lethal.size, lethal.size + 77])
    clipped = np.clip(outside, 0, lethal.size - 1)
    np.testing.assert_array_equal(field.nearest(outside), nearest[clipped])
    np.testing.assert_array_equal(field.shade(outside), shade[clipped])
    empty = np.zeros((70, 90), bool)
    assert_same_as_whole_grid(empty, sun, k, np.arange(empty.size))


def test_tiles_are_only_computed_where_asked():
    lethal = np.zeros((10 * TILE, 10 * TILE), bool)
    lethal[::7, ::5] = True
    field = WallField(lethal, (1.0, 0.0), 0.4)
    field.nearest(np.array([3 * TILE * lethal.shape[1] + 2 * TILE + 1]))  # one cell of tile (3, 2)
    assert field.tiles_computed == 1
    assert MARGIN < TILE
