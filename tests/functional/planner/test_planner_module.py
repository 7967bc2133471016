"""The planner module on the bus: driven by a behaviour file, by its library calls, and what it refuses."""

import math

import numpy as np
import pytest

from robomagellan.app import RunConfig, run
from robomagellan.executive.topics import DIAGNOSTICS, ROUTE, sonar_topic
from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings
from robomagellan.functional.planner.module import PlannerModule
from robomagellan.robot import default_robot
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Diagnostic, Path, Pose2D

from .plannertools import route_is_free
from .siterig import (DATA, ORIGIN_GPS, SITE, SITE_NO_GEO, FieldBackend, StandInLocalization,
                      field_costmap, gps_of, to_map)

BEHAVIOUR = DATA / "plan_to_cone.fsm"
#: the module's default robot radius plus margin: what the route must keep from the walls
INFLATION = 0.35 + 0.1


def field_cspace(extra_radius: float = 0.0) -> ConfigurationSpace:
    return ConfigurationSpace(field_costmap(), InflationSettings(robot_radius=INFLATION + extra_radius, margin=0.0))


def local_of(map_xy) -> tuple[float, float]:
    return LocalFrame(*ORIGIN_GPS).to_xy(*gps_of(map_xy))


class SonarEcho(StandInLocalization.__mro__[1]):  # a Module
    """Publishes one sonar's constant echo at 10 Hz."""

    name = "sonar_echo"
    enabled_at_start = True

    def __init__(self, runtime, sonar: str = "us9", distance: float = 1.0) -> None:
        super().__init__(runtime)
        self.sonar = default_robot().sonar_named(sonar)
        self.topic = sonar_topic(sonar)
        self.distance = distance

    async def run(self) -> None:
        async for now in self.clock.rate(10.0):
            self.runtime.bus.publish(self.topic, self.sonar.reading(self.distance, now))


class EchoingField(FieldBackend):
    def install(self, runtime) -> None:
        super().install(runtime)
        runtime.add_module(SonarEcho)


def behaviour_run(backend: FieldBackend, seed: int = 0, time_limit: float = 20.0):
    routes: list[Path] = []

    def listen(rt, _controller):
        rt.bus.listen(ROUTE, Path, routes.append)

    outcome = run(RunConfig(behaviour=str(BEHAVIOUR), seed=seed, time_limit=time_limit), backend=backend,
                  on_start=listen)
    return outcome, routes


def test_a_behaviour_plans_to_the_cone_then_replans_around_a_sonar_echo():
    outcome, routes = behaviour_run(EchoingField())
    assert [(t["from"], t["to"]) for t in outcome.transitions] == [
        ("setup", "calcular_rota_primeiro_cone"), ("calcular_rota_primeiro_cone", "desviar"),
        ("desviar", "pronto"), ("pronto", "terminate")]
    assert outcome.end_reason == "terminated" and outcome.diagnostics == []
    first, second = routes
    # Planned off the event loop with the modelled 0.2 s latency: the controller ticked meanwhile.
    asked, got = outcome.transitions[0]["t"], outcome.transitions[1]["t"]
    assert 0.2 <= got - asked <= 0.2 + 0.1
    cs = field_cspace()
    goal = local_of((35.0, 20.0))
    for route in (first, second):
        points = route.points
        assert route.frame_id == "map" and len(points) >= 3
        assert points[0] == pytest.approx((0.0, 0.0)) and points[-1] == pytest.approx(goal, abs=1e-6)
        on_map = to_map(points)
        assert route_is_free(cs, on_map)
        # The wall at x = 20 m is open only between y = 22 and 25 m: the route crosses it there.
        k = int(np.argmax(on_map[:, 0] > 20.0))
        a, b = on_map[k - 1], on_map[k]
        y_at_wall = a[1] + (b[1] - a[1]) * (20.0 - a[0]) / (b[0] - a[0])
        assert 22.0 < y_at_wall < 25.0
        headings = [p.theta for p in route.poses]
        d = np.diff(points, axis=0)
        assert headings[:-1] == pytest.approx(list(np.arctan2(d[:, 1], d[:, 0])))
    # us9 (54 degrees left, on Bruce's fan) echoes at 1 m: the second route keeps the robot's radius
    # and margin from that surface; the first went through it.
    us9 = default_robot().sonar_named("us9")
    echo = np.array([us9.x + math.cos(us9.yaw), us9.y + math.sin(us9.yaw)])
    assert _distance_to_route(first.points, echo) < INFLATION
    assert _distance_to_route(second.points, echo) >= INFLATION - 0.2  # within a cell


