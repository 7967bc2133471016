"""Footprint sweeps, the obstacle memory, the avoider and the collision monitor, on their own."""

import math

import numpy as np
import pytest

from robomagellan.functional.sonar import StuckSonarDetector, echo_points
from robomagellan.robot import SONAR_MODELS, Mount, Sonar, default_robot
from robomagellan.functional.trajectory.avoidance import (
    AvoidanceConfig, CollisionMonitor, Footprint, MonitorResult, ObstacleMemory, ReactiveAvoider, arc_poses,
    free_distance, free_distance_along, free_rotation, stopping_speed,
)

BRUCE = Footprint.rectangle(0.43, 0.30)


def test_free_distance_straight_ahead_is_the_gap_to_the_front_edge():
    points = np.array([[2.0, 0.0]])
    free = free_distance(points, np.array([0.0]), BRUCE, margin=0.1, horizon=3.0, step=0.01)
    assert free[0] == pytest.approx(2.0 - 0.215 - 0.1, abs=0.011)


def test_a_point_beside_the_straight_path_leaves_it_free_but_blocks_the_arc_toward_it():
    points = np.array([[1.0, 0.5]])
    free = free_distance(points, np.array([0.0, 0.8]), BRUCE, margin=0.1, horizon=3.0, step=0.02)
    assert free[0] == pytest.approx(3.0)  # 0.5 m to the left: the 0.25 m half-width plus margin passes
    assert free[1] < 1.0  # curving left runs into it


def test_an_arc_is_only_looked_at_up_to_a_quarter_turn():
    free = free_distance(np.zeros((0, 2)), np.array([0.0, 2.0]), BRUCE, 0.1, horizon=3.0)
    assert free == pytest.approx([3.0, math.pi / 4])


def test_a_point_already_inside_ahead_blocks_everything_one_behind_is_ignored():
    ahead = np.array([[0.25, 0.0]])
    behind = np.array([[-0.25, 0.1]])
    ks = np.array([-1.0, 0.0, 1.0])
    assert np.all(free_distance(ahead, ks, BRUCE, 0.1, 3.0) == 0.0)
    assert np.all(free_distance(behind, ks, BRUCE, 0.1, 3.0) > 0.7)


def test_free_rotation_sees_the_swinging_corners():
    # A post just beside the front-left corner: turning left swings the corner into it,
    # turning right swings it away.
    post = np.array([[0.16, 0.17]])
    assert free_rotation(post, BRUCE, 0.0, +1.0) < math.radians(10)
    assert free_rotation(post, BRUCE, 0.0, -1.0) == pytest.approx(math.pi / 2)
    assert free_rotation(np.array([[0.0, 0.5]]), BRUCE, 0.0, +1.0) == pytest.approx(math.pi / 2)


def test_stopping_speed_solves_reaction_plus_braking():
    v = stopping_speed(1.0, reaction_time=0.3, decel=1.0)
    assert v * 0.3 + v * v / 2 == pytest.approx(1.0)
    assert stopping_speed(0.0, 0.3, 1.0) == 0.0


def test_echo_points_span_the_cone_and_skip_no_echo():
    fan = default_robot().sonars
    assert [m.name for m in fan] == [f"us{k}" for k in range(1, 12)]
    assert math.degrees(fan[0].yaw) == pytest.approx(-90) and math.degrees(fan[10].yaw) == pytest.approx(90)
    ranges = [math.inf] * 11
    ranges[5] = 1.0  # us6, straight ahead
    ranges[0] = math.nan  # unknown: no points either
    pts = echo_points(fan, ranges, arc_points=3)
    assert pts.shape == (3, 2)
    assert np.hypot(pts[:, 0] - fan[5].x, pts[:, 1] - fan[5].y) == pytest.approx([1.0, 1.0, 1.0])
    assert pts[:, 1].min() < -0.15 and pts[:, 1].max() > 0.15  # +-10 degrees at 1 m


