"""Moving a candidate's edges to the cone's: a learned box regression, in numpy.

Most candidate boxes that miss a real cone miss it narrowly: the box is a
piece of the cone - its tip cut off where a collar or the haze takes the
colour away, its dark base slab left out, its side lost in the shade - or a
piece with some of the orange behind it. The features of a box
(:mod:`.features`: the colour, luminance and edges on a grid over it and in
strips around it) say which edge is cut off and by about how much - orange
or a cone's slanted edge in the strip above, a dark slab below - so a small
network from them to the four edges' moves, learned from the labelled
photos, puts many of those boxes on the cone (the box regression of R-CNN).
The moved box is one more candidate: the judge scores it with the rest.

The moves are shares of the box's width (left, right) and height (top,
bottom), clipped to ``MAX_MOVE``: a box is refined, not replaced.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .classifier import Adam, standardised

#: the largest move of an edge, as a share of the box's width or height (and what the maps must reach)
MAX_MOVE = 0.5
#: moves wrong by more than this (a share of the box) are learnt from as if by this much (the Huber loss)
HUBER = 0.1


@dataclass(frozen=True)
class BoxRefiner:
    """A small network (one hidden layer of rectified units) from standardised box features to the moves of
    the box's four edges. Not linear: whether to move an edge depends on what is beyond it - a tip cut off
    leaves orange and slanted edges in the strip above, a whole cone leaves background - and a linear map
    moves every box by the average piece's move."""

    mean: np.ndarray  # (features,)
    scale: np.ndarray  # (features,)
    hidden_weights: np.ndarray  # (features, hidden)
    hidden_bias: np.ndarray  # (hidden,)
    output_weights: np.ndarray  # (hidden, 4)
    output_bias: np.ndarray  # (4,)

    def __post_init__(self) -> None:
        n, k = self.hidden_weights.shape
        if self.mean.shape != (n,) or self.scale.shape != (n,) or self.hidden_bias.shape != (k,) \
                or self.output_weights.shape != (k, 4) or self.output_bias.shape != (4,):
            raise ValueError("box refiner weights have inconsistent shapes")

    @property
    def inputs(self) -> int:
        return self.hidden_weights.shape[0]

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (self.mean, self.scale, self.hidden_weights, self.hidden_bias, self.output_weights, self.output_bias)

    def moves(self, features: np.ndarray) -> np.ndarray:
        """N x 4 moves (x0, y0, x1, y1) as shares of each box's width and height."""
        z = (np.asarray(features, np.float32) - self.mean) / self.scale
        # OpenCV's product, as the classifier's: one thread, whatever numpy's BLAS would spread it over
        hidden = np.maximum(cv2.gemm(z, np.ascontiguousarray(self.hidden_weights), 1.0, None, 0.0)
                            + self.hidden_bias, 0.0)
        out = cv2.gemm(hidden, np.ascontiguousarray(self.output_weights), 1.0, None, 0.0) + self.output_bias
        return np.clip(out, -MAX_MOVE, MAX_MOVE)

    def __call__(self, boxes: np.ndarray, features: np.ndarray, width: int, height: int) -> np.ndarray:
        """The boxes moved (N x 4 int32, half-open, clipped to a ``width`` x ``height`` frame)."""
        if len(boxes) == 0:
            return np.zeros((0, 4), np.int32)
        return apply_moves(boxes, self.moves(features), width, height)


def apply_moves(boxes: np.ndarray, moves: np.ndarray, width: int, height: int) -> np.ndarray:
    b = np.asarray(boxes, np.float64)
    size = np.stack([b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]] * 2, axis=1)
    out = np.round(b + moves * size)
    out[:, [0, 2]] = np.clip(out[:, [0, 2]], 0, width)
    out[:, [1, 3]] = np.clip(out[:, [1, 3]], 0, height)
    return out.astype(np.int32)


def moves_to(boxes: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The moves (shares of each box's size) that take ``boxes`` to ``targets`` (N x 4 each)."""
    b = np.asarray(boxes, np.float64)
    size = np.stack([b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]] * 2, axis=1)
    return (np.asarray(targets, np.float64) - b) / np.maximum(size, 1.0)


def mirrored_moves(moves: np.ndarray) -> np.ndarray:
    """The moves of the same boxes in the left-right mirrored frame: the left edge's is the right's, negated."""
    return np.stack([-moves[:, 2], moves[:, 1], -moves[:, 0], moves[:, 3]], axis=1)


def fit_box_refiner(features: np.ndarray, moves: np.ndarray, rng: np.random.Generator, *, hidden: int = 32,
                    epochs: int = 30, learning_rate: float = 3e-3, weight_decay: float = 1e-3,
                    batch: int = 256) -> BoxRefiner:
    """Train on ``features`` (N x F) and the ``moves`` (N x 4, clipped to ``MAX_MOVE``) that put each box on
    its cone: the Huber loss (a few labels are loose: a move 0.1 too far costs no more than linearly), Adam,
    a seeded generator (the same boxes give the same weights)."""
    x = np.asarray(features, np.float32)
    y = np.clip(np.asarray(moves, np.float32), -MAX_MOVE, MAX_MOVE)
    if x.ndim != 2 or y.shape != (len(x), 4) or len(x) == 0:
        raise ValueError("fit_box_refiner needs N x F features and N x 4 moves, N > 0")
    mean, scale, z = standardised(x)
    n, f = z.shape
    w1 = rng.normal(0.0, 1.0 / np.sqrt(f), (f, hidden)).astype(np.float32)
    b1 = np.zeros(hidden, np.float32)
    w2 = rng.normal(0.0, 0.1 / np.sqrt(hidden), (hidden, 4)).astype(np.float32)
    b2 = y.mean(axis=0).astype(np.float32)
    params = [w1, b1, w2, b2]
    adam = Adam(params, learning_rate)
    for _ in range(epochs):
        order = rng.permutation(n)
        for start in range(0, n, batch):
            idx = order[start:start + batch]
            zb, yb = z[idx], y[idx]
            pre = zb @ w1 + b1
            act = np.maximum(pre, 0.0)
            g = np.clip(act @ w2 + b2 - yb, -HUBER, HUBER) / len(idx)  # the Huber loss's gradient
            back = (g @ w2.T) * (pre > 0.0)
            adam.step([zb.T @ back + weight_decay * w1, back.sum(axis=0), act.T @ g + weight_decay * w2,
                       g.sum(axis=0)])
    return BoxRefiner(mean.astype(np.float32), scale.astype(np.float32), w1, b1, w2, b2)
