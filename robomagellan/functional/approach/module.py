"""The approach module: drives onto the cone from ``/cone``, on ``/cmd_vel/approach``.

Disabled until ``send_enable_follow_camera(value: true)``. Enabled, it keeps
the vision module looking (the vision works on demand) and runs
the :class:`ApproachController` at ``rate`` Hz on the latest ``/cone``
detection, the wheel odometry ``/odom`` (for the last stretch the camera
cannot see, and to steer between frames) and ``/bumper``, and publishes
its command every tick - zero when it has stopped - so the velocity
arbiter always has a fresh word from it. Disabling it publishes one zero.
Odometry older than ``odom_timeout`` is not used (the controller then
dead-reckons on its own commands); a stale ``/cone`` stops it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ...executive import topics
from ...robot import RobotProfile
from ...runtime.messages import Twist
from ...runtime.module import Module
from ...runtime.params import Param, ParamType
from ..vision.module import VisionModule
from .controller import ApproachCommand, ApproachConfig, ApproachController, ApproachMode

SOURCE = "approach"
_D = ApproachConfig()  # the defaults
#: odometry older than this is not used, s
ODOM_TIMEOUT = 0.3


class ApproachModule(Module):
    """Centres the cone, slows with distance, and keeps pushing until the controller sees the bumper."""

    name = "approach"
    description = "fine approach to the cone seen by the camera, on /cmd_vel/approach"
    enabled_at_start = False
    PARAMETER_ORDER = (("touch_distance", "slow_distance"), ("touch_speed", "max_speed"))
    PARAMETERS = (
        Param("rate", ParamType.NUMBER, 20.0, "control rate, Hz", minimum=1.0, maximum=200.0),
        Param("max_speed", ParamType.NUMBER, _D.max_speed, "forward speed far from the cone, m/s", minimum=0.05,
              maximum=5.0),
        Param("touch_speed", ParamType.NUMBER, _D.touch_speed, "forward speed over the last stretch, m/s",
              minimum=0.05, maximum=1.0),
        Param("slow_distance", ParamType.NUMBER, _D.slow_distance, "distance at which slowing starts, m",
              minimum=0.2, maximum=20.0),
        Param("touch_distance", ParamType.NUMBER, _D.touch_distance,
              "distance from which it goes at touch speed, m", minimum=0.0, maximum=5.0),
        Param("max_yaw_rate", ParamType.NUMBER, _D.max_yaw_rate, "largest yaw rate, rad/s", minimum=0.05, maximum=10.0),
        Param("min_confidence", ParamType.NUMBER, _D.min_confidence, "detections below this confidence are ignored",
              minimum=0.0, maximum=1.0),
        Param("creep_distance", ParamType.NUMBER, _D.creep_distance,
              "lost closer than this, it creeps on the last estimate instead of searching, m", minimum=0.0,
              maximum=10.0),
        Param("search_angle", ParamType.NUMBER, math.degrees(_D.search_angle),
              "the most it turns looking for a lost cone, degrees", minimum=0.0, maximum=360.0),
        Param("search_time", ParamType.NUMBER, _D.search_time, "the longest it looks for a lost cone, s", minimum=0.0,
              maximum=600.0),
        Param("camera_forward", ParamType.NUMBER, _D.camera_forward, "camera position ahead of the robot's centre, m",
              minimum=-5.0, maximum=5.0),
    )

    @staticmethod
    def parameters_for(robot: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: where its camera sits, and its top speed as the approach's at most."""
        return {"max_speed": min(_D.max_speed, robot.max_wheel_speed), "camera_forward": robot.camera.mount.x}

    def __init__(self, runtime: Any, **params: Any) -> None:
        super().__init__(runtime, **params)
        self.controller = ApproachController(self._config())
        self.last_command: ApproachCommand | None = None
        self._cmd_pub = self.bus.advertise(topics.cmd_vel_source(SOURCE), Twist)
        self._reported: tuple[ApproachMode, str] | None = None

    def _config(self) -> ApproachConfig:
        p = self.params
        return ApproachConfig(
            max_speed=p["max_speed"], touch_speed=p["touch_speed"], slow_distance=p["slow_distance"],
            touch_distance=p["touch_distance"], max_yaw_rate=p["max_yaw_rate"], min_confidence=p["min_confidence"],
            creep_distance=p["creep_distance"], search_angle=math.radians(p["search_angle"]),
            search_time=p["search_time"], camera_forward=p["camera_forward"],
        )

    def on_configure(self, changed: Mapping[str, Any]) -> None:
        self.controller.config = self._config()

    def on_enable(self) -> None:
        self.controller.reset()
        self._reported = None

    def on_disable(self) -> None:
        self._publish(0.0, 0.0)
        self.report(mode="disabled")
        self._reported = None

    def on_stop(self) -> None:
        if self.enabled:
            self._publish(0.0, 0.0)

    async def run(self) -> None:
        async for _ in self.clock.rate(self.params["rate"]):
            if self.enabled:
                self.step()

    def step(self) -> ApproachCommand:
        """One control tick: read the latest inputs, command, report a change of mode."""
        now = self.clock.now()
        if self.runtime.has_module(VisionModule):
            self.runtime.module(VisionModule).want_frames()  # it drives on /cone: the camera must keep looking
        cone = self.bus.latest(topics.CONE)
        odom = self.bus.latest(topics.ODOM)
        bumper = self.bus.latest(topics.BUMPER)
        fresh = odom is not None and odom.age <= ODOM_TIMEOUT
        command = self.controller.update(
            now,
            cone.message if cone is not None else None,
            cone.received if cone is not None else -math.inf,
            odom.message.pose if fresh else None,
            bool(bumper is not None and bumper.message.data),
            speed=odom.message.linear if fresh else None,
        )
        self.last_command = command
        self._publish(command.linear, command.angular)
        if self._reported != (command.mode, command.reason):
            self._reported = (command.mode, command.reason)
            self.report(mode=command.mode.value, reason=command.reason,
                        target_distance=command.target_distance, target_bearing=command.target_bearing)
        return command

    def _publish(self, linear: float, angular: float) -> None:
        self._cmd_pub.publish(Twist(linear=linear, angular=angular, stamp=self.clock.now()))

