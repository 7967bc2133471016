"""The C-space: inflation by a distance transform, unknown and intermediate cells, exact segment checks."""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from .plannertools import cspace_of, grid_map

from robomagellan.functional.planner.cspace import ConfigurationSpace, CSpaceError, InflationSettings


def test_one_obstacle_cell_grows_into_a_disc_of_the_radius_plus_half_a_cell():
    cost = np.zeros((21, 21), np.int8)
    cost[10, 10] = 100
    cs = cspace_of(cost, resolution=0.1, robot_radius=0.3)
    # Blocked: centre-to-centre distance < 0.3 m + half a cell = 3.5 cells. Count by hand:
    # offsets (dx, dy) with dx^2 + dy^2 < 12.25: |dx|,|dy| <= 3 except the four (3, 3)-like corners
    # (18 > 12.25) and the eight (2, 3)/(3, 2) ones (13 > 12.25): 49 - 4 - 8 = 37 cells.
    assert int(cs.blocked.sum()) == 37
    assert cs.blocked[10, 13] and not cs.blocked[10, 14]  # 3 cells away blocked, 4 free
    assert cs.blocked[12, 12] and not cs.blocked[13, 12]  # (2, 2): 2.83; (2, 3): 3.61
    assert cs.obstacle.sum() == 1


def test_clearance_is_the_distance_to_the_nearest_blocked_cell_or_the_edge():
    cost = np.zeros((11, 41), np.int8)
    cost[:, 0] = 100
    cs = cspace_of(cost, resolution=0.5, robot_radius=0.0)
    # column 0 blocked (inflation 0 + half a cell keeps only the obstacle itself)
    assert cs.blocked[:, 0].all() and not cs.blocked[:, 1:].any()
    # cell (column 20, row 5): 20 cells from column 0, 21 from the right edge, 6 from the bottom edge
    assert cs.clearance[5, 20] == pytest.approx(6 * 0.5)
    assert cs.clearance[5, 3] == pytest.approx(3 * 0.5)
    assert cs.clearance[5, 0] == 0.0


def test_unknown_cells_are_obstacles_unless_configured_free():
    cost = np.zeros((20, 20), np.int8)
    cost[5:8, 5:8] = -1
    assert cspace_of(cost, robot_radius=0.0).blocked[6, 6]
    assert not cspace_of(cost, robot_radius=0.0, unknown_is_free=True).blocked.any()


def test_intermediate_cells_are_traversable_at_a_price_and_lethal_threshold_is_configurable():
    cost = np.zeros((20, 20), np.int8)
    cost[:, 10] = 50
    cs = cspace_of(cost, robot_radius=0.0, cost_weight=2.0)
    assert not cs.blocked.any()
    assert cs.penalty is not None and cs.penalty[0, 10] == pytest.approx(1 + 2.0 * 0.5)
    straight = cs.grid_segment_cost(0.5, 5.5, 19.5, 5.5)  # crosses one costly cell of 19 cells
    assert straight == pytest.approx(19 + 2.0 * 0.5 * 1, rel=0.06)
    assert cspace_of(cost, robot_radius=0.0, lethal_cost=50).blocked[:, 10].all()
    assert cspace_of(cost, robot_radius=0.0, cost_weight=0.0).penalty is None


def test_free_regions_separate_what_no_route_can_join():
    cost = np.zeros((30, 30), np.int8)
    cost[:, 14:16] = 100
    cs = cspace_of(cost, robot_radius=0.0)
    assert cs.component_count == 2
    assert cs.region_of(1.0, 1.0) != cs.region_of(5.0, 1.0)


def test_nearest_free_cell_within_a_tolerance():
    cost = np.zeros((50, 50), np.int8)
    cost[20:30, 20:30] = 100
    cs = cspace_of(cost, robot_radius=0.0)
    # (5.0, 5.0) m is grid point (25, 25), the corner between four obstacle cells; the nearest free
    # cell centres are half a cell sideways and 5.5 cells out: sqrt(0.5^2 + 5.5^2) cells = 1.1045 m
    moved = cs.nearest_free(5.0, 5.0, 2.0)
    assert moved is not None and math.hypot(moved[0] - 5.0, moved[1] - 5.0) == pytest.approx(1.1045, abs=1e-3)
    assert cs.is_free(*moved)
    assert cs.nearest_free(5.0, 5.0, 0.5) is None
    assert cs.nearest_free(1.0, 1.0, 0.0) == (1.0, 1.0)


@pytest.mark.parametrize("bad", [dict(robot_radius=-1.0), dict(margin=float("nan")), dict(lethal_cost=0)])
def test_bad_inflation_settings_are_refused(bad):
    with pytest.raises(CSpaceError):
        InflationSettings(**bad)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 12))
