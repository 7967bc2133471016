"""The viewer module on its own: a route and the planner's trees land on the map image where they belong."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from robomagellan.executive import topics
from robomagellan.functional.planner.module import PlannerModule
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import NavSatFix, Path, Pose2D
from robomagellan.runtime.module import Module
from robomagellan.sim.course import load_course
from robomagellan.mission.inspect import read_recording
from robomagellan.viz.rerun_viewer import RerunViewer, ViewerTarget, open_recording

from .test_rerun_recording import read_back

SITE = load_course("fine_approach").site


def expected_pixels(costmap, x, y):
    """Map-frame metres -> image pixels, by the cost map's own cell arithmetic."""
    gx, gy = costmap.world_to_grid(np.asarray(x, float), np.asarray(y, float))
    return np.column_stack([gx, costmap.height - gy])


class _Planner(PlannerModule):
    """Stands in for the planner module: its ``last_trace`` has the shape of the real one's PlanTrace."""

    last_trace = None

    def __init__(self, runtime, **params):
        Module.__init__(self, runtime, **params)  # none of the real one's set-up


def test_a_route_and_the_planners_trees_are_drawn_in_map_pixels(tmp_path):
    rrd = tmp_path / "trees.rrd"
    costmap = SITE.costmap
    rt = Runtime(seed=0)
    planner = rt.add_module(_Planner)
    viewer = rt.add_module(RerunViewer, recording=open_recording(ViewerTarget("save", str(rrd)), "test"),
                           costmap=costmap, trees=True)
    origin = SITE.to_lat_lon(60.0, 80.0)  # the local frame's origin at map point (60, 80)
    route_local = [(0.0, 0.0), (10.0, 5.0), (12.0, 20.0)]
    nodes = np.array([[60.0, 80.0], [65.0, 82.0], [70.0, 85.0], [64.0, 90.0]])  # the map's own frame
    parents = np.array([-1, 0, 1, 0])

    async def main(rt):
        rt.bus.advertise(topics.ORIGIN, NavSatFix).publish(NavSatFix(latitude=float(origin[0]),
                                                                     longitude=float(origin[1]), stamp=0.0))
        await rt.clock.sleep(1.0)
        tree = SimpleNamespace(nodes=nodes, parents=parents)
        planner.last_trace = SimpleNamespace(request=1, result=SimpleNamespace(trees=(tree, tree)),
                                             obstacles=((np.array([[62.0, 81.0]]), 0.5),))
        rt.bus.advertise(topics.ROUTE, Path).publish(
            Path(poses=tuple(Pose2D(x=x, y=y) for x, y in route_local), stamp=rt.clock.now()))
        await rt.clock.sleep(1.0)
        rt.bus.advertise(topics.ROUTE, Path).publish(Path(poses=(), stamp=rt.clock.now()))  # no route: cleared
        await rt.clock.sleep(0.5)
        replan = [(0.0, 0.0), (5.0, 15.0), (12.0, 21.0)]  # to the same goal, within 2 m
        rt.bus.advertise(topics.ROUTE, Path).publish(
            Path(poses=tuple(Pose2D(x=x, y=y) for x, y in replan), stamp=rt.clock.now()))
        await rt.clock.sleep(0.5)
        rt.bus.advertise(topics.ROUTE, Path).publish(Path(poses=(), stamp=rt.clock.now()))
        await rt.clock.sleep(0.5)

    rt.run(main)
    report = {"sim_time_s": 3.5, "result": "stopped", "transitions": [], "routes": 2, "replans": 1,
              "cones_touched": [], "collisions": []}
    assert viewer.finish(report, "table\n") == ""
    entities = read_back(rrd)
    # inspect counts the routes and replans as the report does (an empty route, 'stop', is no route)
    recording = read_recording(rrd)
    assert (recording.routes, recording.replans) == (2, 1) and recording.disagreements() == []

    # the route: local east-north metres at the origin -> GPS -> the map -> pixels, independently
    frame = LocalFrame(float(origin[0]), float(origin[1]))
    lat, lon = frame.to_lat_lon(*np.array(route_local).T)
    want = expected_pixels(costmap, *SITE.to_world(lat, lon))
    drawn = [row for t, row in entities["world/route"] if t is not None]
    assert np.array(drawn[0]["LineStrips2D:strips"][0]) == pytest.approx(want, abs=0.05)  # 1 cm on a 0.2 m map
    assert "LineStrips2D:strips" not in drawn[-1] or not drawn[-1]["LineStrips2D:strips"]  # cleared at the end
    assert [row["TextLog:text"][0] for _, row in entities["events/route"]] == [
        "route 1: 3 waypoints, 26.3 m", "no route: the follower stops", "no route: the follower stops"]
    assert [row["TextLog:text"][0] for _, row in entities["events/replan"]] == ["route 2 (replan): 3 waypoints, 25.0 m"]
    # the trees: one segment per node with a parent, from the parent, in the map's own frame
    (_, row), = [r for r in entities["world/rrt/0"] if r[0] is not None]
    segments = np.array(row["LineStrips2D:strips"])
    child = np.array([1, 2, 3])
    assert segments[:, 0] == pytest.approx(expected_pixels(costmap, *nodes[parents[child]].T))
    assert segments[:, 1] == pytest.approx(expected_pixels(costmap, *nodes[child].T))
    (_, discs), = [r for r in entities["world/rrt/obstacles"] if r[0] is not None]
    assert np.array(discs["Ellipses2D:centers"]) == pytest.approx(expected_pixels(costmap, [62.0], [81.0]))
    assert np.array(discs["Ellipses2D:half_sizes"]) == pytest.approx(np.full((1, 2), 0.5 / costmap.resolution))


