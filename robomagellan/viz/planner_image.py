"""A picture of a plan: the map, its inflated obstacles, the search trees, the guide and the routes.

Pure drawing into an image array (OpenCV); writing the file is the caller's
job. The picture is the map at one pixel per cell, north up.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from ..functional.planner.cspace import ConfigurationSpace
from ..functional.planner.rrt import PlanResult, Tree

# BGR colours
_FREE = (255, 255, 255)
_MARGIN = (200, 200, 255)  # the inflation margin, pale red
_OBSTACLE = (40, 40, 40)
_START_TREE = (230, 160, 60)
_GOAL_TREE = (80, 180, 80)
_ROUTE = (0, 0, 220)
_RAW = (0, 150, 255)
_GUIDE = (200, 0, 200)  # the roadmap's route that guided the trees, magenta


def draw_map(cspace: ConfigurationSpace) -> np.ndarray:
    """The map as the planner sees it, unflipped (row = grid row): obstacles, their margin, costs in grey."""
    image = np.empty((cspace.height, cspace.width, 3), np.uint8)
    image[:] = _FREE
    image[cspace.blocked] = _MARGIN
    image[cspace.obstacle] = _OBSTACLE
    cost = cspace.costmap.cost
    mid = (cost > 0) & (cost < cspace.settings.lethal_cost) & cspace.free
    if mid.any():
        shade = (255 - cost[mid].astype(np.int32) * 2).clip(0, 255).astype(np.uint8)
        image[mid] = np.stack([shade, shade, shade], axis=1)
    return image


def line_width(cspace: ConfigurationSpace) -> int:
    """Pixels of a route's line: wider on a bigger map, so it shows when the picture is scaled down."""
    return max(1, int(round(max(cspace.height, cspace.width) / 600)))


def draw_plans(cspace: ConfigurationSpace, results: Sequence[PlanResult]) -> np.ndarray:
    """Draw every result's trees (if kept), guide, raw route and smoothed route over the map."""
    image = draw_map(cspace)
    thick = line_width(cspace)
    for result in results:
        if result.trees is not None:
            for tree, colour in zip(result.trees, (_START_TREE, _GOAL_TREE)):
                _draw_tree(image, cspace, tree, colour)
        if result.ok:
            draw_line(image, cspace, result.raw_path, _RAW, 1)
            draw_line(image, cspace, result.path, _ROUTE, thick)
        draw_line(image, cspace, result.guide, _GUIDE, 1)  # on top, thin: the trees walked along it
        for point, colour in ((result.start, _START_TREE), (result.goal, _GOAL_TREE)):
            if point is not None:
                cv2.circle(image, pixels(cspace, np.array([point]))[0], 3 * thick, colour, -1)
    return np.ascontiguousarray(image[::-1])  # row 0 of the grid is the bottom: flip to north up


def pixels(cs: ConfigurationSpace, points: np.ndarray) -> list[tuple[int, int]]:
    """Map points -> pixel coordinates of the unflipped grid image (row = grid row)."""
    if len(points) == 0:
        return []
    gx, gy = cs.to_grid(points[:, 0], points[:, 1])
    return [(int(x), int(y)) for x, y in zip(np.floor(gx), np.floor(gy))]


def draw_line(image: np.ndarray, cs: ConfigurationSpace, points: np.ndarray, colour, thickness: int) -> None:
    """A polyline of map points, on the unflipped image."""
    where = pixels(cs, points)
    for a, b in zip(where, where[1:]):
        cv2.line(image, a, b, colour, thickness, cv2.LINE_AA)


def _draw_tree(image: np.ndarray, cs: ConfigurationSpace, tree: Tree, colour) -> None:
    where = pixels(cs, tree.nodes)
    for k, parent in enumerate(tree.parents.tolist()):
        if parent >= 0:
            cv2.line(image, where[k], where[parent], colour, 1, cv2.LINE_AA)
