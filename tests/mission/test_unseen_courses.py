"""The RoboMagellan run on small courses, one per way courses it had never seen made it fail (issue 16).

Each course is a site of its own (a white field, walls where the test puts
them) with ``robomagellan_multi.fsm`` run on it whole - buttons, GPS,
camera, sonars - and everything asserted on the simulator's ground truth:

- a 2 m gap in a wall, the way round 12 m longer: driven through;
- a 2 m x 30 m corridor between two buildings, the way round twice as long:
  driven through, at speed;
- an unmapped crate beside the cone and a post on the way in: touched, the
  cone alone;
- someone walking down the route at the robot: never touched;
- someone crossing the route from the side at a brisk walk while the robot
  cruises, and someone walking slowly at it while it turns on the spot at the
  start: never touched either (the sonars saw neither as a person before the
  echo tracker: the robot stopped in their way and was walked into);
- a bonus cone touched on the way: not moved (RoboGames voids a moved one),
  and not taken for an obstacle once touched;
- a 5 m CEP receiver: the robot sets off at once, not after minutes;
- the front sonar frozen on an echo, and frozen on no echo: found, and the
  robot carries on at the speed the others allow.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest

from robomagellan.app import RunConfig, run
from robomagellan.mission.course_check import fastest_possible
from robomagellan.sim import SimBackend

from ..sim.simkit import write_course

BEHAVIOUR = Path(__file__).resolve().parents[2] / "behaviours" / "robomagellan_multi.fsm"
BUTTONS = """buttons:
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
"""


def drive(tmp_path: Path, body: str, *, walls=(), width: float = 40.0, height: float = 20.0, seed: int = 0,
          on_start=None):
    """``robomagellan_multi.fsm`` on a course of its own; (report, backend, fastest possible seconds)."""
    course = write_course(tmp_path / "site", body + BUTTONS, walls=walls, width_m=width, height_m=height)
    backend = SimBackend(course, "bruce")
    report = run(RunConfig(behaviour=str(BEHAVIOUR), seed=seed, time_limit=backend.course.time_limit),
                 backend=backend, out=io.StringIO(), on_start=on_start).as_dict()
    return report, backend, fastest_possible(backend.course, backend.robot)[1]


def finished_cleanly(report: dict) -> bool:
    return report["result"] == "finished" and report["collisions"] == []


def test_a_2_m_gap_in_a_wall_is_driven_through_not_round(tmp_path):
    # the wall at x = 20 m from y = 0 to 34 m, a 2 m gap at y 19..21; round its end is 12 m longer
    report, backend, fastest = drive(tmp_path, """
time_limit: 120
start: {x: 5.0, y: 20.0, heading: 90}
cones:
  - {name: final, x: 35.0, y: 20.0, final: true}
""", walls=((20.0, 0.0, 20.2, 19.0), (20.0, 21.0, 20.2, 34.0)), height=40.0)
    assert finished_cleanly(report)
    track = backend.truth.trajectory
    crossing = next(y for (_, x0, y, _), (_, x1, _, _) in zip(track, track[1:]) if x0 < 20.1 <= x1)
    assert 19.0 < crossing < 21.0  # through the gap
    assert max(y for _, _, y, _ in track) < 30.0  # never on the way round the wall's end
    assert report["score_detail"]["elapsed_s"] < 1.5 * fastest


def test_a_2_m_corridor_between_two_buildings_is_driven_through_at_speed(tmp_path):
    # buildings at x 15..45 m either side of a corridor from y 19 to 21 m: round them is twice as far
    report, backend, fastest = drive(tmp_path, """
time_limit: 180
start: {x: 5.0, y: 20.0, heading: 90}
cones:
  - {name: final, x: 55.0, y: 20.0, final: true}
""", walls=((15.0, 3.0, 45.0, 19.0), (15.0, 21.0, 45.0, 37.0)), width=60.0, height=40.0)
    assert finished_cleanly(report)
    inside = [(t, x) for t, x, y, _ in backend.truth.trajectory if 16.0 <= x <= 44.0]
    assert all(19.0 < y < 21.0 for _, x, y, _ in backend.truth.trajectory if 15.0 <= x <= 45.0)
    # 28 m of corridor at no less than 0.6 m/s on average (it crept at 0.3 m/s, or turned back, before)
    assert inside[-1][0] - inside[0][0] < 28.0 / 0.6
    assert report["score_detail"]["elapsed_s"] < 1.5 * fastest


def test_a_crate_beside_the_cone_and_a_post_on_the_way_in_are_not_touched(tmp_path):
    report, backend, _ = drive(tmp_path, """
