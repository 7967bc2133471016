"""Path smoothing: shortcutting, then edge smoothing (thesis §2.5.2), for routes in grid units.

Path shortcutting drops the vertices a straight free segment can skip; edge
smoothing splits every edge into ``parts`` and shortcuts between the split
points, rounding each corner toward the shortest route of the same homotopy
class. Edge smoothing stalls where a long edge meets a corner that sits
close to the obstacle it turns round: the split points nearest the corner
are a quarter of the edge away, and every chord between them is blocked. So
a last stage *tightens* each corner instead: it cuts the corner at the
largest distance from it that keeps the cut free (a bisection), which pulls
the route onto the obstacle's corner in a few rounds. Both the planner's
routes and the roadmap's guides go through here.

On a map with intermediate costs, a shortcut is taken only when it costs no
more than the stretch of route it replaces: the smoothing never trades a
detour for a path through costly (let alone blocked) cells.
"""

from __future__ import annotations

import math

from .cspace import ConfigurationSpace

#: bisection steps of a corner cut: its distance from the corner to 1/256 of the shorter edge
_CUT_STEPS = 8


def shortcut_path(cs: ConfigurationSpace, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """From each kept vertex, jump to the farthest later vertex in a free line (that costs no more).

    Galloping - 1, 2, 4, ... vertices ahead while the shortcut holds, then
    bisecting - finds it in O(log n) segment checks instead of trying every
    later vertex, and the last vertex is tried first (a free line to the end
    is common). Visibility along a route is not always monotone, so this may
    keep a vertex that a farther shortcut could skip; the edge-smoothing
    rounds take care of that.
    """
    n = len(points)
    if n <= 2:
        return list(points)
    free = cs.grid_segment_free
    weighted = cs.penalty is not None
    along = [0.0]
    if weighted:
        for k in range(n - 1):
            along.append(along[-1] + cs.grid_segment_cost(*points[k], *points[k + 1]))

    def holds(i: int, j: int) -> bool:
        xi, yi = points[i]
        if not free(xi, yi, *points[j]):
            return False
        return not weighted or cs.grid_segment_cost(xi, yi, *points[j]) <= along[j] - along[i] + 1e-9

    out = [points[0]]
    i = 0
    while i < n - 1:
        if holds(i, n - 1):
            out.append(points[n - 1])
            break
        good, step = i + 1, 1
        while good + step < n - 1 and holds(i, good + step):
            good += step
            step *= 2
        bad = min(good + step, n - 1)  # fails (or is the end, which failed)
        while bad - good > 1:
            mid = (good + bad) // 2
            if holds(i, mid):
                good = mid
            else:
                bad = mid
        out.append(points[good])
        i = good
    return out


def smooth_path(cs: ConfigurationSpace, points: list[tuple[float, float]], parts: int = 4,
                rounds: int = 6, tighten: int = 6) -> list[tuple[float, float]]:
    """Path shortcutting, rounds of edge smoothing, then rounds of corner tightening (grid units).

    Each edge-smoothing round splits every edge into ``parts`` and
    shortcuts between the split points; each tightening round cuts every
    corner as close to the obstacle as it stays free, then shortcuts. Each
    stage stops after its rounds or once a round gains less than 0.1 %.
    """
    path = shortcut_path(cs, points)
    cost = route_cost(cs, path)

    def split(route: list[tuple[float, float]]) -> list[tuple[float, float]]:
        dense = [route[0]]
        for (x0, y0), end in zip(route, route[1:]):
            x1, y1 = end
            for k in range(1, parts):
                t = k / parts
                dense.append((x0 + (x1 - x0) * t, y0 + (y1 - y0) * t))
            dense.append(end)  # the vertex itself, not a rounded copy: the route's ends stay exact
        return dense

    for stage, count in ((split, rounds), (lambda route: _cut_corners(cs, route), tighten)):
        for _ in range(count):
            if len(path) <= 2:
                return path
            candidate = shortcut_path(cs, stage(path))
            new_cost = route_cost(cs, candidate)
            if new_cost >= cost:
                break
            gained = cost - new_cost
            path, cost = candidate, new_cost
            if gained < 1e-3 * cost:
                break
    return path


def _cut_corners(cs: ConfigurationSpace, path: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Each corner V between A and B replaced by P on VA and Q on VB, as far from V as PQ stays free.

    AP and QB lie on the route's own edges, so the route stays valid; a
    bisection on the distance |VP| = |VQ| finds the cut in a few checks.
    On a costed map a cut must cost no more than the corner it replaces.
    """
    free = cs.grid_segment_free
    weighted = cs.penalty is not None
    out = [path[0]]
    for k in range(1, len(path) - 1):
        (ax, ay), (vx, vy), (bx, by) = out[-1], path[k], path[k + 1]
        da, db = math.hypot(ax - vx, ay - vy), math.hypot(bx - vx, by - vy)
        if da == 0.0 or db == 0.0:
            out.append((vx, vy))
            continue
        ua, ub = ((ax - vx) / da, (ay - vy) / da), ((bx - vx) / db, (by - vy) / db)

        def cut(d: float) -> tuple[tuple[float, float], tuple[float, float]] | None:
            p = (vx + ua[0] * d, vy + ua[1] * d)
            q = (vx + ub[0] * d, vy + ub[1] * d)
            if not free(*p, *q):
                return None
            if weighted and cs.grid_segment_cost(*p, *q) > (cs.grid_segment_cost(*p, vx, vy)
                                                            + cs.grid_segment_cost(vx, vy, *q) + 1e-9):
                return None
            return p, q

        lo, hi = 0.0, min(da, db)
        best = cut(hi)
        if best is None:
            for _ in range(_CUT_STEPS):
                mid = 0.5 * (lo + hi)
                found = cut(mid)
                if found is None:
                    hi = mid
                else:
                    lo, best = mid, found
        if best is None or lo < 1e-3 and hi < min(da, db):
            out.append((vx, vy))
        else:
            out.extend(best)
    out.append(path[-1])
    return out


def route_cost(cs: ConfigurationSpace, points: list[tuple[float, float]]) -> float:
    """A route's cost (grid units): its length, weighted by intermediate cell costs if the map has them."""
    if cs.penalty is None:
        return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:]))
    return sum(cs.grid_segment_cost(*a, *b) for a, b in zip(points, points[1:]))
