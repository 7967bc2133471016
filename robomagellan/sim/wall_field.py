"""What the camera renderer knows about the walls near each cell, computed tile by tile where rays land.

The renderer colours a wall from its *nearest impassable cell* (which cell's
height and colour a ray's hit shows) and shades its face by the distance
field's gradient there. Both come from one distance transform with labels.
Over a whole 1500 x 1500 site that is ~0.1 s of start-up and ~40 MB of
transient arrays - most of a 6 m course's camera cost - while a run's rays
only ever land on walls within the camera's range of where the robot went.

So :class:`WallField` computes them by tiles, on the first ray that lands in
a tile, from a window of the tile and a margin around it. The result is the
whole-grid transform's, bit for bit, wherever it is *certified*: OpenCV's
5 x 5 chamfer transform is exact integer arithmetic over paths of
neighbouring cells, each of whose steps advances at most one cell along an
axis per unit of cost, so a cell whose windowed distance is shorter than its
distance to the window's edge has the same shortest paths - the same
distance and the same tie-breaking, hence the same label - in the window as
in the whole grid. A ray's hit is within a few cells of a wall, far inside
that bound; a cell that is not certified (a hit past the map's edge, a map
without walls) is answered from the whole-grid tables, built then, once.
``tests/sim/test_wall_field.py`` pins the tiles against the whole grid.
"""

from __future__ import annotations


import cv2
import numpy as np

#: cells per side of a tile, and of the margin of the window it is computed in
TILE = 64
MARGIN = 16
#: a cell is certified when its distance, and its neighbours' (the shading's gradient reads them), is
#: this much under the margin: a shortest path of that length cannot leave the window
_SLACK = 3
_SHADING_BAND = 64  # rows: the whole-grid face shading is computed band by band


