"""The free space's skeleton as a sparse roadmap: which way round the obstacles, found in a millisecond.

An RRT returns the first route it finds, and on a map of hundreds of
obstacles that is often around the wrong side of one of them, or through the
wrong gap of a fence; no smoothing can fix that (it only straightens a route
within its homotopy class). The skeleton of the free space - its medial
axis, the cells equidistant from two obstacles - has a branch through every
corridor and gap. A roadmap on it, with straight shortcuts between nodes that
see each other so that its distances approach those of taut routes, picks
the sequence of gaps and sides; string-pulled and smoothed, its route is
close to the shortest of that class. It *guides* the bidirectional RRT
(:mod:`.rrt`): the trees walk along the guide and connect in few
iterations, in the right class.

Built once per C-space (one to a few seconds on a 300 x 300 m map):

1. The feature transform of the free cells (``scipy.ndimage``: for every
   cell the nearest blocked cell, the map's edge counting as blocked). The
   medial axis is where that nearest cell jumps, between neighbouring cells,
   by the clearance or more: the two sides of a corridor, seen 60 degrees or
   more apart, not a pixelated wall's jitter.
2. The free space worn away from the obstacles inward, keeping its topology
   and the axis (distance-ordered homotopic thinning): one connected
   skeleton per free region, a ring round every island. Thinned to one cell,
   cut into chains between junctions, spurs (chains to a dead end within
   their junction's clearance) pruned.
3. Nodes at the junctions and every ``spacing`` along the chains; edges
   along the chains (string-pulled), and straight ones to nodes in sight
   within ``reach``: the farthest in each of ``shortcuts`` directions and
   the ``nearest``. A compressed sparse graph for ``scipy``'s compiled
   Dijkstra, with a spare row each for a query's start and goal.

A query (:meth:`Roadmap.guides`) joins start and goal to the nodes they see
(or, when they see none, by *retraction* onto the skeleton: straight away
from the nearest blocked cell, along which the clearance only grows) and runs
Dijkstra from the goal (its tree is kept for the next query to the same
goal). The best route comes from the goal's tree alone; alternatives, when
asked for, from the *via nodes* of both trees, one per homotopy class
(:meth:`Roadmap.homotopy_word`), each string-pulled and smoothed so that its
length says how good its class really is.
"""

from __future__ import annotations

import array
import bisect
import math
from dataclasses import dataclass

import cv2
import numpy as np

from .cspace import ConfigurationSpace
from .smoothing import shortcut_path, smooth_path

def import_graph_kernels() -> None:
    """Import scipy's sparse graphs and Dijkstra, which every query needs (a few tenths of a second).

    scipy is imported where it is used, so that what only reads the
    planner's names (``check``, ``--help``) does not pay for it; a planner
    about to run calls this first, so that the import does not stall the
    event loop at its first query.
    """
    import scipy.sparse.csgraph  # noqa: F401


#: the 8 neighbours as (row, column) offsets
_NEIGHBOURS = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
#: nearest-obstacle jumps of at least this (squared, cells) and the clearance may mark the medial axis
_MIN_JUMP2 = 5
#: ... at cells at least this far (cells) from the obstacles
_MIN_AXIS_CLEARANCE = 3.0
#: rows per band where a whole-grid step works band by band (its temporaries a band's, not the map's)
_BAND = 64
#: a query's start or goal connects to at most this many roadmap nodes in sight
_ATTACH = 6
#: shortcut candidates tried per direction sector, farthest first
_SECTOR_TRIES = 3
#: alternative routes: via nodes tried per route asked for
_VIA_TRIES = 8


@dataclass(frozen=True)
class Guide:
    """A route on the roadmap (grid units), string-pulled and smoothed, and its length (cells)."""

    points: list[tuple[float, float]]
    length: float


@dataclass(frozen=True)
class RoadmapSettings:
    """Density of the roadmap (metres)."""

    #: a node at least every this far along the skeleton
    spacing: float = 8.0
    #: straight edges to nodes in sight up to this far ...
    reach: float = 40.0
    #: ... the farthest in each of this many directions round a node
    shortcuts: int = 8
    #: ... and to this many of the nearest in sight, whatever their direction
    nearest: int = 4

    def __post_init__(self) -> None:
        for name, ok in (("spacing", self.spacing > 0), ("reach", self.reach >= 0),
                         ("shortcuts", self.shortcuts >= 1), ("nearest", self.nearest >= 0)):
            if not ok:
                raise ValueError(f"roadmap setting {name} = {getattr(self, name)!r} is out of range")


