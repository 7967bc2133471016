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

Repeated structure - a row of parked cars, a fence's posts, a line of
trees - fits at more than one place. A match whose echoes fit almost as well
somewhere apart from the best (worse shifts between the two) is refused: the
best of two equal fits is chance, and one Gaussian over both is a lie the
filter would believe - unless it only refines the position where the
estimate already is, the other places clearly farther. So is a match whose echoes on the map could all have
come from one small thing (a post, a bin, a person the map does not have:
it fits any post or corner within reach) and that moves the estimate farther
than a refinement would. And one match is believed only
once another, made from other echoes, agrees with it (:class:`Confirmation`):
two matches that share echoes agree whatever the truth.

Pure: the map's distance field, points and a prior in; a fix or a reason out.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import NamedTuple

import cv2
import numpy as np
from scipy import ndimage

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
    #: a second fit almost as good (within ``near_best``) but apart from the best one - shifts between them fit
    #: worse - farther than this from it: the echoes fit two places, and the match says which of them by chance
    mode_separation: float = 0.6
    #: ... unless the best fit is within this of the estimate and the others at least twice as far: then it
    #: refines the position where the estimate is
    refine_reach: float = 1.0
    #: echoes that one thing this small (a radius, m: a post, a bin, a person, a crate 1.2 m across seen as the
    #: robot passes it, plus the spacing of an arc's points) could all have come from say where that thing is,
    #: not where the robot is: when this share of the inliers could, the match is refused (0.4 m let a 1.24 m
    #: box's echoes through, matched to trees 3.3 m off: forest_park generated-normal-2 seed 3)
    small_thing: float = 0.6
    small_thing_share: float = 0.85
    #: when a search within the prior puts too few echoes on the map, they are looked for this far (m): do they
    #: fit the map clearly, beyond the prior's reach (:func:`fits_elsewhere`)?
    lost_search: float = 8.0
    #: ... and they must put this share of the echoes on the map there: echoes of things the map does not have (a
    #: walker, an unmapped box or wall) fit some mapped face within 8 m by chance, 60-80 % of them (competition_field
    #: generated-hard-5 seed 0, brasilia_block generated-normal-6 seed 0, the estimate 0.1-1 m off); a mapped
    #: fence seen from 5 m off its believed place, 88-93 % (fenced_campus generated-hard-5 seed 3)
    lost_share: float = 0.85


@dataclass(frozen=True)
class MatchResult:
    """A match: the shift (map frame, m) that puts the echoes on the map, and its covariance; or why not."""

    ok: bool
    shift: tuple[float, float] = (0.0, 0.0)
    covariance: np.ndarray | None = None
    inliers: int = 0
    points: int = 0
    reason: str = ""
    #: refused because the echoes fit more than one place (``shift`` is the best of them)
    repeated: bool = False


