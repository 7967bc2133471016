"""What the classifier sees of a candidate box: numbers that say "a whole cone, and only one".

For every box, from integral images of per-pixel maps (the cone-colour
probability, luminance, saturation, probability x luminance, and their
edges by direction), so the cost is a few array look-ups per box whatever
its size:

- a ``GRID_COLUMNS x GRID_ROWS`` grid over the box of the mean colour
  probability (the silhouette: a cone is a trapezoid), of the luminance
  relative to the box's own orange (white collars are brighter, a dark base
  darker) and of the saturation relative to the luminance;
- the edges: on a coarser ``EDGE_COLUMNS x EDGE_ROWS`` grid, how much of the
  box's edge strength (of the probability, and of the luminance) runs
  vertically, horizontally and along either diagonal - a cone's sides
  slant both ways and its collars are horizontal, a pole is vertical, a
  painted line one slant;
- the same three means in eight regions around it: thin strips just outside
  each edge and wider bands beyond (is the orange cut off at the edge - a
  piece of a cone, or of an orange wall - or does the cone end there?);
- its size (log2 of the rows), its proportions, its mean probability, and
  whether it touches the edge of the picture.

The features do not depend on the camera's mount: the geometry is judged
apart, when it is known.
"""

from __future__ import annotations

import cv2
import numpy as np

GRID_COLUMNS = 6
GRID_ROWS = 8
#: regions around the box: (side, depth as a share of the box's size)
CONTEXT = (("top", 0.10), ("bottom", 0.10), ("left", 0.15), ("right", 0.15),
           ("top", 0.5), ("bottom", 0.5), ("left", 0.5), ("right", 0.5))
EDGE_COLUMNS = 3
EDGE_ROWS = 4
#: edge directions: vertical, horizontal, rising (/), falling (\\) - as a mirror sees them: v, h, \\, /
EDGE_BINS = 4
_CELLS = GRID_COLUMNS * GRID_ROWS
#: CONTEXT as columns: each region's depth, whether it is across the box's width (left, right) and its side
_CONTEXT_DEPTH = np.array([[depth] for _, depth in CONTEXT])
_CONTEXT_ACROSS, _CONTEXT_TOP, _CONTEXT_BOTTOM, _CONTEXT_LEFT, _CONTEXT_RIGHT = (
    np.array([[side in sides] for side, _ in CONTEXT]) for sides in (("left", "right"), ("top",), ("bottom",),
                                                                    ("left",), ("right",)))
_EDGE_CELLS = EDGE_COLUMNS * EDGE_ROWS
_EDGES = 2 * EDGE_BINS * _EDGE_CELLS
SIZE = 3 * _CELLS + _EDGES + 3 * len(CONTEXT) + 7