def _distance_to_route(points: np.ndarray, p: np.ndarray) -> float:
    best = math.inf
    for a, b in zip(points, points[1:]):
        t = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
        best = min(best, float(np.hypot(*(a + t * (b - a) - p))))
    return best


def test_same_seed_same_route():
    _, a = behaviour_run(EchoingField(), seed=3)
    _, b = behaviour_run(EchoingField(), seed=3)
    assert [r.poses for r in a] == [r.poses for r in b] and len(a) == 2


def test_an_unreachable_goal_is_no_route_a_diagnostic_and_an_empty_route_never_an_exception():
    outcome, routes = behaviour_run(FieldBackend(goal_on_map=(31.0, 6.0)), time_limit=3.0)  # inside the pen
    assert outcome.end_reason == "time_limit" and outcome.final_state == "calcular_rota_primeiro_cone"
    (diagnostic,) = outcome.diagnostics
    assert diagnostic["source"] == "planner" and diagnostic["level"] == "warn"
    assert diagnostic["message"].startswith("no route: ") and "not reachable" in diagnostic["message"]
    assert [r.poses for r in routes] == [()]  # the follower is told: nothing to follow


def test_a_map_without_geo_block_is_placed_by_the_behaviours_bottom_left_corner():
    outcome, routes = behaviour_run(FieldBackend(map_yaml=SITE_NO_GEO))
    assert outcome.end_reason == "terminated" and outcome.diagnostics == []
    assert routes[0].points[-1] == pytest.approx(local_of((35.0, 20.0)), abs=0.01)
    assert route_is_free(field_cspace(), to_map(routes[0].points))


# The module driven by its library calls -------------------------------------------------------


def rig(script, *, seed: int = 0, until: float = 60.0, localization: bool = True, **params):
    """Run ``script(runtime, planner)`` with a planner on the walled field; returns (planner, routes, diagnostics)."""
    runtime = Runtime(seed=seed)
    if localization:
        runtime.add_module(StandInLocalization)
    planner = runtime.add_module(PlannerModule, **{"map": str(SITE), **params})
    routes: list[Path] = []
    diagnostics: list[Diagnostic] = []
    runtime.bus.listen(ROUTE, Path, routes.append)
    runtime.bus.listen(DIAGNOSTICS, Diagnostic, diagnostics.append)

    async def main(rt):
        await rt.clock.sleep(0.1)
        return await script(rt, planner)

    returned = runtime.run(main, until=until)
    return planner, routes, diagnostics, returned


async def until(rt, predicate, timeout: float = 5.0) -> float:
    start = rt.clock.now()
    while not predicate():
        assert rt.clock.now() - start < timeout, "timed out"
        await rt.clock.sleep(0.05)
    return rt.clock.now() - start


def echo(rt, sonar: str, distance: float) -> None:
    rt.bus.publish(sonar_topic(sonar), default_robot().sonar_named(sonar).reading(distance, rt.clock.now()))


def test_sonar_obstacles_serve_one_plan_then_insertions_are_refused_for_the_cooldown():
    seen: dict[str, object] = {}

    async def script(rt, planner):
        planner.set_goal_gps(*gps_of((5.0, 15.0)))  # 10 m due north, in the open
        rt.module_named("localization").pose = Pose2D(theta=math.pi / 2)  # facing it
        await rt.clock.sleep(0.1)  # published on /odom/filtered
        echo(rt, "us6", 1.0)  # dead ahead
        assert planner.insert_sonar_obstacles(0.5) == ""
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)
        seen["around"] = planner.last_trace
        echo(rt, "us6", 1.0)
        planner.insert_sonar_obstacles(0.5)  # within the cool-down: refused
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)
        seen["refused"] = planner.refused_insertions
        seen["kept"] = planner.last_trace.result.notes
        await rt.clock.sleep(5.0)  # the cool-down is over
        echo(rt, "us6", 1.0)
        planner.insert_sonar_obstacles(0.5)
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)

    planner, routes, diagnostics, _ = rig(script, obstacle_cooldown=5.0)
    around, kept, around_again = (r.points for r in routes)
    goal = local_of((5.0, 15.0))
    # Without the obstacle the straight line is found, but the route round it is still free and the line is
    # not clearly shorter: the robot keeps to its route (planner/commitment.py).
    assert kept == pytest.approx(around, abs=1e-6) and any("kept the current route" in n for n in seen["kept"])
    for bent in (around, around_again):
        assert len(bent) > 2 and bent[-1] == pytest.approx(goal, abs=1e-6)
        # The echo at 1 m from the front sonar (0.215 m ahead): that surface is kept clear.
        assert _distance_to_route(bent, np.array([0.0, 1.215])) >= INFLATION - 0.2
    assert seen["refused"] == 1 and seen["around"].obstacles and planner.last_trace.obstacles
    assert diagnostics == []


