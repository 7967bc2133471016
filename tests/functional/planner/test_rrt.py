"""The bidirectional RRT: collision-free routes, narrow passages, no route, determinism, moved ends."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from .plannertools import cspace_of, route_is_free, wall_with_gap

from robomagellan.functional.planner.reference import ReferenceGraph
from robomagellan.functional.planner.rrt import (
    PlannerSettings,
    PlannerSettingsError,
    RoutePlanner,
    plan_route,
)
from robomagellan.functional.planner.smoothing import route_cost, smooth_path

FAST = PlannerSettings(time_limit_s=None, max_iterations=4000)


def random_obstacles(seed: int, size: int = 200, count: int = 25) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cost = np.zeros((size, size), np.int8)
    for _ in range(count):
        x, y = rng.integers(0, size, 2)
        w, h = rng.integers(2, 30, 2)
        cost[y:y + h, x:x + w] = 100
    return cost


def free_point(cs, rng) -> tuple[float, float]:
    jj, ii = np.nonzero(cs.free)
    k = rng.integers(ii.size)
    return float((ii[k] + rng.random()) * cs.resolution), float((jj[k] + rng.random()) * cs.resolution)


@settings(max_examples=40, deadline=None)
@given(map_seed=st.integers(0, 10_000), seed=st.integers(0, 10_000))
# The goal sat in a one-cell pocket touching the rest only at a corner (a diagonal pinch): the
# 8-connected regions called it reachable, no segment could leave it, and the search ran to its limit.
@example(map_seed=893, seed=3425)
def test_a_route_never_crosses_an_inflated_obstacle(map_seed, seed):
    cs = cspace_of(random_obstacles(map_seed), robot_radius=0.35)
    rng = np.random.default_rng(seed)
    start, goal = free_point(cs, rng), free_point(cs, rng)
    result = plan_route(cs, start, goal, np.random.default_rng(seed), FAST)
    if not result.ok:
        assert "not reachable" in result.reason
        assert not ReferenceGraph(cs).route(start, goal).ok  # an independent search agrees
        return
    assert tuple(result.path[0]) == result.start and tuple(result.path[-1]) == result.goal
    for asked, planned, tolerance in ((start, result.start, FAST.start_tolerance),
                                      (goal, result.goal, FAST.goal_tolerance)):
        assert planned == asked or (result.notes and math.dist(planned, asked) <= tolerance)
    assert route_is_free(cs, result.path)
    segments = np.hypot(*np.diff(result.path, axis=0).T)
    assert result.length_m == pytest.approx(float(segments.sum()))
    assert result.length_m >= math.dist(result.start, result.goal) - 1e-9


def test_a_pocket_behind_a_diagonal_pinch_is_not_reachable_and_an_end_there_is_moved_out():
    cost = np.zeros((40, 40), np.int8)
    cost[:20, :20] = 100  # two blocks touching at a corner: free cells (20, 19) and (19, 20) ...
    cost[20:, 20:] = 100
    cost[21:, 18:20] = 100  # ... and a one-cell pocket (19, 20) above the pinch
    cost[20, :19] = 100
    cs = cspace_of(cost, robot_radius=0.0)
    pocket, field_ = (3.9, 4.1), (6.0, 1.0)  # cells (19, 20) and (30, 5)
    assert cs.is_free(*pocket) and cs.is_free(*field_) and cs.is_free(4.1, 3.9)
    assert cs.region_of(*pocket) != cs.region_of(*field_)  # they touch only at the corner (4.0, 4.0)
    assert not ReferenceGraph(cs).route(pocket, field_).ok
    result = plan_route(cs, field_, pocket, np.random.default_rng(0), FAST)
    assert result.ok and "cut off from the start" in result.notes[0]
    assert cs.region_of(*result.goal) == cs.region_of(*field_) and math.dist(result.goal, pocket) < 0.3
    assert route_is_free(cs, result.path)
    stuck = plan_route(cs, field_, pocket, np.random.default_rng(0), PlannerSettings(goal_tolerance=0.1))
    assert not stuck.ok and "not reachable" in stuck.reason


def test_a_narrow_passage_is_found_and_the_route_is_near_the_shortest():
    # A 60 m map split by a wall whose only gap is 3 m wide (1.8 m once inflated by 0.5 m + half a cell).
    cs = cspace_of(wall_with_gap(size=300, gap_at=40, gap=15), robot_radius=0.5)
    start, goal = (5.0, 55.0), (55.0, 55.0)
    reference = ReferenceGraph(cs).route(start, goal)
    assert reference.ok
    for seed in range(5):
        result = plan_route(cs, start, goal, np.random.default_rng(seed), FAST)
        assert result.ok, result.reason
        assert route_is_free(cs, result.path)
        # The route must pass through the gap: it comes within a few metres of it.
        gap = np.array([30.0, 9.5])
        assert np.min(np.hypot(*(result.path - gap).T)) < 6.0 or _crosses_near(result.path, gap)
        assert result.length_m <= 1.1 * reference.length_m


def _crosses_near(path: np.ndarray, point: np.ndarray) -> bool:
    for a, b in zip(path, path[1:]):
        t = np.clip(np.dot(point - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0, 1)
        if np.hypot(*(a + t * (b - a) - point)) < 3.0:
            return True
    return False


def test_an_unreachable_goal_is_a_clear_no_route_at_once():
    cost = np.zeros((200, 200), np.int8)
    cost[:, 98:102] = 100  # a wall right across
    cs = cspace_of(cost, robot_radius=0.35)
    result = plan_route(cs, (5.0, 5.0), (35.0, 35.0), np.random.default_rng(1))
    assert not result.ok
    assert result.reason.startswith("no route") and "not reachable" in result.reason
    assert result.path.shape == (0, 2) and result.iterations == 0


def test_a_search_that_runs_out_of_iterations_says_so():
    cs = cspace_of(wall_with_gap(size=300, gap_at=10, gap=14), robot_radius=0.5)
    result = plan_route(cs, (5.0, 55.0), (55.0, 55.0), np.random.default_rng(0),
                        PlannerSettings(time_limit_s=None, max_iterations=2))
    assert not result.ok and "iteration limit" in result.reason and result.iterations == 2


def test_same_seed_same_route_and_other_seeds_differ():
    cs = cspace_of(random_obstacles(3), robot_radius=0.35)
    planner = RoutePlanner(cs, FAST)
    start, goal = (2.0, 2.0), (38.0, 37.0)
    assert cs.is_free(*start) and cs.is_free(*goal)
    first = planner.plan(start, goal, np.random.default_rng(42), keep_trees=True)
    again = planner.plan(start, goal, np.random.default_rng(42), keep_trees=True)
    assert first.ok and np.array_equal(first.path, again.path)
    assert np.array_equal(first.trees[0].nodes, again.trees[0].nodes)
    # The search is random: other seeds grow other trees (the routes may still agree, once smoothed).
    others = {planner.plan(start, goal, np.random.default_rng(s), keep_trees=True).trees[0].nodes.tobytes()
              for s in range(6)}
    assert len(others) > 1


def test_a_start_in_the_inflation_margin_is_planned_from_the_nearest_free_cell():
    cost = np.zeros((200, 200), np.int8)
    cost[:, 100:104] = 100
    cost[150:170, 100:104] = 0
    cs = cspace_of(cost, robot_radius=0.5)
    start = (19.7, 5.0)  # 0.3 m from the wall's face at x = 20 m: in the margin, not in the wall
    assert not cs.is_free(*start) and not cs.is_obstacle(*start)
    result = plan_route(cs, start, (25.0, 5.0), np.random.default_rng(0), FAST)
    assert result.ok
    assert result.notes and "start" in result.notes[0] and "inflation margin" in result.notes[0]
    assert cs.is_free(*result.start) and math.dist(result.start, start) < 1.0
    assert tuple(result.path[0]) == result.start
    assert route_is_free(cs, result.path)


def test_a_goal_in_an_obstacle_is_moved_within_the_tolerance_or_refused():
    cost = np.zeros((200, 200), np.int8)
    cost[90:110, 90:110] = 100  # a 4 m block in the middle
    cs = cspace_of(cost, robot_radius=0.3)
    near_edge = (18.3, 20.0)  # inside, 0.3 m from the block's face
    moved = plan_route(cs, (2.0, 2.0), near_edge, np.random.default_rng(0), FAST)
    assert moved.ok and "goal" in moved.notes[0] and "inside an obstacle" in moved.notes[0]
    assert cs.is_free(*moved.goal) and math.dist(moved.goal, near_edge) <= 2.0
    deep = plan_route(cs, (2.0, 2.0), (20.0, 20.0), np.random.default_rng(0),
                      PlannerSettings(goal_tolerance=1.0))
    assert not deep.ok and "inside an obstacle" in deep.reason and "within 1 m" in deep.reason


@pytest.mark.parametrize("point, words", [((500.0, 1.0), "outside the map"), ((float("nan"), 1.0), "not a finite"),
                                           (("a", 1.0), "not a pair of numbers")])
def test_bad_points_give_a_result_not_an_exception(point, words):
    cs = cspace_of(np.zeros((50, 50), np.int8))
    result = plan_route(cs, point, (5.0, 5.0), np.random.default_rng(0))
    assert not result.ok and words in result.reason


def test_a_straight_free_line_is_the_route():
    cs = cspace_of(np.zeros((100, 100), np.int8))
    result = plan_route(cs, (1.0, 1.0), (15.0, 12.0), np.random.default_rng(0))
    assert result.ok and result.path.tolist() == [[1.0, 1.0], [15.0, 12.0]]
    assert result.length_m == pytest.approx(math.hypot(14.0, 11.0))


def test_smoothing_never_shortcuts_into_a_costlier_route():
    # A band of cost-90 cells across the map, free only through a gap near the top. The route via
    # the gap is geometrically longer than the straight line, but with a heavy weight much cheaper:
    # the smoothing may straighten it, not shortcut it across the band.
    cost = np.zeros((200, 200), np.int8)
    cost[:, 95:105] = 90
    cost[180:195, 95:105] = 0
    cs = cspace_of(cost, robot_radius=0.2, cost_weight=100.0)
    via_gap = [(25.0, 25.0), (60.0, 187.0), (100.0, 187.5), (140.0, 187.0), (175.0, 25.0)]
    smoothed = smooth_path(cs, via_gap)
    assert route_cost(cs, smoothed) <= route_cost(cs, via_gap)
    assert all(p[1] > 150 for p in smoothed[1:-1])  # still over the top
    assert route_cost(cs, smoothed) < route_cost(cs, [via_gap[0], via_gap[-1]])
    flat = cspace_of(cost, robot_radius=0.2, cost_weight=0.0)  # costs ignored: straight across
    assert smooth_path(flat, via_gap) == [via_gap[0], via_gap[-1]]


def test_trees_are_returned_on_request_for_viewing():
    cs = cspace_of(wall_with_gap(size=200, gap_at=150, gap=15), robot_radius=0.3)
    result = plan_route(cs, (5.0, 5.0), (35.0, 5.0), np.random.default_rng(0), FAST, keep_trees=True)
    assert result.ok and result.trees is not None
    start_tree, goal_tree = result.trees
    assert tuple(start_tree.nodes[0]) == pytest.approx((5.0, 5.0)) and start_tree.parents[0] == -1
    assert tuple(goal_tree.nodes[0]) == pytest.approx((35.0, 5.0))
    assert (start_tree.parents[1:] < np.arange(1, len(start_tree.parents))).all()
    assert plan_route(cs, (5.0, 5.0), (35.0, 5.0), np.random.default_rng(0), FAST).trees is None


def test_bad_settings_are_refused_with_their_name():
    with pytest.raises(PlannerSettingsError, match="goal_bias"):
        PlannerSettings(goal_bias=1.5)


def test_a_planner_with_temporary_obstacles_routes_around_them_and_leaves_the_original_alone():
    cs = cspace_of(np.zeros((100, 200), np.int8), robot_radius=0.3)
    planner = RoutePlanner(cs, FAST)
    extra = np.zeros(cs.free.shape, bool)
    extra[20:80, 95:105] = True  # a 2 x 12 m block right across the straight line
    blocked = planner.with_cspace(cs.with_obstacles(extra))
    start, goal = (5.0, 10.0), (35.0, 10.0)
    around = blocked.plan(start, goal, np.random.default_rng(0))
    assert around.ok and route_is_free(blocked.cspace, around.path) and around.length_m > 30.5
    straight = planner.plan(start, goal, np.random.default_rng(0))
    assert straight.ok and straight.path.tolist() == [list(start), list(goal)]
    with pytest.raises(ValueError, match="differs"):
        planner.with_cspace(cspace_of(np.zeros((10, 10), np.int8)))
