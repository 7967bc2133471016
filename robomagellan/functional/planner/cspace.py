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
        #: the free cells that carry a penalty (kept so that temporary obstacles can tell when none is left)
        self._penalised_cells = int(np.count_nonzero(intermediate)) if settings.cost_weight > 0 else 0
        if self._penalised_cells:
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
        # Computed in place in the table's own buffer (whole-grid temporaries would be more float32 copies
        # of the map); temporary obstacles lower it in a window (:meth:`_lowered_safe`).
        self._safe = array("f", [-1.0]) * ((self.height + 2) * (self.width + 2))
        inner = np.frombuffer(self._safe, np.float32).reshape(self.height + 2, self.width + 2)[1:-1, 1:-1]
        np.divide(clearance, self.resolution, out=inner)
        inner -= _SQRT2
        np.maximum(inner, 0.0, out=inner)
        inner[self.blocked] = -1.0
        del inner, clearance
        self._stride = self.width + 2
        self._label_regions()

    def _label_regions(self) -> None:
        """The free regions of ``free``: labels, their count, their sizes, the top row of each."""
        # With the regions' areas from OpenCV: a bincount of the labels would cast them to int64 first.
        count, labels, stats, _ = cv2.connectedComponentsWithStats(self.free.astype(np.uint8), connectivity=4)
        if count <= np.iinfo(np.uint16).max + 1:
            labels = labels.astype(np.uint16)  # half the memory, the same labels
        self.component = labels  # 0 on blocked cells, 1.. per free region
        self.component_count = int(count) - 1
        #: free cells per region label (index 0: the blocked cells)
        self.region_sizes = stats[:, cv2.CC_STAT_AREA].astype(np.int64)
        # The row of each region's first cell in scan order (row-major, as OpenCV numbers them): where
        # :meth:`with_obstacles` looks for it.
        self._region_top_rows = stats[:, cv2.CC_STAT_TOP].astype(np.int64)

    def with_obstacles(self, extra: np.ndarray) -> "ConfigurationSpace":
        """This C-space plus the obstacle cells of ``extra`` (a bool grid): temporary obstacles.

        Exactly what a fresh ``ConfigurationSpace(costmap, settings,
        extra_obstacles=...)`` with all the extra cells would hold, but
        updated in windows around the new cells (sonar hits lie within a few
        metres of the robot), not rebuilt over the whole map: a rebuild is two
        full-map distance transforms and a labelling, ~0.1 s, which the
        planner's worker spends on every replan. Arrays that do not change are
        shared with this C-space (no C-space is ever written to). No new
        cells: this C-space.
        """
        extra = self._checked_extra(extra)
        box = _box_of(extra)
        if box is None:
            return self
        j0, j1, i0, i1 = box
        added = extra[j0:j1, i0:i1] & ~self.obstacle[j0:j1, i0:i1]
        box = _box_of(added)
        if box is None:
            return self
        aj0, aj1, ai0, ai1 = box
        added = added[aj0:aj1, ai0:ai1]
        j0, i0 = j0 + aj0, i0 + ai0
        return self._with_added(added, j0, j0 + added.shape[0], i0, i0 + added.shape[1])

    def _with_added(self, added: np.ndarray, j0: int, j1: int, i0: int, i1: int) -> "ConfigurationSpace":
        """This C-space plus the new obstacle cells ``added`` (rows ``j0:j1``, columns ``i0:i1``)."""
        out = object.__new__(ConfigurationSpace)
        out.__dict__.update(self.__dict__)
        out.obstacle = self.obstacle.copy()
        out.obstacle[j0:j1, i0:i1] |= added
        # Blocked: the cells within the inflation radius of a new obstacle cell - a window as large as
        # the new cells' box grown by the radius. The distance transform is exact (the square root of
        # an integer squared distance), so the distance to all obstacles is the smaller of the distances
        # to the old ones and to the new ones, and "closer than the radius" is an OR.
        radius = self._radius_cells()
        grow = int(math.ceil(radius)) + 1
        bj0, bj1 = max(j0 - grow, 0), min(j1 + grow, self.height)
        bi0, bi1 = max(i0 - grow, 0), min(i1 + grow, self.width)
        targets = np.zeros((bj1 - bj0, bi1 - bi0), bool)
        targets[j0 - bj0:j1 - bj0, i0 - bi0:i1 - bi0] = added
        newly = (_distance_to(targets) < radius) & ~self.blocked[bj0:bj1, bi0:bi1]
        box = _box_of(newly)
        if box is None:
            return out  # the new cells lie within what was blocked already: nothing else changes
        nj0, nj1, ni0, ni1 = box
        newly = newly[nj0:nj1, ni0:ni1]
        j0, j1, i0, i1 = bj0 + nj0, bj0 + nj1, bi0 + ni0, bi0 + ni1  # now the newly blocked cells' box
        out.blocked = self.blocked.copy()
        out.blocked[j0:j1, i0:i1] |= newly
        out.free = ~out.blocked
        if self.penalty is not None:
            cost = self.costmap.cost[j0:j1, i0:i1]
            lost = int(np.count_nonzero(newly & (cost > 0) & (cost < self.settings.lethal_cost)))
            out._penalised_cells = self._penalised_cells - lost
            if out._penalised_cells:
                out.penalty = self.penalty.copy()
                out.penalty[j0:j1, i0:i1][newly] = 1.0
            else:
                out.penalty = None
        out._safe = self._lowered_safe(newly, j0, j1, i0, i1)
        out._relabel_regions(self, newly, j0, j1, i0, i1)
        return out

    def _lowered_safe(self, newly: np.ndarray, j0: int, j1: int, i0: int, i1: int) -> array:
        """The tracing table with the newly blocked cells ``newly`` (rows ``j0:j1``, columns ``i0:i1``).

        A cell's clearance can only fall, to its distance to the newly blocked
        cells when that is smaller; the table is a monotone function of the
        clearance, so the new table is the smaller of the old one and that
        function of the distance to the new cells - bit for bit what a rebuild
        gives. Which cells can that reach? Were a cell ``c`` outside a window
        lowered, with ``n`` its nearest new cell, the segment from ``c`` to
        ``n`` would cross the window's outermost ring of cells in some cell
        ``q``, within half a diagonal of the segment; and as distances are
        1-Lipschitz, ``distance(q, new) - clearance(q)`` would be less than a
        diagonal (1.42 cells). So a window is large enough once every cell of
        its ring (on the sides with cells beyond) has a distance to the new
        cells at least 1.5 cells more than its old clearance; the window grows
        until it is.
        """
        safe = self._safe[:]
        table = np.frombuffer(safe, np.float32).reshape(self.height + 2, self.width + 2)
        old = np.frombuffer(self._safe, np.float32).reshape(table.shape)
        rows, cols = table.shape
        j0, j1, i0, i1 = j0 + 1, j1 + 1, i0 + 1, i1 + 1  # padded grid
        reach = 32
        while True:
            wj0, wj1 = max(j0 - reach, 0), min(j1 + reach, rows)
            wi0, wi1 = max(i0 - reach, 0), min(i1 + reach, cols)
            targets = np.zeros((wj1 - wj0, wi1 - wi0), bool)
            targets[j0 - wj0:j1 - wj0, i0 - wi0:i1 - wi0] = newly
            distance = _distance_to(targets)
            whole = (wj0, wj1, wi0, wi1) == (0, rows, 0, cols)
            if whole or _ring_unreached(distance, old[wj0:wj1, wi0:wi1],
                                        (wj0 > 0, wj1 < rows, wi0 > 0, wi1 < cols)):
                break
            reach *= 2
        # The same float32 steps as in :meth:`_derive`, so the same values.
        distance *= self.resolution
        np.divide(distance, self.resolution, out=distance)
        distance -= _SQRT2
        np.maximum(distance, 0.0, out=distance)
        window = table[wj0:wj1, wi0:wi1]
        np.minimum(window, distance, out=window)  # blocked cells (-1) stay blocked
        table[j0:j1, i0:i1][newly] = -1.0
        del table, old, window
        return safe

    def _relabel_regions(self, before: "ConfigurationSpace", newly: np.ndarray,
                         j0: int, j1: int, i0: int, i1: int) -> None:
        """The regions of ``before`` less the newly blocked cells ``newly`` (rows ``j0:j1``, columns ``i0:i1``).

        Removing free cells can only shrink, split or remove regions. In a
        window larger than the new cells' box on every side (so its outermost
        ring keeps its cells), the old free cells fall into pieces; when each
        old piece keeps exactly one connected piece, every path through the
        window can be rerouted through what is left of its piece, so no region
        splits or vanishes. (A window one cell larger is tried first; a hit
        beside a wall may cut that window's free cells in two that join around
        the hit, so larger ones follow.) If, further, no region loses its first
        cell in scan order - what OpenCV numbers the regions by - every label
        stays as it was and only the new cells drop out. Anything else (rare: a
        sonar hit that closes a passage) labels the whole map afresh.
        """
        kept = any(_pieces_kept(before.free, self.free, j0, j1, i0, i1, grow) for grow in (1, 16, 64, 256))
        labels = before.component[j0:j1, i0:i1][newly]
        if kept:
            for label in np.unique(labels).tolist():
                top = int(before._region_top_rows[label])
                first = int(np.argmax(before.component[top] == label))
                if j0 <= top < j1 and i0 <= first < i1 and newly[top - j0, first - i0]:
                    kept = False
                    break
        if not kept:
            self._label_regions()
            return
        self.component = before.component.copy()
        self.component[j0:j1, i0:i1][newly] = 0
        sizes = before.region_sizes.copy()
        sizes -= np.bincount(labels, minlength=sizes.size)
        sizes[0] += labels.size
        self.region_sizes = sizes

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

    def why_blocked(self, x: float, y: float) -> str:
        """Why a map point is not free, in a user's words ('' when it is free, or off the map).

        An unknown cell (a grey between the map's thresholds) is said as such:
        the planner treats it as an obstacle, but the map's painter needs to
        know it is a grey, not a wall.
        """
        cell = self.cell_of(x, y)
        if cell is None or self.free[cell[1], cell[0]]:
            return ""
        if self.obstacle[cell[1], cell[0]]:
            if self.costmap.cost[cell[1], cell[0]] == UNKNOWN:
                return ("on an unknown cell of the map (a grey between free_thresh and occupied_thresh, which the "
                        "planner takes for an obstacle)")
            return "inside an obstacle"
        return "in the inflation margin of an obstacle"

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
                        # a corner within a hair of the end is where the segment ends, not one it passes
                        # through (summed in floats, s + r may fall a rounding error short of the length)
                        return s + r if s + r < length - _BOUNDARY_NUDGE else length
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