def test_memory_remembers_what_left_the_fan_and_forgets_what_a_sonar_sees_through():
    fan = default_robot().sonars
    memory = ObstacleMemory(lifetime=5.0)
    none = [math.inf] * 11
    ranges = list(none)
    ranges[5] = 1.0
    memory.remember((0.0, 0.0, 0.0), fan, ranges, echo_points(fan, ranges), now=0.0)
    assert len(memory) > 0
    # Turned 90 degrees left: the obstacle is now to the right, outside every cone that reports.
    side = list(none)
    side[0] = math.nan  # us1 (the right one) says nothing
    memory.remember((0.0, 0.0, math.pi / 2), fan, side, echo_points(fan, side), now=1.0)
    body = memory.body_points((0.0, 0.0, math.pi / 2))
    assert len(body) > 0 and np.all(body[:, 1] < -0.8)  # remembered on the right
    # Turn back: the front sonar now reads no echo through that place -> forgotten.
    memory.remember((0.0, 0.0, 0.0), fan, none, echo_points(fan, none), now=2.0)
    assert len(memory) == 0
    # And anything expires.
    memory.remember((0.0, 0.0, 0.0), fan, ranges, echo_points(fan, ranges), now=3.0)
    memory.remember((0.0, 0.0, math.pi), fan, [math.nan] * 11, np.zeros((0, 2)), now=9.0)
    assert len(memory) == 0


def test_the_avoider_keeps_a_clear_command_and_bends_around_a_post():
    avoider = ReactiveAvoider(BRUCE)
    clear = avoider.adjust(1.0, 0.0, np.zeros((0, 2)), max_speed=1.0)
    assert (clear.linear, clear.angular, clear.action) == (1.0, 0.0, "clear")
    post = np.array([[1.5, 0.0], [1.5, 0.1], [1.5, -0.1]])
    bent = avoider.adjust(1.0, 0.0, post, max_speed=1.0)
    assert bent.action == "bending" and bent.angular != 0.0 and avoider.engaged
    k = bent.angular / bent.linear
    assert free_distance(post, np.array([k]), BRUCE, 0.12, 3.0)[0] >= bent.clearance - 1e-9
    assert bent.linear <= stopping_speed(bent.clearance - 0.15, 0.3, 0.8) + 1e-9


def test_the_avoider_slows_in_front_of_a_wall_and_turns_when_blocked():
    wall = np.array([[0.8, y] for y in np.linspace(-3, 3, 61)])
    avoider = ReactiveAvoider(BRUCE)
    result = avoider.adjust(1.0, 0.0, wall, max_speed=1.0)
    assert result.linear < 0.5
    k = result.angular / result.linear
    assert free_distance(wall, np.array([k]), BRUCE, 0.12, 3.0)[0] >= result.clearance - 1e-9
    close = wall - [0.35, 0.0]  # 0.45 m ahead of the centre: no arc is worth driving
    result = avoider.adjust(0.5, 0.0, close, max_speed=1.0)
    assert result.action == "turning" and result.linear == 0.0 and result.angular != 0.0


def test_boxed_in_the_avoider_backs_off_a_little_then_gives_up():
    around = np.array([[0.3, y] for y in np.linspace(-0.5, 0.5, 11)]
                      + [[x, s * 0.25] for x in np.linspace(-0.2, 0.3, 6) for s in (-1, 1)])
    avoider = ReactiveAvoider(BRUCE, AvoidanceConfig(backoff_distance=0.2, backoff_retry=3.0))
    actions = [avoider.adjust(0.5, 0.0, around, max_speed=1.0, dt=0.5).action for _ in range(14)]
    # 0.2 m at 0.1 m/s, 0.5 s a call; blocked for 3 s; then another try
    assert actions == ["backing"] * 4 + ["blocked"] * 5 + ["backing"] * 4 + ["blocked"]
    walled_behind = np.vstack((around, [[-0.3, y] for y in np.linspace(-0.3, 0.3, 7)]))
    assert ReactiveAvoider(BRUCE).adjust(0.5, 0.0, walled_behind, max_speed=1.0).action == "blocked"


def test_the_collision_monitor_stops_forward_motion_and_unsafe_turns():
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    ahead = np.array([[0.215 + 0.05 + 0.1, 0.0]])  # 10 cm in front of the grown footprint
    r = monitor.check(0.5, 0.0, ahead)
    assert r.linear == 0.0 and "stopped" in r.reason
    assert monitor.check(0.5, 0.0, ahead + [0.3, 0.0]).reason == ""  # 40 cm: fine
    assert monitor.check(0.5, 0.0, np.array([[0.36, 0.6]])).linear == 0.5  # beside, not ahead
    corner_post = np.array([[0.16, 0.17]])
    assert monitor.check(0.0, 1.0, corner_post).angular == 0.0
    assert monitor.check(-0.5, 0.0, np.zeros((0, 2))).linear == 0.0  # fast reverse refused
    assert monitor.check(-0.1, 0.0, np.array([[-0.35, 0.0]])).linear == 0.0  # remembered post behind