def test_segment_check_agrees_with_dense_sampling(seed, n):
    """The sphere-tracing check never calls a segment free that dense sampling finds blocked."""
    rng = np.random.default_rng(seed)
    cost = np.zeros((80, 80), np.int8)
    for _ in range(n):
        x, y = rng.integers(0, 80, 2)
        w, h = rng.integers(1, 12, 2)
        cost[y:y + h, x:x + w] = 100
    cs = cspace_of(cost, robot_radius=float(rng.uniform(0, 1.0)))
    for _ in range(40):
        x0, y0, x1, y1 = rng.uniform(0, 80, 4)
        length = math.hypot(x1 - x0, y1 - y0)
        t = np.linspace(0, 1, max(int(length * 20), 2))
        i = np.floor(x0 + t * (x1 - x0)).astype(int)
        j = np.floor(y0 + t * (y1 - y0)).astype(int)
        dense_free = bool(cs.free[j, i].all())
        free = cs.grid_segment_free(x0, y0, x1, y1)
        if free:
            assert dense_free
        reach = cs.trace(x0, y0, x1, y1)
        # Everything before the first blocked point is free.
        upto = t * length < reach - 1e-6
        assert cs.free[j[upto], i[upto]].all()
        if not dense_free:
            assert not free


def _two_cells(*cells: tuple[int, int]):
    """A 12 x 12 grid of 1 m cells, free but for ``cells`` (column, row), not inflated."""
    cost = np.zeros((12, 12), np.int8)
    for i, j in cells:
        cost[j, i] = 100
    cs = cspace_of(cost, resolution=1.0, robot_radius=0.0, margin=0.0)
    assert [tuple(c) for c in np.argwhere(cs.blocked)[:, ::-1]] == sorted(cells, key=lambda c: (c[1], c[0]))
    return cs


@pytest.mark.parametrize("corner", [(6.0, 6.0), (6.0 + 1e-12, 6.0 - 1e-12)])
def test_a_segment_through_the_corner_between_two_blocked_cells_is_not_free(corner):
    """docs/planner.md: through a cell's corner both cells beside it must be free - no slipping between two
    blocked cells touching at a corner (here (5, 5) and (6, 6), the segment crossing from (5, 6) to (6, 5))."""
    cs = _two_cells((5, 5), (6, 6))
    cx, cy = corner
    x0, y0, x1, y1 = cx - 0.5, cy + 0.5, cx + 0.5, cy - 0.5  # free cell (5, 6) to free cell (6, 5)
    assert cs.grid_point_free(x0, y0) and cs.grid_point_free(x1, y1)
    assert not cs.grid_segment_free(x0, y0, x1, y1) and not cs.grid_segment_free(x1, y1, x0, y0)
    assert cs.grid_segment_free(x0, y0, x0 + 0.4, y0 - 0.4)  # stopping short of the corner is free


@pytest.mark.parametrize("blocked", [(6, 6), (5, 5)], ids=["above-right", "below-left"])
def test_through_a_corner_one_blocked_cell_beside_it_is_enough_to_stop_the_segment(blocked):
    """docs/planner.md: *both* cells beside the corner must be free - one blocked cell, on either side, and
    either way along the segment, stops it at the corner (the trace says how far it got: to the corner)."""
    cs = _two_cells(blocked)
    x0, y0, x1, y1 = 5.5, 6.5, 6.5, 5.5  # free cell (5, 6) to free cell (6, 5) through the corner (6, 6)
    assert not cs.grid_segment_free(x0, y0, x1, y1) and not cs.grid_segment_free(x1, y1, x0, y0)
    assert cs.trace(x0, y0, x1, y1) == pytest.approx(math.sqrt(0.5), abs=1e-6)
    assert cs.trace(x1, y1, x0, y0) == pytest.approx(math.sqrt(0.5), abs=1e-6)
    free = _two_cells((9, 9))
    assert free.grid_segment_free(x0, y0, x1, y1) and free.trace(x0, y0, x1, y1) == pytest.approx(math.sqrt(2))
    # a segment of one cell exactly: traced whole when free, not free when it ends in the blocked cell
    assert free.trace(2.5, 2.5, 3.5, 2.5) == 1.0 and free.grid_segment_free(2.5, 2.5, 3.5, 2.5)
    assert not _two_cells((6, 6)).grid_segment_free(5.5, 6.5, 6.5, 6.5)


@pytest.mark.parametrize("point", [(-5.0, 2.5), (2.5, -5.0), (500.0, 2.5), (2.5, 500.0), (-0.5, -0.5)])
def test_a_point_off_the_map_is_never_free_and_a_trace_from_it_goes_nowhere(point):
    cs = _two_cells((6, 6))
    assert not cs.grid_point_free(*point)
    assert cs.trace(*point, 2.5, 2.5) == 0.0 and not cs.grid_segment_free(*point, 2.5, 2.5)
    assert not cs.grid_segment_free(*point, *point)  # of no length: the point itself


