"""Where cones might be: candidate boxes from the cone-colour map, for the classifier to judge.

One threshold of the colour map is never right for every frame: a cone in
front of a brick wall or an orange door is one blob with it at a low
threshold and its own blob at a higher one; a cone in the shade is only
found at the low one; a cone in front of orange of its very colour is
one blob at every level, and only its outline - where the shading changes -
sets it apart. So the map is cut at a few levels, and once more along the
edges of the luminance, and at each the blobs give boxes in three ways:

- **the blob itself**, its bounding box;
- **stacked pieces**: white or silver reflective collars cut a cone into a
  tip, perhaps a middle band, and a body; a narrower piece centred over a
  wider one, with light unsaturated pixels between them, is proposed as one
  cone (twice for two collars);
- **tips**: a blob's top profile has one peak per cone. Cones in a row,
  cones touching their neighbours' bases, a cone merged with orange behind
  it: from each peak a walk down the cone's axis through orange and white
  rows finds its base, and the blob's extent near the base (or a cone's
  proportions, when a neighbour hides one side) its width. A flat top that
  continues upward in white (a cone whose upper half is a white sleeve) is
  walked up too.

Boxes are half-open pixel boxes ``(x0, y0, x1, y1)``. Many overlap: the
classifier scores them and the detector keeps the best of each cone.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_CLOSE = np.ones((3, 3), np.uint8)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


@dataclass(frozen=True)
class ProposalConfig:
    """How many candidates are made, and from what."""

    #: thresholds of the colour map (0..255 = probability of cone orange)
    levels: tuple[int, ...] = (77, 150)
    #: one more level, its mask cut along the luminance's edges (where it changes by this much across a pixel)
    cut_level: int = 128
    cut_edge: int = 18
    #: the largest blobs used per level (bounds the work on a cluttered frame)
    max_blobs: int = 24
    #: blobs smaller than this are noise (pixels; rows)
    min_area: int = 5
    min_height: int = 3
    #: blobs with fewer rows give their box alone (no peaks, no walks)
    min_tip_height: int = 4
    #: the most candidates handed to the classifier per frame
    max_proposals: int = 160
    #: a cone's base is at most this wide for its height (a squat sports cone is about 1.1)
    max_width_ratio: float = 1.2
    #: the proportions (rows / columns) a box may have: a cone lying on its side to a slender one with its
    #: base; a pole is thinner, a bar flatter
    aspect: tuple[float, float] = (0.4, 4.5)

    def __post_init__(self) -> None:
        if not self.levels or any(not 0 < t < 256 for t in self.levels):
            raise ValueError(f"proposal levels must be colour-map thresholds in 1..255, got {self.levels!r}")


@dataclass(frozen=True)
class Proposals:
    """Candidate boxes (N x 4 int32, half-open) and how each was made."""

    boxes: np.ndarray
    kinds: tuple[str, ...]


def is_white(lum: np.ndarray, sat: np.ndarray, orange_lum: float) -> np.ndarray:
    """Light, unsaturated pixels: a cone's reflective collar next to orange of brightness ``orange_lum``."""
    return (sat < 0.3 * lum + 12.0) & (lum >= 1.05 * orange_lum)