class Roadmap:
    """The skeleton of one C-space's free space as a graph with shortcuts. Build once, query per route."""

    def __init__(self, cs: ConfigurationSpace, settings: RoadmapSettings = RoadmapSettings()) -> None:
        self.cs = cs
        self.settings = settings
        h, w = cs.height, cs.width
        padded = np.zeros((h + 2, w + 2), bool)
        padded[1:-1, 1:-1] = cs.free
        # The feature transform alone (int32, padded grid coordinates): scipy's distances come with
        # float64 temporaries of four times its size; the same distances are derived here in place.
        from scipy import ndimage

        near = ndimage.distance_transform_edt(padded, return_distances=False, return_indices=True)
        del padded
        near_row, near_col = near[0, 1:-1, 1:-1], near[1, 1:-1, 1:-1]
        clearance = _clearance(near_row, near_col)
        axis = _medial_axis(cs.free, near_row, near_col, clearance)
        #: the nearest blocked cell of every cell, a flat index into the padded grid: the retraction's
        #: direction (:meth:`_away_at`), one int32 a cell instead of two float32 unit vectors
        self._nearest = near_row * np.int32(w + 2) + near_col
        del near, near_row, near_col
        chains = _prune(_trace(_thin(_shrink(cs.free, clearance, axis))), w, clearance.ravel())
        #: (the goal's attachment, its distances and predecessors) of the last query: see :meth:`guides`
        self._goal_tree: tuple[tuple, np.ndarray, np.ndarray] | None = None
        self.skeleton = np.zeros((h, w), bool)
        for c in chains:
            self.skeleton.ravel()[c] = True
        self._holes(cs)
        self._build(chains)

    def _holes(self, cs: ConfigurationSpace) -> None:
        """A point in each island of blocked cells (the free space's holes) and a ray up from it.

        Islands touching the map's edge are not holes. The rays are at
        slightly different x for every island, so no two coincide.
        """
        count, labels = cv2.connectedComponents(cs.blocked.astype(np.uint8), connectivity=8)
        edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        rows, cols = np.nonzero(labels)
        ids = labels[rows, cols]
        top = np.full(count, -1)
        np.maximum.at(top, ids, rows)  # the island's highest row ...
        islands = np.setdiff1d(np.arange(1, count), edge)
        xs = np.zeros(count)
        at_top = rows == top[ids]
        xs[ids[at_top]] = cols[at_top] + 0.5  # ... and a column on it
        self._hole_x = xs[islands] + islands * 1e-7
        self._hole_y = top[islands] + 0.5

    def homotopy_word(self, points: list[tuple[float, float]]) -> tuple[int, ...]:
        """The route's homotopy word: the rays it crosses (+k rightward, -k leftward), reduced.

        Two routes between the same points are in the same homotopy class
        exactly when their words are equal (a crossing undone by the next
        one, k then -k, cancels).
        """
        if self._hole_x.size == 0 or len(points) < 2:
            return ()
        arr = np.array(points, float)
        x0, y0, x1, y1 = arr[:-1, 0:1], arr[:-1, 1:2], arr[1:, 0:1], arr[1:, 1:2]
        hx, hy = self._hole_x[None, :], self._hole_y[None, :]
        crosses = ((x0 < hx) != (x1 < hx))
        with np.errstate(divide="ignore", invalid="ignore"):
            y = y0 + (y1 - y0) * (hx - x0) / (x1 - x0)
        crosses &= y > hy
        seg, hole = np.nonzero(crosses)
        if seg.size == 0:
            return ()
        # In order along the route: by segment, then by where on the segment.
        t = (self._hole_x[hole] - arr[seg, 0]) / (arr[seg + 1, 0] - arr[seg, 0])
        order = np.lexsort((t, seg))
        word: list[int] = []
        for k in order.tolist():
            letter = (int(hole[k]) + 1) * (1 if arr[seg[k] + 1, 0] > arr[seg[k], 0] else -1)
            if word and word[-1] == -letter:
                word.pop()
            else:
                word.append(letter)
        return tuple(word)

    # Building ---------------------------------------------------------------------------------

    def _build(self, chains: list[list[int]]) -> None:
        cs, w = self.cs, self.cs.width
        spacing = self.settings.spacing / cs.resolution
        node_of: dict[int, int] = {}
        xs: list[float] = []
        ys: list[float] = []

        def node(cell: int) -> int:
            k = node_of.get(cell)
            if k is None:
                k = node_of[cell] = len(xs)
                xs.append(cell % w + 0.5)
                ys.append(cell // w + 0.5)
            return k

        edges: dict[tuple[int, int], tuple[float, list[tuple[float, float]]]] = {}

        def add(u: int, v: int, line: list[tuple[float, float]]) -> None:
            if u == v:
                return
            length = _length(line)
            key = (u, v) if u < v else (v, u)
            if key not in edges or length < edges[key][0]:
                edges[key] = (length, line if u < v else line[::-1])

        # Chains, cut every `spacing` cells of arc length: one edge per piece.
        cut: list[np.ndarray] = []  # the pieces
        ends: list[tuple[int, int]] = []  # (u, v) of each piece
        for chain in chains:
            cells = np.array(chain, np.int64)
            steps = np.hypot(np.diff(cells % w), np.diff(cells // w))
            along = np.concatenate([[0.0], np.cumsum(steps)])
            pieces = max(int(round(along[-1] / spacing)), 1)
            cuts = np.unique(np.searchsorted(along, np.linspace(0.0, along[-1], pieces + 1)))
            cuts[-1] = len(cells) - 1
            for a, b in zip(cuts, cuts[1:]):
                if b <= a:
                    continue
                piece = cells[a:b + 1]
                steps4 = _four_connected(piece, cs.free, w)
                if steps4 is None:
                    continue  # a diagonal step through a pinch of two blocked cells: no passage
                line = shortcut_path(cs, _centres(steps4, w))
                u, v = node(int(piece[0])), node(int(piece[-1]))
                add(u, v, line)
                cut.append(piece)
                ends.append((u, v))
        self._index_chains(cut, ends)
        self.xs = np.array(xs)
        self.ys = np.array(ys)
        self.node_count = len(xs)
        self._grid = _NodeGrid(self.xs, self.ys, max(self.settings.reach / cs.resolution, 1.0))
        # Shortcuts: in each direction (``shortcuts`` sectors round the node) a straight edge to the
        # farthest node in sight within reach - the long straight lines a taut route takes.
        reach = self.settings.reach / cs.resolution
        sectors = self.settings.shortcuts
        free = cs.grid_segment_free
        for u in range(self.node_count):
            near = self._grid.near(xs[u], ys[u], reach)
            by_sector: dict[int, list[tuple[int, float]]] = {}
            for v, d in reversed(near):  # farthest first
                if v == u:
                    continue
                angle = math.atan2(ys[v] - ys[u], xs[v] - xs[u])
                by_sector.setdefault(int((angle + math.pi) / (2 * math.pi) * sectors) % sectors, []).append((v, d))
            found = 0
            for v, d in near:  # and the nearest few in sight, whatever their direction
                if found == self.settings.nearest:
                    break
                if v != u and (min(u, v), max(u, v)) not in edges and free(xs[u], ys[u], xs[v], ys[v]):
                    add(u, v, [(xs[u], ys[u]), (xs[v], ys[v])])
                    found += 1
            for options in by_sector.values():
                for v, d in options[:_SECTOR_TRIES]:
                    key = (u, v) if u < v else (v, u)
                    if key in edges and edges[key][0] <= d + 1e-9:
                        break
                    if free(xs[u], ys[u], xs[v], ys[v]):
                        add(u, v, [(xs[u], ys[u]), (xs[v], ys[v])])
                        break
        self._lines = _EdgeLines({key: line for key, (_, line) in edges.items()}, len(xs))
        self.edge_count = len(edges)
        # The graph, symmetric, with two spare rows (start n, goal n + 1) of _ATTACH entries each: a
        # query writes its start's and goal's edges there (unused ones are loops of no consequence).
        n = self.node_count
        keys = np.array(list(edges.keys()), np.int64).reshape(-1, 2)
        weights = np.array([max(v[0], 1e-9) for v in edges.values()], float)
        from scipy.sparse import csr_matrix

        base = csr_matrix((np.concatenate([weights, weights]),
                           (np.concatenate([keys[:, 0], keys[:, 1]]), np.concatenate([keys[:, 1], keys[:, 0]]))),
                          shape=(n + 2, n + 2))
        nnz = base.nnz
        indptr = base.indptr.copy()
        indptr[n + 1] = nnz + _ATTACH
        indptr[n + 2] = nnz + 2 * _ATTACH
        self._graph = csr_matrix((np.concatenate([base.data, np.ones(2 * _ATTACH)]),
                                  np.concatenate([base.indices, np.repeat([n, n + 1], _ATTACH)]), indptr),
                                 shape=(n + 2, n + 2))

    def _index_chains(self, pieces: list[np.ndarray], ends: list[tuple[int, int]]) -> None:
        """Which piece each skeleton cell is on (the first piece, where pieces share a cell: a junction).

        Sorted typed arrays searched by bisection, not a dict of tuples: the
        skeleton has tens of thousands of cells (a dict took 5 MB on the
        competition field for a lookup only a retraction makes).
        """
        sizes = [len(p) for p in pieces]
        cells = np.concatenate(pieces) if pieces else np.zeros(0, np.int64)
        # the pieces end to end, and where each starts: one array, not a thousand (the site's cache maps it)
        self._piece_cells = cells
        self._piece_starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        cells, first = np.unique(cells, return_index=True)  # the first occurrence of each cell
        piece = np.repeat(np.arange(len(sizes)), sizes)[first]
        starts = self._piece_starts[:-1]
        self._chain_cells = array.array("q", cells.astype(np.int64).tobytes())
        self._chain_piece = array.array("i", piece.astype(np.int32).tobytes())
        self._chain_index = array.array("i", (first - starts[piece]).astype(np.int32).tobytes())
        self._piece_ends = ends

    def _on_chain(self, cell: int) -> tuple[int, int, int, int] | None:
        """``(u, v, index in piece, piece id)`` of a skeleton cell, ``None`` off the skeleton."""
        at = bisect.bisect_left(self._chain_cells, cell)
        if at == len(self._chain_cells) or self._chain_cells[at] != cell:
            return None
        pid = self._chain_piece[at]
        u, v = self._piece_ends[pid]
        return u, v, self._chain_index[at], pid

    # Queries ----------------------------------------------------------------------------------

    def attach(self, gx: float, gy: float) -> list[tuple[int, float, list[tuple[float, float]]]]:
        """How a free grid point joins the roadmap: ``(node, distance, polyline from the point)``, nearest first.

        The nodes it sees within ``reach`` (at most a handful); when it sees
        none, the two ends of the skeleton piece its retraction meets.
        """
        cs = self.cs
        out = []
        free = cs.grid_segment_free
        for v, d in self._grid.near(gx, gy, self.settings.reach / cs.resolution):
            if len(out) == _ATTACH:
                break
            x, y = self.xs[v], self.ys[v]
            if free(gx, gy, x, y):
                out.append((v, d, [(gx, gy), (float(x), float(y))]))
        return out or self._retract(gx, gy)

    def _retract(self, gx: float, gy: float) -> list[tuple[int, float, list[tuple[float, float]]]]:
        """Straight away from the nearest blocked cell, onto the skeleton, then along it to both piece ends."""
        cs, w = self.cs, self.cs.width
        i, j = int(gx), int(gy)
        if not (0 <= i < cs.width and 0 <= j < cs.height) or not cs.free[j, i]:
            return []
        ux, uy = self._away_at(i, j)
        x, y = gx, gy
        for _ in range(2 * (cs.width + cs.height)):
            i, j = int(x), int(y)
            if not (0 <= i < cs.width and 0 <= j < cs.height) or not cs.free[j, i]:
                return []
            for di, dj in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)):
                cell = (j + dj) * w + i + di
                hit = self._on_chain(cell) if 0 <= i + di < cs.width and 0 <= j + dj < cs.height else None
                if hit is None:
                    continue
                u, v, k, pid = hit
                centre = (float(cell % w) + 0.5, float(cell // w) + 0.5)
                if not cs.grid_segment_free(gx, gy, *centre):
                    return []
                piece = self._piece_cells[self._piece_starts[pid]:self._piece_starts[pid + 1]]
                out = []
                for end, cells in ((u, piece[:k + 1][::-1]), (v, piece[k:])):
                    steps4 = _four_connected(cells, cs.free, w)
                    if steps4 is not None:
                        line = [(gx, gy)] + _centres(steps4, w)
                        out.append((end, _length(line), line))
                return out
            x += 0.5 * ux
            y += 0.5 * uy
        return []

    def _away_at(self, i: int, j: int) -> tuple[float, float]:
        """The unit vector from the nearest blocked cell's centre to cell ``(i, j)``'s (float32 precision)."""
        row, col = divmod(int(self._nearest[j, i]), self.cs.width + 2)
        away_x = np.float64(i + 0.5) - (col - 1 + 0.5)
        away_y = np.float64(j + 0.5) - (row - 1 + 0.5)
        norm = np.maximum(np.hypot(away_x, away_y), 1e-9)
        return float(np.float32(away_x / norm)), float(np.float32(away_y / norm))

    def guides(self, sx: float, sy: float, gx: float, gy: float, count: int = 1,
               detour: float = 0.3) -> list[Guide]:
        """The shortest roadmap route from start to goal (grid units) and its best alternatives.

        Up to ``count`` routes of different homotopy classes, none costing
        more than ``1 + detour`` times the shortest on the roadmap, each
        string-pulled and smoothed on the C-space; shortest first. Empty when
        start or goal cannot join the roadmap or it does not join them.
        """
        ends = self.attach(sx, sy), self.attach(gx, gy)
        if not ends[0] or not ends[1]:
            return []
        n = self.node_count
        graph = self._graph
        indices, data = graph.indices.copy(), graph.data.copy()
        for row, joins in zip((n, n + 1), ends):
            first = graph.indptr[row]
            for slot in range(_ATTACH):
                if slot < len(joins):
                    indices[first + slot], data[first + slot] = joins[slot][0], max(joins[slot][1], 1e-9)
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        query = csr_matrix((data, indices, graph.indptr), shape=graph.shape)
        # The goal's shortest-path tree does not depend on the start (nothing leads into the start's
        # row): kept for the next query to the same goal - the robot replans to one goal many times.
        goal_key = tuple((node, distance) for node, distance, _ in ends[1])
        cached = self._goal_tree
        if cached is None or cached[0] != goal_key:
            dist, pred = dijkstra(query, directed=True, indices=n + 1, return_predecessors=True)
            cached = self._goal_tree = (goal_key, dist[:n], pred)
        _, dg, pg = cached
        if count == 1:
            # The best route alone: the goal's tree from the start's best join, no search from the start.
            joins = [(distance + dg[node], node) for node, distance, _ in ends[0]]
            cost, node = min(joins)
            if not math.isfinite(cost):
                return []
            return [self._smoothed(self._expand([n] + _back(pg, node, n + 1), ends))]
        dist, ps = dijkstra(query, directed=True, indices=n, return_predecessors=True)
        ds = dist[:n]
        via = ds + dg
        best = float(via.min()) if n else math.inf
        if not math.isfinite(best):
            return []
        # Via nodes: the shortest route through m is start -> m -> goal. The nodes of one corridor share
        # its cost, so each distinct cost is one route; a node both trees reach from the same neighbour
        # is the tip of a detour there and back. A route of the same homotopy class as one already
        # kept (same homotopy word) is that class found again.
        usable = np.isfinite(via) & (via <= (1.0 + detour) * best) & ((ps[:n] != pg[:n]) | (via <= best * (1 + 1e-9)))
        candidates = np.flatnonzero(usable)
        order = candidates[np.argsort(via[candidates], kind="stable")]
        routes: list[list[tuple[float, float]]] = []
        words: list[tuple[int, ...]] = []
        last = -1.0
        for m in order[:_VIA_TRIES * count].tolist():
            if len(routes) == count:
                break
            if via[m] - last <= 1e-6 * best:
                continue
            last = float(via[m])
            points = self._expand(_back(ps, m, n)[::-1] + _back(pg, m, n + 1)[1:], ends)
            word = self.homotopy_word(points)
            if word in words:
                continue  # the same class as a route already kept
            routes.append(points)
            words.append(word)
        return sorted((self._smoothed(points) for points in routes), key=lambda guide: guide.length)

    def _smoothed(self, points: list[tuple[float, float]]) -> Guide:
        # Smoothed enough to compare classes; the route the trees find is tightened in the end.
        smoothed = smooth_path(self.cs, shortcut_path(self.cs, points), tighten=0)
        return Guide(smoothed, _length(smoothed))

    def _expand(self, nodes: list[int], ends) -> list[tuple[float, float]]:
        """The polyline along a node path, from the start row to the goal row."""
        first = {node: line for node, _, line in ends[0]}
        last = {node: line for node, _, line in ends[1]}
        points = list(first[nodes[1]])
        for u, v in zip(nodes[1:-2], nodes[2:-1]):
            line = self._lines[(u, v)] if u < v else self._lines[(v, u)][::-1]
            points.extend(line[1:])
        points.extend(last[nodes[-2]][::-1][1:])
        return points


class _EdgeLines:
    """Each roadmap edge's polyline, by ``(u, v)`` with ``u < v``: all the points in one array.

    A dict of ten thousand short lists of tuples took 10 ms to unpickle at
    every run's start; these arrays are mapped from the site's cache.
    """

    def __init__(self, lines: dict[tuple[int, int], list[tuple[float, float]]], node_count: int) -> None:
        keys = sorted(lines)
        self._stride = node_count
        self._codes = np.array([u * node_count + v for u, v in keys], np.int64)
        self._starts = np.concatenate([[0], np.cumsum([len(lines[k]) for k in keys])]).astype(np.int64)
        self._points = np.array([p for k in keys for p in lines[k]], float).reshape(-1, 2)

    def __getitem__(self, key: tuple[int, int]) -> list[tuple[float, float]]:
        code = key[0] * self._stride + key[1]
        at = int(np.searchsorted(self._codes, code))
        if at == len(self._codes) or self._codes[at] != code:
            raise KeyError(key)
        return [(x, y) for x, y in self._points[self._starts[at]:self._starts[at + 1]].tolist()]


class _NodeGrid:
    """Roadmap nodes bucketed on a coarse grid: the nodes within a radius of a point, nearest first."""

    def __init__(self, xs: np.ndarray, ys: np.ndarray, bucket: float) -> None:
        self.bucket = bucket
        self.xs, self.ys = xs, ys
        self.cells: dict[tuple[int, int], list[int]] = {}
        for k, (x, y) in enumerate(zip((xs // bucket).astype(int).tolist(), (ys // bucket).astype(int).tolist())):
            self.cells.setdefault((x, y), []).append(k)

    def near(self, x: float, y: float, radius: float) -> list[tuple[int, float]]:
        b = self.bucket
        span = int(math.ceil(radius / b))
        cx, cy = int(x // b), int(y // b)
        found = []
        for i in range(cx - span, cx + span + 1):
            for j in range(cy - span, cy + span + 1):
                found.extend(self.cells.get((i, j), ()))
        if not found:
            return []
        ids = np.array(found)
        d = np.hypot(self.xs[ids] - x, self.ys[ids] - y)
        keep = d <= radius
        ids, d = ids[keep], d[keep]
        order = np.argsort(d, kind="stable")
        return list(zip(ids[order].tolist(), d[order].tolist()))


def _four_connected(cells: np.ndarray, free: np.ndarray, width: int) -> np.ndarray | None:
    """An 8-connected chain of cells as a 4-connected one: each diagonal step goes by a free side cell.

    (A segment between diagonal cell centres passes exactly through their
    corner, which the segment check counts as blocked unless both side
    cells are free.) ``None`` when a diagonal step has no free side cell.
    """
    flat = free.ravel()
    out = [int(cells[0])]
    for a, b in zip(cells[:-1].tolist(), cells[1:].tolist()):
        if abs(a - b) not in (1, width):  # diagonal
            side_x, side_y = a + (b % width - a % width), a + (b // width - a // width) * width
            if flat[side_x]:
                out.append(side_x)
            elif flat[side_y]:
                out.append(side_y)
            else:
                return None
        out.append(b)
    return np.array(out, np.int64)


def _centres(cells: np.ndarray, width: int) -> list[tuple[float, float]]:
    return [(float(c % width) + 0.5, float(c // width) + 0.5) for c in cells.tolist()]


def _back(pred: np.ndarray, node: int, root: int) -> list[int]:
    """Node ``node`` back to ``root`` (the search's source) along a predecessor array."""
    out = [node]
    while node != root:
        node = int(pred[node])
        out.append(node)
    return out


def _length(points: list[tuple[float, float]]) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:]))


def _trace(skeleton: np.ndarray) -> list[list[int]]:
    """The skeleton cut into chains of flat cell indices between nodes (cells with other than 2 neighbours).

    Closed rings without a junction are cut open at one of their cells.
    """
    h, w = skeleton.shape
    p = np.zeros((h + 2, w + 2), np.uint8)
    p[1:-1, 1:-1] = skeleton
    degree = sum(p[1 + dr:h + 1 + dr, 1 + dc:w + 1 + dc] for dr, dc in _NEIGHBOURS)
    on = set(np.flatnonzero(skeleton.ravel()).tolist())
    nodes = set(np.flatnonzero((skeleton & (degree != 2)).ravel()).tolist())
    steps = [(dr * w + dc, dr, dc) for dr, dc in _NEIGHBOURS]

    def neighbours(c: int) -> list[int]:
        r, col = divmod(c, w)
        return [c + o for o, dr, dc in steps if 0 <= r + dr < h and 0 <= col + dc < w and c + o in on]

    chains: list[list[int]] = []
    visited: set[int] = set()

    def walk_from(start: int) -> None:
        for first in neighbours(start):
            if first in nodes:
                if start < first:
                    chains.append([start, first])
                continue
            if first in visited:
                continue
            chain, prev, cur = [start, first], start, first
            visited.add(first)
            while True:
                options = [n for n in neighbours(cur) if n != prev and n not in visited]
                ends = [n for n in options if n in nodes and (n != start or len(chain) > 2)]
                if ends:
                    chain.append(ends[0])
                    break
                ahead = [n for n in options if n not in nodes]
                if not ahead:  # a dead end the neighbour count did not see: it becomes a node
                    nodes.add(cur)
                    break
                prev, cur = cur, ahead[0]
                visited.add(cur)
                chain.append(cur)
            chains.append(chain)

    for c in sorted(nodes):
        walk_from(c)
    for c in sorted(on - visited - nodes):
        if c not in visited:
            nodes.add(c)
            walk_from(c)
    return chains


def _prune(chains: list[list[int]], width: int, clearance: np.ndarray) -> list[list[int]]:
    """Spurs off, then chains joined through the nodes left with two of them.

    A spur is a chain to a dead end that stays within the clearance ball of
    its junction (length at most the junction's clearance plus two cells):
    the medial axis's answer to a pixelated obstacle's corners, not a
    corridor. A real dead end - a corridor, a room's corner far from its
    centre - reaches beyond that ball and stays.
    """
    edges = dict(enumerate(chains))
    at: dict[int, set[int]] = {}
    for e, c in edges.items():
        at.setdefault(c[0], set()).add(e)
        at.setdefault(c[-1], set()).add(e)

    def cells_length(c: list[int]) -> float:
        a = np.array(c)
        return float(np.hypot(np.diff(a % width), np.diff(a // width)).sum())

    for _ in range(10):
        removed = False
        for e in list(edges):
            c = edges.get(e)
            if c is None:
                continue
            for leaf, junction in ((c[0], c[-1]), (c[-1], c[0])):
                if len(at[leaf]) == 1 and leaf != junction and len(at[junction]) >= 3 \
                        and cells_length(c) <= clearance[junction] + 2.0:
                    del edges[e]
                    at[leaf].discard(e)
                    at[junction].discard(e)
                    removed = True
                    break
        if not removed:
            break
    # Join the chains through every node left with exactly two (not a loop's own node).
    for node in list(at):
        ids = at[node]
        if len(ids) != 2:
            continue
        e1, e2 = sorted(ids)
        a, b = edges[e1], edges[e2]
        if a[0] == a[-1] or b[0] == b[-1]:
            continue
        if a[-1] != node:
            a = a[::-1]
        if b[0] != node:
            b = b[::-1]
        joined = a + b[1:]
        del edges[e2]
        edges[e1] = joined
        at[node] = set()
        far = joined[-1]
        at[far].discard(e2)
        at[far].add(e1)
    return [c for _, c in sorted(edges.items())]


def _clearance(near_row: np.ndarray, near_col: np.ndarray) -> np.ndarray:
    """The distance (cells, float64) from each cell to its nearest blocked cell, from the feature transform
    (padded grid coordinates): exactly scipy's, the integer squares summed before the root."""
    h, w = near_row.shape
    d2 = near_row - np.arange(1, h + 1, dtype=np.int32)[:, None]
    d2 *= d2
    dc = near_col - np.arange(1, w + 1, dtype=np.int32)[None, :]
    dc *= dc
    d2 += dc
    del dc
    return np.sqrt(d2, dtype=np.float64)


def _medial_axis(free: np.ndarray, near_row: np.ndarray, near_col: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Free cells where the nearest blocked cell jumps, between 4-neighbours, by the clearance or more.

    Seen from such a cell the two nearest obstacle points are at least 60
    degrees apart: the two sides of a corridor, not the jitter of one
    pixelated wall (which also rules out cells right against an obstacle,
    under ``_MIN_AXIS_CLEARANCE``). Of the two cells across a jump the one
    farther from the obstacles is marked, so a diagonal axis stays one cell
    wide. Where this misses a link - the axis toward a narrow gap, seen from
    far inside a room; a corridor too narrow to have one - the homotopic
    shrinking (:func:`_shrink`) restores it.
    """
    h = free.shape[0]
    axis = np.zeros(free.shape, bool)
    # Row bands overlapping by one row (each vertical pair in one band; a row's horizontal pairs
    # twice over, which marks nothing new): the temporaries of a band, not of the map.
    for top in range(0, h, _BAND):
        rows = slice(top, min(top + _BAND + 1, h))
        _mark_axis(free[rows], near_row[rows], near_col[rows], dist[rows], axis[rows])
    return axis


def _mark_axis(free: np.ndarray, r: np.ndarray, c: np.ndarray, dist: np.ndarray, axis: np.ndarray) -> None:
    """:func:`_medial_axis` on a band of rows, marked in ``axis`` (a view of the band)."""
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        jump2 = (r[a] - r[b]) ** 2 + (c[a] - c[b]) ** 2
        d = np.maximum(dist[a], dist[b])
        hit = free[a] & free[b] & (jump2 >= np.maximum(_MIN_JUMP2, d * d)) & (d >= _MIN_AXIS_CLEARANCE)
        first = dist[a] >= dist[b]
        axis[a] |= hit & first
        axis[b] |= hit & ~first


def _shrink(free: np.ndarray, clearance: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The free space worn away from its edges inward, never through a ``keep`` cell nor its topology.

    Distance-ordered homotopic thinning: cells go in order of clearance,
    nearest the obstacles first, each when it is simple (see :func:`_thin`;
    here a line's end goes too, unless kept). What is left is the medial
    axis (``keep``) joined up as the free space is: a gap the axis leaves
    where a narrow corridor opens into a wide one is bridged, and every
    island keeps a ring round it, so each free region has one connected
    skeleton.
    """
    img, flat, stride, ring = _flat_cells(free)
    kept = _padded(keep & free)
    # Over the free cells (millions): int32 indices and levels, each temporary freed once used.
    level = clearance[free]
    np.floor(level, out=level)
    level = level.astype(np.int32)
    order = np.argsort(level, kind="stable")
    flat = flat[order]
    level = level[order]
    del order
    parity = _parity(flat, stride)
    bounds = np.flatnonzero(np.diff(level)) + 1
    for lo, hi in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [flat.size]])):
        cells, classes = flat[lo:hi], parity[lo:hi]
        cells_classes = [(cells[classes == c]) for c in range(4)]
        while True:
            changed = False
            for group in cells_classes:
                pick = group[(img[group] == 1) & (kept[group] == 0)]
                if pick.size == 0:
                    continue
                remove, _ = _simple(img, pick, ring)
                if remove.any():
                    img[pick[remove]] = 0
                    changed = True
            if not changed:
                break
    return _unflat(np.flatnonzero(img), stride, free.shape)


def _thin(mask: np.ndarray) -> np.ndarray:
    """Thin a band of cells to a one-cell-wide, 8-connected skeleton, keeping its topology.

    A cell goes when it is *simple* - its marked neighbours stay
    8-connected without it (Yokoi's connectivity number is 1) - and does
    not end a line (it has two marked neighbours or more). Cells of one
    parity class, (row, column) mod 2, never neighbour each other, so each
    class is thinned in one vectorised pass, repeated until nothing goes.
    Worked on the marked cells only (a flat index list, neighbours by
    offset): the medial axis is a thin band of a few per cent of the cells.
    (Zhang-Suen, the usual choice, erases a 2 x 2 block entirely, and the
    band has some where two of its arms meet: it would cut the skeleton.)
    """
    img, flat, stride, ring = _flat_cells(mask)
    parity = _parity(flat, stride)
    while True:
        changed = False
        for cls in range(4):
            pick = flat[(parity == cls) & (img[flat] == 1)]
            if pick.size == 0:
                continue
            simple, count = _simple(img, pick, ring)
            remove = simple & (count >= 2)
            if remove.any():
                img[pick[remove]] = 0
                changed = True
        if not changed:
            break
        keep = img[flat] == 1
        flat, parity = flat[keep], parity[keep]
    return _unflat(flat, stride, mask.shape)


def _flat_cells(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, list[int]]:
    """``mask`` as a flat 0/1 image padded by one cell, its set cells' flat indices, the row stride, and
    the offsets of the 8 neighbours E, NE, N, NW, W, SW, S, SE (in that order, as Yokoi's number needs)."""
    stride = mask.shape[1] + 2
    img = _padded(mask)
    flat = np.flatnonzero(img).astype(np.int32)
    return img, flat, stride, [1, -stride + 1, -stride, -stride - 1, -1, stride - 1, stride, stride + 1]


def _padded(mask: np.ndarray) -> np.ndarray:
    """``mask`` as a flat 0/1 image (uint8) padded by one cell all round."""
    h, w = mask.shape
    img = np.zeros((h + 2, w + 2), np.uint8)
    img[1:-1, 1:-1] = mask
    return img.ravel()


def _parity(flat: np.ndarray, stride: int) -> np.ndarray:
    """The parity class, (row mod 2) * 2 + column mod 2, of each flat index (uint8)."""
    row = flat // stride
    col = flat - row * stride
    row &= 1
    col &= 1
    row *= 2
    row += col
    return row.astype(np.uint8)


def _simple(img: np.ndarray, cells: np.ndarray, ring: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``cells``: is it a simple point (Yokoi's 8-connectivity number is 1), and how many
    of its 8 neighbours are set."""
    x = [img[cells + o].astype(np.int8) for o in ring]
    xb = [1 - v for v in x]
    n8 = sum(xb[k] - xb[k] * xb[(k + 1) % 8] * xb[(k + 2) % 8] for k in (0, 2, 4, 6))
    return n8 == 1, sum(x)


def _unflat(flat: np.ndarray, stride: int, shape: tuple[int, int]) -> np.ndarray:
    out = np.zeros(shape, bool)
    out[flat // stride - 1, flat % stride - 1] = True
    return out