class ObstacleDistance:
    """How far (m) a map point is from being on the face of an obstacle of the map.

    A signed distance to the obstacles' faces, at the cells' centres (two
    distance transforms, once) and interpolated between them: from outside,
    the distance to the nearest face; from inside, the depth times
    ``inside_weight`` (an echo comes off a face seen from the open, never
    from within a wall: a thick wall's far face must not fit as well as its
    near one). Off the map counts as inside an obstacle, and the map's edge
    is a face: to the planner off the map is impassable, and the simulator
    walls it - the echoes of that wall fitted nothing, and matched to a mapped
    fence 2.6 m in, the passage between them, they put the estimate on the
    fence (competition_field generated-hard-7 seed 0: 3.3 m off, sigma
    0.2 m, crept and blocked there for 200 s).
    """

    #: cells of "off the map" kept round the map, so that the edge is a face and a point just off it is inside
    PAD = 4

    def __init__(self, costmap: CostMap, obstacle: np.ndarray, inside_weight: float = 3.0) -> None:
        self.costmap = costmap
        padded = np.pad(obstacle, self.PAD, constant_values=True)
        outside = cv2.distanceTransform((~padded).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        inside = cv2.distanceTransform(padded.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        # cell centres one cell apart across a face are half a cell from it each
        signed = np.where(padded, -(inside - 0.5), outside - 0.5) * costmap.resolution
        self.cost = np.where(signed >= 0.0, signed, -inside_weight * signed).astype(np.float32)
        self.obstacle = obstacle
        self.height, self.width = obstacle.shape
        self._edge = float(np.max(self.cost))  # farther off the map: as far off a face as anything gets

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The cost field at map points, interpolated bilinearly between the cells' centres."""
        gx, gy = self.costmap.world_to_grid(x, y)
        fx, fy = np.asarray(gx, float) - 0.5 + self.PAD, np.asarray(gy, float) - 0.5 + self.PAD
        i0, j0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
        ax, ay = fx - i0, fy - j0
        rows, columns = self.cost.shape
        inside = (i0 >= 0) & (j0 >= 0) & (i0 + 1 < columns) & (j0 + 1 < rows)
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
    fit = _scores(field, echoes, shifts, c.truncation)
    score = fit + c.prior_weight * c.truncation**2 * np.einsum("ki,ij,kj->k", shifts, inverse, shifts)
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
    on_map = residual <= c.inlier
    if _one_small_thing(echoes[on_map], c.small_thing) >= c.small_thing_share * inliers \
            and math.hypot(*shift) > c.refine_reach:
        # One thing's echoes fit any post or corner within reach: a jump to one is chance. Where the thing
        # is where the estimate already puts a mapped one, the match only refines the position (the default
        # course's trees and posts, passed one at a time: refusing those left 2 matches of 55).
        return MatchResult(False, (float(shift[0]), float(shift[1])), inliers=inliers, points=n,
                           reason="the echoes on the map could all come from one small thing: no match")
    near = score <= score[best] + c.near_best * inliers * c.echo_noise**2
    near, mine, others = _modes(field, echoes[on_map], robot, shifts, near, score, best, c)
    if others:
        # The echoes fit several places. Where the estimate already is one of them, and clearly the nearest,
        # the match refines the position there (the prior already chose among them: a fence post or a
        # parked car on either side, the right one under the GPS); otherwise which one is chance.
        nearest = min(math.hypot(*o) for o in others)
        if math.hypot(*shifts[best]) > c.refine_reach or nearest < 2.0 * math.hypot(*shifts[best]):
            other = min(others, key=lambda o: math.dist(o, shifts[best]))
            return MatchResult(False, (float(shift[0]), float(shift[1])), inliers=inliers, points=n,
                               reason=f"the echoes fit {math.dist(other, shifts[best]):.1f} m away almost as well "
                                      f"(repeated structure): no match", repeated=True)
        near = mine
    # The spread is what the echoes allow round the best shift, not what the prior does: the filter fuses the
    # match with that same prior, and counted twice a corridor's or a fence's match said "along it, to within
    # the prior" - each fix shrank the estimate's sigma along the passage while the wheels' drift went on
    # (competition_field generated-hard-7 seed 0: 4.5 m off along a 2.6 m passage with a sigma of 0.2 m).
    plausible = shifts[_joined(shifts, fit <= fit[best] + c.near_best * inliers * c.echo_noise**2, best,
                               c.coarse_step)]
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


def fits_elsewhere(field: ObstacleDistance, echoes: np.ndarray, prior: np.ndarray, within: MatchResult,
                   config: MatchConfig = MatchConfig(), robot: tuple[float, float] | None = None) -> MatchResult | None:
    """A match of ``echoes`` beyond the prior's reach, where ``within`` (their match within it) put few on the map.

    After a wrong fix the position's sigma is decimetres and the search follows it: the truth metres away is
    out of reach, and "0 of 60 echoes on the map" for half a minute said the estimate explained nothing, to no
    one (parking_plaza generated-hard-1 seed 1, fenced_campus generated-hard-5 seed 3: 5.9 m off with a sigma
    of 0.4 m after a walker's echoes fitted a fence). Then the echoes are looked for ``lost_search`` round the
    estimate, with the checks of :func:`match` (enough of them on the map, not one small thing); the answer is
    a match that puts at least twice as many on the map, and nearly all of them (``lost_share``), outside what
    the prior allows (None when there is none). It may fit more than one place (a fence's posts): the question
    is not where the robot is but whether the estimate explains what it sees, and no shift within the prior's
    reach puts as many echoes on the map (the search within it found none). Echoes of things the map does not
    have (a parked van, a crowd, one post) fit nowhere, or anywhere, and say nothing.
    """
    c = config
    if within.ok or within.points < c.min_inliers or within.inliers >= c.min_inlier_share * within.points:
        return None  # matched, too few echoes, or refused for another reason (they are on the map there)
    wide = c.lost_search / c.search_sigmas
    found = match(field, echoes, np.eye(2) * wide**2, replace(c, max_search=c.lost_search), robot=robot)
    if not (found.ok or found.repeated) or found.inliers < max(2 * within.inliers, c.lost_share * found.points):
        return None
    shift = np.asarray(found.shift)
    try:
        inverse = np.linalg.inv(np.asarray(prior, float) + np.eye(2) * 1e-6)
    except np.linalg.LinAlgError:
        return None
    if float(shift @ inverse @ shift) <= c.search_sigmas**2 or math.hypot(*shift) <= c.min_search:
        return None  # within the prior's reach: the match within it should have found it
    return found


def away_from(echoes: np.ndarray, point: tuple[float, float], clearance: float) -> np.ndarray:
    """Which of ``echoes`` (N x K x 2 arcs) lie wholly farther than ``clearance`` from ``point``.

    For the cone the robot is going to: a thing the map does not have, that the robot ends up beside. Its
    echoes fit a planter 0.9 m behind it as well as anything - and moved the estimate 0.9 m, so the robot
    stopped beside the cone instead of touching it (parking_plaza generated-hard-5).
    """
    return np.hypot(echoes[..., 0] - point[0], echoes[..., 1] - point[1]).min(axis=-1) > clearance


def _one_small_thing(echoes: np.ndarray, radius: float) -> int:
    """How many of ``echoes`` (N x K x 2 arcs) one thing of ``radius`` could have given, at most.

    A post, a bin or a person seen by several sonars as the robot passes gives a fan of arcs that all pass
    by it; matched to the map, they fit whatever post or corner lies within reach as well as the truth
    (parking_plaza generated-hard-5: 20 echoes of one unmapped cylinder, nothing of the map within 4 m, matched
    to a car 6 m away; the estimate jumped there). Each arc point is tried as the thing's place.
    """
    if len(echoes) == 0:
        return 0
    points = echoes.reshape(-1, 2)
    near = np.hypot(points[:, None, 0] - points[None, :, 0], points[:, None, 1] - points[None, :, 1]) <= radius
    return int(near.reshape(len(points), len(echoes), -1).any(axis=2).sum(axis=1).max())


def _joined(shifts: np.ndarray, near: np.ndarray, best: int, step: float) -> np.ndarray:
    """The shifts marked ``near`` that are joined to ``best`` through near ones (on the coarse grid)."""
    cells = np.round((shifts - shifts.min(axis=0)) / step).astype(np.int64)
    grid = np.zeros(tuple(cells.max(axis=0)[::-1] + 1), bool)
    grid[cells[near, 1], cells[near, 0]] = True
    grid[cells[best, 1], cells[best, 0]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3), bool))
    label = labels[cells[:, 1], cells[:, 0]]
    return (near | (np.arange(len(shifts)) == best)) & (label == label[best])