def test_a_new_request_supersedes_the_ready_route_and_a_repeat_while_computing_does_not_restart():
    times: dict[str, float] = {}

    async def script(rt, planner):
        planner.set_goal_gps(*gps_of((35.0, 20.0)))
        planner.request_route()
        await rt.clock.sleep(0.1)
        planner.request_route()  # the same request while it is computed: still due at 0.2 s
        times["first"] = await until(rt, lambda: planner.route_calculated) + 0.1
        planner.request_route()  # from the new pose: the old route is no longer the answer
        assert not planner.route_calculated
        times["second"] = await until(rt, lambda: planner.route_calculated)
        planner.set_calculating(True)
        planner.set_goal_gps(*gps_of((10.0, 10.0)))  # ignored while calculating, as the request is
        planner.request_route()
        assert planner.route_calculated

    planner, routes, _, _ = rig(script)
    assert times["first"] == pytest.approx(0.2, abs=0.051) and times["second"] == pytest.approx(0.2, abs=0.051)
    assert len(routes) == 2 and planner.superseded == 0
    assert planner.goal == pytest.approx(gps_of((35.0, 20.0)))


def test_requests_it_cannot_take_say_why_and_nothing_is_published():
    async def script(rt, planner):
        no_goal = planner.request_route()
        planner.set_goal_gps(*gps_of((35.0, 20.0)))
        planner.request_route()
        await rt.clock.sleep(0.5)
        return no_goal, planner.route_calculated, planner.problem

    no_goal, calculated, problem = rig(script, localization=False)[3]
    assert "no goal" in no_goal and not calculated
    assert problem.startswith("no route: no localization origin yet")


def test_a_bad_map_is_a_diagnostic_at_start_and_the_reason_of_every_no_route(tmp_path):
    bad = tmp_path / "map.yaml"
    bad.write_text("image: missing.png\nresolution: 0.2\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\n"
                   "free_thresh: 0.196\n")

    async def script(rt, planner):
        planner.set_goal_gps(*gps_of((35.0, 20.0)))
        planner.request_route()
        await rt.clock.sleep(0.5)
        return planner.problem

    _, routes, diagnostics, problem = rig(script, map=str(bad))
    assert diagnostics[0].level.name == "ERROR" and "missing.png" in diagnostics[0].message
    assert str(bad) in diagnostics[0].message
    assert problem.startswith("no route: no map:") and "missing.png" in problem
    assert [r.poses for r in routes] == [()]


def test_a_bottom_left_corner_far_from_the_maps_geo_block_is_reported_and_the_map_is_kept():
    async def script(rt, planner):
        lat, lon = gps_of((0.0, 30.0))  # the top-left corner: 30 m off
        warning = planner.set_map_bottom_left(lat, lon)
        again = planner.set_map_bottom_left(lat, lon)
        planner.set_goal_gps(*gps_of((35.0, 20.0)))
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)
        return warning, again

    _, routes, diagnostics, (warning, again) = rig(script)
    assert "30.0 m from the map's geo block" in warning and again == warning
    assert [d.message for d in diagnostics] == [warning]  # once, not every tick
    assert routes[0].points[-1] == pytest.approx(local_of((35.0, 20.0)), abs=1e-6)