def distances(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every cell's distance (cells, float32) to the nearest zero of ``free``, and that zero's label."""
    return cv2.distanceTransformWithLabels(free, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)


def nearest_blocked(lethal: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Flat index (in ``lethal``) of every cell's nearest impassable cell, from the transform's labels.

    The labels number the zero pixels (the impassable cells) in raster order.
    """
    blocked = np.flatnonzero(lethal.ravel()).astype(np.int32)
    labels = labels.ravel()
    np.maximum(labels, 1, out=labels)
    labels -= 1
    return blocked[labels] if len(blocked) else np.zeros(lethal.size, np.int32)


def face_shading_rows(dist: np.ndarray, top: int, bottom: int, sun: tuple[float, float], k: float) -> np.ndarray:
    """How lit a wall face seen from each cell of rows ``top:bottom`` is (uint8), from the distance field.

    The face's normal is the distance field's gradient; it reads one row
    either side, from ``dist`` where there is one (the grid's edge reflects).
    float32 and OpenCV's arithmetic, element by element.
    """
    h = dist.shape[0]
    lo, hi = max(top - 1, 0), min(bottom + 1, h)
    gx = cv2.Sobel(dist[top:bottom], cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(dist[lo:hi], cv2.CV_32F, 0, 1, ksize=1)[top - lo:top - lo + bottom - top]
    norm = cv2.magnitude(gx, gy)
    np.maximum(norm, 1e-6, out=norm)
    lit = cv2.addWeighted(gx, sun[0], gy, sun[1], 0.0)
    del gx, gy
    cv2.divide(lit, norm, dst=lit)
    np.maximum(lit, 0.0, out=lit)
    return cv2.convertScaleAbs(lit, alpha=255.0 * k, beta=255.0 * 0.55)


def face_shading(dist: np.ndarray, sun: tuple[float, float], k: float) -> np.ndarray:
    """:func:`face_shading_rows` over the whole grid, by bands of rows (a band's temporaries, not the grid's)."""
    h = dist.shape[0]
    out = np.empty(dist.shape, np.uint8)
    for top in range(0, h, _SHADING_BAND):
        bottom = min(top + _SHADING_BAND, h)
        out[top:bottom] = face_shading_rows(dist, top, bottom, sun, k)
    return out


#: one table holds both answers of a certified cell: its nearest impassable cell plus one in the low
#: bits, its face shading above them; 0 is a cell not computed yet (or not certified)
_SHADE_SHIFT = 23
_NEAREST_BITS = (1 << _SHADE_SHIFT) - 1


class WallField:
    """Nearest impassable cell and face shading of the cells rays land on, computed by tiles on demand."""

    def __init__(self, lethal: np.ndarray, sun: tuple[float, float], k: float,
                 tile: int = TILE, margin: int = MARGIN) -> None:
        h, w = lethal.shape
        if h * w >= _NEAREST_BITS:
            raise ValueError(f"a {w} x {h} grid has more cells than the wall field can number")
        self._lethal = lethal
        self._h, self._w, self._size = h, w, h * w
        self._tile, self._margin = tile, margin
        self._certified_below = float(margin - _SLACK)
        self._tiles_x = -(-w // tile)
        self._n_tiles = self._tiles_x * -(-h // tile)
        self._whole: tuple[np.ndarray, np.ndarray] | None = None  # (dist, nearest) of the whole grid, if needed
        self._whole_shade: np.ndarray | None = None
        self.tiles_computed = 0
        self.set_light(sun, k)

    def set_light(self, sun: tuple[float, float], k: float) -> None:
        """A new sun: the tiles are computed anew when next needed (the shading is in them)."""
        self._sun, self._k = (float(sun[0]), float(sun[1])), float(k)
        # Zeroed on demand by the OS: only the pages of the tiles computed are ever touched.
        self._table = np.zeros(self._size, np.int32)
        self._done = np.zeros(self._n_tiles, bool)
        self._whole_shade = None

    # Lookups -------------------------------------------------------------------

    def nearest(self, flat: np.ndarray) -> np.ndarray:
        """The nearest impassable cell of each cell (flat indices; out-of-grid ones clipped to it)."""
        v = self._table.take(flat, mode="clip")
        if not v.all():
            v = self._complete(flat, v)
        v &= _NEAREST_BITS
        v -= 1
        return v

    def shade(self, flat: np.ndarray) -> np.ndarray:
        """How lit (0..255) a face seen from each cell is (flat indices; out-of-grid ones clipped to it)."""
        v = self._table.take(flat, mode="clip")
        if not v.all():
            v = self._complete(flat, v)
        v >>= _SHADE_SHIFT
        return v

    def _complete(self, flat: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``v`` with its zeros filled: their tiles computed, and the cells still not certified from the whole grid."""
        flat = np.clip(flat, 0, self._size - 1)
        t = self._tile
        ids = (flat // self._w) // t * self._tiles_x + (flat % self._w) // t
        for tile_id in np.unique(ids[~self._done.take(ids)]).tolist():
            self._compute(tile_id)
        v = self._table.take(flat)
        missing = v == 0
        if missing.any():
            dist, nearest = self._whole_tables()
            if self._whole_shade is None:
                self._whole_shade = face_shading(dist, self._sun, self._k).ravel()
            cells = flat[missing]
            v[missing] = (self._whole_shade.take(cells).astype(np.int32) << _SHADE_SHIFT) | (nearest.take(cells) + 1)
        return v

    # Tiles ---------------------------------------------------------------------

    def _compute(self, tile_id: int) -> None:
        """A tile's answers from the distance transform of its window (the tile and a margin around it)."""
        t, m = self._tile, self._margin
        r0, c0 = (tile_id // self._tiles_x) * t, (tile_id % self._tiles_x) * t
        r1, c1 = min(r0 + t, self._h), min(c0 + t, self._w)
        wr0, wr1, wc0, wc1 = max(r0 - m, 0), min(r1 + m, self._h), max(c0 - m, 0), min(c1 + m, self._w)
        self.tiles_computed += 1
        self._done[tile_id] = True
        free = np.logical_not(self._lethal[wr0:wr1, wc0:wc1]).view(np.uint8)
        blocked = np.flatnonzero(free.ravel() == 0)
        if not len(blocked):  # no wall in reach: nothing here is certified (the whole grid answers)
            return
        dist, labels = distances(free)
        inner = (slice(r0 - wr0, r1 - wr0), slice(c0 - wc0, c1 - wc0))
        ww = wc1 - wc0
        blocked = ((blocked // ww + wr0) * self._w + blocked % ww + wc0 + 1).astype(np.int32)
        np.maximum(labels, 1, out=labels)
        labels -= 1
        v = blocked[labels[inner]]
        # The gradient reads one row either side: the window's rows (or the grid's edge, as the whole grid's).
        top = r0 - wr0
        shade = face_shading_rows(dist, top, top + r1 - r0, self._sun, self._k)[:, inner[1]]
        v |= shade.astype(np.int32) << _SHADE_SHIFT
        # certified: the cell and its neighbours (the gradient's) are nearer a wall than the window's edge
        reach = cv2.dilate(dist, np.ones((3, 3), np.uint8))[inner]
        v[reach >= self._certified_below] = 0
        self._table.reshape(self._h, self._w)[r0:r1, c0:c1] = v

    def _whole_tables(self) -> tuple[np.ndarray, np.ndarray]:
        if self._whole is None:
            dist, labels = distances(np.logical_not(self._lethal).view(np.uint8))
            self._whole = (dist, nearest_blocked(self._lethal, labels))
        return self._whole