def _modes(field: ObstacleDistance, inliers: np.ndarray, robot: tuple[float, float] | None, shifts: np.ndarray,
           near: np.ndarray, score: np.ndarray, best: int,
           config: MatchConfig) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The fits almost as good as the best that are possible; those joined to the best; the others' bests.

    ``near`` marks the shifts (on the coarse grid) that fit almost as well as the best. A straight wall or a
    corridor gives one connected run of them (the match is long along it: its covariance says so). Two runs
    with worse shifts between them are two places the echoes fit - a row of parked cars one car or one row
    off, a fence one post off - and a Gaussian summary of the two is a lie: the filter would take it as one
    position with a tight spread. A run that puts most of the echoes behind the map's obstacles, seen from
    where it puts the robot, is no place at all (the far face of a hedge or a planter fits the echoes as well
    as the near one, but no sonar sees through it): it is dropped. A run whose best is within
    ``mode_separation`` of the best one counts as part of it.
    """
    cells = np.round((shifts - shifts.min(axis=0)) / config.coarse_step).astype(np.int64)
    grid = np.zeros(tuple(cells.max(axis=0)[::-1] + 1), bool)
    grid[cells[near, 1], cells[near, 0]] = True
    labels, count = ndimage.label(grid, structure=np.ones((3, 3), bool))
    label = labels[cells[:, 1], cells[:, 0]]
    near, mine = near.copy(), near & (label == label[best])
    others: list[np.ndarray] = []
    if count < 2:
        return near, mine, others
    rest = np.flatnonzero(near & (label != label[best]))
    for run in np.unique(label[rest]):
        members = rest[label[rest] == run]
        k = members[np.argmin(score[members])]
        if robot is not None and _seen_share(field, robot, inliers, shifts[k]) < 0.2:
            near[members] = False
        elif math.dist(shifts[k], shifts[best]) > config.mode_separation:
            others.append(shifts[k])
        else:
            mine[members] = True
    return near, mine, others


def _seen_share(field: ObstacleDistance, robot: tuple[float, float], echoes: np.ndarray, shift: np.ndarray,
                step: float = 0.1, margin: float = 0.3) -> float:
    """The share of ``echoes`` (arcs) a sonar could see from the robot, both shifted: none behind an obstacle.

    Each arc's middle point is looked at along a straight line from the robot, up to ``margin`` short of it
    (the sonars sit on the hull, the echo on a face).
    """
    if len(echoes) == 0:
        return 1.0
    ox, oy = robot[0] + shift[0], robot[1] + shift[1]
    tx, ty = echoes[:, echoes.shape[1] // 2, 0] + shift[0], echoes[:, echoes.shape[1] // 2, 1] + shift[1]
    length = np.hypot(tx - ox, ty - oy)
    fractions = np.arange(0.0, 1.0, step / max(float(length.max()), step))
    reach = np.clip((length - margin) / np.maximum(length, 1e-9), 0.0, 1.0)
    f = fractions[None, :] * reach[:, None]
    px, py = ox + f * (tx - ox)[:, None], oy + f * (ty - oy)[:, None]
    return float(np.mean(~field.blocked(px, py).any(axis=1)))


def _scores(field: ObstacleDistance, echoes: np.ndarray, shifts: np.ndarray, truncation: float) -> np.ndarray:
    """Sum over the echoes of their squared distance to the map's obstacles (truncated), for each shift."""
    x = echoes[None, :, :, 0] + shifts[:, 0, None, None]
    y = echoes[None, :, :, 1] + shifts[:, 1, None, None]
    d = np.minimum(field.at(x, y).min(axis=-1), truncation)
    return np.sum(d * d, axis=1)