def test_a_segment_ending_on_the_edge_of_a_blocked_cell_ends_in_it():
    """docs/planner.md: a point on a cell's edge belongs to the cell above or right of it, as floor says."""
    cs = _two_cells((6, 5))
    assert not cs.grid_segment_free(2.5, 5.5, 6.0, 5.5)  # ends on the blocked cell's left edge: in it
    assert cs.grid_segment_free(2.5, 5.5, 6.0 - 1e-9, 5.5)
    assert not cs.grid_segment_free(6.5, 1.5, 6.5, 5.0)  # ends on its bottom edge: in it
    assert cs.grid_segment_free(6.5, 1.5, 6.5, 5.0 - 1e-9)
    assert cs.grid_segment_free(10.5, 5.5, 7.0, 5.5)  # its right edge belongs to the free cell (7, 5)
    assert cs.grid_segment_free(6.5, 9.5, 6.5, 6.0)  # its top edge belongs to the free cell (6, 6)
    # ending exactly on a corner, arriving diagonally: the cells beside that corner are not crossed
    beside = _two_cells((8, 8))
    assert beside.grid_segment_free(10.0, 10.0, 9.0, 8.0) and beside.grid_segment_free(10.5, 9.5, 9.0, 8.0)


def test_temporary_obstacles_are_inflated_like_the_maps_own_and_leave_the_base_alone():
    cost = np.zeros((100, 100), np.int8)
    cost[:, 0:10] = 100
    base = cspace_of(cost, resolution=0.1, robot_radius=0.3)
    before = base.blocked.copy()
    extra = np.zeros(cost.shape, bool)
    extra[50, 50] = True
    more = base.with_obstacles(extra)
    # One obstacle cell grows into a disc of 0.3 m + half a cell: 37 cells (as in the first test here).
    assert int((more.blocked & ~base.blocked).sum()) == 37 and more.blocked[50, 53] and not more.blocked[50, 54]
    assert np.array_equal(base.blocked, before)
    twice = more.with_obstacles(np.roll(extra, 20, axis=1))  # obstacles add up
    assert twice.blocked[50, 50] and twice.blocked[50, 70]
    assert base.with_obstacles(np.zeros(cost.shape, bool)) is base
    assert more.component_count == base.component_count


def test_through_a_corner_free_cells_beside_it_let_the_segment_pass_even_next_to_an_obstacle():
    """The corner rule looks at whether the two cells beside the corner are blocked, not at how near they are
    to an obstacle: here (6, 5), beside the corner (6, 6), is free though the blocked (7, 5) touches it, and
    the segment from (5, 5) to (6, 6) is free. And a diagonal segment that leaves a cell through its top edge
    (no corner) is not stopped by a blocked cell to the right of that cell."""
    cs = _two_cells((7, 5))
    assert cs.grid_segment_free(5.5, 5.5, 6.5, 6.5) and cs.grid_segment_free(6.5, 6.5, 5.5, 5.5)
    assert cs.trace(5.5, 5.5, 6.5, 6.5) == math.sqrt(2.0)
    beside = _two_cells((8, 5))
    assert beside.grid_segment_free(7.2, 5.2, 7.6, 6.5)  # (7, 5) up into (7, 6), (8, 5) blocked on the right
    assert beside.grid_segment_free(7.6, 6.5, 7.2, 5.2)


def test_a_trace_is_the_segments_length_when_free_and_no_more():
    """trace says how far the segment stays free, at most its length: a segment stopping short of a corner
    beside a blocked cell is traced whole (not up to the corner beyond its end), a point is traced 0."""
    cs = _two_cells((6, 6))
    assert cs.trace(5.5, 6.5, 5.9, 6.1) == pytest.approx(math.hypot(0.4, 0.4), rel=1e-12)  # towards the corner (6, 6), short of it
    assert cs.trace(5.9, 6.1, 5.5, 6.5) == pytest.approx(math.hypot(0.4, 0.4), rel=1e-12)
    assert cs.trace(2.5, 2.5, 2.5, 2.5) == 0.0


def test_the_maps_outermost_cells_are_free_and_just_beyond_them_nothing_is_or_fails():
    """Every cell of the map, the outermost rows and columns included, is as free as the map says; a point
    beyond them, up to the padding's far side and past it, is not free, and saying so is no error."""
    cs = _two_cells((6, 6))  # 12 x 12
    for x, y in ((0.0, 0.0), (11.99, 0.0), (0.0, 11.99), (11.99, 11.99), (5.5, 11.5), (11.5, 5.5)):
        assert cs.grid_point_free(x, y), (x, y)
    assert cs.grid_segment_free(0.5, 11.5, 11.5, 11.5) and cs.grid_segment_free(11.5, 0.5, 11.5, 11.5)
    for x, y in ((12.0, 11.5), (13.0, 11.5), (12.0, 12.0), (13.0, 13.0), (11.5, 12.0), (11.5, 13.0),
                 (-1.0, 5.5), (5.5, -1.0), (13.5, 13.5), (11.5, 13.999), (13.0, 12.5)):
        assert not cs.grid_point_free(x, y), (x, y)
        assert cs.trace(x, y, 5.5, 5.5) == 0.0, (x, y)