def test_a_start_brushing_a_wall_is_planned_from_the_nearest_free_cell_and_the_route_starts_at_the_robot():
    async def script(rt, planner):
        x, y = local_of((19.6, 10.0))  # 0.2 m from the wall's face: inside the 0.45 m margin
        rt.module_named("localization").pose = Pose2D(x=x, y=y)
        await rt.clock.sleep(0.1)
        planner.set_goal_gps(*gps_of((10.0, 10.0)))
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)
        return planner.last_trace

    _, routes, _, trace = rig(script)
    points = to_map(routes[0].points)
    assert points[0] == pytest.approx((19.6, 10.0), abs=1e-6)
    assert "start" in trace.result.notes[0] and route_is_free(field_cspace(), points[1:])
    assert math.dist(points[0], points[1]) < 0.5


@pytest.mark.parametrize("sigma", [0.1, 1.5])
def test_a_start_where_the_robot_cannot_be_is_planned_from_the_nearest_free_place_within_its_uncertainty(sigma):
    """An estimate inside the closed pen (the robot cannot have got in: its estimate is off) more than the
    settings' 2 m from the way out: refused for a robot that knows where it is, planned from outside the pen
    for one whose position is 1.5 m uncertain (3 sigma reach it) - not refused at every try while it stands."""
    async def script(rt, planner):
        localization = rt.module_named("localization")
        x, y = local_of((31.0, 6.0))
        localization.pose, localization.sigma = Pose2D(x=x, y=y), sigma
        await rt.clock.sleep(0.1)
        planner.set_goal_gps(*gps_of((10.0, 10.0)))
        planner.request_route()
        await until(rt, lambda: planner.route_calculated or planner.route_failed)
        return planner.last_trace

    planner, routes, _, trace = rig(script)
    if sigma < 0.5:
        assert planner.route_failed and not trace.result.ok and "not reachable" in trace.result.reason
        return
    assert planner.route_calculated and trace.result.ok
    points = to_map(routes[0].points)
    assert points[0] == pytest.approx((31.0, 6.0), abs=1e-6)  # the route starts at the robot, as ever
    outside = points[1]
    assert not (28.0 < outside[0] < 34.0 and 3.0 < outside[1] < 9.0)  # then leaves from outside the pen
    assert math.dist((31.0, 6.0), outside) <= 3 * sigma + 1e-6 and route_is_free(field_cspace(), points[1:])


def test_a_no_route_repeated_every_tick_is_reported_once():
    async def script(rt, planner):
        planner.set_goal_gps(*gps_of((31.0, 6.0)))  # inside the closed pen
        for _ in range(10):
            planner.request_route()
            await rt.clock.sleep(0.3)
        return planner.route_calculated

    _, routes, diagnostics, calculated = rig(script)
    assert not calculated and len(diagnostics) == 1 and "not reachable" in diagnostics[0].message
    assert [r.poses for r in routes] == [()]


def test_a_new_robot_radius_rebuilds_the_cspace_before_the_next_plan():
    async def script(rt, planner):
        planner.set_goal_gps(*gps_of((25.0, 23.5)))  # just through the 3 m gap
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)
        planner.configure(robot_radius=1.6)  # too wide for the gap now
        planner.request_route()
        await rt.clock.sleep(0.5)
        return planner.route_calculated, planner.problem

    calculated, problem = rig(script)[3]
    assert not calculated and "no route" in problem


def test_route_failed_holds_from_a_request_without_route_until_the_next_request():
    seen = []

    async def script(rt, planner):
        seen.append(planner.route_pending)  # nothing asked yet
        planner.set_goal_gps(*gps_of((31.0, 6.0)))  # inside the closed pen
        planner.request_route()
        seen.append((planner.route_failed, planner.route_pending))  # asked, not answered yet
        await until(rt, lambda: planner.route_failed)
        seen.append((planner.route_calculated, planner.route_pending))
        planner.set_goal_gps(*gps_of((5.0, 15.0)))  # in the open
        planner.request_route()
        seen.append((planner.route_failed, planner.route_pending))  # a new request: not failed (yet)
        await until(rt, lambda: planner.route_calculated)
        seen.append((planner.route_failed, planner.route_pending))

    rig(script)
    assert seen == [False, (False, True), (False, False), (False, True), (False, False)]