@dataclass(frozen=True)
class Candidate:
    """A match waiting to be believed: the robot's position it gave, and what it was made from."""

    #: the position the match gave (the estimate's frame), and the wheel odometry's position then (its own frame)
    position: tuple[float, float]
    odometry: tuple[float, float]
    #: stamps (s) of the oldest and the newest echo it matched
    oldest: float
    newest: float
    #: the match's covariance (2 x 2, the estimate's frame); None: it pins the position both ways
    covariance: np.ndarray | None = None


class Verdict(NamedTuple):
    """What :meth:`Confirmation.offer` made of a match."""

    confirmed: bool
    reason: str = ""
    #: what is confirmed of the match (2 x 2, the estimate's frame): its own covariance, but as wide as the
    #: confirming match's along a direction that one does not pin; None when not confirmed
    covariance: np.ndarray | None = None


class Confirmation:
    """A match is believed once an earlier one, made from none of its echoes, agrees with it.

    Two matches 1 s apart on a 2 s window share half their echoes: while the
    robot stands or turns in place they agree whatever the truth (parking_plaza
    generated-hard-5: two such matches put the robot a row of cars off, 4.8 m,
    and it searched for a gap where there was none until the time ran out). A
    fence one post off, a row of trees one tree off, fit once; the right place
    fits again - from other echoes. The earlier match is carried to now by the
    wheel odometry (``turn``: the estimate's heading minus the odometry's) and
    must be within ``agreement`` of the new one. Matches older than ``keep``
    seconds are forgotten (the odometry's drift grows; the world has moved on).
    A refused match is no evidence either way: it forgets nothing.

    An earlier match confirms only what it pins itself. Along a wall or a
    corridor it says nothing of how far along the robot is (its sigma there
    is the search's): it can neither disagree there nor vouch for a later
    match that claims to know. What is confirmed of the later one is its
    covariance widened to the earlier one's along such a direction; when that
    leaves nothing pinned (two walls at a right angle), nothing is confirmed
    (parking_plaza generated-hard-1 seed 1: a kerb matched for 30 s, across
    it only, then 18 echoes at its end fitted 5.6 m short of the truth along
    it - "confirmed" by the kerb's matches, the estimate stayed 5.6 m off
    with a sigma of 0.4 m, and the run timed out).
    """

    def __init__(self, agreement: float, keep: float) -> None:
        self.agreement = agreement
        self.keep = keep
        self._kept: deque[Candidate] = deque()

    def offer(self, match: Candidate, turn: float) -> Verdict:
        """Whether ``match`` is confirmed (and if not, why, and if so, how well); it is kept to confirm later
        ones."""
        while self._kept and self._kept[0].newest < match.newest - self.keep:
            self._kept.popleft()
        earlier = [c for c in self._kept if c.newest < match.oldest]
        self._kept.append(match)
        if not earlier:
            return Verdict(False, "waiting for a match from other echoes to agree")
        before = earlier[-1]
        dx, dy = match.odometry[0] - before.odometry[0], match.odometry[1] - before.odometry[1]
        c, s = math.cos(turn), math.sin(turn)
        expected = (before.position[0] + c * dx - s * dy, before.position[1] + s * dx + c * dy)
        theirs = _covariance(before)  # in the estimate's frame, as its position
        values, vectors = np.linalg.eigh(theirs)
        pinned = values <= self.agreement**2
        offset = vectors.T @ (np.asarray(match.position) - np.asarray(expected))
        off = float(np.linalg.norm(offset[pinned]))
        if off > self.agreement:
            return Verdict(False, f"the match disagrees with the one from the echoes before by {off:.1f} m")
        own, axes = np.linalg.eigh(_covariance(match))
        widened = 0
        for k in range(2):
            along = float(axes[:, k] @ theirs @ axes[:, k])
            if along > self.agreement**2 and along > own[k]:
                own[k], widened = along, widened + 1
        if widened and own.min() > self.agreement**2:
            return Verdict(False, "the match before pins nothing this one does: no confirmation")
        return Verdict(True, "", axes @ np.diag(own) @ axes.T)


def _covariance(match: Candidate) -> np.ndarray:
    return np.zeros((2, 2)) if match.covariance is None else np.asarray(match.covariance, float)