def _cells_crossed(x0: Fraction, y0: Fraction, x1: Fraction, y1: Fraction) -> set[tuple[int, int]]:
    """Exactly (rational arithmetic), the cells docs/planner.md says a segment crosses: each cell it passes
    through (a point on an edge belongs to the cell above or right of it, as floor says), its end's cell, and
    through a corner the two cells beside it."""
    dx, dy = x1 - x0, y1 - y0
    ts = {Fraction(0), Fraction(1)}
    for start, delta in ((x0, dx), (y0, dy)):
        if delta:
            lo, hi = sorted((start, start + delta))
            ts |= {(k - start) / delta for k in range(math.ceil(lo), math.floor(hi) + 1)}
    ts = sorted(t for t in ts if 0 <= t <= 1)

    def at(t: Fraction) -> tuple[Fraction, Fraction]:
        return x0 + t * dx, y0 + t * dy

    cells = {tuple(math.floor(v) for v in at(t)) for t in ts}  # the cells of the crossings and the ends
    cells |= {tuple(math.floor(v) for v in at((a + b) / 2)) for a, b in itertools.pairwise(ts)}  # between crossings
    hair = Fraction(1, 10**9)
    for t in ts[:-1]:  # the start too: leaving a corner it starts on is passing through it
        x, y = at(t)
        if x.denominator == 1 and y.denominator == 1 and dx and dy:  # through a corner: the two cells beside it
            before = tuple(math.floor(v) for v in at(t - hair if t else t))
            after = tuple(math.floor(v) for v in at(t + hair))
            cells |= {(after[0], before[1]), (before[0], after[1])}
    return cells


@pytest.mark.parametrize("seed", range(3))
def test_the_segment_check_is_free_exactly_when_every_cell_it_crosses_is_free(seed):
    """Against the cells worked out exactly (``_cells_crossed``), for segments between cell corners, centres
    and edge midpoints - where the float walk has to decide on boundaries - on random maps. (A segment
    arriving diagonally exactly at a corner with a blocked cell beside it was traced a rounding error short of
    its length and refused.)"""
    rng = np.random.default_rng(seed)
    n = 20
    cost = np.zeros((n, n), np.int8)
    cost[rng.random((n, n)) < 0.2] = 100
    cs = cspace_of(cost, resolution=1.0, robot_radius=0.0, margin=0.0)
    for _ in range(600):
        p = [Fraction(int(v), 2) for v in rng.integers(0, 2 * n, 4)]
        if p[:2] == p[2:]:
            continue
        want = all(0 <= i < n and 0 <= j < n and not cs.blocked[j, i] for i, j in _cells_crossed(*p))
        assert cs.grid_segment_free(*map(float, p)) == want, p


def test_a_segment_in_map_metres_is_checked_on_the_cells_it_crosses_wherever_the_map_is_placed():
    """segment_free takes map-frame metres: through the map's origin and rotation to cells. A 12 x 12 map of
    0.5 m cells, blocked at (6, 2), placed at (100, 50) and turned a quarter left: its columns run north."""
    cost = np.zeros((12, 12), np.int8)
    cost[2, 6] = 100  # row 2, column 6
    cs = ConfigurationSpace(grid_map(cost, 0.5, (100.0, 50.0, math.pi / 2)),
                            InflationSettings(robot_radius=0.0, margin=0.0))
    # cell (i, j)'s centre: 0.5 (i + 0.5) north and 0.5 (j + 0.5) west of the origin (not inflated)

    def centre(i, j):
        return 100.0 - 0.5 * (j + 0.5), 50.0 + 0.5 * (i + 0.5)
    assert not cs.segment_free(*centre(6, 0), *centre(6, 5))  # along column 6, through the blocked cell
    assert cs.segment_free(*centre(5, 0), *centre(5, 5)) and cs.segment_free(*centre(7, 0), *centre(7, 5))
    assert not cs.segment_free(*centre(0, 2), *centre(11, 2))  # along row 2
    assert cs.segment_free(*centre(0, 3), *centre(11, 3))
    assert not cs.segment_free(*centre(6, 2), *centre(6, 2))  # a point in it
    assert not cs.segment_free(100.5, 50.5, 99.0, 51.0)  # starting off the map (east of it)
