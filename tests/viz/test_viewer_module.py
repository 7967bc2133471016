"""The viewer module on its own: routes and trees in their frames, the camera panel, the series, the wall clock."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from robomagellan.executive import topics
from robomagellan.functional.planner.module import PlannerModule
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.mission.inspect import read_recording
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import ConeDetection, Image, NavSatFix, Path, Pose2D, Twist
from robomagellan.runtime.module import Module
from robomagellan.sim.course import load_course
from robomagellan.viz.recording import open_recording
from robomagellan.viz.rerun_viewer import RerunViewer
from robomagellan.viz.target import ViewerTarget

from .test_rerun_recording import read_back

SITE = load_course("fine_approach").site


def local_to_map(row, points):
    """Points of the robot's local frame -> the map's, through a ``world/local`` row (p_local = R p_map + t)."""
    angle = row["Transform3D:rotation_axis_angle"][0]["angle"]
    tx, ty = row["Transform3D:translation"][0][:2]
    x, y = np.asarray(points, float).T - np.array([[tx], [ty]])
    c, s = math.cos(angle), math.sin(angle)
    return np.column_stack([c * x + s * y, -s * x + c * y])


class _Planner(PlannerModule):
    """Stands in for the planner module: its ``last_trace`` has the shape of the real one's PlanTrace."""

    last_trace = None

    def __init__(self, runtime, **params):
        Module.__init__(self, runtime, **params)  # none of the real one's set-up


def test_a_route_is_drawn_in_the_local_frame_and_the_planners_trees_on_the_map(tmp_path):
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

    # the route as planned, in the local frame; that frame placed on the map so that the route lands where
    # local east-north metres at the origin -> GPS -> the site's map put it, independently
    drawn = [row for t, row in entities["world/local/route"] if t is not None]
    route = np.array(drawn[0]["LineStrips3D:strips"][0])
    assert route[:, :2] == pytest.approx(np.array(route_local))
    (_, local), = [r for r in entities["world/local"] if r[0] is not None]
    frame = LocalFrame(float(origin[0]), float(origin[1]))
    lat, lon = frame.to_lat_lon(*np.array(route_local).T)
    assert local_to_map(local, route[:, :2]) == pytest.approx(np.column_stack(SITE.to_world(lat, lon)), abs=0.01)
    assert "LineStrips3D:strips" not in drawn[-1] or not drawn[-1]["LineStrips3D:strips"]  # cleared at the end
    assert [row["TextLog:text"][0] for _, row in entities["events/route"]] == [
        "route 1: 3 waypoints, 26.3 m", "no route: the follower stops", "no route: the follower stops"]
    assert [row["TextLog:text"][0] for _, row in entities["events/replan"]] == ["route 2 (replan): 3 waypoints, 25.0 m"]
    # the trees: one segment per node with a parent, from the parent, in the map's own metres
    (_, row), = [r for r in entities["world/rrt/0"] if r[0] is not None]
    segments = np.array(row["LineStrips3D:strips"])
    child = np.array([1, 2, 3])
    assert segments[:, 0, :2] == pytest.approx(nodes[parents[child]])
    assert segments[:, 1, :2] == pytest.approx(nodes[child])
    (_, discs), = [r for r in entities["world/rrt/obstacles"] if r[0] is not None]
    assert np.array(discs["Ellipsoids3D:centers"])[:, :2] == pytest.approx(np.array([[62.0, 81.0]]))
    assert np.array(discs["Ellipsoids3D:half_sizes"])[:, :2] == pytest.approx(np.array([[0.5, 0.5]]))


def _frame(stamp: float) -> Image:
    return Image(data=np.zeros((48, 64, 3), np.uint8), stamp=stamp)


def record(tmp_path, main, simulated: bool = True):
    """Run ``main`` with the viewer alone on the runtime, recording to a file; the file."""
    rrd = tmp_path / "run.rrd"
    rt = Runtime(seed=0, simulated=simulated)
    viewer = rt.add_module(RerunViewer, recording=open_recording(ViewerTarget("save", str(rrd)), "test"))
    end = rt.run(main)
    assert viewer.finish({"sim_time_s": end, "result": "stopped", "transitions": [], "routes": 0, "replans": 0,
                          "cones_touched": [], "collisions": []}, "table\n") == ""
    return rrd


