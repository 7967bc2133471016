"""The planner's configuration space: a cost map inflated by the robot's footprint.

The thesis's robot hit a building because its planner treated the robot as a
point. Here the robot is a disc: every obstacle cell is grown by the robot's
radius plus a safety margin with a distance transform (once per map, not per
query), and the planner then moves a *point* through what is left.

Built once per map (and with temporary obstacles: :meth:`ConfigurationSpace.with_obstacles`):

* ``obstacle``: the cells the robot must not touch - cost at or above
  ``lethal_cost``, and unknown cells unless ``unknown_is_free``.
* ``blocked``: the C-space obstacles - cells whose centre is closer than the
  inflation radius plus half a cell (the obstacle cell's own half-width) to
  the centre of an obstacle cell. A robot centred on a free cell keeps the
  radius from every obstacle face.
* ``clearance``: for every cell, the distance (metres) from its centre to the
  nearest blocked cell or the map's edge (computed when read; the tracing
  table keeps what the checks need). It lets a segment check jump by the
  clearance ("sphere tracing") instead of visiting every cell.
* ``penalty``: cells between free and lethal stay traversable, at a price:
  ``1 + cost_weight * cost / 100`` per metre (``None`` when the map has none).
* ``component``: 4-connected regions of free cells. Two points in different
  regions are not connected by any route, so the planner can say "no route"
  at once instead of searching until its time runs out. Not 8-connected: two
  free cells that touch only at a corner (a diagonal pinch, where the
  inflations of two obstacles meet) are no passage - a segment between them
  crosses a blocked neighbour or runs exactly through the corner point, which
  lies in a blocked cell too - so 8-connected labels would promise routes
  that no planner (and no robot) can take.

Geometry is in *grid units* internally (fractional cells, column ``gx`` from
the left, row ``gy`` from the bottom); the public methods take map-frame
metres like :class:`~robomagellan.geo.costmap.CostMap`.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import cv2
import numpy as np

from ...geo.costmap import LETHAL, UNKNOWN, CostMap

_SQRT2 = math.sqrt(2.0)
#: sphere-tracing steps shorter than this (cells) switch to an exact cell-by-cell walk
_MIN_SPHERE_STEP = 1.0
#: how far past a cell boundary the exact walk lands (cells): far below any sampling step
_BOUNDARY_NUDGE = 1e-7


class CSpaceError(ValueError):
    """The configuration space cannot be built with these settings."""


@dataclass(frozen=True)
class InflationSettings:
    """How the cost map becomes a configuration space."""

    #: the robot's radius (m): obstacles grow by it
    robot_radius: float = 0.35
    #: extra clearance (m) on top of the radius, for localization and control errors
    margin: float = 0.1
    #: cells with this cost or more are obstacles (100 = only lethal cells)
    lethal_cost: int = LETHAL
    #: unknown cells (-1) are obstacles unless this is true
    unknown_is_free: bool = False
    #: extra cost per metre through a cell of cost 100 (0: intermediate costs are ignored)
    cost_weight: float = 1.0

    def __post_init__(self) -> None:
        for name in ("robot_radius", "margin", "cost_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise CSpaceError(f"{name} must be a number >= 0, got {value!r}")
        if not 1 <= self.lethal_cost <= LETHAL:
            raise CSpaceError(f"lethal_cost must be in 1..100, got {self.lethal_cost!r}")

    @property
    def inflation_radius(self) -> float:
        return self.robot_radius + self.margin


class ConfigurationSpace:
    """A cost map's C-space for a disc robot, with fast segment checks."""

    def __init__(self, costmap: CostMap, settings: InflationSettings = InflationSettings(),
                 extra_obstacles: np.ndarray | None = None) -> None:
        """Inflate ``costmap``; ``extra_obstacles`` (a bool grid) adds obstacle cells (e.g. sonar hits)."""
        self.costmap = costmap
        self.settings = settings
        self.resolution = costmap.resolution
        cost = costmap.cost
        obstacle = cost >= settings.lethal_cost
        if not settings.unknown_is_free:
            obstacle |= cost == UNKNOWN
        if extra_obstacles is not None:
            obstacle |= self._checked_extra(extra_obstacles)
        self.obstacle = obstacle
        self.height, self.width = cost.shape
        self.blocked = _distance_to(obstacle) < self._radius_cells()
        intermediate = (cost > 0) & (cost < settings.lethal_cost) & ~self.blocked
        if settings.cost_weight > 0 and intermediate.any():
            penalty = np.ones(cost.shape, np.float32)
            penalty[intermediate] += settings.cost_weight * cost[intermediate].astype(np.float32) / LETHAL
            self.penalty: np.ndarray | None = penalty
        else:
            self.penalty = None
        self._derive()

    def _radius_cells(self) -> float:
        """Cells whose centre is closer than this (cells) to an obstacle cell's centre are blocked."""
        return self.settings.inflation_radius / self.resolution + 0.5

    def _checked_extra(self, extra: np.ndarray) -> np.ndarray:
        if extra.shape != self.costmap.cost.shape:
            raise CSpaceError(f"extra obstacle grid {extra.shape} differs from the map's {self.costmap.cost.shape}")
        return extra.astype(bool, copy=False)

    @property
    def clearance(self) -> np.ndarray:
        """For every cell, the distance (m, float32) from its centre to the nearest blocked cell or the map's edge.

        Computed when read (tens of milliseconds), not kept: only the
        planner's setup reads it, and every C-space - one more with each set
        of temporary obstacles - would keep a float32 copy of the map.
        """
        # The map's edge counts as blocked: pad one blocked cell all round.
        padded = np.ones((self.height + 2, self.width + 2), bool)
        padded[1:-1, 1:-1] = self.blocked
        distance = _distance_to(padded)
        distance *= self.resolution
        return distance[1:-1, 1:-1]  # a view: no second copy of the grid

    def _derive(self) -> None:
        """What follows from ``blocked``: free cells, the tracing table (from the clearance), the regions."""
        self.free = ~self.blocked
        clearance = self.clearance
        # Sphere-tracing table over the padded grid, in cells: a point anywhere in
        # a cell is at least (clearance - sqrt 2) from any point of a blocked cell
        # (half a diagonal on each side). -1 marks blocked cells and the border.
        # Computed in place in the table's own buffer (a planner rebuilds this with every set of temporary
        # obstacles: whole-grid temporaries would be more float32 copies of the map).
        self._safe = array("f", [-1.0]) * ((self.height + 2) * (self.width + 2))
        inner = np.frombuffer(self._safe, np.float32).reshape(self.height + 2, self.width + 2)[1:-1, 1:-1]
        np.divide(clearance, self.resolution, out=inner)
        inner -= _SQRT2
        np.maximum(inner, 0.0, out=inner)
        inner[self.blocked] = -1.0
        del inner, clearance
        self._stride = self.width + 2
        # With the regions' areas from OpenCV: a bincount of the labels would cast them to int64 first.
        count, labels, stats, _ = cv2.connectedComponentsWithStats(self.free.astype(np.uint8), connectivity=4)
        if count <= np.iinfo(np.uint16).max + 1:
            labels = labels.astype(np.uint16)  # half the memory, the same labels
        self.component = labels  # 0 on blocked cells, 1.. per free region
        self.component_count = int(count) - 1
        #: free cells per region label (index 0: the blocked cells)
        self.region_sizes = stats[:, cv2.CC_STAT_AREA].astype(np.int64)

    def with_obstacles(self, extra: np.ndarray) -> "ConfigurationSpace":
        """This C-space plus the obstacle cells of ``extra`` (a bool grid): temporary obstacles.

        Built afresh: the distance transforms are OpenCV's and take tens of
        milliseconds on a 1500 x 1500 grid, which a windowed update does not
        beat once the tracing table and the regions are redone. (What is
        worth sharing - the planner's tables and roadmap - is shared by
        :meth:`.rrt.RoutePlanner.with_cspace`.) No new cells: this C-space.
        """
        added = self._checked_extra(extra) & ~self.obstacle
        if not added.any():
            return self
        costmap, settings = self.costmap, self.settings
        base = costmap.cost >= settings.lethal_cost
        if not settings.unknown_is_free:
            base |= costmap.cost == UNKNOWN
        return ConfigurationSpace(costmap, settings, extra_obstacles=(self.obstacle & ~base) | added)

    # Frames ------------------------------------------------------------------

    def to_grid(self, x, y):
        """Map-frame metres -> grid units (fractional columns and rows from the bottom-left corner)."""
        return self.costmap.world_to_grid(x, y)

    def to_map(self, gx, gy):
        """Grid units -> map-frame metres."""
        ox, oy, yaw = self.costmap.origin
        c, s, r = math.cos(yaw), math.sin(yaw), self.resolution
        gx = np.asarray(gx, float) * r
        gy = np.asarray(gy, float) * r
        return ox + c * gx - s * gy, oy + s * gx + c * gy

    def contains(self, x: float, y: float) -> bool:
        gx, gy = self.to_grid(x, y)
        return bool(0 <= gx < self.width and 0 <= gy < self.height)

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        """``(column, row)`` of a map point, or ``None`` off the map."""
        gx, gy = self.to_grid(x, y)
        if not (0 <= gx < self.width and 0 <= gy < self.height):
            return None
        return int(gx), int(gy)

    def is_free(self, x: float, y: float) -> bool:
        cell = self.cell_of(x, y)
        return cell is not None and bool(self.free[cell[1], cell[0]])

    def is_obstacle(self, x: float, y: float) -> bool:
        """Inside an obstacle cell itself (not just its inflation), or off the map."""
        cell = self.cell_of(x, y)
        return cell is None or bool(self.obstacle[cell[1], cell[0]])

    def region_of(self, x: float, y: float) -> int:
        """Free region label at a map point (0: blocked or off the map)."""
        cell = self.cell_of(x, y)
        return 0 if cell is None else int(self.component[cell[1], cell[0]])

    # Segment checks ------------------------------------------------------------

    def segment_free(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """True when every cell the segment between two map points crosses is free."""
        gx0, gy0 = self.to_grid(x0, y0)
        gx1, gy1 = self.to_grid(x1, y1)
        return self.grid_segment_free(float(gx0), float(gy0), float(gx1), float(gy1))

    def grid_segment_free(self, gx0: float, gy0: float, gx1: float, gy1: float) -> bool:
        """Every cell the segment crosses is free, its end's cell included (a point on a cell's edge
        belongs to the cell above or to the right of it, as ``floor`` says)."""
        length = math.hypot(gx1 - gx0, gy1 - gy0)
        if length == 0.0:
            return self.grid_point_free(gx0, gy0)
        return self.trace(gx0, gy0, gx1, gy1) >= length and self.grid_point_free(gx1, gy1)

    def trace(self, gx0: float, gy0: float, gx1: float, gy1: float) -> float:
        """How far (cells) from ``(gx0, gy0)`` toward ``(gx1, gy1)`` the segment stays free.

        Returns the segment's length when it is free all the way, otherwise
        the distance to the first blocked point: every point before it lies
        in a free cell. Far from obstacles it jumps by the clearance; near
        them it walks exactly from cell boundary to cell boundary, so no cell
        the segment crosses is skipped.
        """
        dx = gx1 - gx0
        dy = gy1 - gy0
        length = math.sqrt(dx * dx + dy * dy)
        safe = self._safe
        stride = self._stride
        x = gx0 + 1.0  # padded grid
        y = gy0 + 1.0
        if not (0.0 <= x < stride and 0.0 <= y < self.height + 2):
            return 0.0
        if length == 0.0:
            return 0.0
        ux = dx / length
        uy = dy / length
        s = 0.0
        while True:
            i = int(x)
            j = int(y)
            r = safe[j * stride + i]
            if r < 0.0:
                return s
            if r < _MIN_SPHERE_STEP:
                # Near an obstacle: step exactly to where the ray leaves this cell.
                if ux > 0.0:
                    tx = (i + 1 - x) / ux
                    di = 1
                elif ux < 0.0:
                    tx = (i - x) / ux
                    di = -1
                else:
                    tx = math.inf
                    di = 0
                if uy > 0.0:
                    ty = (j + 1 - y) / uy
                    dj = stride
                elif uy < 0.0:
                    ty = (j - y) / uy
                    dj = -stride
                else:
                    ty = math.inf
                    dj = 0
                r = tx if tx < ty else ty
                if di and dj and abs(tx - ty) <= 2.0 * _BOUNDARY_NUDGE:
                    # Through a cell corner (or within a hair of one): the two cells beside it count
                    # too, so no segment slips between two blocked cells that touch at a corner.
                    k = j * stride + i
                    if safe[k + di] < 0.0 or safe[k + dj] < 0.0:
                        return s + r if s + r < length else length
                r += _BOUNDARY_NUDGE
            s += r
            if s >= length:
                return length
            x = gx0 + 1.0 + ux * s
            y = gy0 + 1.0 + uy * s

    def grid_point_free(self, gx: float, gy: float) -> bool:
        x = gx + 1.0
        y = gy + 1.0
        if not (0.0 <= x < self._stride and 0.0 <= y < self.height + 2):
            return False
        return self._safe[int(y) * self._stride + int(x)] >= 0.0

    def grid_clearance(self, gx: float, gy: float) -> float:
        """Clearance (cells) at a grid point's cell, 0 when blocked or off the map."""
        x = gx + 1.0
        y = gy + 1.0
        if not (0.0 <= x < self._stride and 0.0 <= y < self.height + 2):
            return 0.0
        return max(self._safe[int(y) * self._stride + int(x)] + _SQRT2, 0.0)

    def grid_segment_cost(self, gx0: float, gy0: float, gx1: float, gy1: float) -> float:
        """A free segment's cost (cells): its length, weighted by the cells' penalties."""
        length = math.hypot(gx1 - gx0, gy1 - gy0)
        penalty = self.penalty
        if penalty is None or length == 0.0:
            return length
        n = max(int(length * 2.0), 1)  # half-cell samples at the sample midpoints
        t = (np.arange(n) + 0.5) / n
        i = np.clip((gx0 + t * (gx1 - gx0)).astype(np.int64), 0, self.width - 1)
        j = np.clip((gy0 + t * (gy1 - gy0)).astype(np.int64), 0, self.height - 1)
        return float(penalty[j, i].mean()) * length

    # Nearest free cell -----------------------------------------------------------

    def nearest_free(self, x: float, y: float, max_distance: float,
                     region: int = 0) -> tuple[float, float] | None:
        """The centre of the free cell nearest a map point, within ``max_distance`` m (or ``None``).

        A point already in a free cell is returned unchanged. With ``region``
        (a label of :attr:`component`), only that region's cells count.
        """
        gx, gy = self.to_grid(x, y)
        gx, gy = float(gx), float(gy)
        if self.grid_point_free(gx, gy) and (not region or self.region_of(x, y) == region):
            return x, y
        reach = max_distance / self.resolution
        span = int(math.ceil(reach)) + 1
        i0, i1 = max(int(math.floor(gx)) - span, 0), min(int(math.floor(gx)) + span + 1, self.width)
        j0, j1 = max(int(math.floor(gy)) - span, 0), min(int(math.floor(gy)) + span + 1, self.height)
        if i0 >= i1 or j0 >= j1:
            return None
        window = self.component[j0:j1, i0:i1] == region if region else self.free[j0:j1, i0:i1]
        jj, ii = np.nonzero(window)
        if ii.size == 0:
            return None
        cx = ii + i0 + 0.5
        cy = jj + j0 + 0.5
        d2 = (cx - gx) ** 2 + (cy - gy) ** 2
        k = int(np.argmin(d2))
        if d2[k] > reach * reach:
            return None
        mx, my = self.to_map(cx[k], cy[k])
        return float(mx), float(my)


def _distance_to(mask: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance (cells) from each cell centre to the nearest ``True`` cell centre."""
    if not mask.any():
        return np.full(mask.shape, np.inf, np.float32)
    # OpenCV measures the distance to the nearest zero pixel: zeros are the targets.
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
