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


def test_someone_crossing_in_front_of_the_robot_standing_is_seen_as_they_come_into_a_sonar_s_cone():
    # 2.5 m ahead, left to right at 1.2 m/s, the robot standing (waiting for a route): each sonar's earlier
    # readings from the same place saw its whole cone empty, its edge too
    history = run(lambda t: (0.0, 0.0, 0.0), 2.0, walkers=[(2.5, 2.0, 0.0, -1.2)])
    seen = first_seen(history)
    assert seen is not None and seen < 1.0
    t, (person,), ((wx, wy),) = history[-1]
    assert math.hypot(person.x - wx, person.y - wy) < 0.4
    assert person.vx == pytest.approx(0.0, abs=0.3) and person.vy == pytest.approx(-1.2, abs=0.3)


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


def box_walls(cx, cy, half_length, half_width, angle):
    """The four faces of a box (segments), as the simulator's Box."""
    u, v = (math.cos(angle), math.sin(angle)), (-math.sin(angle), math.cos(angle))
    corners = [(cx + a * half_length * u[0] + b * half_width * v[0], cy + a * half_length * u[1] + b * half_width * v[1])
               for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    return [(corners[k], corners[(k + 1) % 4]) for k in range(4)]


@pytest.mark.parametrize("angle, offset", [(0.26, -0.4), (2.88, 0.4)])
def test_a_box_driven_at_is_no_one_as_its_far_corner_comes_into_a_cone_s_edge(angle, offset):
    """A box askew across the path: as the robot drives at it, the box's far corner (at the end of a face seen
    edge-on) comes into a side sonar's cone at its very edge; earlier readings of that sonar, a degree or two
    further round, saw nothing there. (Before the cones' edges counted as seen empty only well inside them,
    that was someone walking, and the dodge and the slow-down near people left the robot turning on the spot
    beside the box until the time ran out: test_trajectory_module's box on the route, seed 1.)"""
    walls = box_walls(7.0, offset, 0.25, 0.8, angle)
    tracker = PersonTracker(FAN)
    for tick in range(50):  # 1 m/s to 1.8 m from its near face
        t = 0.1 * tick
        pose = (1.0 * t, 0.0, 0.0)
        tracker.add(sonar_ranges(pose, walls), t, pose)
        assert not tracker.people(t), f"someone at {tracker.people(t)} at {t:.1f} s"


def test_the_way_someone_crossing_the_fan_walks_is_known_within_20_degrees():
    """Walkers at 1.4 m/s from 2.5-3.5 m ahead-left, five headings across the fan, the robot standing or driving
    at 0.5 or 1 m/s: the direction the tracker gives them, over the 2 s, is within 20 degrees (median) in all but
    two of the 45 cases. An echo puts them anywhere across its cone: the place nearest the track's prediction,
    fitted to a line, made a wrong first guess confirm itself (10 of these 45 were over 20 degrees)."""
    off = []
    for heading in (200, 215, 230, 245, 260):
        for start in ((3.0, 2.0), (2.5, 1.5), (3.5, 2.5)):
            for speed in (0.0, 0.5, 1.0):
                a = math.radians(heading)
                history = run(lambda t: (speed * t, 0.0, 0.0), 2.0,
                              walkers=[(*start, 1.4 * math.cos(a), 1.4 * math.sin(a))])
                errors = sorted(abs(math.degrees(math.remainder(math.atan2(p.vy, p.vx) - a, math.tau)))
                                for _, people, _ in history for p in people)
                if not errors or errors[len(errors) // 2] > 20.0:
                    off.append((heading, start, speed, errors[len(errors) // 2] if errors else None))
    assert len(off) <= 2, off


def test_a_thin_post_beside_the_path_is_no_one_walking():
    """A post 0.1 m wide, 0.1-1.55 m beside the path, driven past at 0.5-1.4 m/s: from afar it slips between what
    the beam hears, then its echo comes where earlier readings saw nothing - as someone's would. One thin thing
    standing still explains its echoes, so it is no one (25 of these 90 were someone walking)."""
    seen = []
    for k in range(30):
        side = 0.1 + 0.05 * k
        for speed in (0.5, 1.0, 1.4):
            tracker = PersonTracker(FAN)
            for tick in range(int(7.0 / speed * 10)):
                t = 0.1 * tick
                pose = (speed * t, 0.0, 0.0)
                tracker.add(sonar_ranges(pose, (), [(8.0, side, 0.05)]), t, pose)
                if tracker.people(t):
                    seen.append((round(side, 2), speed, round(t, 1)))
                    break
    assert not seen, seen


def test_the_way_someone_crossing_walks_is_among_the_tracker_s_walks_while_the_robot_turns():
    """Walkers at 1.2 m/s from 3 m ahead-left (40-80 degrees), crossing at three angles, the robot driving (1.2 m/s
    then standing, or 0.5 m/s on) for a second, then turning either way: the walk nearest theirs among the ones
    the tracker gives (:attr:`Person.others` too - what the dodge keeps clear of) is within 20 degrees of it
    (median over each case). A fit that stopped as soon as one start failed a step, with the others settled, kept
    a shallow walk beside the deeper one it was sliding to (2 of these 36 were 71 degrees off); and heard at one
    cone's edge, the robot turning, two walks 25 degrees apart explain the echoes alike (brasilia_block
    generated-hard-1 seed 2: the tracker's had them pass ahead, and the robot drove on into their side)."""

    def motion(v0, v1, w):
        def pose(t):
            if t <= 1.0:
                return (v0 * t, 0.0, 0.0)
            d = t - 1.0
            return (v0 + v1 / w * math.sin(w * d), v1 / w * (1 - math.cos(w * d)), w * d)
        return pose

    off = []
    for bearing in (40, 60, 80):
        for cross in (-40, 0, 40):
            for w in (0.6, -1.2):
                for v0, v1 in ((1.2, 0.0), (0.5, 0.5)):
                    b = math.radians(bearing)
                    a = b + math.pi + math.radians(cross)
                    history = run(motion(v0, v1, w), 3.0,
                                  walkers=[(3.0 * math.cos(b), 3.0 * math.sin(b), 1.2 * math.cos(a), 1.2 * math.sin(a))])
                    errors = sorted(
                        min(abs(math.degrees(math.remainder(math.atan2(vy, vx) - a, math.tau)))
                            for _, _, vx, vy in ((p.x, p.y, p.vx, p.vy), *p.others))
                        for t, people, truth in history if t >= 1.0
                        for p in people if math.dist((p.x, p.y), truth[0]) < 1.2)
                    if errors and errors[len(errors) // 2] > 20.0:
                        off.append((bearing, cross, w, v0, v1, round(errors[len(errors) // 2])))
    assert not off, off