def _box_of(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """``(row0, row1, col0, col1)``, the smallest box holding every ``True`` cell (``None``: none)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    j0, j1 = int(rows[0]), int(rows[-1]) + 1
    cols = np.flatnonzero(mask[j0:j1].any(axis=0))
    return j0, j1, int(cols[0]), int(cols[-1]) + 1


def _pieces_kept(old_free: np.ndarray, new_free: np.ndarray, j0: int, j1: int, i0: int, i1: int,
                 grow: int) -> bool:
    """In the box ``j0:j1, i0:i1`` grown by ``grow`` cells, does every 4-connected piece of ``old_free``
    keep exactly one piece in ``new_free`` (its subset, equal outside the box)?"""
    height, width = old_free.shape
    window = np.s_[max(j0 - grow, 0):min(j1 + grow, height), max(i0 - grow, 0):min(i1 + grow, width)]
    old_free, new_free = old_free[window], new_free[window]
    old_count, old_pieces = cv2.connectedComponents(old_free.astype(np.uint8), connectivity=4)
    new_count, new_pieces = cv2.connectedComponents(new_free.astype(np.uint8), connectivity=4)
    if new_count != old_count:
        return False
    piece_of = np.zeros(new_count, np.int64)
    piece_of[new_pieces[new_free]] = old_pieces[new_free]  # each new piece lies within one old piece
    return np.unique(piece_of[1:]).size == new_count - 1


def _ring_unreached(distance: np.ndarray, safe: np.ndarray, beyond: tuple[bool, bool, bool, bool]) -> bool:
    """On a window's outermost cells (the sides with cells ``beyond``: top, bottom, left, right rows/columns),
    is every distance (cells) to the new blocked cells 1.5 cells or more past the old clearance?

    ``safe`` is the old tracing table there: clearance - sqrt 2 (at most
    sqrt 2 at 0, and 0 for blocked cells), so clearance <= max(safe, 0) + sqrt 2.
    """
    sides = []
    if beyond[0]:
        sides.append((distance[0], safe[0]))
    if beyond[1]:
        sides.append((distance[-1], safe[-1]))
    if beyond[2]:
        sides.append((distance[:, 0], safe[:, 0]))
    if beyond[3]:
        sides.append((distance[:, -1], safe[:, -1]))
    # 1e-2: far above float32 rounding of clearances up to a few thousand cells.
    return all(bool(np.all(d >= np.maximum(s, 0.0) + (_SQRT2 + 1.5 + 1e-2))) for d, s in sides)


def _distance_to(mask: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance (cells) from each cell centre to the nearest ``True`` cell centre.

    Exact to the bit: the float32 square root of the integer squared
    distance, whatever the grid's size. :meth:`ConfigurationSpace.with_obstacles`
    relies on that - it takes the smaller of an old distance and one measured
    in a window, which must be what a whole-map transform gives. OpenCV's own
    transform is exact, but on small images (under 2^14 pixels, or on one
    thread) it hands over to IPP, whose values are a few ulps off; rounding the
    squares back to integers (the error is far below half of one for
    distances up to thousands of cells) gives the exact values in both cases.
    """
    if not mask.any():
        return np.full(mask.shape, np.inf, np.float32)
    # OpenCV measures the distance to the nearest zero pixel: zeros are the targets.
    distance = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    squared = np.square(distance, dtype=np.float64)
    np.rint(squared, out=squared)
    np.sqrt(squared, out=squared)
    distance[...] = squared  # float32 rounding of an exact float64 root: the float32 root of the integer
    return distance