class ProposalMaker:
    """Makes the candidate boxes of one frame (pure: no state between frames)."""

    def __init__(self, config: ProposalConfig | None = None) -> None:
        self.config = config or ProposalConfig()

    def __call__(self, prob: np.ndarray, lum: np.ndarray, sat: np.ndarray) -> Proposals:
        """Candidates from the colour map ``prob`` (uint8), the frame's luminance and saturation (float32)."""
        c = self.config
        height, width = prob.shape
        found: list[np.ndarray] = []  # float boxes, N x 4, of one kind each
        kinds: list[str] = []

        def add(boxes, kind: str) -> None:
            boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
            if len(boxes):
                found.append(boxes)
                kinds.append(kind)

        edges = None
        brightest = int(prob.max()) if prob.size else 0
        for level, cut in [(t, False) for t in c.levels] + [(c.cut_level, True)]:
            if brightest < level:
                continue  # no pixel of cone colour at this level: no blob (a frame without a cone, mostly)
            # the closing and the labelling only where the level has pixels (a margin of 2 keeps the closing
            # exact): on most frames the cone's colour covers a small part of the picture
            above = (prob >= level).view(np.uint8)
            bx, by, bw, bh = cv2.boundingRect(above)
            ox, oy = max(0, bx - 2), max(0, by - 2)
            window = (slice(oy, min(height, by + bh + 2)), slice(ox, min(width, bx + bw + 2)))
            crop = cv2.morphologyEx(above[window], cv2.MORPH_CLOSE, _CLOSE)
            if cut:
                # a cone in front of orange of its own colour: its outline, where the shading changes,
                # cuts it out of the wall behind
                if edges is None:
                    edges = cv2.morphologyEx(lum, cv2.MORPH_GRADIENT, _CROSS) >= c.cut_edge
                crop[edges[window]] = 0
            mask = np.zeros((height, width), np.uint8)
            mask[window] = crop
            # (Wu's block-based algorithm: the fastest of OpenCV's here, three times its default)
            n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(crop, 8, cv2.CV_32S, cv2.CCL_BBDT)
            stats[:, cv2.CC_STAT_LEFT] += ox
            stats[:, cv2.CC_STAT_TOP] += oy
            keep = np.flatnonzero((stats[1:, cv2.CC_STAT_AREA] >= c.min_area)
                                  & (stats[1:, cv2.CC_STAT_HEIGHT] >= c.min_height)) + 1
            keep = keep[np.argsort(-stats[keep, cv2.CC_STAT_AREA], kind="stable")][:c.max_blobs]
            x, y = stats[keep, cv2.CC_STAT_LEFT], stats[keep, cv2.CC_STAT_TOP]
            blobs = [(int(a), int(b), int(a + w), int(b + h), int(i)) for a, b, w, h, i in
                     zip(x, y, stats[keep, cv2.CC_STAT_WIDTH], stats[keep, cv2.CC_STAT_HEIGHT], keep)]
            add([b[:4] for b in blobs], "blob")
            orange = mask.view(bool)
            add(_stacked(blobs, lum, sat, orange), "stacked")
            tips = []
            for x0, y0, x1, y1, i in blobs:
                if y1 - y0 < c.min_tip_height:
                    continue  # too few rows to walk: its box is the cone's
                piece = labels[y0 - oy:y1 - oy, x0 - ox:x1 - ox] == i
                orange_lum = float(lum[y0:y1, x0:x1][piece].sum()) / max(1, int(stats[i, cv2.CC_STAT_AREA]))
                columns, top = _tip_columns(piece)
                tips += [(x0 + int(k), y0 + int(top[k]), orange_lum) for k in columns]
            add(_tip_boxes(tips, orange, lum, sat, c.max_width_ratio), "tip")
        if not found:
            return Proposals(np.zeros((0, 4), np.int32), ())
        labels_of = np.concatenate([np.full(len(b), k) for k, b in enumerate(found)])
        boxes = np.round(np.concatenate(found))
        boxes[:, [0, 2]] = np.minimum(np.maximum(boxes[:, [0, 2]], 0), width)
        boxes[:, [1, 3]] = np.minimum(np.maximum(boxes[:, [1, 3]], 0), height)
        w, h = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
        ok = (w >= 2) & (h >= 4) & (h >= c.aspect[0] * w) & (h <= c.aspect[1] * w)
        boxes, labels_of = boxes[ok].astype(np.int32), labels_of[ok]
        if not len(boxes):
            return Proposals(np.zeros((0, 4), np.int32), ())
        # the first of each repeated box; one 64-bit key per box (13 bits a side: a frame is at most 4096 pixels
        # wide), five times faster than np.unique over rows
        key = ((boxes[:, 0].astype(np.int64) << 39) | (boxes[:, 1].astype(np.int64) << 26)
               | (boxes[:, 2].astype(np.int64) << 13) | boxes[:, 3])
        _, first = np.unique(key, return_index=True)
        first = np.sort(first)[:c.max_proposals]
        return Proposals(boxes[first], tuple(kinds[labels_of[k]] for k in first))


