"""Sonar echoes as temporary obstacles, and the georeference of a map given by one corner.

Pure geometry for :mod:`.module`: no bus, no clock.

A sonar echo at range ``r`` says something is ``r`` away somewhere in a
20-degree cone. As on the original robot, the obstacle put into the map for
it is a disc of radius ``inflation`` just *behind* the echo - centred at
``r + inflation`` along the beam, so it touches the echoing surface and does
not swallow the robot that is looking at it - here at the cone's centre line
and at both of its edges, so that the whole arc that echoed is covered. The
C-space then grows it by the robot's radius and margin like any obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...geo.costmap import CORNERS, CostMap, GeoCorners
from ...geo.geodesy import LocalFrame
from ...robot.sonar import Sonar


@dataclass(frozen=True)
class Echo:
    """One sonar's echo: where the sonar sits (its mount: position, axis, cone) and the range (m)."""

    mount: Sonar
    range: float


def echo_obstacle_centres(pose: tuple[float, float, float], echoes: Sequence[Echo], inflation: float) -> np.ndarray:
    """Centres (N x 2, the pose's frame) of the obstacle discs of radius ``inflation`` for ``echoes``.

    ``pose`` is the robot's ``(x, y, heading)``; three discs per echo, on the
    cone's centre line and edges, ``range + inflation`` from the sonar.
    """
    px, py, heading = pose
    c, s = math.cos(heading), math.sin(heading)
    out = []
    for echo in echoes:
        m = echo.mount
        reach = echo.range + inflation
        for off in (-0.5 * m.field_of_view, 0.0, 0.5 * m.field_of_view):
            bx = m.x + reach * math.cos(m.yaw + off)
            by = m.y + reach * math.sin(m.yaw + off)
            out.append((px + c * bx - s * by, py + s * bx + c * by))
    return np.array(out, float).reshape(-1, 2)


def disc_cells(costmap: CostMap, centres: np.ndarray, radius: float) -> np.ndarray:
    """A bool grid of ``costmap``'s shape: the cells of the discs at ``centres`` (map metres).

    A cell belongs to a disc when its centre lies within ``radius`` of the
    disc's centre; the cell holding the centre always does (a zero radius is
    a point obstacle). Discs off the map mark nothing.
    """
    grid = np.zeros(costmap.cost.shape, bool)
    if len(centres) == 0:
        return grid
    h, w = grid.shape
    r = radius / costmap.resolution
    gx, gy = costmap.world_to_grid(centres[:, 0], centres[:, 1])
    span = int(math.ceil(r)) + 1
    for cx, cy in zip(np.atleast_1d(gx).tolist(), np.atleast_1d(gy).tolist()):
        i0, j0 = int(math.floor(cx)), int(math.floor(cy))
        if 0 <= i0 < w and 0 <= j0 < h:
            grid[j0, i0] = True
        ii = np.arange(max(i0 - span, 0), min(i0 + span + 1, w))
        jj = np.arange(max(j0 - span, 0), min(j0 + span + 1, h))
        if ii.size == 0 or jj.size == 0:
            continue
        inside = (ii[None, :] + 0.5 - cx) ** 2 + (jj[:, None] + 0.5 - cy) ** 2 <= r * r
        grid[jj[0]:jj[-1] + 1, ii[0]:ii[-1] + 1] |= inside
    return grid


def north_aligned_corners(costmap: CostMap, bottom_left: tuple[float, float]) -> GeoCorners:
    """The GPS corners of ``costmap``'s image when its bottom-left corner is at ``bottom_left``.

    The original robot's maps had no geo block: the behaviour gave the
    bottom-left corner, and the map was taken as north-aligned (image x
    east, y north) at its resolution. The corners are placed on the local
    plane at that corner, so the map keeps its size in metres exactly.
    """
    frame = LocalFrame(*bottom_left)
    w, h = costmap.size_m
    local = {"bottom_left": (0.0, 0.0), "bottom_right": (w, 0.0), "top_left": (0.0, h), "top_right": (w, h)}
    corners = {name: bottom_left if name == "bottom_left" else frame.to_lat_lon(*local[name]) for name in CORNERS}
    return GeoCorners(**corners)
