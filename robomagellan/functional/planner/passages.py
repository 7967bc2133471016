"""How wide the way is where a route goes: the free width across it, wall to wall.

A route round a building's corner runs close to a wall on one side only;
through a gap in a fence, a corridor or a footbridge it has walls on both.
The width across the route - from the nearest obstacle on its left to the
nearest on its right, measured square to it on the map's own obstacle cells
- tells the two apart, and says how far off the route the robot may stray
there: what a course generator looks for (routes through gaps), and what
tells the robot how good its position must be before it sets off.

Pure: a grid, points and directions in; widths out.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def free_along(obstacle: np.ndarray, to_grid: Callable, resolution: float, points: np.ndarray,
               directions: np.ndarray, reach: float) -> np.ndarray:
    """How far (m) from each point along its unit direction the map stays free, up to ``reach`` (inf beyond).

    ``obstacle`` is the map's obstacle cells (rows from the bottom, as a
    C-space keeps them); ``to_grid`` turns map metres into fractional grid
    columns and rows; off the map counts as an obstacle.
    """
    if len(points) == 0:
        return np.zeros(0)
    steps = np.arange(0.0, reach + 1e-9, resolution / 2)
    px = points[:, 0, None] + directions[:, 0, None] * steps[None, :]
    py = points[:, 1, None] + directions[:, 1, None] * steps[None, :]
    gx, gy = to_grid(px, py)
    gi, gj = np.floor(gx).astype(int), np.floor(gy).astype(int)
    height, width = obstacle.shape
    inside = (gi >= 0) & (gj >= 0) & (gi < width) & (gj < height)
    hit = ~inside
    hit[inside] = obstacle[gj[inside], gi[inside]]
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
    return np.where(first >= 0, steps[np.maximum(first, 0)], math.inf)


def widths_across(obstacle: np.ndarray, to_grid: Callable, resolution: float, points: np.ndarray,
                  directions: np.ndarray, reach: float) -> np.ndarray:
    """The free width (m) across the route at each point, wall to wall; inf where either side is open
    farther than ``reach``."""
    normal = np.stack([-directions[:, 1], directions[:, 0]], axis=1) if len(directions) else directions
    return (free_along(obstacle, to_grid, resolution, points, normal, reach)
            + free_along(obstacle, to_grid, resolution, points, -normal, reach))


def samples(path: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` metres along a polyline (N x 2), and the unit direction of the route there."""
    if len(path) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    seg = np.diff(path, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    keep = lengths > 1e-9
    seg, lengths, starts = seg[keep], lengths[keep], path[:-1][keep]
    if len(lengths) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
    s = np.arange(0.0, cumulative[-1], step)
    k = np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(lengths) - 1)
    unit = seg / lengths[:, None]
    return starts[k] + unit[k] * (s - cumulative[k])[:, None], unit[k]
