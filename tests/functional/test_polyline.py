"""Route geometry: projection, arc length, interpolation."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robomagellan.functional.polyline import LOOP_SEGMENTS, Polyline


def test_projection_on_an_l_shaped_route():
    route = Polyline([(0, 0), (10, 0), (10, 10)])
    assert route.length == pytest.approx(20.0)
    p = route.project(4.0, 1.5)
    assert p.along == pytest.approx(4.0) and p.cross_track == pytest.approx(1.5) and p.segment == 0
    p = route.project(11.0, 6.0)  # right of the northbound leg
    assert p.along == pytest.approx(16.0) and p.cross_track == pytest.approx(-1.0) and p.segment == 1
    assert p.heading == pytest.approx(math.pi / 2)
    assert route.point_at(15.0) == pytest.approx((10.0, 5.0))
    assert route.point_at(-3.0) == (0.0, 0.0) and route.point_at(99.0) == (10.0, 10.0)
    assert route.max_turn_within(5.0, 6.0) == pytest.approx(math.pi / 2)
    assert route.max_turn_within(11.0, 6.0) == 0.0


def test_restricted_search_does_not_shortcut_a_route_that_doubles_back():
    route = Polyline([(0, 0), (10, 0), (10, 1), (0, 1)])
    assert route.project(2.0, 0.8).segment == 2  # nearest overall: the return leg
    assert route.project(2.0, 0.8, 0, 0).segment == 0  # searching only the first leg


def test_repeated_points_are_dropped_and_a_single_point_is_a_route():
    route = Polyline([(1, 1), (1, 1), (4, 5)])
    assert len(route.points) == 2 and route.length == pytest.approx(5.0)
    dot = Polyline([(2, 2)])
    assert dot.length == 0.0 and dot.distance_to(5, 6) == pytest.approx(5.0)


def test_bad_points_are_refused():
    with pytest.raises(ValueError, match="at least one point"):
        Polyline(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="finite"):
        Polyline([(0, 0), (math.nan, 1)])


coords = st.floats(-50, 50, allow_nan=False)


@given(st.lists(st.tuples(coords, coords), min_size=2, max_size=8), coords, coords)
def test_projection_is_the_nearest_point_of_the_polyline(points, x, y):
    route = Polyline(points)
    p = route.project(x, y)
    # Brute force: dense samples along the route are never nearer than the projection.
    samples = np.array([route.point_at(s) for s in np.linspace(0, route.length, 400)])
    brute = float(np.min(np.hypot(samples[:, 0] - x, samples[:, 1] - y)))
    assert abs(p.cross_track) <= brute + 1e-6
    assert route.point_at(p.along) == pytest.approx(p.foot, abs=1e-6)
    assert math.hypot(p.foot[0] - x, p.foot[1] - y) == pytest.approx(abs(p.cross_track), abs=1e-9)


@given(st.lists(st.tuples(coords, coords), min_size=1, max_size=12), coords, coords,
       st.integers(-2, 14), st.one_of(st.none(), st.integers(-2, 14)))
def test_the_plain_float_projection_gives_the_vectorized_ones_bits(points, x, y, first, last):
    route = Polyline(points)
    fast = route.project(x, y, first, last)
    if route.segment_count == 0:
        assert fast.segment == 0 and fast.cross_track == pytest.approx(math.dist((x, y), route.points[0]))
        return
    n = route.segment_count
    lo = max(0, min(first, n - 1))
    hi = n if last is None else max(lo + 1, min(last + 1, n))
    assert fast == route.project_vectorized(x, y, lo, hi)


def test_a_long_search_goes_through_numpy_and_agrees_with_the_loop():
    rng = np.random.default_rng(3)
    route = Polyline(np.cumsum(rng.normal(size=(4 * LOOP_SEGMENTS, 2)), axis=0))
    for x, y in rng.uniform(-20, 20, size=(200, 2)):
        whole = route.project(x, y)  # more than LOOP_SEGMENTS: vectorized
        assert whole == route.project_vectorized(x, y, 0, route.segment_count)
        # the winner's neighbourhood, small enough for the loop, finds the same point
        lo = max(0, whole.segment - LOOP_SEGMENTS // 2)
        near = route.project(x, y, lo, lo + LOOP_SEGMENTS - 1)
        assert near.segment == whole.segment and near.along == whole.along and near.foot == whole.foot


@given(st.lists(st.tuples(coords, coords), min_size=1, max_size=10), st.floats(-20, 200), st.floats(-5, 100))
def test_lookups_by_arc_length_match_their_definitions(points, start, distance):
    route = Polyline(points)
    # max_turn_within: the largest turn at a vertex within [start, start + distance]
    seg = np.diff(route.points, axis=0)
    turns = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(seg[:, 1], seg[:, 0])))))
    inside = (route.cumulative[1:-1] >= start) & (route.cumulative[1:-1] <= start + distance)
    assert route.max_turn_within(start, distance) == (float(turns[inside].max()) if inside.any() else 0.0)
    # segment_at and point_at: the segment whose span holds the arc length, and the point along it
    if route.segment_count:
        i = max(0, min(int(np.searchsorted(route.cumulative, start, side="right")) - 1, route.segment_count - 1))
        assert route.segment_at(start) == i
        if 0.0 < start < route.length:
            t = (start - route.cumulative[i]) / np.hypot(*seg[i])
            assert route.point_at(start) == tuple(float(v) for v in route.points[i] + t * seg[i])