def _stacked(blobs: list[tuple[int, int, int, int, int]], lum: np.ndarray, sat: np.ndarray,
             orange: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Boxes of a narrower piece over a wider one with a light, unsaturated gap: a collared cone.

    Two rounds: a tip over a band, stacked, over a body is two collars.
    """
    lower = np.array([b[:4] for b in blobs], np.int64).reshape(-1, 4)
    upper = lower
    out: list[tuple[int, int, int, int]] = []
    for _ in range(2):
        found = []
        for i, j in zip(*np.nonzero(_over(upper, lower))):
            ax0, ay0, ax1, ay1 = (int(v) for v in upper[i])
            bx0, by0, bx1, by1 = (int(v) for v in lower[j])
            if by0 - ay1 >= 2 and not _white_gap(ax0, ay0, ax1, ay1, by0, bx1 - bx0, lum, sat, orange):
                continue
            found.append((min(ax0, bx0), ay0, max(ax1, bx1), by1))
        out += found
        if not found:
            break
        upper = np.array(found, np.int64)
    return out


def _over(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[i, j]: piece ``a[i]`` sits over ``b[j]`` like a cone's upper part over its lower: no wider, centred over
    it, above it by a gap no taller than the two pieces (the collar between them)."""
    aw, ah = a[:, 2] - a[:, 0], a[:, 3] - a[:, 1]
    bw, bh = b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]
    gap = b[None, :, 1] - a[:, None, 3]
    centre_a, centre_b = 0.5 * (a[:, 0] + a[:, 2]), 0.5 * (b[:, 0] + b[:, 2])
    return ((gap >= 0) & (gap <= 1.6 * (ah[:, None] + bh[None, :]) + 2) & (aw[:, None] <= bw[None, :] + 2)
            & (np.abs(centre_a[:, None] - centre_b[None, :]) <= 0.3 * bw[None, :] + 1))


def _white_gap(ax0: int, ay0: int, ax1: int, ay1: int, by0: int, bw: int, lum: np.ndarray, sat: np.ndarray,
               orange: np.ndarray) -> bool:
    """The rows between an upper piece and a lower one are mostly a light, unsaturated band - and only as
    wide as a cone there (a pale sky or a white wall between two orange things is no collar)."""
    centre = 0.5 * (ax0 + ax1)
    half = max(0.5, 0.25 * min((ax1 - ax0) + 0.5 * (by0 - ay1), bw))
    c0, c1 = int(centre - half), int(centre + half) + 1
    upper = orange[ay0:ay1, ax0:ax1]
    if not upper.any():
        return False
    orange_lum = float(lum[ay0:ay1, ax0:ax1][upper].sum()) / int(np.count_nonzero(upper))
    if _white_share(lum[ay1:by0, c0:c1], sat[ay1:by0, c0:c1], orange_lum) < 0.6:
        return False
    reach = int(round(2 * half)) + 2  # beside the cone, past its base's half width
    width = lum.shape[1]
    sides = [(max(0, c0 - 2 * reach), max(0, c0 - reach)), (min(width, c1 + reach), min(width, c1 + 2 * reach))]
    beside = [_white_share(lum[ay1:by0, a:b], sat[ay1:by0, a:b], orange_lum) for a, b in sides if b > a]
    return not beside or min(beside) < 0.5


def _white_share(lum: np.ndarray, sat: np.ndarray, orange_lum: float) -> float:
    """The share of white pixels in a region (0 when it is empty)."""
    return int(np.count_nonzero(is_white(lum, sat, orange_lum))) / lum.size if lum.size else 0.0