def test_the_collision_monitor_passes_a_free_command_through_and_a_stop_is_a_whole_stop():
    """What the monitor answers, whole: a free command unchanged (forward, reverse, turning in place, still);
    a stop is zero on both wheels' terms (linear and angular) with its reason - not a speed left over."""
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    nothing = np.zeros((0, 2))
    for linear, angular in ((0.5, 0.3), (0.5, 0.0), (-0.1, -0.2), (-0.1, 0.0), (0.0, 1.0), (0.0, -1.0), (0.0, 0.0)):
        assert monitor.check(linear, angular, nothing) == MonitorResult(linear, angular)
    corner_post = np.array([[0.16, 0.17]])  # beside the front-left corner: turning left in place sweeps it
    assert monitor.check(0.0, 1.0, corner_post) == MonitorResult(0.0, 0.0, "turning in place would hit an "
                                                                           "obstacle: stopped")
    assert monitor.check(-0.1, 0.0, np.array([[-0.35, 0.0]])) == MonitorResult(
        0.0, 0.0, "obstacle within 0.15 m behind: stopped")
    ahead = np.array([[0.215 + 0.05 + 0.1, 0.0]])
    # stopped ahead, the turn is kept while the robot has room to turn in place (it is how it gets out) ...
    assert monitor.check(0.5, 0.4, ahead) == MonitorResult(0.0, 0.4, "obstacle within 0.15 m ahead: stopped")
    # ... and dropped when turning would sweep an obstacle too
    assert monitor.check(0.5, 1.0, np.vstack([ahead, corner_post])) == MonitorResult(
        0.0, 0.0, "obstacle within 0.15 m ahead: stopped")


def test_the_collision_monitor_follows_the_reversing_arc():
    """Reversing with a positive yaw rate the robot goes back and to the right (its path's centre is on its
    right): a post behind-right, clear of the straight reverse path, stops that arc and no other."""
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    post = np.array([[-0.275, -0.25]])
    assert monitor.check(-0.1, 0.5, post).linear == 0.0
    assert monitor.check(-0.1, 0.0, post) == MonitorResult(-0.1, 0.0)
    assert monitor.check(-0.1, -0.5, post) == MonitorResult(-0.1, -0.5)
    assert monitor.check(-0.1, -0.5, post * [1.0, -1.0]).linear == 0.0  # the mirror image, the mirror arc


@pytest.mark.parametrize("turn", [1.0, -1.0], ids=["left", "right"])
def test_the_collision_monitor_follows_the_commanded_arc_turning_either_way(turn):
    """A post off the front corner, beside the straight path: curving toward it stops the robot, curving
    away or going straight does not. Bruce's front corner (0.215, 0.15) grown by the 5 cm margin swings
    into a post at (0.24, 0.22) within the 15 cm stop distance on an arc of 0.5 m radius."""
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    post = np.array([[0.24, 0.22 * turn]])  # on the side the robot turns to
    toward = monitor.check(0.5, 1.0 * turn, post)
    assert toward.linear == 0.0 and toward.reason == "obstacle within 0.15 m ahead: stopped"
    away = monitor.check(0.5, -1.0 * turn, post)
    assert (away.linear, away.angular, away.reason) == (0.5, -1.0 * turn, "")
    assert monitor.check(0.5, 0.0, post).linear == 0.5  # straight: 0.22 m is beyond the 0.20 m half-width + margin


def _post_beyond_the_corner(gap: float, ahead_deg: float, turn: float) -> np.ndarray:
    """A post ``gap`` outside the circle Bruce's front corner sweeps turning in place, ``ahead_deg`` ahead of
    that corner in the direction of the turn (``turn`` = +1 left, -1 right): the corner passes it at ``gap``."""
    corner = math.atan2(0.15, 0.215)  # the front-left corner's direction
    radius = math.hypot(0.215, 0.15) + gap
    bearing = corner + math.radians(ahead_deg)
    return np.array([[radius * math.cos(bearing), turn * radius * math.sin(bearing)]])


