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

The camera sees the cone, not what stands between: the command goes
through the same sonar avoidance as the route follower's (an
:class:`~robomagellan.functional.trajectory.obstacle_layer.SonarObstacleLayer`;
the reactive avoider; the collision monitor), with the echoes within
``cone_clearance`` of where the cone is believed to be left out - the robot
must be able to touch it. The layer is the route follower's, lent by
``send_enable_follow_camera`` (what the sonars saw on the way in is known,
and which of them lie); a run without a route follower keeps one of its
own, watched every tick. So it bends
round a tree on the way in, slows near anything but the cone, stops short
of a pillar, and steps out of the way of someone walking at it. Blind
sonars limit its speed as they do the follower's; a robot whose sonars were
never heard from (a camera-only test rig) drives on the camera alone, and
says so once. :meth:`ApproachModule.touching_cone` tells the cone's touch
from a bump into something else: the bumper pressed where the cone is
believed to stand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...executive import topics
from ...robot import RobotProfile, Sonar, default_robot, sonar_echo
from ...runtime.messages import ConeDetection, Level, Pose2D, Twist
from ...runtime.module import Module
from ...runtime.params import Param, ParamType
from ..trajectory.avoidance import AvoidanceConfig, CollisionMonitor, Footprint, KeptDodge, ReactiveAvoider, dodge
from ..trajectory.obstacle_layer import SonarObstacleLayer, blind_speed_limit
from ..vision.module import VisionModule
from .controller import ApproachCommand, ApproachConfig, ApproachController, ApproachMode