def _tip_columns(piece: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns (in the piece) of the peaks of its top profile, and the profile (first row per column)."""
    h, w = piece.shape
    top = np.where(piece.any(axis=0), piece.argmax(axis=0), h).astype(np.float32)
    k = max(2, w // 10)
    lowest = cv2.erode(top[None, :], np.ones((1, 2 * k + 1), np.uint8), borderType=cv2.BORDER_REPLICATE)[0]
    peak = (top == lowest) & (top < h)
    columns = []
    # the middle of each run of peak columns (a flat top is one peak), then at least k apart
    padded = np.zeros(w + 2, bool)
    padded[1:-1] = peak
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    for start, stop in zip(edges[::2], edges[1::2]):
        middle = (start + stop - 1) // 2
        if not columns or middle - columns[-1] > k:
            columns.append(middle)
    return np.array(columns, np.intp), top


def _tip_boxes(tips: list[tuple[int, int, float]], orange: np.ndarray, lum: np.ndarray, sat: np.ndarray,
               max_width_ratio: float) -> np.ndarray:
    """Boxes of the cones whose tips are ``tips`` ((column, row, the blob's orange luminance) each).

    From each tip a walk down the axis, through orange and white rows, to the base (it stops at two rows of
    neither); a walk up through white rows to an orange tip when the tip found is the flat top of a band
    under a white sleeve; the width from the orange's reach left and right near the base. All tips at once,
    as columns of arrays.
    """
    if not tips:
        return []
    height, width = orange.shape
    cols = np.array([t[0] for t in tips], np.intp)
    tip = np.array([t[1] for t in tips], np.intp)
    orange_lum = np.array([t[2] for t in tips], np.float64)
    rows = np.arange(height)[:, None]
    # a 3-pixel-wide band down each axis: orange anywhere across it, its mean luminance and saturation
    around = np.minimum(np.maximum(cols[None, :] + np.array([-1, 0, 1])[:, None], 0), width - 1)  # 3 x T
    band = orange[:, around].any(axis=1)  # H x T
    lum_band = lum[:, around].mean(axis=1, dtype=np.float32)
    sat_band = sat[:, around].mean(axis=1, dtype=np.float32)
    white = is_white(lum_band, sat_band, orange_lum[None, :])
    below = rows >= tip[None, :]
    cone = band | white | ~below  # rows above the tip never stop the walk down
    stops = ~cone[:-1] & ~cone[1:]
    end = np.where(stops.any(axis=0), stops.argmax(axis=0), height)
    reached = band & below & (rows < end[None, :])
    found = reached.any(axis=0)
    bottom = height - reached[::-1].argmax(axis=0)
    # the white run just above the tip: its first row (None when it goes on to the top of the frame)
    dark_above = ~white & ~below
    has_dark = dark_above.any(axis=0)
    above = height - dark_above[::-1].argmax(axis=0)
    # the cones (axis column, top, bottom): each tip's, and after it the white sleeve's over it, if any
    k = np.flatnonzero(found)
    t0, b0, up = tip[k], bottom[k], above[k]
    # orange in the two rows over the sleeve (the rows there are in the frame: the sleeve starts below its top)
    orange_over = band[np.maximum(up - 2, 0), k] | band[np.maximum(up - 1, 0), k]
    sleeved = has_dark[k] & (t0 - 2 > up) & (up >= t0 - 1.5 * (b0 - t0)) & orange_over
    cx = np.stack([cols[k], cols[k]], axis=1)
    t = np.stack([t0, up], axis=1)
    b = np.stack([b0, b0], axis=1)
    listed = np.stack([np.ones(len(k), bool), sleeved], axis=1) & (b - t >= 4)
    cx, t, b = cx[listed].astype(np.intp), t[listed].astype(np.intp), b[listed].astype(np.intp)
    if not len(cx):
        return []
    # the orange's reach left and right of the axis, 80 % and 90 % of the way down
    h = b - t
    r = np.minimum(b[:, None] - 1, t[:, None] + (np.array([0.8, 0.9])[None, :] * h[:, None]).astype(np.intp))
    left, right = _runs(orange[r.ravel()], np.repeat(cx, 2))
    on = orange[r.ravel(), np.repeat(cx, 2)]
    near = np.where(on, np.minimum(left, right), 0).reshape(-1, 2).max(axis=1)
    far = np.where(on, np.maximum(left, right), 0).reshape(-1, 2).max(axis=1)
    # three widths: the nearer side's reach (a neighbour on the other), the farther's, a cone's proportions
    limit = 0.5 * max_width_ratio * h
    halves = np.maximum(1.5, np.stack([np.minimum(near, limit), np.minimum(far, limit), 0.33 * h]))  # 3 x N
    out = np.empty((3, len(cx), 4))
    out[..., 0] = cx - halves
    out[..., 1] = t
    out[..., 2] = cx + halves + 1
    out[..., 3] = b
    return out.reshape(-1, 4)


def _runs(rows: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row of ``rows`` (a mask, N x W) and its column ``at``: how many pixels of the mask follow one
    another just left of it, and just right of it."""
    n, width = rows.shape
    # one running max (min) over the rows laid end to end, each clamped to its own row: a 1-d accumulate is
    # several times faster than one along the rows of a 2-d array
    index = np.arange(n * width)
    start = np.arange(n) * width
    at_flat = start + at
    last_off = np.maximum(np.maximum.accumulate(np.where(rows.ravel(), -1, index))[at_flat], start - 1)
    next_off = np.minimum(np.minimum.accumulate(np.where(rows.ravel(), n * width, index)[::-1])[::-1][at_flat],
                          start + width)
    return at_flat - last_off - 1, next_off - at_flat - 1