@pytest.mark.parametrize("turn", [1.0, -1.0], ids=["left", "right"])
def test_the_collision_monitor_lets_a_turn_in_place_pass_a_post_by_half_its_margin(turn):
    """A turn in place only swings the corners: it is refused when one would pass within half the monitor's
    margin (2.5 cm of the 5 cm) of an echo in its next 5 degrees, and allowed otherwise - it is how a robot
    stopped in front of something gets out. Stopped ahead, the turn is kept only with 10 degrees of room."""
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    refused = MonitorResult(0.0, 0.0, "turning in place would hit an obstacle: stopped")
    # the corner passes 2 cm from a post just ahead of it: within 2.5 cm, refused either way of computing it
    assert monitor.check(0.0, turn, _post_beyond_the_corner(0.02, 4.5, turn)) == refused
    # 4 cm: more than half the margin (though less than the margin itself): allowed
    assert monitor.check(0.0, turn, _post_beyond_the_corner(0.04, 4.5, turn)) == MonitorResult(0.0, turn)
    # turning away from either post sweeps nothing
    assert monitor.check(0.0, -turn, _post_beyond_the_corner(0.02, 4.5, turn)) == MonitorResult(0.0, -turn)
    # 2 cm, 11 degrees ahead: the corner turns 6 degrees before it is within 2.5 cm - enough for the next
    # control ticks (refused below 5 degrees) ...
    six_degrees = _post_beyond_the_corner(0.02, 11.0, turn)
    assert monitor.check(0.0, turn, six_degrees) == MonitorResult(0.0, turn)
    assert monitor.check(0.0, turn, _post_beyond_the_corner(0.02, 8.0, turn)) == refused  # 3 degrees: not
    # ... but stopped in front of a wall the turn is kept only with at least 10 degrees of room
    wall = np.array([[0.215 + 0.05 + 0.1, 0.0]])
    stopped = "obstacle within 0.15 m ahead: stopped"
    for room in (six_degrees, _post_beyond_the_corner(0.02, 13.0, turn)):  # 6 and 9 degrees: not enough
        assert monitor.check(0.5, turn, np.vstack([wall, room])) == MonitorResult(0.0, 0.0, stopped)
    assert monitor.check(0.5, turn, np.vstack([wall, _post_beyond_the_corner(0.02, 17.0, turn)])) == (
        MonitorResult(0.0, turn, stopped))
    # and the room is judged by the same half margin
    assert monitor.check(0.5, turn, np.vstack([wall, _post_beyond_the_corner(0.04, 4.5, turn)])) == (
        MonitorResult(0.0, turn, stopped))
    assert monitor.check(0.5, turn, np.vstack([wall, _post_beyond_the_corner(0.02, 4.5, turn)])) == (
        MonitorResult(0.0, 0.0, stopped))


@pytest.mark.parametrize("turn", [1.0, -1.0], ids=["left", "right"])
def test_the_turn_in_place_check_follows_the_corner_to_the_degree_at_any_turn_rate(turn):
    """Where the swinging corner comes within half the margin decides, not the turn rate: a post the corner
    passes 2.35 cm off at 3 degrees of the turn refuses it, one it passes 2.35 cm off at 8 degrees leaves the
    6 degrees a turn needs - at 0.5 rad/s as at 1 rad/s."""
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    for rate in (0.5, 1.0):
        assert monitor.check(0.0, rate * turn, _post_beyond_the_corner(0.0235, 3.0, turn)).reason == (
            "turning in place would hit an obstacle: stopped")
        assert monitor.check(0.0, rate * turn, _post_beyond_the_corner(0.0235, 8.0, turn)) == (
            MonitorResult(0.0, rate * turn))
        assert monitor.check(0.0, rate * turn, _post_beyond_the_corner(0.02, 4.5, turn)).linear == 0.0
        assert monitor.check(0.0, rate * turn, _post_beyond_the_corner(0.02, 4.5, turn)).angular == 0.0


def test_the_collision_monitor_refuses_a_fast_reverse_whole_and_takes_a_millimetre_a_second_for_standing_still():
    """A reverse faster than max_reverse is a whole stop with its reason; |linear| up to 1 mm/s and |angular|
    up to 1e-6 rad/s are standing still (no sweep: nothing moves), whatever is around."""
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05, max_reverse=0.1)
    nothing = np.zeros((0, 2))
    assert monitor.check(-0.2, 0.3, nothing) == MonitorResult(0.0, 0.0, "reverse faster than 0.10 m/s refused")
    touching_ahead = np.array([[0.215 + 0.01, 0.0]])
    touching_behind = np.array([[-0.215 - 0.01, 0.0]])
    corner_post = np.array([[0.16, 0.17]])
    assert monitor.check(1e-3, 0.0, touching_ahead) == MonitorResult(1e-3, 0.0)
    assert monitor.check(-1e-3, 0.0, touching_behind) == MonitorResult(-1e-3, 0.0)
    assert monitor.check(0.0, 1e-6, corner_post) == MonitorResult(0.0, 1e-6)
    # and just beyond: moving
    assert monitor.check(2e-3, 0.0, touching_ahead).linear == 0.0
    assert monitor.check(-2e-3, 0.0, touching_behind).linear == 0.0
    assert monitor.check(0.0, 2e-6, corner_post).angular == 0.0
    # stopped ahead, a 1e-6 rad/s turn is no turn to keep
    wall = np.array([[0.215 + 0.05 + 0.1, 0.0]])
    assert monitor.check(0.5, 1e-6, wall) == MonitorResult(0.0, 0.0, "obstacle within 0.15 m ahead: stopped")