def test_the_map_the_backend_already_read_is_copied_not_read_again_and_any_other_map_is_read(monkeypatch):
    from robomagellan.executive.backend import SiteMap
    from robomagellan.functional.planner import module

    known = field_costmap()
    reads = []
    read = module.load_map
    monkeypatch.setattr(module, "load_map", lambda path: reads.append(path) or read(path))

    def planners_map(path):
        runtime = Runtime(seed=0)
        planner = runtime.add_module(PlannerModule, map=str(path), site=SiteMap(SITE, known))

        async def main(rt):
            await rt.clock.sleep(0.1)

        runtime.run(main, until=1.0)
        return planner._costmap

    same = planners_map(SITE)
    assert reads == []
    assert np.array_equal(same.cost, known.cost) and not np.shares_memory(same.cost, known.cost)
    assert same.geo == known.geo and same.resolution == known.resolution
    other = planners_map(SITE_NO_GEO)
    assert [str(p) for p in reads] == [str(SITE_NO_GEO)] and other.geo is None


def _walker_and_crate_inserted(all_echoes: bool):
    """Someone walks at the standing robot from 3.8 m, 0.2 m left of its axis, beside a crate (ahead, right):
    the obstacle disc centres the next plan saw, in the ``map`` frame; where the walker was; the crate; the
    planner."""
    from robomagellan.functional.trajectory.module import TrajectoryModule
    from tests.functional.trajectory.test_people import FAN, sonar_ranges

    runtime = Runtime(seed=0)
    runtime.add_module(StandInLocalization).pose = Pose2D(theta=math.pi / 2)  # facing north, in the open
    planner = runtime.add_module(PlannerModule, map=str(SITE))
    runtime.add_module(TrajectoryModule)
    crate = (1.0, 0.9, 0.3)  # ahead and to the right (x east, y north): in us3-us4's cones
    seen = {}

    async def main(rt):
        planner.set_goal_gps(*gps_of((5.0, 15.0)))  # 10 m due north
        await rt.clock.sleep(0.1)
        for tick in range(20):  # at 1.2 m/s
            walker = (-0.2, 3.8 - 0.12 * tick, 0.25)
            now = rt.clock.now()
            for sonar, r in zip(FAN, sonar_ranges((0.0, 0.0, math.pi / 2), (), [walker, crate])):
                rt.bus.publish(sonar_topic(sonar.name), sonar.reading(r, now))
            await rt.clock.sleep(0.1)
        seen["walker"] = np.array(walker[:2])
        seen["people"] = len(rt.module(TrajectoryModule).layer.people)
        assert planner.insert_sonar_obstacles(0.3, all_echoes) == ""
        planner.request_route()
        await until(rt, lambda: planner.route_calculated)

    runtime.run(main, until=30.0)
    assert seen["people"] == 1  # the tracker did take them for someone
    (centres, _), = planner.last_trace.obstacles
    x, y = planner.last_trace.to_local.apply(centres[:, 0], centres[:, 1])
    return np.column_stack([x, y]), seen["walker"], np.array(crate[:2]), planner


def test_someone_walking_at_the_robot_is_no_obstacle_for_the_map_a_crate_beside_them_is():
    """desviar_obstaculo inserts the echoes in front: a walker's went in as a wall, and the route planned round
    them was kept for minutes after they had walked on. The route follower's people tracker tells the planner
    which echoes are people's; a crate's echo still goes in."""
    inserted, walker, crate, planner = _walker_and_crate_inserted(all_echoes=False)
    assert min(np.hypot(*(inserted - walker).T)) > 0.6  # nothing where the walker was
    assert min(np.hypot(*(inserted - crate).T)) < 0.5  # the crate's echoes went in
    assert planner.people_echoes > 0


def test_a_blocked_robot_inserts_every_echo_people_s_too():
    """desviar_bloqueio (all_echoes): whatever is in the way goes in - a robot turning in a gap makes the
    tracker see people in the gap's own echoes, and with them left out the blocked route was planned again as
    it was (fenced_campus generated-hard-7 seed 1: three times, then a 100 s detour)."""
    inserted, walker, crate, planner = _walker_and_crate_inserted(all_echoes=True)
    assert min(np.hypot(*(inserted - walker).T)) < 0.5 and min(np.hypot(*(inserted - crate).T)) < 0.5
    assert planner.people_echoes == 0
