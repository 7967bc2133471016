"""Thesis test 1, the fine approach, end to end: behaviour file, controller, vision, approach, arbiter, gate.

``behaviours/thesis_fine_approach.fsm`` runs through ``app.run`` on the
kinematic stand-in robot, given eyes and a bumper here: rendered camera
frames (the vision tests' synthetic renderer) of a cone 6 m away at an
angle, and a bumper that presses when the robot's front meets the cone (which
then blocks its forward motion). Until the simulator's ``fine_approach``
course exists this is the test; the assertions are the thesis's: it touches
the cone and stops, and it is the controller that stops it on the bumper
while the camera approach still asks to move.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from robomagellan.app import RunConfig, run
from robomagellan.executive import topics
from robomagellan.executive.kinematic import KinematicBackend, KinematicRobot
from robomagellan.functional.approach.controller import ApproachCommand, ApproachMode
from robomagellan.runtime.messages import Bool, Image, Transition
from robomagellan.runtime.module import Module
from tests.functional.vision.cone_scenes import Cone, Lighting, Scene, SceneCamera, SceneRenderer

BEHAVIOUR = Path(__file__).resolve().parents[3] / "behaviours" / "thesis_fine_approach.fsm"
CAMERA = SceneCamera(mount_height=0.2, pitch=math.radians(5.0))
CAMERA_FORWARD = 0.2
BUMPER_FORWARD = 0.25  # the bumper's front, ahead of the robot's centre
BUMPER_HALF_WIDTH = 0.15
CONE_RADIUS = 0.12  # at the bumper's height


class BlockedRobot(KinematicRobot):
    """The stand-in robot, which cannot drive through the cone and leaves the bumper to the scene."""

    cone = (0.0, 0.0)

    def touching(self) -> bool:
        p = self.pose
        dx, dy = self.cone[0] - p.x, self.cone[1] - p.y
        fwd = math.cos(p.theta) * dx + math.sin(p.theta) * dy
        left = -math.sin(p.theta) * dx + math.cos(p.theta) * dy
        return 0.0 < fwd - BUMPER_FORWARD <= CONE_RADIUS and abs(left) <= BUMPER_HALF_WIDTH + CONE_RADIUS

    def _integrate(self, v: float, w: float, dt: float) -> None:
        super()._integrate(0.0 if self.touching() and v > 0.0 else v, w, dt)

    def _quiet_defaults(self, now: float) -> None:
        pass  # the scene publishes the bumper, buttons stay unpressed, the link up

    @classmethod
    def placed(cls, cone: tuple[float, float]) -> type["BlockedRobot"]:
        return type("PlacedRobot", (cls,), {"cone": cone})


class CameraAndBumper(Module):
    """Renders what the robot's camera sees at 15 Hz and reads its bumper at 50 Hz."""

    name = "test_scene"
    enabled_at_start = True

    def attach(self, robot: BlockedRobot) -> "CameraAndBumper":
        self.robot = robot
        self.renderer = SceneRenderer(seed=21)
        self.touched_at: float | None = None
        self.speed_at_touch: float | None = None
        return self

    def seen(self) -> tuple[float, float]:
        p = self.robot.pose
        cx = p.x + CAMERA_FORWARD * math.cos(p.theta)
        cy = p.y + CAMERA_FORWARD * math.sin(p.theta)
        dx, dy = self.robot.cone[0] - cx, self.robot.cone[1] - cy
        return math.hypot(dx, dy), math.remainder(math.atan2(dy, dx) - p.theta, math.tau)

    async def run(self) -> None:
        camera = self.bus.advertise(topics.CAMERA_IMAGE, Image)
        bumper = self.bus.advertise(topics.BUMPER, Bool)
        rng = np.random.default_rng(5)
        k = 0
        async for now in self.clock.rate(50.0):
            pressed = self.robot.touching()
            if pressed and self.touched_at is None:
                self.touched_at = now
                self.speed_at_touch = self.robot.bus.latest_message(topics.ODOM).linear
            bumper.publish(Bool(data=pressed, stamp=now))
            if k % 3 == 0 and k % 10 != 9:  # about 15 frames a second (the 50 Hz grid, 3 of every 10 ticks)
                distance, bearing = self.seen()
                scene = Scene(CAMERA, Lighting(noise_sigma=3.0), "grass", (Cone(bearing, distance, base_yaw=0.4),), ())
                frame, _ = self.renderer.render(scene, rng)
                camera.publish(Image(data=frame, horizontal_fov=CAMERA.horizontal_fov, stamp=now))
            k += 1


class FineApproachBackend(KinematicBackend):
    name = "kinematic+camera"

    def __init__(self, cone: tuple[float, float], start_heading: float) -> None:
        super().__init__()
        self.cone = cone
        self.start_heading = start_heading

    def install(self, runtime) -> None:
        self.robot = runtime.add_module(BlockedRobot.placed(self.cone))
        self.robot.pose = type(self.robot.pose)(x=0.0, y=0.0, theta=self.start_heading)
        self.scene = runtime.add_module(CameraAndBumper).attach(self.robot)


def test_thesis_fine_approach_touches_the_cone_and_the_controller_stops_it_on_the_bumper():
    # the cone 6 m away, 20 degrees to the right of where the robot looks
    heading = math.radians(20.0)
    backend = FineApproachBackend(cone=(6.0, 0.0), start_heading=heading)
    at_stop: dict[str, object] = {}

    def on_start(rt, controller):
        rt.module("vision").configure(camera_height=CAMERA.mount_height, camera_pitch=math.degrees(CAMERA.pitch),
                                      camera_forward=CAMERA_FORWARD)
        rt.module("approach").configure(camera_forward=CAMERA_FORWARD)

        def on_transition(t: Transition) -> None:
            if t.target == "parar":
                # what vision and the approach wanted when the controller stopped the robot
                # (the same line disabled the approach first: its last own command is what it wanted)
                at_stop["approach"] = rt.module("approach").last_command
                at_stop["time"] = rt.clock.now()
                at_stop["pose"] = backend.robot.pose

        rt.bus.listen(topics.FSM_TRANSITION, Transition, on_transition)

    outcome = run(RunConfig(behaviour=str(BEHAVIOUR), time_limit=40.0), backend=backend, out=io.StringIO(),
                  on_start=on_start)
    scene, robot = backend.scene, backend.robot
    assert [t["to"] for t in outcome.transitions] == ["seguir_cone", "parar"]
    assert outcome.final_state == "parar" and outcome.result == "settled"
    # it touched the cone, at touch speed, with the middle of its bumper
    assert scene.touched_at is not None and scene.touched_at < 20.0
    assert 0.2 <= scene.speed_at_touch <= 0.3
    distance, bearing = scene.seen()
    assert abs(distance * math.sin(bearing)) < 0.08
    # the controller stopped it on the bumper (check_touch_sensor: 2 ticks) while the camera approach
    # still asked to move - creeping on its last estimate: 17 cm from the lens, the cone overflows the frame
    assert at_stop["time"] - scene.touched_at < 0.3
    approach: ApproachCommand = at_stop["approach"]
    assert approach.linear >= 0.2 and approach.mode in (ApproachMode.TRACKING, ApproachMode.CREEPING)
    # and it stays stopped
    stopped_at, end = at_stop["pose"], robot.pose
    assert math.hypot(end.x - stopped_at.x, end.y - stopped_at.y) < 0.01