def test_an_echo_on_the_footprints_outline_is_no_error_for_the_turn_check():
    """An echo exactly on the outline (distance 0: the bumper's business) is left out of the turn check, as one
    inside is, without an error."""
    on_the_front_edge = np.array([[0.215, 0.05]])
    assert free_rotation(on_the_front_edge, BRUCE, 0.025, 1.0) == pytest.approx(math.pi / 2)
    # with an echo the turn does reach (the left side's middle swings into it after ~30 degrees) ...
    beside = np.array([[0.0, 0.2]])
    alone = free_rotation(beside, BRUCE, 0.025, 1.0)
    assert math.radians(20.0) < alone < math.radians(35.0)
    assert free_rotation(np.vstack([on_the_front_edge, beside]), BRUCE, 0.025, 1.0) == alone
    monitor = CollisionMonitor(BRUCE, stop_distance=0.15, margin=0.05)
    assert monitor.check(0.0, 1.0, np.vstack([on_the_front_edge, beside])) == MonitorResult(0.0, 1.0)


def test_echo_points_start_at_each_sonars_mount():
    model = SONAR_MODELS["hc_sr04"]
    mounts = (Sonar("us6", Mount(0.25, 0.0, 0.0), model), Sonar("us11", Mount(0.15, 0.245, math.pi / 2), model))
    pts = echo_points(mounts, [1.0, math.inf], arc_points=1)
    assert pts == pytest.approx(np.array([[1.25, 0.0]]))
    pts = echo_points(mounts, [math.nan, 0.5], arc_points=1)
    assert pts == pytest.approx(np.array([[0.15, 0.745]]))


def test_a_reading_that_does_not_shorten_as_the_robot_closes_in_is_stuck():
    front, side = default_robot().sonars[5], default_robot().sonars[10]
    detector = StuckSonarDetector(distance=0.5, readings=3)
    assert not detector.stuck(front, 2.0, (0.0, 0.0, 0.0))
    assert not detector.stuck(front, 2.0, (0.4, 0.0, 0.0))
    assert detector.stuck(front, 2.0, (0.6, 0.0, 0.0))  # 0.6 m closer, the same 2.0 m: stuck
    assert not detector.stuck(front, 1.4, (0.6, 0.0, 0.0))  # it changed: fine again
    assert not detector.stuck(side, 1.0, (0.0, 0.0, 0.0))
    assert not detector.stuck(side, 1.0, (3.0, 0.0, 0.0))  # driving past a wall: a side sonar may read constant
    assert not detector.stuck(front, math.inf, (5.0, 0.0, 0.0)) and not detector.stuck(front, math.inf, (9.0, 0, 0))


def test_a_reading_that_stays_while_the_robot_turns_away_is_stuck_but_not_before_enough_readings():
    front = default_robot().sonars[5]
    detector = StuckSonarDetector(readings=8)
    headings = np.radians(np.arange(0.0, 80.0, 8.0))  # turning in place, a reading every 8 degrees
    stuck = [detector.stuck(front, 0.53, (0.0, 0.0, float(h))) for h in headings]
    # 45 degrees turned (twice the 20-degree cone) and 8 identical readings: stuck from the 8th on
    assert stuck == [False] * 7 + [True] * 3
    # the same reading read again (not a new one) does not count as another
    again = StuckSonarDetector(readings=8)
    assert not any(again.stuck(front, 0.53, (0.0, 0.0, float(h)), fresh=k == 0) for k, h in enumerate(headings))


