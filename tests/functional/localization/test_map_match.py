"""Matching the sonars' echoes to the map: the shift that puts them on its obstacles, and how sure it is."""

import math
from pathlib import Path

import numpy as np
import pytest

from robomagellan.functional.localization.map_match import (
    Candidate,
    Confirmation,
    MatchConfig,
    ObstacleDistance,
    away_from,
    fits_elsewhere,
    match,
)
from robomagellan.geo.costmap import LETHAL, CostMap, load_map

RES = 0.2


def site(walls) -> tuple[CostMap, np.ndarray]:
    cost = np.zeros((150, 250), np.int8)  # 50 x 30 m
    for x0, y0, x1, y1 in walls:
        cost[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = 100
    return CostMap(cost, RES, (0.0, 0.0, 0.0)), cost >= 100


def arcs_on(surfaces: list[tuple[float, float]], width: float = 0.3) -> np.ndarray:
    """An echo per surface point: three points across a cone, the middle one on the surface."""
    return np.array([[(x, y - width), (x, y), (x, y + width)] for x, y in surfaces], float)


def test_echoes_of_a_corner_pin_the_position_and_a_person_does_not_pull_it():
    costmap, obstacle = site([(20.0, 10.0, 30.0, 20.0)])  # a building; its south-west corner at (20, 10)
    field = ObstacleDistance(costmap, obstacle)
    rng = np.random.default_rng(3)
    west = [(20.0, y) for y in rng.uniform(11.0, 16.0, 12)]
    south = [(x, 10.0) for x in rng.uniform(21.0, 26.0, 12)]
    true = np.concatenate([arcs_on(west), np.array([[(x - 0.3, y), (x, y), (x + 0.3, y)] for x, y in south])])
    true += rng.normal(0.0, 0.03, true.shape)
    error = np.array([1.1, -0.8])  # where the GPS-biased estimate puts the echoes
    person = np.array([[(14.0, 8.0), (14.0, 8.2), (14.0, 8.4)]] * 5)  # five echoes off someone in the open
    result = match(field, np.concatenate([true + error, person]), np.eye(2) * 1.5**2)
    assert result.ok and result.inliers >= 24
    assert result.shift == pytest.approx(tuple(-error), abs=0.1)
    assert np.sqrt(np.linalg.eigvalsh(result.covariance)).max() < 0.3  # a corner says both ways


def test_a_corridor_pins_the_position_across_it_not_along_it():
    costmap, obstacle = site([(10.0, 12.0, 40.0, 14.0), (10.0, 16.0, 40.0, 18.0)])  # 2 m wide, along x
    field = ObstacleDistance(costmap, obstacle)
    xs = np.linspace(20.0, 26.0, 10)
    walls = [[(x - 0.3, 14.0), (x, 14.0), (x + 0.3, 14.0)] for x in xs] + \
            [[(x - 0.3, 16.0), (x, 16.0), (x + 0.3, 16.0)] for x in xs]
    result = match(field, np.array(walls) + np.array([0.5, 0.6]), np.eye(2) * 2.0**2, robot=(23.5, 15.6))
    assert result.ok
    assert result.shift[1] == pytest.approx(-0.6, abs=0.1)  # across: found
    assert math.sqrt(result.covariance[1, 1]) < 0.3 and math.sqrt(result.covariance[0, 0]) > 10.0  # along: unknown


@pytest.mark.parametrize("sigma", [0.2, 0.5])
def test_a_corridor_says_nothing_along_it_however_well_the_position_is_known_already(sigma):
    # the prior limits where the shift is looked for, not what the echoes say: counted in the match's
    # covariance too, a corridor's match said "along it, to within the prior", and fused with that same prior
    # each fix shrank the estimate's sigma along the passage while the wheels' drift went on (competition_field
    # generated-hard-7 seed 0: 4.5 m off along a 2.6 m passage with a sigma of 0.2 m)
    costmap, obstacle = site([(10.0, 12.0, 40.0, 14.0), (10.0, 16.0, 40.0, 18.0)])
    field = ObstacleDistance(costmap, obstacle)
    xs = np.linspace(20.0, 26.0, 10)
    walls = [[(x - 0.3, 14.0), (x, 14.0), (x + 0.3, 14.0)] for x in xs] + \
            [[(x - 0.3, 16.0), (x, 16.0), (x + 0.3, 16.0)] for x in xs]
    result = match(field, np.array(walls) + np.array([0.5, 0.1]), np.eye(2) * sigma**2, robot=(23.5, 15.1))
    assert result.ok and result.shift[1] == pytest.approx(-0.1, abs=0.1)
    assert math.sqrt(result.covariance[1, 1]) < 0.3 and math.sqrt(result.covariance[0, 0]) > 10.0


def test_nothing_to_match_in_the_open_and_too_few_echoes_on_the_map():
    costmap, obstacle = site([(40.0, 0.0, 41.0, 30.0)])
    field = ObstacleDistance(costmap, obstacle)
    scattered = arcs_on([(10.0 + k, 15.0) for k in range(15)])  # echoes off things the map does not have
    result = match(field, scattered, np.eye(2) * 2.0**2)
    assert not result.ok and "no match" in result.reason
    assert not match(field, scattered[:3], np.eye(2)).ok  # too few to try
    assert MatchConfig().min_inliers > 3


def parking_lot() -> tuple[ObstacleDistance, np.ndarray]:
    """Rows of parked cars (2 m wide, 0.6 m apart, 2 m deep) every 5 m, and posts down the aisle at 12-15 m.

    Returns the map's distance field and the cars' left edges.
    """
    cars = np.arange(5.0, 44.0, 2.6)
    blocks = [(x, 5.0 * k, x + 2.0, 5.0 * k + 2.0) for k in range(6) for x in cars]
    blocks += [(x + 0.8, 13.0, x + 1.2, 13.4) for x in cars]
    costmap, obstacle = site(blocks)
    return ObstacleDistance(costmap, obstacle), cars


def across(points: list[tuple[float, float]], width: float = 0.3) -> np.ndarray:
    """An echo per point of a surface facing north or south: three points across a cone."""
    return np.array([[(x - width, y), (x, y), (x + width, y)] for x, y in points], float)


def test_parked_cars_that_fit_a_car_or_a_row_off_as_well_are_no_match():
    """The robot in the aisle between the rows at 5-7 m and 10-12 m (at y 8.5), where the estimate puts it.

    It sees the cars' fronts on both sides and a line of things the map does not have down its aisle
    (parking_plaza generated-hard-5: unmapped obstacles by the route). One row north, the posts down
    that aisle are where those things are: shifted 5 m north, every echo is on the map. But so it is one
    car farther along: the echoes cannot say which car, and a match that picked one by chance put the
    robot 4.8 m off (the filter took the covariance of the best fit's neighbours for the truth).
    """
    field, cars = parking_lot()
    rng = np.random.default_rng(5)
    seen = cars[5:9]  # the four cars abreast of the robot, each side
    fronts = [(x + rng.uniform(0.2, 1.8), y) for x in seen for y in (7.0, 10.0) for _ in range(3)]
    unmapped = [(x + 1.0, 8.4) for x in seen for _ in range(3)]
    echoes = across(fronts + unmapped) + rng.normal(0.0, 0.03, (len(fronts) + len(unmapped), 3, 2))
    result = match(field, echoes, np.eye(2) * 2.2**2, robot=(21.0, 8.5))
    assert not result.ok and "almost as well" in result.reason
    # Sure of the position to half a metre, the other cars and rows are out of reach: the match stands,
    # across the rows (its along-the-row spread is the cars' own ambiguity: unbounded)
    result = match(field, echoes, np.eye(2) * 0.5**2, robot=(21.0, 8.5))
    assert result.ok and abs(result.shift[1]) < 0.2 and math.sqrt(result.covariance[1, 1]) < 0.3


def test_a_fence_is_matched_to_the_nearest_post_only_when_it_is_clearly_the_nearest_and_its_end_pins_it():
    """A fence of posts 2 m apart along y = 15 m, seen from the south; where it ends at a wall, it is pinned.

    With the estimate 0.4 m off, the right post is the nearest fit and the next post 1.6 m beyond: the match
    refines the position. With it 1.2 m off, the right post and the wrong one are about as near: no match
    (fenced_campus generated-hard-1: matched a post off).
    """
    posts = [(x, 15.0, x + 0.2, 15.2) for x in np.arange(10.0, 30.0, 2.0)]
    costmap, obstacle = site(posts + [(30.0, 15.0, 31.0, 25.0)])  # the fence ends at a building at x 30
    field = ObstacleDistance(costmap, obstacle)
    rng = np.random.default_rng(7)
    along = across([(x + 0.1 + rng.normal(0.0, 0.05), 15.0) for x in np.arange(16.0, 24.0, 2.0) for _ in range(4)],
                   width=0.05)
    for error, matched in (((0.4, -0.3), True), ((1.2, -0.3), False)):
        error = np.array(error)
        result = match(field, along + error, np.eye(2) * 1.5**2, robot=(20.0 + error[0], 13.5 + error[1]))
        assert result.ok == matched, (error, result.reason)
        if matched:
            assert result.shift[0] == pytest.approx(-error[0], abs=0.15)
        else:
            assert "almost as well" in result.reason
    error = np.array([1.2, -0.3])
    end = [(x + 0.1, 15.0) for x in (24.0, 26.0, 28.0) for _ in range(4)]
    wall = arcs_on([(30.0, y) for y in rng.uniform(15.5, 17.0, 12)], width=0.05)
    echoes = np.concatenate([across(end, width=0.05), wall]) + rng.normal(0.0, 0.03, (24, 3, 2))
    result = match(field, echoes + error, np.eye(2) * 1.5**2, robot=(27.0 + error[0], 13.5 + error[1]))
    assert result.ok and result.shift == pytest.approx(tuple(-error), abs=0.15)


def candidate(position, odometry, oldest, newest) -> Candidate:
    return Candidate(position, odometry, oldest, newest)


def test_a_match_is_confirmed_by_an_earlier_one_from_other_echoes_only():
    """Matches every second of a 2 s window: the one a second before shares half the echoes."""
    confirm = Confirmation(agreement=0.5, keep=5.0)
    waiting = (False, "waiting for a match from other echoes to agree")
    assert confirm.offer(candidate((5.0, 0.0), (0.0, 0.0), 0.0, 2.0), 0.0)[:2] == waiting
    ok, why, _ = confirm.offer(candidate((5.0, 0.0), (0.0, 0.0), 1.0, 3.0), 0.0)  # the robot stands: the same place
    assert not ok and "other echoes" in why  # shares the echoes of 1-2 s: no confirmation
    assert confirm.offer(candidate((5.0, 0.05), (0.0, 0.0), 2.1, 4.0), 0.0)[:2] == (True, "")


def test_a_confirming_match_is_carried_by_the_wheels_and_must_agree():
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(candidate((5.0, 0.0), (10.0, 10.0), 0.0, 2.0), math.pi / 2)
    # the wheels went 2 m along their own x: the estimate's frame is turned 90 degrees from theirs
    assert confirm.offer(candidate((5.1, 2.0), (12.0, 10.0), 2.5, 4.5), math.pi / 2)[:2] == (True, "")
    ok, why, _ = confirm.offer(candidate((5.1, 6.0), (14.0, 10.0), 4.6, 6.6), math.pi / 2)
    assert not ok and "disagrees" in why and "2.0 m" in why  # expected (5.1, 4.0)
    # too old to confirm: forgotten
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(candidate((5.0, 0.0), (0.0, 0.0), 0.0, 2.0), 0.0)
    assert not confirm.offer(candidate((5.0, 0.0), (0.0, 0.0), 7.5, 9.5), 0.0)[0]



def test_a_wall_s_match_vouches_for_nothing_along_the_wall():
    """parking_plaza generated-hard-1 seed 1: a kerb along x matched for 30 s (across it only), then 18 echoes at
    its end fitted 5.6 m short of the truth along it with a sigma of 0.4 m - and the kerb's match "confirmed" it."""
    kerb = np.diag([100.0**2, 0.14**2])  # along x: nothing; across: 0.14 m
    end = np.array([[0.39**2, 0.0], [0.0, 0.18**2]])
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(Candidate((5.0, 3.0), (0.0, 0.0), 0.0, 2.0, kerb), 0.0)
    verdict = confirm.offer(Candidate((7.3, 3.05), (2.0, 0.0), 2.5, 4.5, end), 0.0)
    assert verdict.confirmed  # across the kerb both agree ...
    assert math.sqrt(verdict.covariance[1, 1]) == pytest.approx(0.18, abs=0.01)
    assert math.sqrt(verdict.covariance[0, 0]) > 10.0  # ... along it only the later one says: unconfirmed
    # and where along the kerb the earlier one put the robot is no disagreement (it did not know)
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(Candidate((5.0, 3.0), (0.0, 0.0), 0.0, 2.0, kerb), 0.0)
    assert confirm.offer(Candidate((12.0, 3.05), (2.0, 0.0), 2.5, 4.5, end), 0.0).confirmed
    # a match that pins nothing vouches for nothing
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(Candidate((5.0, 3.0), (0.0, 0.0), 0.0, 2.0, np.eye(2) * 50.0**2), 0.0)
    verdict = confirm.offer(Candidate((7.0, 3.0), (2.0, 0.0), 2.5, 4.5, end), 0.0)
    assert not verdict.confirmed and "pins nothing" in verdict.reason
    # two walls at a right angle: each pins what the other does not
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(Candidate((5.0, 3.0), (0.0, 0.0), 0.0, 2.0, kerb), 0.0)
    verdict = confirm.offer(Candidate((7.0, 3.0), (2.0, 0.0), 2.5, 4.5, np.diag([0.14**2, 100.0**2])), 0.0)
    assert not verdict.confirmed and "pins nothing" in verdict.reason
    # two matches at the kerb's end, each pinning both ways: the later one as it claims
    confirm = Confirmation(agreement=0.5, keep=5.0)
    confirm.offer(Candidate((5.0, 3.0), (0.0, 0.0), 0.0, 2.0, end), 0.0)
    verdict = confirm.offer(Candidate((7.1, 3.0), (2.0, 0.0), 2.5, 4.5, end * 0.5), 0.0)
    assert verdict.confirmed and np.allclose(verdict.covariance, end * 0.5)

def echoes_of_a_bin(bin_x: float = 20.0, bin_y: float = 15.0, radius: float = 0.3) -> np.ndarray:
    """The arcs the sonars (every 18 degrees, 20 degrees wide) give of a bin as the robot drives past it."""
    echoes = []
    for x in np.arange(17.0, 20.0, 0.25):  # the robot at (x, 13.5), heading east; sonars every 18 degrees
        for yaw in np.radians(np.arange(-90.0, 91.0, 18.0)):
            bearing = math.atan2(bin_y - 13.5, bin_x - x)
            reach = math.hypot(bin_x - x, bin_y - 13.5) - radius
            if abs(bearing - yaw) <= math.radians(10.0 + 8.0) and reach < 3.0:  # the cone's half-width + the bin's
                across_cone = yaw + np.radians([-10.0, 0.0, 10.0])
                echoes.append(np.column_stack([x + reach * np.cos(across_cone), 13.5 + reach * np.sin(across_cone)]))
    return np.array(echoes)


def test_the_echoes_of_one_small_thing_the_map_does_not_have_are_no_match():
    """The robot drives past an unmapped bin (r 0.3 m); the map's only thing within reach is a post 5 m on.

    Every sonar that sees the bin gives an arc (20 degrees wide) at its range; shifted 5 m, the arcs fan round
    the post just as well (parking_plaza generated-hard-5: 20 echoes of one cylinder matched to a car 6 m off).
    """
    costmap, obstacle = site([(24.8, 14.8, 25.2, 15.2), (40.0, 0.0, 46.0, 30.0)])  # the post; a building far east
    field = ObstacleDistance(costmap, obstacle)
    echoes = echoes_of_a_bin()
    assert len(echoes) >= 20
    result = match(field, echoes, np.eye(2) * 2.0**2, robot=(19.0, 13.5))
    assert not result.ok and "one small thing" in result.reason
    # a surface seen along 6 m is no small thing: the building's face pins the robot across it
    wall = arcs_on([(40.0, y) for y in np.linspace(12.0, 18.0, 14)], width=0.3) + np.array([0.5, 0.0])
    result = match(field, wall, np.eye(2) * 2.0**2, robot=(38.5, 15.0))
    assert result.ok and result.shift[0] == pytest.approx(-0.5, abs=0.1)


def echoes_of_a_crate(x0: float = 18.4, y0: float = 14.6, x1: float = 19.64, y1: float = 15.37) -> np.ndarray:
    """The arcs the sonars (every 18 degrees, 20 degrees wide) give of a box as the robot drives past it along
    y = 13.5 m: each sonar's nearest point of the box within its cone."""
    edge = np.linspace(0.0, 1.0, 40)
    outline = np.concatenate([np.column_stack([x0 + (x1 - x0) * edge, np.full(40, y0)]),
                              np.column_stack([np.full(40, x0), y0 + (y1 - y0) * edge]),
                              np.column_stack([np.full(40, x1), y0 + (y1 - y0) * edge])])
    echoes = []
    for x in np.arange(15.5, 21.5, 0.25):
        d = outline - (x, 13.5)
        bearing = np.arctan2(d[:, 1], d[:, 0])
        for yaw in np.radians(np.arange(-90.0, 91.0, 18.0)):
            seen = np.abs(bearing - yaw) <= math.radians(10.0)
            reach = float(np.hypot(d[seen, 0], d[seen, 1]).min()) if seen.any() else math.inf
            if reach < 3.0:
                across_cone = yaw + np.radians([-10.0, 0.0, 10.0])
                echoes.append(np.column_stack([x + reach * np.cos(across_cone), 13.5 + reach * np.sin(across_cone)]))
    return np.array(echoes)


def test_the_echoes_of_one_unmapped_crate_are_no_match_to_a_mapped_one_metres_off():
    """The robot drives past a crate the map does not have (1.24 x 0.77 m); the map's only thing within reach
    is a box like it 3.5 m east.

    Matched, the crate's echoes fit that box as well as anything (forest_park generated-normal-2 seed 3: the
    echoes of an unmapped 1.24 m box, 57 of 60 on mapped trees 3.3 m off; the estimate jumped 3 m the wrong
    way and every later match refined it there: 300 s of driving 5-6 m from where it believed, 2.9x the
    fastest run). One thing's echoes say where the thing is, not where the robot is.
    """
    costmap, obstacle = site([(21.9, 14.6, 23.14, 15.37), (40.0, 0.0, 46.0, 30.0)])  # the mapped box; a building
    field = ObstacleDistance(costmap, obstacle)
    echoes = echoes_of_a_crate()
    assert len(echoes) >= 30
    result = match(field, echoes, np.eye(2) * 1.8**2, robot=(19.0, 13.5))
    assert not result.ok and "one small thing" in result.reason


def test_one_mapped_thing_where_the_estimate_puts_it_refines_the_position():
    """The same fan of echoes from a post the map has, the estimate 0.5 m off: the match moves it back.

    Passing trees and posts one at a time is most of what a course gives the sonars (competition_field's
    default run: refusing every such match left 2 fixes in 55 tries, and the run took 9 % longer); only a jump
    to some other post is chance.
    """
    costmap, obstacle = site([(19.7, 14.7, 20.3, 15.3)])  # the post, on the map
    field = ObstacleDistance(costmap, obstacle)
    echoes = echoes_of_a_bin() + np.array([0.5, 0.0])  # where an estimate 0.5 m east of the truth puts them
    result = match(field, echoes, np.eye(2) * 2.0**2, robot=(19.5, 13.5))
    assert result.ok and result.shift[0] == pytest.approx(-0.5, abs=0.2) and abs(result.shift[1]) < 0.2


def test_beside_the_cone_its_echoes_are_not_matched():
    """A moment of parking_plaza generated-hard-5 (the project's simulator): the robot 1 m from the final cone.

    Where the estimate puts the echoes (it was 0.02 m off), the cone's fit the planter 0.9 m behind it, and
    matched they moved the estimate 0.9 m: the robot stopped beside the cone and never touched it. Left out
    within the clearance the module uses (1 m plus twice the position's sigma), nothing is left to match.
    """
    data = np.load(Path(__file__).parent / "data" / "beside_the_cone.npz")
    costmap = load_map(Path(__file__).parents[3] / "maps" / "parking_plaza" / "map.yaml")
    field = ObstacleDistance(costmap, costmap.cost >= LETHAL)
    echoes, prior, robot = data["echoes"], data["prior"], tuple(data["robot"])
    truth = data["truth"] - data["robot"]
    result = match(field, echoes, prior, robot=robot)
    assert result.ok and math.dist(result.shift, truth) > 0.8  # the trap: all echoes, 0.9 m off
    clearance = 1.0 + 2.0 * math.sqrt(prior.max())
    kept = away_from(echoes, tuple(data["cone"]), clearance)
    result = match(field, echoes[kept], prior, robot=robot)
    assert not result.ok or math.dist(result.shift, truth) < 0.3


def test_the_far_face_of_a_hedge_is_not_a_second_fit():
    """A hedge 1 m thick along y = 15-16 m, its near face seen from 1.5 m south of it.

    Shifted 1 m north the echoes lie on its far face as well - but seen through the hedge: no second place.
    """
    costmap, obstacle = site([(5.0, 15.0, 45.0, 16.0)])
    field = ObstacleDistance(costmap, obstacle)
    rng = np.random.default_rng(11)
    face = across([(x, 15.0) for x in rng.uniform(20.0, 26.0, 20)]) + rng.normal(0.0, 0.03, (20, 3, 2))
    result = match(field, face + np.array([0.0, -0.4]), np.eye(2) * 1.5**2, robot=(23.0, 13.1))
    assert result.ok and result.shift[1] == pytest.approx(0.4, abs=0.1)
    assert math.sqrt(result.covariance[1, 1]) < 0.3  # across the hedge: pinned (along it: unbounded)


def test_the_map_s_edge_is_a_face_the_echoes_off_it_are_not_put_on_a_fence_inside():
    # a passage between a mapped fence and the map's east edge, 2.6 m (competition_field generated-hard-7
    # seed 0): to the planner off the map is impassable and the simulator walls it. The edge's echoes fitted
    # nothing, the fence's did - and the best shift put the edge's echoes on the fence, 2.6 m in
    cost = np.zeros((150, 125), np.int8)  # 25 x 30 m: the map's east edge at x = 25 m
    cost[:, int(21.8 / RES):int(22.4 / RES)] = 100
    field = ObstacleDistance(CostMap(cost, RES, (0.0, 0.0, 0.0)), cost >= 100)
    rng = np.random.default_rng(5)
    edge = [[(25.0, y - 0.2), (25.0, y), (25.0, y + 0.2)] for y in rng.uniform(10.0, 16.0, 14)]
    fence = [[(22.4, y - 0.4), (22.4, y), (22.4, y + 0.4)] for y in rng.uniform(9.0, 17.0, 8)]
    echoes = np.array(edge + fence) + rng.normal(0.0, 0.03, (22, 3, 2))
    error = np.array([-0.3, 0.5])  # where the estimate puts them
    result = match(field, echoes + error, np.eye(2) * 2.0**2, robot=(24.3 + error[0], 13.0 + error[1]))
    assert result.ok and result.inliers == 22
    assert result.shift[0] == pytest.approx(0.3, abs=0.15)  # across the passage: where it is
    assert field.blocked(np.array([25.1]), np.array([13.0]))[0]  # off the map: inside


def corner_echoes(rng) -> np.ndarray:
    """Echoes of a building's south-west corner at (20, 10), seen from the south-west."""
    west = [(20.0, y) for y in rng.uniform(11.0, 16.0, 12)]
    south = [(x, 10.0) for x in rng.uniform(21.0, 26.0, 12)]
    true = np.concatenate([arcs_on(west), np.array([[(x - 0.3, y), (x, y), (x + 0.3, y)] for x, y in south])])
    return true + rng.normal(0.0, 0.03, true.shape)


def test_echoes_that_fit_the_map_only_beyond_a_wrong_fix_s_reach_say_the_estimate_is_wrong():
    # A wrong fix left the estimate 4.3 m off with a sigma of 0.3 m: the search within its reach puts few of
    # the corner's echoes on the map, and the truth is beyond it (fenced_campus generated-hard-5 seed 3, 5.9 m
    # off with a sigma of 0.4 m; parking_plaza generated-hard-1 seed 1, "0 of 60 echoes on the map" for 25 s).
    costmap, obstacle = site([(20.0, 10.0, 30.0, 20.0), (40.0, 0.0, 41.0, 30.0)])
    field = ObstacleDistance(costmap, obstacle)
    error = np.array([-3.5, 2.5])  # where the wrong estimate puts the echoes
    echoes = corner_echoes(np.random.default_rng(4)) + error
    robot, tight = (16.0 - 3.5, 7.0 + 2.5), np.eye(2) * 0.3**2
    within = match(field, echoes, tight, robot=robot)
    assert not within.ok and within.inliers < 0.5 * within.points
    found = fits_elsewhere(field, echoes, tight, within, robot=robot)
    assert found is not None and found.shift == pytest.approx(tuple(-error), abs=0.15)
    # as uncertain as the GPS, the search reaches the truth itself: nothing to say beyond it
    wide = np.eye(2) * 2.0**2
    assert match(field, echoes, wide, robot=robot).ok
    assert fits_elsewhere(field, echoes, wide, match(field, echoes, wide, robot=robot), robot=robot) is None
    # the echoes of one thing the map does not have fit a mapped post as well as anything: no evidence
    costmap, obstacle = site([(24.8, 14.8, 25.2, 15.2), (40.0, 0.0, 46.0, 30.0)])  # a post 5 m on
    field = ObstacleDistance(costmap, obstacle)
    bin_echoes = echoes_of_a_bin()
    within = match(field, bin_echoes, tight, robot=(19.0, 13.5))
    assert not within.ok and fits_elsewhere(field, bin_echoes, tight, within, robot=(19.0, 13.5)) is None
    # an unmapped wall's echoes (the estimate right) fit a mapped wall's corner 5 m off, most but not all of them:
    # no evidence (competition_field generated-hard-5 seed 0: the estimate 1 m off, withdrawn, 100 s lost)
    costmap, obstacle = site([(20.0, 10.0, 30.0, 20.0)])
    field = ObstacleDistance(costmap, obstacle)
    unmapped = np.concatenate([corner_echoes(np.random.default_rng(6))[:17],  # these fit the corner there,
                               arcs_on([(14.0 + 0.3 * k, 6.0) for k in range(7)])])  # these fit nothing
    unmapped = unmapped + np.array([-4.0, -3.0])
    within = match(field, unmapped, tight, robot=(12.0, 2.0))
    assert not within.ok and within.inliers == 0
    assert fits_elsewhere(field, unmapped, tight, within, robot=(12.0, 2.0)) is None
    # a fence's posts fit at every post: one place or another, all of them beyond the wrong fix's reach
    posts = [(x, 20.0, x + 0.6, 20.4) for x in np.arange(10.0, 40.0, 1.5)]
    costmap, obstacle = site(posts)
    field = ObstacleDistance(costmap, obstacle)
    seen = np.array([[(x + 0.15, 20.0), (x + 0.3, 20.0), (x + 0.45, 20.0)] for x in np.arange(19.0, 25.0, 1.5)
                     for _ in range(4)])  # each arc on its post's face
    seen += np.random.default_rng(5).normal(0.0, 0.02, seen.shape) + np.array([0.0, -3.0])
    within = match(field, seen, tight, robot=(22.0, 15.5))
    found = fits_elsewhere(field, seen, tight, within, robot=(22.0, 15.5))
    assert not within.ok and found is not None and not found.ok and found.shift[1] == pytest.approx(3.0, abs=0.25)