def test_the_camera_panel_goes_blank_when_the_vision_stops_and_the_cone_distance_breaks_between_sightings(tmp_path):
    """Frames at 10 Hz for 2 s with the cone found, then lost for 1 s, found again for 1 s, then no frames."""
    async def main(rt):
        images = rt.bus.advertise(topics.CAMERA_IMAGE, Image)
        cones = rt.bus.advertise(topics.CONE, ConeDetection)
        for k in range(40):
            now = rt.clock.now()
            images.publish(_frame(now))
            found = not 20 <= k < 30
            cones.publish(ConeDetection(found=found, distance=5.0 - 0.1 * k, box=(10, 10, 5, 8) if found else None,
                                        stamp=now))
            await rt.clock.sleep(0.1)
        await rt.clock.sleep(3.0)
        return rt.clock.now()

    entities = read_back(record(tmp_path, main))
    shown = [t for t, row in entities["world/robot/camera/image"] if "EncodedImage:blob" in row]
    assert len(shown) == 8 and shown[-1] == pytest.approx(3.5)  # 2 Hz of the 10
    cleared = [t for t, row in entities["world/robot/camera/image"] if "Clear:is_recursive" in row]
    assert cleared == [pytest.approx(3.9 + RerunViewer.CAMERA_STALE)]  # the last frame's time + the stale limit
    boxes = [(t, "Boxes2D:half_sizes" in row) for t, row in entities["world/robot/camera/detection"]]
    assert boxes[-1] == (pytest.approx(3.9 + RerunViewer.CAMERA_STALE), False)
    # the distance plot: a line while the cone is seen, broken (a Clear) when it is lost and when the vision stops
    distance = entities["plots/cone/distance"]
    breaks = [t for t, row in distance if "Clear:is_recursive" in row]
    assert breaks == [pytest.approx(2.0), pytest.approx(3.9 + RerunViewer.CAMERA_STALE)]
    values = [t for t, row in distance if row.get("Scalars:scalars")]
    assert len(values) == 30 and not [t for t in values if 2.0 <= t < 2.95]


def test_one_row_per_time_the_last_command_at_an_instant_is_the_one_plotted(tmp_path):
    async def main(rt):
        cmd = rt.bus.advertise(topics.CMD_VEL, Twist)
        for k in range(5):
            cmd.publish(Twist(linear=0.1 * k, angular=0.0, stamp=rt.clock.now()))
            cmd.publish(Twist(linear=0.5, angular=0.2, stamp=rt.clock.now()))  # a second command, the same instant
            await rt.clock.sleep(0.05)
        return rt.clock.now()

    rows = [(t, row["Scalars:scalars"]) for t, row in read_back(record(tmp_path, main))["plots/speed/commanded"]
            if t is not None]
    assert rows == [(pytest.approx(0.05 * k), pytest.approx([0.5, 0.2])) for k in range(5)]


def test_a_run_on_the_wall_clock_is_recorded_on_a_timeline_named_wall_clock(tmp_path):
    async def main(rt):
        await rt.clock.sleep(0.3)
        rt.bus.advertise(topics.CMD_VEL, Twist).publish(Twist(linear=0.3, stamp=rt.clock.now()))
        await rt.clock.sleep(0.3)
        return rt.clock.now()

    before = time.time()
    rrd = record(tmp_path, main, simulated=False)
    after = time.time()
    import pyarrow as pa
    from rerun.chunk import RrdReader

    stamps = []
    for chunk in RrdReader(rrd).stream():
        names = chunk.to_record_batch().schema.names
        assert "sim_time" not in names
        if chunk.entity_path == "/plots/speed/commanded" and "wall_clock" in names:
            column = chunk.to_record_batch().column("wall_clock").cast(pa.int64())
            stamps += [nanos / 1e9 for nanos in column.to_pylist()]
    assert len(stamps) == 1 and before + 0.25 < stamps[0] < after  # Unix time, when the command came
    recording = read_recording(rrd)  # inspect reads it on the runtime clock's seconds again
    assert 0.25 < recording.last_time < 0.7 and recording.disagreements() == []


