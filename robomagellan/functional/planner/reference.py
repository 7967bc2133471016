"""A reference shortest route, for benchmarks and tests: grid Dijkstra, then string pulling.

Too slow for the robot (it visits every reachable cell, up to the 2.25
million of a 300 x 300 m map), but it finds the shortest route's *homotopy*
(which side of each obstacle) for certain, which the sampling planner can
only approach. Steps:

1. Dijkstra on the free cells of the inflated grid, 16-connected (moves of
   (1, 0), (1, 1) and (2, 1) cells, and their mirrors); a move is allowed only
   when every cell its segment crosses is free. Edge costs are Euclidean, so
   the grid route is at most ~2.7 % longer than the true shortest route.
   It is vectorised with Dial's buckets: all cells whose distance lies in
   ``[k, k + 1)`` cells are settled together - no edge is shorter than one
   cell, so none of them can improve another.
2. Line-of-sight string pulling on the cell centres until no vertex can be
   dropped, which straightens the grid route into any-angle segments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .cspace import ConfigurationSpace

# (di, dj, weight, cells the move crosses besides its ends, relative to the source)
_MOVES: list[tuple[int, int, float, tuple[tuple[int, int], ...]]] = []
for _di, _dj in [(1, 0), (0, 1), (-1, 0), (0, -1)]:
    _MOVES.append((_di, _dj, 1.0, ()))
for _di, _dj in [(1, 1), (1, -1), (-1, 1), (-1, -1)]:
    _MOVES.append((_di, _dj, math.sqrt(2.0), ((_di, 0), (0, _dj))))
for _di, _dj in [(2, 1), (2, -1), (-2, 1), (-2, -1), (1, 2), (1, -2), (-1, 2), (-1, -2)]:
    if abs(_di) == 2:
        _via = ((_di // 2, 0), (_di // 2, _dj))
    else:
        _via = ((0, _dj // 2), (_di, _dj // 2))
    _MOVES.append((_di, _dj, math.sqrt(5.0), _via))

_PAD = 2  # a blocked border wide enough that no move's flat offset wraps around a row


@dataclass(frozen=True)
class ReferenceRoute:
    """The reference shortest route between two map points."""

    ok: bool
    #: vertices in map-frame metres (empty when there is no route)
    path: np.ndarray
    length_m: float
    #: the 16-connected grid route's length, before string pulling
    grid_length_m: float
    reason: str = ""


class ReferenceGraph:
    """The free cells of a C-space as a 16-connected graph (built once per C-space)."""

    def __init__(self, cspace: ConfigurationSpace) -> None:
        self.cspace = cspace
        h, w = cspace.height, cspace.width
        self._stride = w + 2 * _PAD
        free = np.zeros((h + 2 * _PAD, self._stride), bool)
        free[_PAD:-_PAD, _PAD:-_PAD] = cspace.free
        flat = free.ravel()
        self._size = flat.size
        self._offsets = np.array([dj * self._stride + di for di, dj, _, _ in _MOVES], np.int64)
        self._weights = np.array([m[2] for m in _MOVES])
        # allowed[d][k]: the move d from flat cell k stays on free cells
        self._allowed = []
        for di, dj, _, via in _MOVES:
            ok = flat & np.roll(flat, -(dj * self._stride + di))
            for vi, vj in via:
                ok &= np.roll(flat, -(vj * self._stride + vi))
            self._allowed.append(ok)

    def _flat(self, i: int, j: int) -> int:
        return (j + _PAD) * self._stride + (i + _PAD)

    def route(self, start: tuple[float, float], goal: tuple[float, float]) -> ReferenceRoute:
        """The shortest route from ``start`` to ``goal`` (map metres)."""
        problem = self._unroutable(start, goal)
        if problem:
            return ReferenceRoute(False, np.zeros((0, 2)), math.inf, math.inf, problem)
        source, target = self._flat(*self.cspace.cell_of(*start)), self._flat(*self.cspace.cell_of(*goal))
        parent, _ = self._search(source, target)
        return self._extract(parent, source, target, start, goal)

    def tree(self, start: tuple[float, float]) -> "ReferenceTree":
        """Every reachable cell's shortest route from ``start`` (one search; then as many routes as wanted)."""
        if not self.cspace.is_free(*start):
            raise ValueError(f"start {start} is not in free space")
        source = self._flat(*self.cspace.cell_of(*start))
        parent, dist = self._search(source, -1)
        return ReferenceTree(self, start, source, parent, dist)

    def _unroutable(self, start: tuple[float, float], goal: tuple[float, float]) -> str:
        """Why there is no route between the two ('' when there may be one)."""
        cs = self.cspace
        for name, point in (("start", start), ("goal", goal)):
            if not cs.is_free(*point):
                return f"{name} {point} is not in free space"
        if cs.region_of(*start) != cs.region_of(*goal):
            return "start and goal are in separate free regions"
        return ""

    def _extract(self, parent: np.ndarray, source: int, target: int, start: tuple[float, float],
                 goal: tuple[float, float]) -> ReferenceRoute:
        """The route to ``target`` down the search's ``parent`` moves, string-pulled."""
        cs = self.cspace
        empty = np.zeros((0, 2))
        if target != source and parent[target] < 0:
            # Cannot happen while the regions are 4-connected like this graph; never backtrack garbage.
            return ReferenceRoute(False, empty, math.inf, math.inf, "the grid search did not reach the goal")
        cells = [target]
        k = target
        while k != source:
            k -= int(self._offsets[parent[k]])
            cells.append(k)
        cells.reverse()
        flat = np.array(cells, np.int64)
        gx = flat % self._stride - _PAD + 0.5
        gy = flat // self._stride - _PAD + 0.5
        grid_length = float(np.sum(np.hypot(np.diff(gx), np.diff(gy)))) * cs.resolution
        sx, sy = (float(v) for v in cs.to_grid(*start))
        tx, ty = (float(v) for v in cs.to_grid(*goal))
        points = [(sx, sy)] + list(zip(gx[1:-1].tolist(), gy[1:-1].tolist())) + [(tx, ty)]
        pulled = pull_string(cs, points)
        arr = np.array(pulled)
        mx, my = cs.to_map(arr[:, 0], arr[:, 1])
        path = np.column_stack([mx, my])
        length = float(np.sum(np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))))
        return ReferenceRoute(True, path, length, grid_length)

    def _search(self, source: int, target: int) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra with Dial's unit buckets: the move index that reached each settled cell, and the cells'
        distances (cells); ``target`` -1 settles every reachable cell."""
        dist = np.full(self._size, np.inf)
        parent = np.full(self._size, -1, np.int8)
        settled = np.zeros(self._size, bool)
        dist[source] = 0.0
        buckets: dict[int, list[np.ndarray]] = {0: [np.array([source], np.int64)]}
        k = 0
        while buckets:
            if k not in buckets:
                k += 1
                continue
            cells = np.unique(np.concatenate(buckets.pop(k)))
            cells = cells[~settled[cells]]
            cells = cells[np.floor(dist[cells]) == k]
            k += 1
            if cells.size == 0:
                continue
            settled[cells] = True
            if target >= 0 and settled[target]:
                break
            base = dist[cells]
            reached = []
            for d in range(len(_MOVES)):
                ok = self._allowed[d][cells]
                nb = cells[ok] + self._offsets[d]
                nd = base[ok] + self._weights[d]
                better = nd < dist[nb]
                nb, nd = nb[better], nd[better]
                dist[nb] = nd
                parent[nb] = d
                reached.append(nb)
            nb = np.concatenate(reached)
            if nb.size == 0:
                continue
            bucket = np.floor(dist[nb]).astype(np.int64)
            for b in np.unique(bucket).tolist():
                buckets.setdefault(b, []).append(nb[bucket == b])
        return parent, dist


@dataclass(frozen=True, eq=False)
class ReferenceTree:
    """The shortest routes from one start to every reachable free cell (:meth:`ReferenceGraph.tree`)."""

    graph: ReferenceGraph
    start: tuple[float, float]
    _source: int
    _parent: np.ndarray
    _dist: np.ndarray

    def grid_distance(self) -> np.ndarray:
        """(rows, cols) metres along the 16-connected grid route from the start to each cell (inf: none)."""
        g = self.graph
        h, w = g.cspace.height, g.cspace.width
        return self._dist.reshape(h + 2 * _PAD, w + 2 * _PAD)[_PAD:-_PAD, _PAD:-_PAD] * g.cspace.resolution

    def route(self, goal: tuple[float, float]) -> ReferenceRoute:
        """The shortest route from the start to ``goal`` (map metres)."""
        g = self.graph
        problem = g._unroutable(self.start, goal)
        if problem:
            return ReferenceRoute(False, np.zeros((0, 2)), math.inf, math.inf, problem)
        return g._extract(self._parent, self._source, g._flat(*g.cspace.cell_of(*goal)), self.start, goal)


def pull_string(cs: ConfigurationSpace, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop every vertex (grid units) whose neighbours see each other, until none can be dropped."""
    # Greedy walk: from each anchor, go as far along the route as stays visible.
    out = [points[0]]
    anchor = 0
    n = len(points)
    while anchor < n - 1:
        j = anchor + 1
        ax, ay = points[anchor]
        while j + 1 < n and cs.grid_segment_free(ax, ay, *points[j + 1]):
            j += 1
        out.append(points[j])
        anchor = j
    changed = True
    while changed:
        changed = False
        i = 1
        while i < len(out) - 1:
            if cs.grid_segment_free(*out[i - 1], *out[i + 1]):
                del out[i]
                changed = True
            else:
                i += 1
    return out