class FrameMaps:
    """The integral images of one frame, from which any box's features are read.

    Every map is 8-bit, so every integral is exact in 32-bit integers. Made
    once per detector and loaded with each frame (its buffers are reused).
    """

    def __init__(self) -> None:
        self.shape = (0, 0)
        self.picture = (0, 0, 0, 0)
        #: the part of the frame the maps cover (its corner, its width and height)
        self.origin = (0, 0)
        self.window = (0, 0)
        #: the integral images, a pixel's maps side by side (a corner's sums of every map are then read from
        #: one place in memory, not from four or eight)
        self._integrals = np.zeros((1, 1, 4), np.int32)
        self._edges = np.zeros((1, 1, 2 * EDGE_BINS), np.int32)
        #: the maps last loaded (references, not copies), for :meth:`cover`
        self._loaded: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def of(cls, prob: np.ndarray, lum: np.ndarray, sat: np.ndarray,
           picture: tuple[int, int, int, int] | None = None) -> "FrameMaps":
        maps = cls()
        maps.load(prob, lum, sat, picture)
        return maps

    def load(self, prob: np.ndarray, lum: np.ndarray, sat: np.ndarray,
             picture: tuple[int, int, int, int] | None = None, boxes: np.ndarray | None = None) -> None:
        """``prob`` (0..255 = probability of cone orange), ``lum`` and ``sat``: H x W uint8; ``picture`` is the
        part of the frame that holds the image (x0, y0, x1, y1: the rest is letterbox padding), the whole
        frame by default. With ``boxes`` the maps are made only over the part of the frame the features of
        those boxes read (the boxes, their grids and the regions around them): the same sums, and on the
        robot, where a cone is a small part of the frame, a fraction of the work."""
        height, width = prob.shape
        x0, y0, x1, y1 = _reach(boxes, width, height) if boxes is not None and len(boxes) else (0, 0, width, height)
        self._load_window(prob, lum, sat, picture or (0, 0, width, height), x0, y0, x1, y1)

    def cover(self, boxes: np.ndarray) -> None:
        """Make sure the maps reach what the features of ``boxes`` read, remaking them over a wider window of
        the frame last loaded when they do not (boxes refined out of the proposals' window: the refiner only
        runs on a few boxes, so the maps are made over the proposals first and widened when it needs it)."""
        if self._loaded is None or not len(boxes):
            return
        height, width = self.shape
        (ox, oy), (ww, wh) = self.origin, self.window
        x0, y0, x1, y1 = _reach(boxes, width, height)
        if x0 >= ox and y0 >= oy and x1 <= ox + ww and y1 <= oy + wh:
            return
        self._load_window(*self._loaded, self.picture, min(x0, ox), min(y0, oy), max(x1, ox + ww),
                          max(y1, oy + wh))

    def _load_window(self, prob: np.ndarray, lum: np.ndarray, sat: np.ndarray,
                     picture: tuple[int, int, int, int], x0: int, y0: int, x1: int, y1: int) -> None:
        height, width = prob.shape
        self.shape = (height, width)
        self.picture = picture
        self._loaded = (prob, lum, sat)
        self.origin = (x0, y0)
        self.window = (x1 - x0, y1 - y0)
        inside = (slice(y0, y1), slice(x0, x1))
        prob_in, lum_in, sat_in = prob[inside], lum[inside], sat[inside]
        weighted = cv2.multiply(prob_in, lum_in, scale=1.0 / 255.0)  # probability x luminance, rounded to 8 bits
        self._integrals = cv2.integral(cv2.merge((prob_in, lum_in, sat_in, weighted)), sdepth=cv2.CV_32S)
        # the edges from a pixel more around the window (a Sobel reads its neighbours), then cut to it
        ex0, ey0 = max(0, x0 - 1), max(0, y0 - 1)
        ex1, ey1 = min(width, x1 + 1), min(height, y1 + 1)
        cut = (slice(y0 - ey0, y1 - ey0), slice(x0 - ex0, x1 - ex0))
        around = (slice(ey0, ey1), slice(ex0, ex1))
        edges = cv2.merge((*_edge_bins(prob[around]), *_edge_bins(lum[around])))
        self._edges = cv2.integral(np.ascontiguousarray(edges[cut]), sdepth=cv2.CV_32S)

    def sums(self, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, edges: bool = False) -> np.ndarray:
        """Sums of the four maps - the probability scaled to 0..1 - (or of the eight edge maps) over boxes
        (index arrays that broadcast, clipped to the frame): maps x shape, float64."""
        out = self._read(self._edges if edges else self._integrals, x0, y0, x1, y1).astype(np.float64, order="C")
        if not edges:
            out[0] *= 1.0 / 255.0
        return out

    def orange(self, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray) -> np.ndarray:
        """Sums of the colour probability map (0..255 a pixel) over boxes, as :meth:`sums`: exact integers."""
        return self._read(self._integrals, x0, y0, x1, y1)[0]

    def _read(self, integrals: np.ndarray, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray,
              y1: np.ndarray) -> np.ndarray:
        """The sums over boxes of the maps whose integrals (rows x columns x maps) are ``integrals``: maps
        first, int32."""
        (ox, oy), (ww, wh) = self.origin, self.window
        # moved into the window and clipped to it: the same as clipped to the frame first, as the window lies
        # inside the frame (and holds every box read: the clip to it is a guard)
        x0, x1 = _within(x0 - ox, ww), _within(x1 - ox, ww)
        y0, y1 = _within(y0 - oy, wh), _within(y1 - oy, wh)
        s = integrals.reshape((wh + 1) * (ww + 1), integrals.shape[2])
        # flat indices and one take of the four corners, each corner's maps side by side
        stride = ww + 1
        r0, r1 = y0 * stride, y1 * stride
        corners = s.take(np.stack((r1 + x1, r0 + x1, r1 + x0, r0 + x0)), axis=0)
        return np.moveaxis(corners[0] - corners[1] - corners[2] + corners[3], -1, 0)


def _reach(boxes: np.ndarray, width: int, height: int) -> tuple[int, int, int, int]:
    """The part of the frame that :func:`box_features` reads for ``boxes``: each box, a cell's pixel past it
    (tiny boxes' grids), the widest regions around it (half its size) and a pixel of rounding more."""
    x0, y0, x1, y1 = (boxes[:, k].astype(np.int64) for k in range(4))
    dx = (x1 - x0 + 1) // 2 + 2
    dy = (y1 - y0 + 1) // 2 + 2
    return (max(0, int((x0 - dx).min())), max(0, int((y0 - dy).min())),
            min(width, int((x1 + dx).max())), min(height, int((y1 + dy).max())))


