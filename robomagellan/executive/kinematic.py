"""A minimal kinematic stand-in for the robot: a unicycle obeying the gated ``/cmd_vel``.

Until the pymunk simulator backend exists, this lets a behaviour really
drive: it integrates the velocity command that the executive level's
``CommandGate`` lets through (stale command, released dead-man, manual RF
mode -> stop), converts it through the differential-drive limits, and
publishes perfect wheel odometry on ``/odom``. It also keeps the other
executive topics quiet but alive: bumper not pressed, no button pressed,
the RF remote in autonomous mode with the trigger held. Its ground truth
(pose, distance driven) is for reports and tests, never for modules.
"""

from __future__ import annotations

import math
from typing import Any

from ..runtime import Runtime
from ..runtime.messages import Bool, Buttons, Odometry, Pose2D, RfMode, RfState, Twist, WheelSpeeds
from ..runtime.module import Module
from ..runtime.params import STALE_LIMIT, Param, ParamType
from . import topics
from .backend import GroundTruth, SiteMap
from .drive import CommandGate, DiffDrive


class KinematicRobot(Module):
    """The stand-in robot: integrates the gated command at ``rate`` Hz (exact arcs)."""

    name = "kinematic_robot"
    description = "unicycle stand-in for the robot (no physics)"
    enabled_at_start = True
    PARAMETERS = (
        Param("rate", ParamType.NUMBER, 50.0, "integration and /odom rate (Hz)", minimum=1.0, maximum=1000.0),
        Param("track_width", ParamType.NUMBER, 0.5, "effective track width (m)", minimum=0.05, maximum=5.0),
        Param("max_wheel_speed", ParamType.NUMBER, 2.5, "per-side speed limit (m/s)", minimum=0.1, maximum=20.0),
        Param("command_timeout", ParamType.NUMBER, 0.5, "stop when /cmd_vel is older than this (s)", minimum=0.01,
              maximum=STALE_LIMIT),
    )

    def __init__(self, runtime: Runtime, **params: Any) -> None:
        super().__init__(runtime, **params)
        self.drive = DiffDrive(self.params["track_width"], self.params["max_wheel_speed"])
        self.gate = CommandGate(self.params["command_timeout"])
        self.pose = Pose2D()
        self.distance = 0.0
        self.turned = 0.0
        self._odom = self.bus.advertise(topics.ODOM, Odometry)
        self._wheels = self.bus.advertise(topics.WHEELS_MEASURED, WheelSpeeds)
        self._bumper = self.bus.advertise(topics.BUMPER, Bool)
        self._buttons = self.bus.advertise(topics.BUTTONS, Buttons)
        self._rf = self.bus.advertise(topics.RF, RfState)
        self._link = self.bus.advertise(topics.LINK, Bool)
        self.listen(topics.CMD_VEL, Twist, lambda t: self.gate.accept(t, self.clock.now()))
        self.listen(topics.RF, RfState, self._rf_changed)

    def _rf_changed(self, rf: RfState) -> None:
        self.gate.rf = rf

    def _quiet_defaults(self, now: float) -> None:
        self._bumper.publish(Bool(data=False, stamp=now))
        self._buttons.publish(Buttons(stamp=now))
        self._link.publish(Bool(data=True, stamp=now))

    async def run(self) -> None:
        period = 1.0 / self.params["rate"]
        self._rf.publish(RfState(mode=RfMode.AUTONOMOUS, trigger=True, stamp=self.clock.now()))
        k = 0
        async for now in self.clock.rate(self.params["rate"]):
            if k % max(1, round(0.2 / period)) == 0:
                self._quiet_defaults(now)
            k += 1
            linear, angular = self.gate.command(now)
            left, right, _ = self.drive.wheel_speeds(linear, angular)
            v, w = self.drive.twist(left, right)
            self._integrate(v, w, period)
            self._wheels.publish(WheelSpeeds(left=left, right=right, stamp=now))
            self._odom.publish(Odometry(pose=self.pose, linear=v, angular=w, stamp=now))

    def _integrate(self, v: float, w: float, dt: float) -> None:
        """Exact unicycle motion over ``dt`` at constant (v, w)."""
        p = self.pose
        dtheta = w * dt
        if abs(dtheta) < 1e-9:
            x = p.x + v * dt * math.cos(p.theta)
            y = p.y + v * dt * math.sin(p.theta)
        else:
            r = v / w
            x = p.x + r * (math.sin(p.theta + dtheta) - math.sin(p.theta))
            y = p.y - r * (math.cos(p.theta + dtheta) - math.cos(p.theta))
        theta = math.atan2(math.sin(p.theta + dtheta), math.cos(p.theta + dtheta))
        self.pose = Pose2D(x=x, y=y, theta=theta)
        self.distance += abs(v) * dt
        self.turned += dtheta


class KinematicBackend:
    """The :class:`~.backend.Backend` that installs :class:`KinematicRobot` (no course, no map, no ground truth).

    A bare unicycle describes no robot (``robot`` is None): the modules keep
    their own defaults.
    """

    name = "kinematic"
    simulated = True
    camera = False
    course_name = None
    course_file = None
    robot = None

    def __init__(self, **unicycle_params: Any) -> None:
        self._params = unicycle_params
        self.unicycle: KinematicRobot | None = None

    def install(self, runtime: Runtime) -> None:
        self.unicycle = runtime.add_module(KinematicRobot, **self._params)

    def course_variables(self) -> dict[str, Any]:
        return {}

    def site(self) -> SiteMap:
        return SiteMap()

    def ground_truth(self) -> GroundTruth | None:
        return None

    def summary(self) -> dict[str, Any]:
        unicycle = self.unicycle
        if unicycle is None:
            return {}
        p = unicycle.pose
        return {
            "pose": {"x": p.x, "y": p.y, "theta_deg": math.degrees(p.theta)},
            "distance_m": unicycle.distance,
            "turned_deg": math.degrees(unicycle.turned),
        }
