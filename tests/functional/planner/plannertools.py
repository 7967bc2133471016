"""Small hand-made maps for the planner tests."""

from __future__ import annotations

import math

import numpy as np

from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings
from robomagellan.geo.costmap import CostMap


def grid_map(cost: np.ndarray, resolution: float = 0.2, origin=(0.0, 0.0, 0.0)) -> CostMap:
    """A cost map from an array whose row 0 is the bottom (as CostMap stores it)."""
    return CostMap(np.asarray(cost, np.int8), resolution, origin)


def cspace_of(cost: np.ndarray, resolution: float = 0.2, **settings) -> ConfigurationSpace:
    settings.setdefault("margin", 0.0)
    return ConfigurationSpace(grid_map(cost, resolution), InflationSettings(**settings))


def wall_with_gap(size: int = 300, gap_at: int = 250, gap: int = 15, thick: int = 4) -> np.ndarray:
    """A square map (cells) cut in two by a vertical wall with one gap."""
    cost = np.zeros((size, size), np.int8)
    mid = size // 2
    cost[:, mid - thick // 2: mid + thick // 2] = 100
    cost[gap_at: gap_at + gap, mid - thick // 2: mid + thick // 2] = 0
    return cost


def route_is_free(cs: ConfigurationSpace, path: np.ndarray, step_cells: float = 0.25) -> bool:
    """Independent check: every point at quarter-cell steps along the route is in a free cell."""
    for (x0, y0), (x1, y1) in zip(path, path[1:]):
        n = max(int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (cs.resolution * step_cells))), 1)
        t = np.linspace(0.0, 1.0, n + 1)
        gx, gy = cs.to_grid(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        i, j = np.floor(gx).astype(int), np.floor(gy).astype(int)
        if ((i < 0) | (i >= cs.width) | (j < 0) | (j >= cs.height)).any():
            return False
        if not cs.free[j, i].all():
            return False
    return True