def test_an_echo_ahead_but_beside_the_arc_slows_the_robot_to_a_speed_it_can_stop_from():
    # brasilia_block seed 13: a resident walking across the route, seen 0.5 m away 40 degrees to the left
    # while the arc curved right - the arc was clear, so the robot drove on at 1 m/s into them
    avoider = ReactiveAvoider(BRUCE)
    c = avoider.config
    person = np.array([[BRUCE.front + 0.5 * math.cos(math.radians(40)), 0.5 * math.sin(math.radians(40))]])
    result = avoider.adjust(1.0, -0.3, person, max_speed=1.0)
    near = float(BRUCE.distance(person).min())
    # from the command's speed it brakes (after the reaction time) before the stop distance
    v = result.linear
    assert 0.0 < v < 0.6
    assert v * c.reaction_time + v * v / (2 * c.decel) <= near - c.stop_distance + 1e-9
    # the same echo off to the side (beyond the sector ahead) or behind does not slow it
    beside = np.array([[0.1, 0.5]])
    assert avoider.adjust(1.0, -0.3, beside, max_speed=1.0).linear == pytest.approx(1.0)
    assert ReactiveAvoider(BRUCE).proximity_limit(np.array([[-0.6, 0.0]]), 1.0) == 1.0
    # and nothing at all: no limit
    assert ReactiveAvoider(BRUCE).proximity_limit(np.zeros((0, 2)), 0.8) == 0.8


def _sweep_every_point(points, curvatures, footprint, margin, horizon, step=0.05, max_turn=math.pi / 2):
    """free_distance as first written: every point against every sample pose (the reference)."""
    curvatures = np.asarray(curvatures, dtype=float)
    limits = np.minimum(horizon, max_turn / np.maximum(np.abs(curvatures), 1e-9))
    if len(points) == 0:
        return limits
    now = footprint.distance(points)
    if np.any((now <= 0.0) & (points[:, 0] >= 0.0)):
        return np.zeros_like(curvatures)
    keep = (now > 0.0) & (np.hypot(points[:, 0], points[:, 1]) <= horizon + footprint.radius + margin)
    pts, now = points[keep], now[keep]
    if len(pts) == 0:
        return limits
    threshold = np.minimum(margin, now - 1e-9)
    s = np.arange(step, horizon + 1e-9, step)
    x, y, h = arc_poses(curvatures, s)
    c, sn = np.cos(h)[..., None], np.sin(h)[..., None]
    dx = pts[None, None, :, 0] - x[..., None]
    dy = pts[None, None, :, 1] - y[..., None]
    gap = footprint.distance(np.stack((c * dx + sn * dy, -sn * dx + c * dy), axis=-1))
    hit = ((gap < threshold) | (gap <= 0.0)).any(axis=2)
    hit &= s[None, :] <= limits[:, None] + 1e-9
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
    return np.maximum(np.where(first >= 0, s[np.maximum(first, 0)] - step, limits), 0.0)


@pytest.mark.parametrize("seed", range(6))
def test_setting_aside_the_points_beside_the_arcs_changes_no_bit(seed):
    """free_distance skips points no arc can reach; its answer is the full sweep's, bit for bit."""
    rng = np.random.default_rng(seed)
    fans = [np.linspace(-2.0, 2.0, 25), np.array([0.0]), np.array([1e-7]), np.array([-0.3]), np.array([1.7])]
    for trial in range(60):
        n = int(rng.integers(1, 120))
        # clutter everywhere, plus points placed just outside and just inside a straight or bent path
        points = rng.uniform(-4.0, 4.0, size=(n, 2))
        edge = BRUCE.half_width + 0.12 + rng.normal(0.0, 0.02, size=(8, 1))
        beside = np.hstack((rng.uniform(0.3, 3.0, size=(8, 1)), edge * rng.choice([-1, 1], (8, 1))))
        points = np.vstack((points, beside))
        if trial % 10 == 0:
            points = np.vstack((points, [[0.2, 0.0]]))  # touching ahead: everything blocked
        for ks in fans:
            for horizon, step, margin in ((3.0, 0.1, 0.12), (0.2, 0.025, 0.05)):
                gaps = BRUCE.distance(points) if trial % 2 else None
                got = free_distance(points, ks, BRUCE, margin, horizon, step, gaps=gaps)
                want = _sweep_every_point(points, ks, BRUCE, margin, horizon, step)
                assert got.tobytes() == want.tobytes(), (trial, ks, horizon)


