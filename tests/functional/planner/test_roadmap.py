"""The skeleton roadmap: connected like the free space, guides that are free, short and in the right class."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import connected_components

from robomagellan.functional.planner.reference import ReferenceGraph
from robomagellan.functional.planner.roadmap import Roadmap, RoadmapSettings
from robomagellan.functional.planner.rrt import PlannerSettings, RoutePlanner

from .plannertools import cspace_of, route_is_free
from .test_rrt import free_point, random_obstacles


def grid_route_is_free(cs, points) -> bool:
    arr = np.array(points, float)
    x, y = cs.to_map(arr[:, 0], arr[:, 1])
    return route_is_free(cs, np.column_stack([x, y]))


@settings(max_examples=25, deadline=None)
@given(map_seed=st.integers(0, 10_000), count=st.integers(5, 60))
def test_the_roadmap_is_connected_wherever_the_free_space_is(map_seed, count):
    cs = cspace_of(random_obstacles(map_seed, count=count), robot_radius=0.35)
    roadmap = Roadmap(cs)
    n = roadmap.node_count
    _, labels = connected_components(roadmap._graph[:n, :n], directed=False)
    region = cs.component[roadmap.ys.astype(int), roadmap.xs.astype(int)]
    assert (region > 0).all()  # every node on a free cell
    for r in np.unique(region):
        assert np.unique(labels[region == r]).size == 1, f"region {r} is split on the roadmap"


@settings(max_examples=25, deadline=None)
@given(map_seed=st.integers(0, 10_000), seed=st.integers(0, 10_000))
def test_guides_are_free_and_join_start_and_goal(map_seed, seed):
    cs = cspace_of(random_obstacles(map_seed), robot_radius=0.35)
    roadmap = Roadmap(cs)
    rng = np.random.default_rng(seed)
    start, goal = free_point(cs, rng), free_point(cs, rng)
    (sx, sy), (gx, gy) = (tuple(float(v) for v in cs.to_grid(*p)) for p in (start, goal))
    guides = roadmap.guides(sx, sy, gx, gy, count=3)
    if cs.region_of(*start) != cs.region_of(*goal):
        assert guides == []
        return
    if roadmap.attach(sx, sy) and roadmap.attach(gx, gy):
        assert guides
    lengths = [g.length for g in guides]
    assert lengths == sorted(lengths)
    for guide in guides:
        assert guide.points[0] == (sx, sy) and guide.points[-1] == (gx, gy)
        assert grid_route_is_free(cs, guide.points)
        assert guide.length >= math.hypot(gx - sx, gy - sy) - 1e-9


def y_at(points, x: float) -> float:
    """Where a route (grid units) first crosses the vertical line at ``x``."""
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if (x0 - x) * (x1 - x) <= 0 and x0 != x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return math.nan


def two_gaps() -> np.ndarray:
    """60 x 40 m: a wall across at x = 30 m with a gap near the bottom (y 2..5 m) and one near the top."""
    cost = np.zeros((200, 300), np.int8)
    cost[:, 148:152] = 100
    cost[10:25, 148:152] = 0
    cost[170:185, 148:152] = 0
    return cost


def test_the_guide_goes_through_the_gap_of_the_shortest_route_and_is_as_short():
    cs = cspace_of(two_gaps(), robot_radius=0.3)
    start, goal = (10.0, 8.0), (50.0, 12.0)  # both low: the bottom gap is the short way
    (sx, sy), (gx, gy) = (tuple(float(v) for v in cs.to_grid(*p)) for p in (start, goal))
    best = Roadmap(cs).guides(sx, sy, gx, gy)[0]
    assert y_at(best.points, 150.0) < 40.0  # through the wall below y = 8 m
    reference = ReferenceGraph(cs).route(start, goal)
    assert best.length * cs.resolution <= 1.03 * reference.length_m  # not yet tightened: that is the route's job


def test_alternatives_go_round_the_other_side_of_a_block():
    cost = np.zeros((200, 300), np.int8)
    cost[60:150, 130:170] = 100  # an 8 x 18 m block, its centre above the line from start to goal
    cs = cspace_of(cost, robot_radius=0.3)
    guides = Roadmap(cs).guides(50.0, 90.0, 250.0, 90.0, count=2)
    assert len(guides) == 2
    shorter, longer = guides
    assert shorter.length < longer.length
    assert y_at(shorter.points, 150.0) < 60 and y_at(longer.points, 150.0) > 150  # below the block, then above


def test_a_point_that_sees_no_node_is_retracted_onto_the_skeleton():
    cs = cspace_of(two_gaps(), robot_radius=0.3)
    roadmap = Roadmap(cs, RoadmapSettings(reach=0.1))  # nothing is ever in reach
    joins = roadmap.attach(40.0, 100.0)
    assert len(joins) == 2
    for node, distance, line in joins:
        assert line[0] == (40.0, 100.0) and line[-1] == (roadmap.xs[node], roadmap.ys[node])
        assert grid_route_is_free(cs, line) and distance >= math.dist(line[0], line[-1]) - 1e-9


def test_a_guided_search_needs_far_fewer_iterations_and_plans_as_well():
    cs = cspace_of(random_obstacles(7, count=60), robot_radius=0.35)
    rng = np.random.default_rng(3)
    guided, unguided = RoutePlanner(cs, PlannerSettings(time_limit_s=None)), \
        RoutePlanner(cs, PlannerSettings(time_limit_s=None, guided=False))
    reference = ReferenceGraph(cs)
    checked = 0
    for _ in range(6):
        start, goal = free_point(cs, rng), free_point(cs, rng)
        if cs.region_of(*start) != cs.region_of(*goal) or cs.segment_free(*start, *goal):
            continue
        a = guided.plan(start, goal, np.random.default_rng(0))
        b = unguided.plan(start, goal, np.random.default_rng(0))
        assert a.ok and b.ok and route_is_free(cs, a.path) and len(a.guide) >= 2 and len(b.guide) == 0
        assert a.iterations <= b.iterations
        assert a.length_m <= 1.02 * reference.route(start, goal).length_m
        checked += 1
    assert checked >= 3


def test_a_temporary_obstacle_across_the_guide_sends_the_trees_the_other_way():
    cs = cspace_of(two_gaps(), robot_radius=0.3)
    planner = RoutePlanner(cs, PlannerSettings(time_limit_s=None))
    extra = np.zeros(cs.free.shape, bool)
    extra[5:30, 140:160] = True  # the bottom gap closed
    closed = planner.with_cspace(cs.with_obstacles(extra))
    result = closed.plan((10.0, 8.0), (50.0, 12.0), np.random.default_rng(0))
    assert result.ok and route_is_free(closed.cspace, result.path)
    assert result.path[:, 1].max() > 30.0  # round by the top gap


def test_homotopy_words_tell_the_sides_of_an_island_apart_and_ignore_wiggles():
    cost = np.zeros((100, 100), np.int8)
    cost[40:60, 40:60] = 100  # an island in the middle
    cost[0:5, 0:100] = 100  # a wall along the bottom edge: touches the edge, no hole
    roadmap = Roadmap(cspace_of(cost, robot_radius=0.0))
    below = [(10.0, 50.0), (50.0, 30.0), (90.0, 50.0)]
    wiggly_below = [(10.0, 50.0), (30.0, 20.0), (50.0, 35.0), (70.0, 10.0), (90.0, 50.0)]
    above = [(10.0, 50.0), (50.0, 80.0), (90.0, 50.0)]
    round_and_back = above + [(50.0, 30.0), (10.0, 50.0), (50.0, 80.0), (90.0, 50.0)]
    assert roadmap.homotopy_word(below) == roadmap.homotopy_word(wiggly_below) == ()
    assert len(roadmap.homotopy_word(above)) == 1
    assert roadmap.homotopy_word(above) != roadmap.homotopy_word(below)
    # Over it, back under it (a full turn round the island) and over it again: two crossings, not one.
    assert roadmap.homotopy_word(round_and_back) == roadmap.homotopy_word(above) * 2
    there_and_back = above + above[::-1][1:]
    assert roadmap.homotopy_word(there_and_back) == ()  # crossed and crossed back: cancels


def test_replanning_to_the_same_goal_reuses_its_tree_and_gives_what_a_fresh_roadmap_gives():
    cs = cspace_of(random_obstacles(11, count=40), robot_radius=0.35)
    roadmap, fresh = Roadmap(cs), Roadmap(cs)
    rng = np.random.default_rng(5)
    goal = free_point(cs, rng)
    gx, gy = (float(v) for v in cs.to_grid(*goal))
    starts = [p for p in (free_point(cs, rng) for _ in range(12)) if cs.region_of(*p) == cs.region_of(*goal)][:4]
    assert len(starts) >= 2
    kept = None
    for start in starts:
        sx, sy = (float(v) for v in cs.to_grid(*start))
        again = roadmap.guides(sx, sy, gx, gy)
        assert kept is None or roadmap._goal_tree[1] is kept  # the goal's tree computed once
        kept = roadmap._goal_tree[1]
        fresh._goal_tree = None
        assert [g.points for g in again] == [g.points for g in fresh.guides(sx, sy, gx, gy)]


def test_edge_lines_give_back_each_polyline_by_its_ends_and_refuse_other_pairs():
    from robomagellan.functional.planner.roadmap import _EdgeLines

    lines = {(0, 3): [(0.5, 0.5), (2.25, 1.0)], (1, 2): [(1.0, 1.0), (1.5, 2.0), (3.0, 2.0)],
             (2, 3): [(3.0, 2.0), (2.25, 1.0)]}
    packed = _EdgeLines(lines, 4)
    for key, line in lines.items():
        assert packed[key] == line
    for missing in [(0, 1), (3, 0), (0, 2), (3, 3)]:
        with pytest.raises(KeyError):
            packed[missing]
