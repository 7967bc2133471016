"""Camera frames to bumper: the vision module and the approach module together on a kinematic robot.

The frames are rendered (the synthetic renderer of the vision tests) from
the robot's true pose; the vision module finds the cone in them and the
approach module drives onto it. This is the thesis's fine-approach test
(thesis 4.1) without the simulator and the behaviour file.
"""

from __future__ import annotations

import math

from robomagellan.functional.approach.controller import ApproachConfig, ApproachMode
from robomagellan.functional.approach.module import ApproachModule
from robomagellan.functional.vision.module import VisionModule
from robomagellan.runtime import Runtime
from tests.functional.approach.kinematic_world import KinematicWorld
from tests.functional.vision.cone_scenes import Cone, Lighting, Scene, SceneCamera, SceneRenderer

TOUCH = ApproachConfig().touch_speed  # the default the module drives the last stretch at

CAMERA = SceneCamera(mount_height=0.2, pitch=math.radians(5.0))


def test_rendered_frames_bring_the_robot_onto_the_cone_from_6_m_at_an_angle():
    renderer = SceneRenderer(seed=11)
    lighting = Lighting(noise_sigma=3.0)

    def render(seen, rng):
        distance, bearing = seen
        frame, _ = renderer.render(Scene(CAMERA, lighting, "grass", (Cone(bearing, distance, base_yaw=0.3),), ()), rng)
        return frame, CAMERA.horizontal_fov

    world = KinematicWorld(start=(0.0, 0.0, math.radians(20.0)), cone=(6.2, 0.0), render=render, seed=12)
    rt = Runtime(seed=12)
    vision = rt.add_module(VisionModule, camera_height=0.2, camera_pitch=5.0, camera_forward=world.camera_forward)
    approach = rt.add_module(ApproachModule, camera_forward=world.camera_forward)
    modes = []

    async def main(rt):
        world.install(rt)
        vision.want_frames()  # the controller asks about the cone (the vision works on demand)
        await rt.clock.sleep(0.5)
        assert vision.cone_found(0.5, 3)  # it sees the cone before it moves
        approach.enable()
        while world.touched_at is None and rt.clock.now() < 25.0:
            await rt.clock.sleep(0.05)
            mode = approach.last_command.mode
            if not modes or modes[-1] is not mode:
                modes.append(mode)

    rt.run(main)
    assert world.touched_at is not None and world.touched_at < 18.0
    assert TOUCH - 0.05 <= world.speed_at_touch <= TOUCH + 0.05
    assert abs(world.cone_in_body()[1]) < 0.08  # met it with the middle of the bumper
    assert world.command_at_touch.linear > 0.0  # still asking to move: the behaviour file stops it
    assert modes[0] is ApproachMode.TRACKING or modes[:2] == [ApproachMode.WAITING, ApproachMode.TRACKING]
    assert ApproachMode.SEARCHING not in modes and ApproachMode.STOPPED not in modes
    assert vision.frames_rejected == 0