SOURCE = "approach"
_D = ApproachConfig()  # the defaults
#: odometry older than this is not used, s
ODOM_TIMEOUT = 0.3
#: s: this long after the avoidance last steered, a lost cone is driven toward rather than searched for
AVOIDANCE_HOLD = 2.0
#: s: a detection this recent when the approach is enabled is where it starts from (the behaviour's search saw it)
SIGHTING_AGE = 1.0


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
        Param("cone_clearance", ParamType.NUMBER, 0.5,
              "sonar echoes within this of where the cone is believed to stand are the cone, m (and, farther "
              "off, within cone_range_error of its distance along the line of sight)", minimum=0.0, maximum=5.0),
        Param("cone_range_error", ParamType.NUMBER, 0.15,
              "how far off the camera's distance to the cone may be, as a share of it", minimum=0.0, maximum=1.0),
        Param("touch_range", ParamType.NUMBER, 0.6,
              "touching_cone: the cone believed at most this far from the camera when the bumper fires, m",
              minimum=0.0, maximum=5.0),
        Param("robot_length", ParamType.NUMBER, 0.43, "footprint length, m", minimum=0.05, maximum=5.0),
        Param("robot_width", ParamType.NUMBER, 0.30, "footprint width, m", minimum=0.05, maximum=5.0),
        Param("margin", ParamType.NUMBER, 0.12, "clearance the avoider keeps around the footprint, m", minimum=0.0,
              maximum=5.0),
        Param("stop_distance", ParamType.NUMBER, 0.15, "collision monitor: stop when this close along the motion, m",
              minimum=0.0, maximum=5.0),
    )

    def __init__(self, runtime: Any, *, sonars: Sequence[Sonar] | None = None, **params: Any) -> None:
        """``sonars``: the robot's (default the default robot's)."""
        super().__init__(runtime, **params)
        self.controller = ApproachController(self._config())
        self.sonars: tuple[Sonar, ...] = tuple(sonars) if sonars is not None else default_robot().sonars
        #: its own layer, kept up to date by it, until a route follower lends its own (use_layer)
        self.layer = SonarObstacleLayer(self.sonars)
        self._own_layer = True
        #: the dodge's motion at the last tick and when it was chosen
        self._dodging = KeptDodge()
        self._sonar_topics = [topics.sonar_topic(m.name) for m in self.sonars]
        self._build_avoidance()
        self.last_command: ApproachCommand | None = None
        #: what the avoidance did to the last command ("" when it passed unchanged)
        self.last_avoidance = ""
        #: when the avoidance last steered round something (the search then drives on toward the cone)
        self._avoiding_at = -math.inf
        self._cmd_pub = self.bus.advertise(topics.cmd_vel_source(SOURCE), Twist)
        #: the latest confident detection and the odometry pose it came with (while disabled too: the sighting
        #: that starts an approach is the one it starts from)
        self._sighting: tuple[ConeDetection, Pose2D] | None = None
        self.listen(topics.CONE, ConeDetection, self._on_cone)
        self._reported: tuple[ApproachMode, str] | None = None
        self._warned_no_sonar = False
        #: any sonar reading seen at all (a camera-only rig has none: then there is nothing to avoid with)
        self._sonars_heard = False

    @staticmethod
    def parameters_for(robot: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: where its camera sits, its top speed as the approach's at most,
        its footprint and its sonars."""
        return {"max_speed": min(_D.max_speed, robot.max_wheel_speed), "camera_forward": robot.camera.mount.x,
                "robot_length": robot.length, "robot_width": robot.width, "sonars": robot.sonars}

    def _build_avoidance(self) -> None:
        p = self.params
        self.footprint = Footprint.rectangle(p["robot_length"], p["robot_width"])
        self.avoider = ReactiveAvoider(self.footprint, AvoidanceConfig(margin=p["margin"],
                                                                       stop_distance=p["stop_distance"]))
        self.monitor = CollisionMonitor(self.footprint, stop_distance=p["stop_distance"],
                                        margin=min(p["margin"], 0.05), max_reverse=0.3)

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
        self._build_avoidance()

    def use_layer(self, layer: SonarObstacleLayer) -> None:
        """See the sonars through ``layer`` (the route follower's, which keeps it up to date) from now on."""
        self.layer, self._own_layer = layer, False
        self._sonars_heard = True

    def _on_cone(self, cone: ConeDetection) -> None:
        odom = self.bus.latest(topics.ODOM)
        if self.controller.usable(cone) and odom is not None and odom.age <= ODOM_TIMEOUT:
            self._sighting = (cone, odom.message.pose)

    def on_enable(self) -> None:
        self.controller.reset()
        sighting, odom = self._sighting, self.bus.latest(topics.ODOM)
        if sighting is not None and self.clock.now() - sighting[0].stamp <= SIGHTING_AGE \
                and odom is not None and odom.age <= ODOM_TIMEOUT:  # the controller steers on this odometry
            self.controller.seed(*sighting)
        self.avoider.reset()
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
            if self._own_layer:
                self._sense(self.clock.now())  # enabled or not: what is beside the robot is known when it starts
            if self.enabled:
                self.step()

    def _sense(self, now: float) -> None:
        """The obstacle layer brought up to date with the sonars' latest readings and the odometry."""
        odom = self.bus.latest(topics.ODOM)
        if odom is None or odom.age > ODOM_TIMEOUT:
            return  # no pose to place echoes with: the layer keeps what it had (its readings go stale)
        latest = self.bus.latest
        readings = [sonar_echo(latest(topic), sonar.timeout) for sonar, topic in zip(self.sonars, self._sonar_topics)]
        self._sonars_heard = self._sonars_heard or any(e.stamp > -math.inf for e in readings)
        self.layer.update(now, readings, "odom", odom.stamp, odom.message.pose)

    def touching_cone(self) -> bool:
        """The bumper is pressed and the cone is believed right there (within ``touch_range`` of the camera,
        ahead): the cone's touch, not a bump into something else."""
        bumper = self.bus.latest(topics.BUMPER)
        if bumper is None or not bumper.message.data:
            return False
        odom = self.bus.latest(topics.ODOM)
        target = None if odom is None else self.controller.target_from(odom.message.pose)
        return target is not None and target[0] <= self.params["touch_range"] and abs(target[1]) < math.radians(45)

    def _without_the_cone(self, points: np.ndarray) -> np.ndarray:
        """The body-frame points but those that may be the cone: within ``cone_clearance`` of where it is
        believed to stand, or - the camera's distance is the least certain part - on the line of sight to it,
        within ``cone_range_error`` of its distance and ``cone_clearance`` across."""
        target = self.controller.target
        if target is None or len(points) == 0:
            return points
        x, y, th = self.layer.pose
        c, s = math.cos(th), math.sin(th)
        dx, dy = target[0] - x, target[1] - y
        tx, ty = c * dx + s * dy, -s * dx + c * dy
        distance = math.hypot(tx, ty)
        clearance = self.params["cone_clearance"]
        near = np.hypot(points[:, 0] - tx, points[:, 1] - ty) <= clearance
        if distance > 1e-6:
            ux, uy = tx / distance, ty / distance
            along = points[:, 0] * ux + points[:, 1] * uy
            across = np.abs(-points[:, 0] * uy + points[:, 1] * ux)
            near |= (np.abs(along - distance) <= clearance + self.params["cone_range_error"] * distance) \
                & (across <= clearance)
        return points[~near]

    def _safe(self, command: ApproachCommand) -> tuple[float, float]:
        """The controller's command through the sonar avoidance, the cone's own echoes left out."""
        if not self._sonars_heard:
            if not self._warned_no_sonar:
                self._warned_no_sonar = True
                self.runtime.diagnose(self.name, Level.WARN, "no sonar reading at all: approaching on the camera "
                                                             "alone, without obstacle avoidance")
            self.last_avoidance = ""
            return command.linear, command.angular
        points = self._without_the_cone(self.layer.points())
        blind = list(self.layer.blind)
        top = self.params["max_speed"]
        if blind:
            top = blind_speed_limit(self.sonars, blind, top, stop_distance=self.params["stop_distance"])
        now = self.clock.now()
        avoided = dodge((command.linear, command.angular), self.layer.movers(), self.layer.without_people(points),
                        self.footprint, self.params["margin"], previous=self._dodging.motion,
                        elapsed=self._dodging.elapsed(now)) \
            or self.avoider.adjust(command.linear, command.angular, points, top, 1.0 / self.params["rate"])
        self._dodging.keep(avoided, now)
        linear, angular = min(avoided.linear, top), avoided.angular
        checked = self.monitor.check(linear, angular, points)
        changed = (checked.linear, checked.angular) != (command.linear, command.angular)
        self.last_avoidance = (checked.reason or avoided.action) if changed else ""
        return checked.linear, checked.angular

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
        self._publish(*self._safe(self._round_the_obstacle(command, now)))
        if self._reported != (command.mode, command.reason):
            self._reported = (command.mode, command.reason)
            self.report(mode=command.mode.value, reason=command.reason,
                        target_distance=command.target_distance, target_bearing=command.target_bearing)
        return command

    def _round_the_obstacle(self, command: ApproachCommand, now: float) -> ApproachCommand:
        """While the avoidance steers round something, the cone it put out of view is driven toward, not
        searched for in place.

        The avoider turns to the side it chose; the camera loses the cone; the
        controller's search turns back toward it, into the obstacle; in view
        again, the avoider turns away: the robot rocked in place by a post or
        a gap's corner until the time ran out. Asking to drive on toward
        where the cone is lets the avoider go round as it does on a route.
        """
        if self.last_avoidance in ("turning", "bending", "backing", "blocked", "dodging"):
            self._avoiding_at = now
        if command.mode is not ApproachMode.SEARCHING or command.target_bearing is None \
                or now - self._avoiding_at > AVOIDANCE_HOLD:
            return command
        c = self.controller.config
        angular = max(-c.max_yaw_rate, min(c.max_yaw_rate, c.yaw_gain * command.target_bearing))
        return replace(command, linear=c.touch_speed, angular=angular)

    def _publish(self, linear: float, angular: float) -> None:
        self._cmd_pub.publish(Twist(linear=linear, angular=angular, stamp=self.clock.now()))