def test_with_rerun_trees_the_real_planners_trees_and_route_are_drawn_on_its_map(tmp_path):
    """The planner module's own trace (the walled field of the planner's tests): both trees, in the map's pixels."""
    from robomagellan.app import RunConfig, run
    from tests.functional.planner.siterig import DATA, FieldBackend

    rrd = tmp_path / "plan.rrd"
    keep = {}
    outcome = run(RunConfig(behaviour=str(DATA / "plan_to_cone.fsm"), time_limit=20.0,
                            rerun=ViewerTarget("save", str(rrd)), rerun_trees=True), backend=FieldBackend(),
                  on_start=lambda rt, _c: keep.update(planner=rt.module_named("planner")))
    assert outcome.routes >= 1
    trace = keep["planner"].last_trace
    entities = read_back(rrd)
    for k, tree in enumerate(trace.result.trees):
        (_, row), = [r for r in entities[f"world/rrt/{k}"] if r[0] is not None][-1:]
        segments = np.array(row["LineStrips3D:strips"])
        child = np.flatnonzero(tree.parents >= 0)
        assert len(segments) == len(child) > 0
        assert segments[:, 1, :2] == pytest.approx(tree.nodes[child])
    # the route drawn last is the planner's last route, and it ends where the planner's own path (map frame) ends
    (_, route), = [r for r in entities["world/local/route"] if r[0] is not None][-1:]
    (_, local), = [r for r in entities["world/local"] if r[0] is not None][-1:]
    drawn = local_to_map(local, np.array(route["LineStrips3D:strips"][0])[:, :2])
    assert drawn[-1] == pytest.approx(trace.result.path[-1], abs=0.05)
    assert read_recording(rrd).disagreements() == []


def test_without_ground_truth_the_robot_is_its_estimate_placed_on_the_map(tmp_path):
    """The real robot: no truth, so world/robot (with the sonars and camera in its frame) is the estimate, moved
    from the local east-north frame onto the map - where GPS and the site's map put that local point."""
    from robomagellan.runtime.messages import Odometry

    rrd = tmp_path / "robot.rrd"
    rt = Runtime(seed=0)
    viewer = rt.add_module(RerunViewer, recording=open_recording(ViewerTarget("save", str(rrd)), "test"),
                           costmap=SITE.costmap)
    origin = SITE.to_lat_lon(60.0, 80.0)

    async def main(rt):
        rt.bus.advertise(topics.ORIGIN, NavSatFix).publish(NavSatFix(latitude=float(origin[0]),
                                                                     longitude=float(origin[1]), stamp=0.0))
        odom = rt.bus.advertise(topics.ODOM_FILTERED, Odometry)
        for _ in range(10):
            odom.publish(Odometry(pose=Pose2D(x=10.0, y=5.0, theta=0.5), frame_id="map", stamp=rt.clock.now()))
            await rt.clock.sleep(0.1)

    rt.run(main)
    viewer.finish({"sim_time_s": 1.0}, "table\n")
    entities = read_back(rrd)
    placed = [(row["Transform3D:translation"][0], row["Transform3D:quaternion"][0])
              for t, row in entities["world/robot"] if t is not None]
    assert placed
    frame = LocalFrame(float(origin[0]), float(origin[1]))
    want = np.column_stack(SITE.to_world(*frame.to_lat_lon(10.0, 5.0)))[0]
    (x, y, _), (_, _, qz, qw) = placed[-1]
    assert (x, y) == pytest.approx(tuple(want), abs=0.01)
    # the map is north-aligned, so the heading on the map is the estimate's east-north heading
    assert 2.0 * math.atan2(qz, qw) == pytest.approx(0.5, abs=1e-3)
