"""The learned judge of candidate boxes: a small neural network, in numpy.

One hidden layer of rectified units over the standardised box features
(:mod:`.features`), a logistic output: the probability that the box holds
one whole cone. Small on purpose - a few thousand weights learned from a
few hundred photographed cones must generalise to cameras and places it
never saw, so the capacity is low and the weight decay high; and at run
time it is two matrix products for all the candidates of a frame.

:func:`fit_classifier` trains it (Adam on the weighted log loss, a seeded
generator: the same data gives the same weights).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class ConeClassifier:
    """Weights of the network: input standardisation, hidden layer, output unit."""

    mean: np.ndarray  # (features,)
    scale: np.ndarray  # (features,)
    hidden_weights: np.ndarray  # (features, hidden)
    hidden_bias: np.ndarray  # (hidden,)
    output_weights: np.ndarray  # (hidden,)
    output_bias: float

    def __post_init__(self) -> None:
        n, k = self.hidden_weights.shape
        if self.mean.shape != (n,) or self.scale.shape != (n,) or self.hidden_bias.shape != (k,) \
                or self.output_weights.shape != (k,):
            raise ValueError("classifier weights have inconsistent shapes")

    @property
    def inputs(self) -> int:
        return self.hidden_weights.shape[0]

    def __call__(self, features: np.ndarray) -> np.ndarray:
        """The probability (float32, 0..1) that each row of ``features`` is a whole cone."""
        if len(features) == 0:
            return np.zeros(0, np.float32)
        z = (np.asarray(features, np.float32) - self.mean) / self.scale
        # OpenCV's product, not numpy's: a BLAS that spreads a product this small over threads is slower, and
        # the robot's one core for vision is what cv2.setNumThreads says
        hidden = np.maximum(cv2.gemm(z, self._hidden, 1.0, None, 0.0) + self.hidden_bias, 0.0)
        logit = (hidden * self.output_weights).sum(axis=1) + self.output_bias
        return (1.0 / (1.0 + np.exp(-np.clip(logit, -30.0, 30.0)))).astype(np.float32)

    @property
    def _hidden(self) -> np.ndarray:
        return np.ascontiguousarray(self.hidden_weights, np.float32)


def fit_classifier(features: np.ndarray, labels: np.ndarray, rng: np.random.Generator, *, hidden: int = 16,
                   epochs: int = 40, learning_rate: float = 3e-3, weight_decay: float = 1e-2,
                   batch: int = 256) -> ConeClassifier:
    """Train on ``features`` (N x F) with ``labels`` (N, 0 or 1)."""
    x = np.asarray(features, np.float32)
    y = np.asarray(labels, np.float32)
    if x.ndim != 2 or len(x) != len(y) or len(x) == 0:
        raise ValueError("fit_classifier needs N x F features and N labels, N > 0")
    if not (0.0 < float(y.mean()) < 1.0):
        raise ValueError("fit_classifier needs both cones and non-cones among its samples")
    mean, scale, z = standardised(x)
    n, f = z.shape
    w1 = rng.normal(0.0, 1.0 / np.sqrt(f), (f, hidden)).astype(np.float32)
    b1 = np.zeros(hidden, np.float32)
    w2 = rng.normal(0.0, 1.0 / np.sqrt(hidden), hidden).astype(np.float32)
    b2 = np.zeros(1, np.float32)
    params = [w1, b1, w2, b2]
    adam = Adam(params, learning_rate)
    for _ in range(epochs):
        order = rng.permutation(n)
        for start in range(0, n, batch):
            idx = order[start:start + batch]
            zb, yb = z[idx], y[idx]
            pre = zb @ w1 + b1
            act = np.maximum(pre, 0.0)
            p = 1.0 / (1.0 + np.exp(-np.clip(act @ w2 + b2[0], -30.0, 30.0)))
            g = (p - yb) / len(idx)
            grads = [None, None, act.T @ g + weight_decay * w2, np.array([g.sum()], np.float32)]
            back = np.outer(g, w2) * (pre > 0.0)
            grads[0] = zb.T @ back + weight_decay * w1
            grads[1] = back.sum(axis=0)
            adam.step(grads)
    return ConeClassifier(mean.astype(np.float32), scale.astype(np.float32), w1, b1, w2, float(b2[0]))


def averaged(judges: list[ConeClassifier]) -> ConeClassifier:
    """One network whose logit is the mean of the ``judges``' logits: their hidden layers side by side.

    Several judges trained alike but from different starts disagree most on frames unlike any they learnt
    from (another renderer, another camera), each in its own way; their mean is steadier there. The sum is
    exact: each judge's standardisation is folded into its hidden weights, rewritten for the first's.
    """
    if not judges:
        raise ValueError("averaged needs at least one judge")
    mean, scale = judges[0].mean.astype(np.float64), judges[0].scale.astype(np.float64)
    weights, biases = [], []
    for j in judges:
        w = j.hidden_weights.astype(np.float64)
        # (x - m_j) / s_j = (x - m) / s * (s / s_j) + (m - m_j) / s_j
        weights.append(w * (scale / j.scale)[:, None])
        biases.append(j.hidden_bias + ((mean - j.mean) / j.scale) @ w)
    k = len(judges)
    return ConeClassifier(judges[0].mean, judges[0].scale, np.concatenate(weights, axis=1).astype(np.float32),
                          np.concatenate(biases).astype(np.float32),
                          (np.concatenate([j.output_weights for j in judges]) / k).astype(np.float32),
                          float(np.mean([j.output_bias for j in judges])))


def standardised(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The features' means and scales (their spreads, a little more: a constant feature divides by 1e-3) and
    the features standardised with them: what a network here learns from."""
    mean = x.mean(axis=0)
    scale = x.std(axis=0) + 1e-3
    return mean, scale, (x - mean) / scale


class Adam:
    """Adam's updates of float32 arrays, in place (the networks here are trained with it)."""

    def __init__(self, params: list[np.ndarray], learning_rate: float) -> None:
        self.params = params
        self.learning_rate = learning_rate
        self._first = [np.zeros_like(p) for p in params]
        self._second = [np.zeros_like(p) for p in params]
        self._steps = 0

    def step(self, grads: list[np.ndarray]) -> None:
        self._steps += 1
        t = self._steps
        for k, (param, grad) in enumerate(zip(self.params, grads)):
            self._first[k] = 0.9 * self._first[k] + 0.1 * grad
            self._second[k] = 0.999 * self._second[k] + 0.001 * grad * grad
            param -= (self.learning_rate * (self._first[k] / (1 - 0.9 ** t))
                      / (np.sqrt(self._second[k] / (1 - 0.999 ** t)) + 1e-8)).astype(np.float32)