time_limit: 90
start: {x: 5.0, y: 10.0, heading: 90}
cones:
  - {name: final, x: 30.0, y: 10.0, final: true}
obstacles:
  - {name: crate, shape: box, x: 29.6, y: 11.3, size: [0.8, 0.6], heading: 0, height: 0.8}
  - {name: post, shape: cylinder, x: 27.0, y: 9.9, radius: 0.2, height: 1.2}
""")
    assert finished_cleanly(report)  # the camera approach went round the post and past the crate
    (cone,) = report["ground_truth"]["cones"]
    assert cone["touched_by"] == "bumper" and cone["moved"] <= 0.05
    assert backend.truth.contacts[0].what == "cone:final"  # the first thing touched was the cone


def drive_among_walkers(tmp_path: Path, body: str):
    """``robomagellan_multi.fsm`` on a course with walkers; (report, the closest the robot's centre came to a
    walker's, in m)."""
    closest = [math.inf]
    backend = SimBackend(write_course(tmp_path / "site", body + BUTTONS), "bruce")

    def watch(rt, controller):
        async def measure():
            async for _ in rt.clock.rate(20):
                x, y, _ = backend.world.pose()
                for walker in backend.world.movers:
                    wx, wy = walker.position
                    closest[0] = min(closest[0], math.hypot(wx - x, wy - y))

        rt.spawn(measure(), "measure")

    report = run(RunConfig(behaviour=str(BEHAVIOUR), time_limit=backend.course.time_limit), backend=backend,
                 out=io.StringIO(), on_start=watch).as_dict()
    return report, closest[0]


@pytest.mark.parametrize("across", [24.7, 24.9])
def test_someone_crossing_the_route_from_the_side_is_never_touched(tmp_path, across):
    # walking across the route ~20 m ahead, up and down a 12 m path at 1.4 m/s: they reach the route from the
    # robot's right just as the robot, at cruise speed, gets there (before the tracker: walked into its side,
    # or stopped in their way)
    report, closest = drive_among_walkers(tmp_path, f"""
time_limit: 90
start: {{x: 5.0, y: 10.0, heading: 90}}
cones:
  - {{name: final, x: 35.0, y: 10.0, final: true}}
movers:
  - {{name: walker, path: [[{across}, 3.0], [{across}, 15.0]], speed: 1.4}}
""")
    assert finished_cleanly(report)
    assert closest < 1.5  # they did meet


@pytest.mark.parametrize("setting_out", [10.5, 11.0])
def test_someone_walking_slowly_at_the_robot_while_it_turns_on_the_spot_is_never_touched(tmp_path, setting_out):
    # the robot starts facing north, the cone east of it: it turns on the spot as someone walks slowly at it
    # from the east, along the robot's route and on past where it stands (before the tracker: walked into
    # while it turned - a turning robot's sonars saw no one coming)
    report, closest = drive_among_walkers(tmp_path, f"""
time_limit: 90
start: {{x: 5.0, y: 10.0, heading: 0}}
cones:
  - {{name: final, x: 35.0, y: 10.0, final: true}}
movers:
  - {{name: walker, path: [[{setting_out}, 10.0], [1.0, 10.0]], speed: 0.7}}
""")
    assert finished_cleanly(report)
    assert closest < 1.5


def test_someone_walking_down_the_route_at_the_robot_is_never_touched(tmp_path):
    closest = [math.inf]

    def watch(rt, controller):
        async def measure():
            async for _ in rt.clock.rate(20):
                x, y, _ = backend_of[0].world.pose()
                wx, wy = backend_of[0].world.movers[0].position
                closest[0] = min(closest[0], math.hypot(wx - x, wy - y))

        rt.spawn(measure(), "measure")

    backend_of: list[SimBackend] = []
    course = write_course(tmp_path / "site", """
time_limit: 90
start: {x: 5.0, y: 10.0, heading: 90}
cones:
  - {name: final, x: 35.0, y: 10.0, final: true}
movers:
  - {name: walker, path: [[25.0, 10.0], [6.0, 10.0]], speed: 1.2}
""" + BUTTONS)
    backend_of.append(SimBackend(course, "bruce"))
    report = run(RunConfig(behaviour=str(BEHAVIOUR), time_limit=90.0), backend=backend_of[0], out=io.StringIO(),
                 on_start=watch).as_dict()
    assert finished_cleanly(report)  # no contact with the walker, nor with anything else
    assert closest[0] < 1.5  # they did meet, head on


def test_a_bonus_cone_is_touched_without_moving_it_and_is_no_obstacle_once_touched(tmp_path):
    report, _, _ = drive(tmp_path, """
time_limit: 120
start: {x: 5.0, y: 10.0, heading: 90}
cones:
  - {name: bonus, x: 18.0, y: 11.0, bonus: 0.5}
  - {name: final, x: 33.0, y: 8.0, final: true}
""")
    assert finished_cleanly(report)
    cones = {c["name"]: c for c in report["ground_truth"]["cones"]}
    assert cones["bonus"]["touched_by"] == "bumper" and cones["bonus"]["moved"] <= 0.05
    assert report["score_detail"]["bonus_counted"] == ["bonus"]  # it counts: not moved, not knocked over
    touched = cones["bonus"]["touched_at"]
    # on its way to the final cone the robot did not plan round the cone it had just touched
    assert not [t for t in report["transitions"]
                if touched < t["t"] < touched + 6.0 and t["to"] in ("desviar_obstaculo", "desviar_bloqueio")]


def test_with_a_5_m_cep_receiver_the_robot_sets_off_at_once(tmp_path):
    report, backend, fastest = drive(tmp_path, """
time_limit: 120
start: {x: 5.0, y: 10.0, heading: 90}
cones:
  - {name: final, x: 33.0, y: 10.0, final: true}
gps: {cep: 5.0}
""")
    assert finished_cleanly(report)
    start = report["score_detail"]["started_at_s"]
    x0, y0 = backend.truth.trajectory[0][1:3]
    moved = next(t for t, x, y, _ in backend.truth.trajectory if math.hypot(x - x0, y - y0) > 0.3)
    # odom_ok's 2.5 m sigma took 185-235 s with this receiver: the position is as good as it gets in seconds
    assert moved - start < 8.0
    assert report["score_detail"]["elapsed_s"] < 1.6 * fastest


@pytest.mark.parametrize("frozen", ["on an echo", "on no echo"])
def test_a_front_sonar_frozen_is_found_and_the_robot_carries_on(tmp_path, frozen):
    if frozen == "on an echo":  # frozen while a crate stands 2 m ahead of it
        things, heading = "  - {name: crate, shape: box, x: 7.6, y: 10.0, size: [0.4, 0.8], heading: 0, height: 0.8}\n", 90
        fault = "us6: {mode: stuck, from: 2.0}"
    else:  # frozen on open ground; the robot turns on the spot among posts at the start and by a bonus cone
        posts = [(5.0, 11.5), (5.0, 8.5), (4.0, 11.1), (4.0, 8.9), (18.5, 12.0), (18.5, 8.0), (17.2, 11.6)]
        things = "".join(f"  - {{name: post_{k}, shape: cylinder, x: {x}, y: {y}, radius: 0.15, height: 1.0}}\n"
                         for k, (x, y) in enumerate(posts))
        heading, fault = 270, "us6: {mode: stuck, from: 1.0}"
    bonus = "" if frozen == "on an echo" else "  - {name: bonus, x: 18.0, y: 10.0, bonus: 0.5}\n"
    report, backend, fastest = drive(tmp_path, f"""
time_limit: 120
start: {{x: 5.0, y: 10.0, heading: {heading}}}
cones:
{bonus}  - {{name: final, x: 35.0, y: 14.0, final: true}}
obstacles:
{things}sensors:
  {fault}
""")
    assert finished_cleanly(report)
    found = [d for d in report["diagnostics"] if d["source"] == "trajectory" and "sonar blind: us6 (stuck" in d["message"]]
    assert found and found[0]["t"] < 40.0
    # it carried on at the speed its other sonars allow (0.74 m/s with us6 blind), not at a crawl
    assert report["score_detail"]["elapsed_s"] < 2.5 * fastest
    speeds = [math.dist(a[1:3], b[1:3]) / (b[0] - a[0]) for a, b in zip(backend.truth.trajectory,
                                                                        backend.truth.trajectory[1:])]
    assert 0.6 < max(s for s, (t, *_) in zip(speeds, backend.truth.trajectory) if t > found[0]["t"] + 1.0) < 0.8
