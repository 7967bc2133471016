"""Where the robot is relative to the map, from what its sonars see: match the echoes to the map's obstacles.

A hobby GPS places the robot metres off - mostly a bias that wanders over
minutes and that no filter averages away. Near a 2 m gap, a corridor or a
row of trees that is the difference between through and into. But there
the sonars see the very walls, posts and trunks the map has: shifted by
where the robot really is, the echoes lie on the map's obstacles.

:func:`match` tries every shift within the position's uncertainty (the
prior's ellipse, ``search_sigmas`` wide) and scores each by how far the
shifted echoes lie from the nearest obstacle of the map, each echo's
distance truncated at ``truncation`` (an echo off a person or an unmapped
box costs the same wherever the shift puts it, so it cannot pull the
match). The best shift must put enough echoes on the map (``min_inliers``,
and ``min_inlier_share`` of them). How well the match pins the position
is read off the score itself: every shift that scores almost as well is as
plausible, and their spread is the match's covariance - small at a corner
or in a gap, long along a corridor (its walls say nothing about how far
along it the robot is), large where a row of trees repeats. The fix is
then fused like a GPS fix, but without the receiver's bias
(:class:`~.filter.MapFix`), gated by the filter.

Pure: the map's distance field, points and a prior in; a fix or a reason out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ...geo.costmap import CostMap


@dataclass(frozen=True)
class MatchConfig:
    """Distances in m."""

    #: shifts are tried within this many sigmas of the prior (but at least ``min_search`` and never farther
    #: than ``max_search``)
    search_sigmas: float = 3.0
    min_search: float = 1.5
    max_search: float = 6.0
    coarse_step: float = 0.2
    fine_step: float = 0.05
    #: an echo farther than this from the map's obstacles is not one of them (whatever the shift)
    truncation: float = 0.5
    #: an echo this near an obstacle of the map after the shift is on it
    inlier: float = 0.2
    min_inliers: int = 12
    min_inlier_share: float = 0.5
    #: how far an echo is off the surface it comes from (the cone's width aside): sets what "almost as
    #: well" means - a score within this many echo-noises, summed over the inliers, of the best
    echo_noise: float = 0.1
    near_best: float = 4.0
    #: the match never claims better than this (1-sigma)
    floor: float = 0.08
    #: a shift one sigma of the prior away costs as much as this share of one echo off the map: between two
    #: fits almost as good (a row of trees, a fence seen at two places) the nearer one wins
    prior_weight: float = 0.5


@dataclass(frozen=True)
class MatchResult:
    """A match: the shift (map frame, m) that puts the echoes on the map, and its covariance; or why not."""

    ok: bool
    shift: tuple[float, float] = (0.0, 0.0)
    covariance: np.ndarray | None = None
    inliers: int = 0
    points: int = 0
    reason: str = ""


class ObstacleDistance:
    """How far (m) a map point is from being on the face of an obstacle of the map.

    A signed distance to the obstacles' faces, at the cells' centres (two
    distance transforms, once) and interpolated between them: from outside,
    the distance to the nearest face; from inside, the depth times
    ``inside_weight`` (an echo comes off a face seen from the open, never
    from within a wall: a thick wall's far face must not fit as well as its
    near one). Off the map counts as inside an obstacle.
    """

    def __init__(self, costmap: CostMap, obstacle: np.ndarray, inside_weight: float = 3.0) -> None:
        self.costmap = costmap
        outside = cv2.distanceTransform((~obstacle).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        inside = cv2.distanceTransform(obstacle.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        # cell centres one cell apart across a face are half a cell from it each
        signed = np.where(obstacle, -(inside - 0.5), outside - 0.5) * costmap.resolution
        self.cost = np.where(signed >= 0.0, signed, -inside_weight * signed).astype(np.float32)
        self.obstacle = obstacle
        self.height, self.width = obstacle.shape
        self._edge = float(np.max(self.cost))  # off the map: as far off a face as anything gets

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The cost field at map points, interpolated bilinearly between the cells' centres."""
        gx, gy = self.costmap.world_to_grid(x, y)
        fx, fy = np.asarray(gx, float) - 0.5, np.asarray(gy, float) - 0.5
        i0, j0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
        ax, ay = fx - i0, fy - j0
        inside = (i0 >= 0) & (j0 >= 0) & (i0 + 1 < self.width) & (j0 + 1 < self.height)
        out = np.full(np.shape(i0), self._edge, np.float32)
        i, j, ax, ay = i0[inside], j0[inside], ax[inside], ay[inside]
        c = self.cost
        out[inside] = ((c[j, i] * (1 - ax) + c[j, i + 1] * ax) * (1 - ay)
                       + (c[j + 1, i] * (1 - ax) + c[j + 1, i + 1] * ax) * ay)
        return out

    def blocked(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Which map points are inside an obstacle of the map (or off the map)."""
        gx, gy = self.costmap.world_to_grid(x, y)
        i, j = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
        inside = (i >= 0) & (j >= 0) & (i < self.width) & (j < self.height)
        out = np.ones(np.shape(i), bool)
        out[inside] = self.obstacle[j[inside], i[inside]]
        return out


def match(field: ObstacleDistance, echoes: np.ndarray, prior: np.ndarray,
          config: MatchConfig = MatchConfig(), robot: tuple[float, float] | None = None) -> MatchResult:
    """The shift of ``echoes`` onto the map's obstacles.

    ``echoes`` (N x K x 2, map frame, where the estimate puts them): each
    echo as K points across its sonar's cone at its range - the surface that
    echoed is somewhere on that arc, so an echo is as near the map as the
    nearest of its points. ``prior`` is the position's 2 x 2 covariance in
    the map frame (where the robot may be: where the shift is looked for).
    ``robot``, where the estimate puts the robot: no shift may put it inside
    an obstacle.
    """
    c = config
    n = len(echoes)
    if n < c.min_inliers:
        return MatchResult(False, points=n, reason=f"{n} echoes: too few to match")
    prior = np.asarray(prior, float)
    sigma = math.sqrt(max(prior[0, 0], prior[1, 1], 0.0))
    reach = min(c.max_search, max(c.min_search, c.search_sigmas * sigma))
    axis = np.arange(-reach, reach + 1e-9, c.coarse_step)
    sx, sy = np.meshgrid(axis, axis)
    shifts = np.stack([sx.ravel(), sy.ravel()], axis=1)
    try:
        inverse = np.linalg.inv(prior + np.eye(2) * 1e-6)
    except np.linalg.LinAlgError:
        inverse = np.eye(2) / sigma**2
    inside = np.einsum("ki,ij,kj->k", shifts, inverse, shifts) <= c.search_sigmas**2
    inside |= np.hypot(shifts[:, 0], shifts[:, 1]) <= c.min_search
    shifts = shifts[inside]
    if robot is not None:
        shifts = shifts[~field.blocked(robot[0] + shifts[:, 0], robot[1] + shifts[:, 1])]
        if len(shifts) == 0:
            return MatchResult(False, points=n, reason="every shift puts the robot inside an obstacle")
    score = _scores(field, echoes, shifts, c.truncation)
    score += c.prior_weight * c.truncation**2 * np.einsum("ki,ij,kj->k", shifts, inverse, shifts)
    best = int(np.argmin(score))
    # refine round the best coarse shift
    fine_axis = np.arange(-c.coarse_step, c.coarse_step + 1e-9, c.fine_step)
    fx, fy = np.meshgrid(fine_axis, fine_axis)
    fine = shifts[best] + np.stack([fx.ravel(), fy.ravel()], axis=1)
    fine_score = _scores(field, echoes, fine, c.truncation)
    shift = fine[int(np.argmin(fine_score))]
    residual = field.at(echoes[..., 0] + shift[0], echoes[..., 1] + shift[1]).min(axis=-1)
    inliers = int(np.count_nonzero(residual <= c.inlier))
    if inliers < c.min_inliers or inliers < c.min_inlier_share * n:
        return MatchResult(False, (float(shift[0]), float(shift[1])), inliers=inliers, points=n,
                           reason=f"{inliers} of {n} echoes on the map's obstacles: no match")
    plausible = shifts[score <= score[best] + c.near_best * inliers * c.echo_noise**2]
    spread = np.cov(plausible.T) if len(plausible) > 2 else np.zeros((2, 2))
    # a uniform spread over a grid of coarse cells: add the cell's own variance, and the floor
    covariance = spread + np.eye(2) * (c.coarse_step**2 / 12 + c.floor**2)
    # Along a direction where the plausible shifts reach the edge of the search, the echoes say nothing
    # (a straight wall, a corridor): the match is no wider than the search only because the search stops.
    values, vectors = np.linalg.eigh(covariance)
    for k in range(2):
        extent = float(np.max(np.abs((plausible - shifts[best]) @ vectors[:, k]))) if len(plausible) else 0.0
        if extent >= 0.8 * reach:
            values[k] = 1e4
    covariance = vectors @ np.diag(values) @ vectors.T
    return MatchResult(True, (float(shift[0]), float(shift[1])), covariance, inliers, n)


def _scores(field: ObstacleDistance, echoes: np.ndarray, shifts: np.ndarray, truncation: float) -> np.ndarray:
    """Sum over the echoes of their squared distance to the map's obstacles (truncated), for each shift."""
    x = echoes[None, :, :, 0] + shifts[:, 0, None, None]
    y = echoes[None, :, :, 1] + shifts[:, 1, None, None]
    d = np.minimum(field.at(x, y).min(axis=-1), truncation)
    return np.sum(d * d, axis=1)