def _within(index: np.ndarray, size: int) -> np.ndarray:
    """``np.clip(index, 0, size)`` without its per-call overhead (it is called for every grid, every frame)."""
    return np.minimum(np.maximum(index, 0), size)


def _edge_bins(image: np.ndarray) -> tuple[np.ndarray, ...]:
    """An image's edge strength (|dx| + |dy| of a Sobel, 8-bit) split by direction: vertical edges (the
    change is across, x), horizontal, rising (/) and falling (\\) diagonals."""
    gx = cv2.Sobel(image, cv2.CV_16S, 1, 0, ksize=3)
    gy = cv2.Sobel(image, cv2.CV_16S, 0, 1, ksize=3)
    ax = cv2.convertScaleAbs(gx, alpha=0.25)
    ay = cv2.convertScaleAbs(gy, alpha=0.25)
    strength = cv2.add(ax, ay)
    vertical = cv2.compare(ax, cv2.add(ay, ay), cv2.CMP_GT)
    horizontal = cv2.compare(ay, cv2.add(ax, ax), cv2.CMP_GT)
    diagonal = cv2.bitwise_not(cv2.bitwise_or(vertical, horizontal))
    # the two changes of opposite signs (brighter up and right, or down and left): an edge like /
    opposite = cv2.compare(cv2.bitwise_xor(gx, gy), 0, cv2.CMP_LT)
    rising = cv2.bitwise_and(diagonal, opposite)
    falling = cv2.bitwise_and(diagonal, cv2.bitwise_not(opposite))
    return tuple(cv2.bitwise_and(strength, m) for m in (vertical, horizontal, rising, falling))


def _grid(n: int, x0, y0, w, h, columns: int, rows: int):
    """Cell edges of a columns x rows grid over each box (at least one pixel each): (x0, y0, x1, y1), each
    broadcasting to n x rows x columns."""
    gx = np.round(x0[:, None] + w[:, None] * np.arange(columns + 1) / columns).astype(np.int64)
    gy = np.round(y0[:, None] + h[:, None] * np.arange(rows + 1) / rows).astype(np.int64)
    gx1 = np.maximum(gx[:, 1:], gx[:, :-1] + 1)
    gy1 = np.maximum(gy[:, 1:], gy[:, :-1] + 1)
    return gx[:, None, :-1], gy[:, :-1, None], gx1[:, None, :], gy1[:, :, None]


#: a box whose mean colour probability is below this holds too little orange to be a cone (a cone fills about
#: half its box): it is not worth its features
MIN_ORANGE = 0.12


def mostly_orange(maps: FrameMaps, boxes: np.ndarray) -> np.ndarray:
    """Indices of the boxes with enough orange in them to be judged."""
    if len(boxes) == 0:
        return np.zeros(0, np.intp)
    x0, y0, x1, y1 = (boxes[:, k].astype(np.int64) for k in range(4))
    prob = maps.orange(x0, y0, x1, y1) * (1.0 / 255.0) / ((x1 - x0) * (y1 - y0))
    return np.flatnonzero(prob >= MIN_ORANGE)