def test_a_trail_is_kept_in_pieces_that_join_and_are_styled_once():
    from robomagellan.viz.rerun_viewer import _Pieces

    trail = _Pieces("world/trail", size=3)
    for k in range(4):
        trail.add(float(k), k, 0)
    first = trail.changed()
    assert [(e, p[:, 0].tolist(), new) for e, p, new in first] == [
        ("world/trail/0000", [0, 1, 2], True), ("world/trail/0001", [2, 3], True)]  # the second starts where the first ends
    trail.add(4.0, 4, 0)
    assert [(e, p[:, 0].tolist(), new) for e, p, new in trail.changed()] == [("world/trail/0001", [2, 3, 4], False)]
    assert trail.changed() == [] and trail.stamp == 4.0


def test_with_rerun_trees_the_real_planners_trees_and_route_are_drawn_on_its_map(tmp_path):
    """The planner module's own trace (the walled field of the planner's tests): both trees, in the map's pixels."""
    from robomagellan.app import RunConfig, run
    from tests.functional.planner.siterig import DATA, FieldBackend, field_costmap

    rrd = tmp_path / "plan.rrd"
    keep = {}
    outcome = run(RunConfig(behaviour=str(DATA / "plan_to_cone.fsm"), time_limit=20.0,
                            rerun=ViewerTarget("save", str(rrd)), rerun_trees=True), backend=FieldBackend(),
                  on_start=lambda rt, _c: keep.update(planner=rt.module_named("planner")))
    assert outcome.routes >= 1
    trace = keep["planner"].last_trace
    entities = read_back(rrd)
    costmap = field_costmap()
    for k, tree in enumerate(trace.result.trees):
        (_, row), = [r for r in entities[f"world/rrt/{k}"] if r[0] is not None][-1:]
        segments = np.array(row["LineStrips2D:strips"])
        child = np.flatnonzero(tree.parents >= 0)
        assert len(segments) == len(child) > 0
        assert segments[:, 1] == pytest.approx(expected_pixels(costmap, *tree.nodes[child].T))
    # the route drawn last is the planner's last route, and it runs through the planner's own path
    (_, route), = [r for r in entities["world/route"] if r[0] is not None][-1:]
    drawn = np.array(route["LineStrips2D:strips"][0])
    planned = expected_pixels(costmap, *trace.result.path.T)
    assert drawn[-1] == pytest.approx(planned[-1], abs=0.05)
    assert read_recording(rrd).disagreements() == []