class _EveryPairMemory:
    """ObstacleMemory as first written: every point's bearing to every sonar (the reference)."""

    def __init__(self, memory: ObstacleMemory) -> None:
        self.m = memory  # its settings
        self.points: dict = {}

    def remember(self, pose, mounts, ranges, echoes_body, now):
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        if self.points:
            keys = list(self.points)
            world = np.array([self.points[k][:2] for k in keys])
            body = np.stack((c * (world[:, 0] - x) + s * (world[:, 1] - y),
                             -s * (world[:, 0] - x) + c * (world[:, 1] - y)), axis=1)
            stamps = np.array([self.points[k][2] for k in keys])
            drop = (now - stamps > self.m.lifetime) | (np.hypot(body[:, 0], body[:, 1]) > self.m.radius)
            looking = [(m, r) for m, r in zip(mounts, ranges) if not math.isnan(r)]
            if looking:
                mx, my, yaw, half, seen = (np.array(v) for v in zip(*(
                    (m.x, m.y, m.yaw, self.m.clear_cone * m.field_of_view / 2,
                     min(r, m.max_range) - self.m.clear_tolerance)
                    for m, r in looking)))
                rx, ry = body[:, :1] - mx, body[:, 1:] - my
                bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(ry, rx) - yaw))))
                drop |= ((bearing <= half) & (np.hypot(rx, ry) < seen)).any(axis=1)
            for key, d in zip(keys, drop):
                if d:
                    del self.points[key]
        for bx, by in echoes_body:
            wx, wy = x + c * bx - s * by, y + s * bx + c * by
            self.points[(math.floor(wx / self.m.cell), math.floor(wy / self.m.cell))] = (wx, wy, now)

    def body_points(self, pose):
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        world = np.array([p[:2] for p in self.points.values()]).reshape(-1, 2)
        return np.stack((c * (world[:, 0] - x) + s * (world[:, 1] - y),
                         -s * (world[:, 0] - x) + c * (world[:, 1] - y)), axis=1)


@pytest.mark.parametrize("seed", range(4))
def test_the_memory_keeps_and_forgets_the_same_points_as_checking_every_pair(seed):
    """Bearings only for the pairs in range: the same points kept, in the same order, to the bit."""
    rng = np.random.default_rng(seed)
    fan = default_robot().sonars
    memory = ObstacleMemory(lifetime=2.0)
    reference = _EveryPairMemory(memory)
    pose = np.zeros(3)
    echoes = None
    for tick in range(300):
        pose += (rng.normal(0.05, 0.02), rng.normal(0.0, 0.02), rng.normal(0.0, 0.05))
        ranges = list(rng.uniform(0.1, 5.0, size=len(fan)))
        for k in rng.choice(len(fan), size=int(rng.integers(0, 4)), replace=False):
            ranges[k] = [math.nan, math.inf][int(rng.integers(2))]
        # every other tick the same sweep again (the sonars run at half the control rate)
        echoes = echo_points(fan, ranges) if tick % 2 == 0 else echoes
        for m in (memory, reference):
            m.remember(tuple(pose), fan, ranges, echoes, now=0.05 * tick)
        assert len(memory) == len(reference.points)
        assert memory.body_points(tuple(pose)).tobytes() == reference.body_points(tuple(pose)).tobytes()
    assert len(memory) > 20  # the test saw a full memory, not an empty one


def test_one_arcs_free_distance_as_a_float_is_the_arrays_answer_with_or_without_points():
    """free_distance_along works out the empty case on floats: the same bits as free_distance."""
    rng = np.random.default_rng(11)
    ks = [0.0, -0.0, 1e-9, 5e-10, -1e-7, 0.3, -1.7, 2.0, 40.0, 1e12, math.inf, -math.inf, math.nan,
          *rng.normal(0.0, 1.5, 200), *rng.uniform(-1e-8, 1e-8, 20)]
    for k in ks:
        for points in (np.zeros((0, 2)), rng.uniform(-3.0, 3.0, size=(int(rng.integers(1, 30)), 2))):
            for horizon, step, margin, max_turn in ((3.0, 0.1, 0.12, math.pi / 2), (0.2, 0.025, 0.05, math.pi / 2),
                                                    (1.0, 0.05, 0.1, 0.7)):
                got = free_distance_along(points, k, BRUCE, margin, horizon, step, max_turn)
                want = float(free_distance(points, np.array([k]), BRUCE, margin, horizon, step, max_turn)[0])
                assert type(got) is float
                assert got == want or (math.isnan(got) and math.isnan(want)), (k, len(points), horizon)