def box_features(maps: FrameMaps, boxes: np.ndarray) -> np.ndarray:
    """N x SIZE float32 features of N half-open boxes (x0, y0, x1, y1)."""
    n = len(boxes)
    if n == 0:
        return np.zeros((0, SIZE), np.float32)
    x0, y0, x1, y1 = (boxes[:, k].astype(np.int64) for k in range(4))
    w, h = x1 - x0, y1 - y0
    cx0, cy0, cx1, cy1 = _grid(n, x0, y0, w, h, GRID_COLUMNS, GRID_ROWS)
    # the regions around every box, all at once (CONTEXT's rows by each box's columns)
    height, width = maps.shape
    d = np.maximum(1, np.round(_CONTEXT_DEPTH * np.where(_CONTEXT_ACROSS, w, h))).astype(np.int64)
    rx0 = _within(np.where(_CONTEXT_LEFT, x0 - d, np.where(_CONTEXT_RIGHT, x1, x0)), width)
    rx1 = _within(np.where(_CONTEXT_LEFT, x0, np.where(_CONTEXT_RIGHT, x1 + d, x1)), width)
    ry0 = _within(np.where(_CONTEXT_TOP, y0 - d, np.where(_CONTEXT_BOTTOM, y1, y0)), height)
    ry1 = _within(np.where(_CONTEXT_TOP, y0, np.where(_CONTEXT_BOTTOM, y1 + d, y1)), height)

    # the boxes, their grids' cells and the regions around them in one read of the maps (a read each cost
    # more than the sums)
    cells = np.zeros((1, GRID_ROWS, GRID_COLUMNS), np.int64)  # the grid's corners spread over its every cell
    read = maps.sums(*(np.concatenate([box, (cell + cells).ravel(), region.ravel()]) for box, cell, region in
                       zip((x0, y0, x1, y1), (cx0, cy0, cx1, cy1), (rx0, ry0, rx1, ry1))))
    cells_end = n + n * _CELLS
    whole = read[:, :n]
    area = (w * h).astype(np.float64)
    # the box's orange: its mean luminance weighted by the colour probability (or its plain mean)
    orange_lum = np.where(whole[0] > 0.5, whole[3] / np.maximum(whole[0], 1e-9), whole[1] / area)
    orange_lum = np.maximum(orange_lum, 8.0)

    cell_area = ((cx1 - cx0) * (cy1 - cy0)).astype(np.float64)
    grid = _means(read[:, n:cells_end].reshape(4, n, GRID_ROWS, GRID_COLUMNS), cell_area,
                  orange_lum[:, None, None])

    # edges by direction, each cell's share of the box's whole edge strength (of that map)
    edges = maps.sums(*_grid(n, x0, y0, w, h, EDGE_COLUMNS, EDGE_ROWS), edges=True)  # 8 x n x rows x columns
    edges = edges.reshape(2, EDGE_BINS, n, EDGE_ROWS, EDGE_COLUMNS)
    edges = edges / (edges.sum(axis=(1, 3, 4), keepdims=True) + 1.0)

    region_area = ((rx1 - rx0) * (ry1 - ry0)).astype(np.float64)
    context = _means(read[:, cells_end:].reshape(4, len(CONTEXT), n), region_area,
                     orange_lum).transpose(2, 1, 0)  # n x regions x 3

    cut = on_picture_edge(boxes, maps.picture)
    scalars = np.stack([np.log2(h), np.log2(h / w), whole[0] / area,
                        cut[:, 0], cut[:, 2], cut[:, 1], cut[:, 3]], axis=1)
    return np.concatenate([grid.transpose(1, 0, 2, 3).reshape(n, -1), edges.transpose(2, 0, 1, 3, 4).reshape(n, -1),
                           context.reshape(n, -1), scalars], axis=1).astype(np.float32)


def on_picture_edge(boxes: np.ndarray, picture: tuple[int, int, int, int]) -> np.ndarray:
    """Which edges (x0, y0, x1, y1 columns) of each of ``boxes`` (N x 4) lie on the picture's edge: there the
    picture ends, and what is beyond - more cone or not - is unseen. The features tell the judge and the
    refiner so, and the refiner leaves those edges where they are."""
    px0, py0, px1, py1 = picture
    return np.stack([boxes[:, 0] <= px0, boxes[:, 1] <= py0, boxes[:, 2] >= px1, boxes[:, 3] >= py1], axis=1)


def _means(sums: np.ndarray, area: np.ndarray, orange_lum: np.ndarray) -> np.ndarray:
    """(probability, luminance / the box's orange, saturation / luminance) means, 3 x shape; 0 where empty."""
    safe = np.maximum(area, 1.0)
    empty = area <= 0
    prob = sums[0] / safe
    lum = sums[1] / safe
    out = np.stack([prob, lum / orange_lum, (sums[2] / safe) / (lum + 8.0)])
    out[:, empty] = 0.0
    return out


def mirrored(features: np.ndarray) -> np.ndarray:
    """The features of the same boxes in the left-right mirrored frame (for training on both)."""
    n = len(features)
    out = features.copy()
    grid = features[:, :3 * _CELLS].reshape(n, 3, GRID_ROWS, GRID_COLUMNS)
    out[:, :3 * _CELLS] = grid[:, :, :, ::-1].reshape(n, -1)
    base = 3 * _CELLS
    edges = features[:, base:base + _EDGES].reshape(n, 2, EDGE_BINS, EDGE_ROWS, EDGE_COLUMNS)[:, :, [0, 1, 3, 2]]
    out[:, base:base + _EDGES] = edges[:, :, :, :, ::-1].reshape(n, -1)
    base += _EDGES
    order = []
    for side, depth in CONTEXT:
        swapped = {"left": "right", "right": "left"}.get(side, side)
        order.append(CONTEXT.index((swapped, depth)))
    context = features[:, base:base + 3 * len(CONTEXT)].reshape(n, len(CONTEXT), 3)
    out[:, base:base + 3 * len(CONTEXT)] = context[:, order].reshape(n, -1)
    s = base + 3 * len(CONTEXT)
    out[:, s + 3], out[:, s + 4] = features[:, s + 4], features[:, s + 3]
    return out
