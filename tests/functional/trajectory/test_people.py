"""The people tracker: echoes that move over the ground are people, whichever sonar sees them and however the
robot moves; walls, posts and corridors are not, however it drives past them."""

import math

import pytest

from robomagellan.functional.trajectory.people import PersonTracker
from robomagellan.robot import default_robot

FAN = default_robot().sonars
SPECULAR = math.radians(75.0)


def sonar_ranges(pose, walls=(), discs=()):
    """What each sonar of the fan reads at ``pose``: the nearest echoing surface over 9 rays across its cone
    (walls heard only within 75 degrees of their normal, as the simulator's sonars), inf when none within
    range. ``walls``: segments ((x0, y0), (x1, y1)); ``discs``: (x, y, radius)."""
    x, y, th = pose
    out = []
    for m in FAN:
        sx = x + m.x * math.cos(th) - m.y * math.sin(th)
        sy = y + m.x * math.sin(th) + m.y * math.cos(th)
        best = math.inf
        for k in range(9):
            a = th + m.yaw + m.field_of_view * (k / 8 - 0.5)
            dx, dy = math.cos(a), math.sin(a)
            for cx, cy, radius in discs:  # a disc reflects straight back from its near side
                fx, fy = cx - sx, cy - sy
                along = fx * dx + fy * dy
                miss = fx * dy - fy * dx
                if along > 0 and abs(miss) < radius:
                    best = min(best, along - math.sqrt(radius * radius - miss * miss))
            for (x0, y0), (x1, y1) in walls:
                ex, ey = x1 - x0, y1 - y0
                den = dx * ey - dy * ex
                if abs(den) < 1e-12:
                    continue
                t = ((x0 - sx) * ey - (y0 - sy) * ex) / den
                u = ((x0 - sx) * dy - (y0 - sy) * dx) / den
                normal = math.atan2(ex, -ey)
                incidence = abs(math.remainder(a - normal, math.pi))
                if t > 0 and 0 <= u <= 1 and min(incidence, math.pi - incidence) <= SPECULAR:
                    best = min(best, t)
        out.append(round(best, 2) if best <= m.max_range else math.inf)
    return out


def run(motion, seconds, walls=(), walkers=()):
    """The tracker fed at 10 Hz: ``motion(t)`` the robot's pose, ``walkers`` (x0, y0, vx, vy) walking on;
    returns [(t, people, truth)] where truth is each walker's centre then."""
    tracker = PersonTracker(FAN)
    out = []
    for tick in range(int(round(seconds * 10))):
        t = 0.1 * tick
        pose = motion(t)
        truth = [(x0 + vx * t, y0 + vy * t) for x0, y0, vx, vy in walkers]
        tracker.add(sonar_ranges(pose, walls, [(wx, wy, 0.25) for wx, wy in truth]), t, pose)
        out.append((t, tracker.people(t), truth))
    return out


def first_seen(history):
    return next((t for t, people, _ in history if people), None)


def test_someone_crossing_from_the_side_is_seen_while_the_robot_cruises():
    # the robot along x at 1.2 m/s; someone 3.5 m to its right and 3 m ahead walks across its path at 1.4 m/s
    history = run(lambda t: (1.2 * t, 0.0, 0.0), 2.5, walkers=[(3.0, -3.5, 0.0, 1.4)])
    seen = first_seen(history)
    assert seen is not None and seen < 1.2  # seen by the side sonars, well before they reach the path
    t, (person,), ((wx, wy),) = history[-1]
    assert math.hypot(person.x - wx, person.y - wy) < 0.4  # where they are ...
    assert person.vx == pytest.approx(0.0, abs=0.3) and person.vy == pytest.approx(1.4, abs=0.3)  # ... and how


def test_someone_walking_slowly_at_the_robot_is_seen_while_it_turns_on_the_spot():
    history = run(lambda t: (0.0, 0.0, 0.8 * t), 2.0, walkers=[(3.0, 0.0, -0.7, 0.0)])
    seen = first_seen(history)
    assert seen is not None and seen < 1.0
    t, (person,), ((wx, wy),) = history[-1]
    assert math.hypot(person.x - wx, person.y - wy) < 0.4
    assert person.vx == pytest.approx(-0.7, abs=0.3) and person.vy == pytest.approx(0.0, abs=0.3)


def test_someone_standing_is_no_one_walking():
    history = run(lambda t: (0.3 * t, 0.0, 0.0), 3.0, walkers=[(3.0, 0.5, 0.0, 0.0)])
    assert first_seen(history) is None


@pytest.mark.parametrize("place", ["a wall beside the path", "a 2 m corridor", "posts", "a wall, turning"])
def test_walls_and_posts_are_no_one(place):
    posts = [(x, 0.9 * side, 0.15) for x in (2.0, 4.0, 6.0) for side in (-1, 1)]
    walls, discs, motion = {
        "a wall beside the path": ([((-1.0, -1.2), (12.0, -1.2))], [], lambda t: (1.2 * t, 0.0, 0.0)),
        # 0.85 m either side: the front sonars hear the walls at grazing angles only now and then
        "a 2 m corridor": ([((-1.0, -1.0), (12.0, -1.0)), ((-1.0, 1.0), (12.0, 1.0))], [],
                           lambda t: (1.2 * t, 0.05 * math.sin(t), 0.03 * math.sin(2 * t))),
        "posts": ([], posts, lambda t: (1.0 * t, 0.0, 0.2 * math.sin(t))),
        # on the spot 1 m from a wall's corner, turning one way then the other
        "a wall, turning": ([((1.0, -3.0), (1.0, 0.5)), ((1.0, 0.5), (4.0, 0.5))], [],
                            lambda t: (0.0, 0.0, 1.2 * math.sin(0.6 * t))),
    }[place]
    tracker = PersonTracker(FAN)
    for tick in range(80):
        t = 0.1 * tick
        pose = motion(t)
        tracker.add(sonar_ranges(pose, walls, discs), t, pose)
        assert not tracker.people(t), f"{place}: someone at {tracker.people(t)} at {t:.1f} s"