def test_someone_walking_at_the_robot_is_stepped_away_from_not_waited_for():
    from robomagellan.functional.trajectory.avoidance import Mover, dodge

    # someone 2.5 m dead ahead walking at the robot at 1.2 m/s; the robot wants to drive on at 0.5 m/s
    ahead = [Mover(2.5, 0.0, -1.2, 0.0)]
    step = dodge((0.5, 0.0), ahead, np.zeros((0, 2)), BRUCE, 0.12)
    assert step is not None and step.action == "dodging"
    # the step it takes keeps it out of their way for the next 2.5 s (its body a disc round it)
    v, w = step.linear, step.angular
    for t in np.arange(0.1, 2.5, 0.1):
        x, y = (v * t, 0.0) if abs(w) < 1e-6 else (v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)))
        assert math.hypot(2.5 - 1.2 * t - x, -y) - 0.3 - BRUCE.radius > 0.0
    # a wall along its left: it steps the other way
    wall = np.array([[x, 0.45] for x in np.arange(-1.0, 3.0, 0.1)])
    right = dodge((0.5, 0.0), ahead, wall, BRUCE, 0.12)
    assert right is not None and right.angular <= 0.0
    # someone walking away, or passing well clear: nothing to dodge
    assert dodge((0.5, 0.0), [Mover(2.5, 0.0, 1.2, 0.0)], np.zeros((0, 2)), BRUCE, 0.12) is None
    assert dodge((0.5, 0.0), [Mover(2.5, 3.0, -1.2, 0.0)], np.zeros((0, 2)), BRUCE, 0.12) is None


@pytest.mark.parametrize("robot_speed", [0.0, 0.5])
@pytest.mark.parametrize("walker_speed", [1.0, 1.4])
@pytest.mark.parametrize("offset", [0.0, 0.2, 0.3])
def test_someone_walking_head_on_beside_a_wall_is_stepped_away_from_in_time(robot_speed, walker_speed, offset):
    """The dodge followed tick by tick (the robot speeding up at 0.8 m/s^2, turning at up to 4 rad/s^2) while
    someone walks straight at it from 3 m, ``offset`` to its left, a wall 0.75 m to its right: it leaves their
    line before they arrive. From the slow motions alone (0.7 m/s at most) there was no way out in time: walked
    into (competition_field generated-hard-5, walker_3 along the site's edge). And a motion is judged by where
    it leaves the robot too (DodgeConfig.standing): at 0.5 m/s with them 0.3 m left, motions that only put
    off their arrival kept them clear for the 2.5 s looked at and were taken one after another (a tight circle,
    a slow back-off, slow straight on), and the way out came too late (walked into before it)."""
    from robomagellan.functional.trajectory.avoidance import Mover, dodge

    dt, wall_y = 0.05, -0.75
    x = y = heading = 0.0
    v, w = robot_speed, 0.0
    px, py = 3.0, offset
    previous, closest = None, math.inf
    for _ in range(int(4.0 / dt)):
        c, s = math.cos(heading), math.sin(heading)
        dx, dy = px - x, py - y
        walker = Mover(c * dx + s * dy, -s * dx + c * dy, -walker_speed * c, walker_speed * s)
        along = np.arange(x - 3.0, x + 5.0, 0.1)  # the wall as the sonars and the memory have it
        wx, wy = c * (along - x) + s * (wall_y - y), -s * (along - x) + c * (wall_y - y)
        wall = np.column_stack((wx, wy))[(np.hypot(wx, wy) < 4.0) & (wx > -0.3)]
        step = dodge((robot_speed, 0.0), [walker], wall, BRUCE, 0.12, previous=previous, elapsed=dt)
        want_v, want_w = (robot_speed, 0.0) if step is None else (step.linear, step.angular)
        previous = None if step is None else step.motion or None
        v = min(want_v, v + 0.8 * dt) if want_v > v else max(want_v, v - 3.0 * dt)
        w += max(-4.0 * dt, min(4.0 * dt, want_w - w))
        heading += w * dt
        x, y = x + v * math.cos(heading) * dt, y + v * math.sin(heading) * dt
        px -= walker_speed * dt
        bx, by = c * (px - x) + s * (py - y), -s * (px - x) + c * (py - y)
        closest = min(closest, float(BRUCE.distance(np.array([[bx, by]]))[0]) - 0.25)
        assert abs(y - wall_y) > BRUCE.half_width, "into the wall"
    assert closest > 0.05
