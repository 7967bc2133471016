"""The vision module's library entries: declared under the original names, driving the real module."""

from __future__ import annotations

import math

import numpy as np

from robomagellan.executive import topics
from robomagellan.functional.vision import actions
from robomagellan.functional.vision.module import VisionModule
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.organizational.library import Library
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Image, NavSatFix, Odometry, Pose2D
from tests.functional.vision.call_context import Context
from tests.functional.vision.cone_scenes import Cone, Lighting, Scene, SceneCamera, SceneRenderer

CAM = SceneCamera(mount_height=0.2, pitch=0.0)
ORIGIN = (-15.7631, -47.8706)  # UnB, Brasilia


def test_declared_with_the_original_names():
    library = Library()
    library.add_from(actions)
    assert [s.signature() for s in library.actions()] == ["insert_camera_readings_in_map()"]
    assert [s.signature() for s in library.conditions()] == [
        "cone_found(min_confidence: number = 0.5, min_frames: integer = 3)",
        "cone_near_gps(latitude: number, longitude: number, distance: number = 3.0)",
    ]
    assert {v.name for v in library.variables()} == {
        "cone_encontrado", "cone.found", "cameraReadDistance", "cameraReadOrientation", "cone.x", "cone.y"}


def test_a_cone_seen_placed_in_the_map_and_checked_against_its_gps_position():
    frame, _ = SceneRenderer(seed=2).render(Scene(CAM, Lighting(), "grass", (Cone(0.0, 5.0),), ()),
                                            np.random.default_rng(0))
    rt = Runtime(seed=0)
    rt.add_module(VisionModule, camera_height=0.2, camera_pitch=0.0, camera_forward=0.2, latency=0.0)
    frame_of_origin = LocalFrame(*ORIGIN)
    # the robot stands at (3, 4) in the map, facing north: the cone is 5.2 m north of it
    cone_lat, cone_lon = frame_of_origin.to_lat_lon(3.0, 4.0 + 5.2)

    async def main(rt):
        ctx = Context(rt)
        seen = {"before": (actions.cone_found(ctx, min_confidence=0.5, min_frames=3),
                           actions._cone_encontrado(rt), actions._camera_distance(rt))}
        actions.insert_camera_readings_in_map(ctx)  # nothing seen yet: a warning, no sighting
        rt.bus.advertise(topics.ORIGIN, NavSatFix).publish(NavSatFix(latitude=ORIGIN[0], longitude=ORIGIN[1]))
        odom = rt.bus.advertise(topics.ODOM_FILTERED, Odometry)
        camera = rt.bus.advertise(topics.CAMERA_IMAGE, Image)
        for _ in range(4):
            now = rt.clock.now()
            odom.publish(Odometry(pose=Pose2D(x=3.0, y=4.0, theta=math.pi / 2), frame_id="map", stamp=now))
            camera.publish(Image(data=frame, horizontal_fov=CAM.horizontal_fov, stamp=now))
            await rt.clock.sleep(1 / 15)
        seen["after"] = (actions.cone_found(ctx, min_confidence=0.5, min_frames=3),
                         actions._cone_encontrado(rt), actions._camera_distance(rt), actions._camera_bearing(rt))
        actions.insert_camera_readings_in_map(ctx)
        seen["near"] = actions.cone_near_gps(ctx, latitude=cone_lat, longitude=cone_lon, distance=0.5)
        elsewhere = frame_of_origin.to_lat_lon(3.0 + 4.0, 4.0 + 5.2)
        seen["elsewhere"] = actions.cone_near_gps(ctx, latitude=elsewhere[0], longitude=elsewhere[1], distance=3.0)
        seen["xy"] = (actions._cone_x(rt), actions._cone_y(rt))
        return seen, ctx.warnings

    seen, warnings = rt.run(main)
    assert seen["before"] == (False, False, None)
    found, encontrado, distance, bearing = seen["after"]
    assert found and encontrado and abs(distance - 5.0) < 0.3 and abs(bearing) < 0.5
    assert seen["near"] and not seen["elsewhere"]
    assert math.hypot(seen["xy"][0] - 3.0, seen["xy"][1] - 9.2) < 0.3
    assert warnings == ["insert_camera_readings_in_map: nothing placed: no cone in the latest camera frame"]


def test_cone_near_gps_without_an_origin_is_false_with_a_warning():
    rt = Runtime(seed=0)
    rt.add_module(VisionModule)

    async def main(rt):
        ctx = Context(rt)
        return actions.cone_near_gps(ctx, latitude=ORIGIN[0], longitude=ORIGIN[1], distance=10.0), ctx.warnings

    near, warnings = rt.run(main)
    assert near is False and "no origin yet" in warnings[0]
