"""The trajectory module: follows /route with reactive avoidance (the thesis's ``robo_virtual``).

Modes, as the original's ``send_enable_path_follow`` values:

====  =====================================================================
0     stop: one zero request on ``/cmd_vel/path`` (the robot stops now, not
      when the arbiter's timeout lapses), then silent - unless someone is
      about to walk into the standing robot: then it steps out of their way
      (the dodge) and stops again once they have passed
1     follow ``/route``
2     follow ``/route`` to the camera goal (the same tracking)
3     camera approach: silent, the approach module drives
4     free velocity: silent, the behaviour's ``set_velocity`` drives
====  =====================================================================

While following, every tick: the tracker's command for the pose on
``/odom/filtered``, bent or slowed by the avoider for what the sonars show
(:class:`~.obstacle_layer.SonarObstacleLayer`: the echoes, the ones
remembered in the ``/odom`` frame, and where people walking at the robot
will be), limited in acceleration, and finally checked by the collision
monitor, published on ``/cmd_vel/path``. The layer is kept up to date in
every mode (what the sonars saw, and which of them lie, is known when
following starts); which sonars are not to be believed is published on
``/sonar/health`` when it changes.
Bad input holds the robot (a zero request) with a diagnostic saying why:
no route or an empty one, no pose or a stale one, a pose not in the route's
frame. A sonar that is silent, stale, NaN or stuck (frozen on an echo or on
no echo) counts as blind: every sonar blind stops the robot; blind ones
looking ahead limit the speed to one from which it stops short of a thing
``blind_object`` wide that they hide (:func:`~.obstacle_layer.blind_speed_limit`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...executive.topics import (ODOM, ODOM_FILTERED, ORIGIN, ROUTE, SONAR_HEALTH, SONAR_NAMES, cmd_vel_source,
                                 sonar_topic)
from ...robot import RobotProfile, Sonar, SonarEcho, default_robot, sonar_echo
from ...runtime.messages import Level, NavSatFix, Odometry, Path, Range, SonarHealth, Twist
from ...runtime.module import Module, Param
from ...runtime.params import STALE_LIMIT, ParamType
from ..polyline import Polyline
from ..planner.module import PlannerModule
from ..velocity import VelocityArbiter
from .avoidance import (AvoidanceConfig, AvoidanceResult, CollisionMonitor, DodgeConfig, Footprint, MonitorResult,
                        KeptDodge, Mover, ObstacleMemory, ReactiveAvoider, dodge)
from .obstacle_layer import LayerConfig, SonarObstacleLayer, blind_speed_limit
from .pursuit import RouteTracker, TrackerCommand, TrackerConfig

N = ParamType.NUMBER
#: the defaults the module's parameters take, declared once in what they configure (and the default robot's size)
_TRACKER, _AVOIDANCE, _MEMORY, _ROBOT = TrackerConfig(), AvoidanceConfig(), ObstacleMemory(), default_robot()
PATH_SOURCE = "path"
MODES = {0: "stop", 1: "follow", 2: "follow_to_camera_goal", 3: "camera_approach", 4: "free_velocity"}
FOLLOWING = (1, 2)
#: no points (the map's obstacles, when there is no map or no pose good enough to place them)
_NO_POINTS = np.zeros((0, 2))
#: the arbiter's sources nobody checks but this module (a behaviour's set_velocity, the dance)
GUARDED_SOURCES = ("manual", "dance")


def limit_rates(wanted: tuple[float, float], last: tuple[float, float], max_accel: float,
                max_angular_accel: float, dt: float) -> tuple[float, float]:
    """``wanted`` (linear, angular) sped up gently from ``last``, keeping the arc's curvature.

    Slowing down is never delayed, and that includes coming out of a reverse: a forward request after
    backing away (the avoider's reversing arc) speeds up from a standstill, not from the reverse speed -
    ramping from a negative speed would scale the arc by a negative factor (the turn reversed) or, for a
    request to stop, divide by its zero speed.
    """
    linear, angular = wanted
    last_v, last_w = last
    scale = 1.0
    base = abs(last_v) if last_v * linear > 0.0 else 0.0
    if abs(linear) > base + max_accel * dt:
        scale = (base + max_accel * dt) / abs(linear)
    if abs(angular) > abs(last_w) + max_angular_accel * dt:
        scale = min(scale, (abs(last_w) + max_angular_accel * dt) / abs(angular))
    return linear * scale, angular * scale


class TrajectoryModule(Module):
    """Route following (regulated pure pursuit) with sonar avoidance and a collision monitor."""

    name = "trajectory"
    description = "follows /route (pure pursuit), avoiding what the sonars see"
    enabled_at_start = True
    PARAMETER_ORDER = (("min_speed", "max_speed"), ("min_lookahead", "max_lookahead"))
    PARAMETERS = (
        Param("rate", N, 20.0, "control rate, Hz", minimum=1.0, maximum=200.0),
        Param("max_speed", N, _TRACKER.max_speed, "cruise speed, m/s", minimum=0.05, maximum=5.0),
        Param("min_speed", N, _TRACKER.min_speed, "slowest useful driving speed, m/s", minimum=0.0, maximum=5.0),
        Param("max_angular", N, _TRACKER.max_angular, "yaw rate limit, rad/s", minimum=0.05, maximum=10.0),
        Param("max_accel", N, 0.8, "speed-up limit, m/s^2 (slowing down is never limited)", minimum=0.05, maximum=20.0),
        Param("max_angular_accel", N, 4.0, "yaw acceleration limit, rad/s^2", minimum=0.1, maximum=50.0),
        Param("lookahead_time", N, _TRACKER.lookahead_time, "pursuit lookahead = speed x this, s", minimum=0.1, maximum=10.0),
        Param("min_lookahead", N, _TRACKER.min_lookahead, "m", minimum=0.1, maximum=20.0),
        Param("max_lookahead", N, _TRACKER.max_lookahead, "m", minimum=0.1, maximum=20.0),
        Param("rotate_threshold_deg", N, round(math.degrees(_TRACKER.rotate_threshold), 6),
              "heading error that turns the robot in place, degrees", minimum=5.0, maximum=180.0),
        Param("goal_tolerance", N, _TRACKER.goal_tolerance, "the goal is reached within this distance, m",
              minimum=0.05, maximum=10.0),
        Param("robot_length", N, _ROBOT.length, "footprint length, m (the robot's)", minimum=0.05, maximum=5.0),
        Param("robot_width", N, _ROBOT.width, "footprint width, m (the robot's)", minimum=0.05, maximum=5.0),
        Param("reference_offset", N, 0.0, "the pose's reference point ahead of the footprint's centre, m", minimum=-5.0,
              maximum=5.0),
        Param("margin", N, _AVOIDANCE.margin, "clearance the avoider keeps around the footprint, m", minimum=0.0,
              maximum=5.0),
        Param("stop_distance", N, _AVOIDANCE.stop_distance, "collision monitor: stop when this close along the motion, m", minimum=0.0,
              maximum=5.0),
        Param("blind_object", N, 0.2, "blind sonars: the speed lets the robot stop short of a thing this wide "
              "that they hide, m", minimum=0.05, maximum=5.0),
        Param("memory_time", N, _MEMORY.lifetime, "echoes are remembered this long, s", minimum=0.0, maximum=600.0),
        Param("pose_timeout", N, 0.5, "a pose estimate older than this stops the robot, s", minimum=0.01,
              maximum=STALE_LIMIT),
        Param("people_distance", N, 2.5, "someone walking this near (m, from the robot's centre) slows it to "
              "people_speed, and for people_hold after: a simulated walker turns back at the end of its beat, a "
              "real one stumbles or steps sideways, and at cruise a 1 m pass leaves no time to answer", minimum=0.0,
              maximum=20.0),
        Param("people_speed", N, 0.5, "top speed near someone walking, m/s", minimum=0.0, maximum=5.0),
        Param("people_hold", N, 1.5, "the slow-down near someone lasts this long after they were last near, s "
              "(the sonars are on the front arc: a walker beside the robot is out of their sight)", minimum=0.0,
              maximum=30.0),
        Param("odom_timeout", N, 0.5, "/odom older than this: remember echoes in the estimate's frame, s",
              minimum=0.01, maximum=STALE_LIMIT),
        Param("map_check_sigma", N, 0.5, "a behaviour's own commands are checked against the map's obstacles "
              "too while the position's sigma is at most this, m", minimum=0.0, maximum=10.0),
    )

    def __init__(self, runtime, *, sonars: Sequence[Sonar] | None = None, **params: Any) -> None:
        """``sonars``: the robot's (default the default robot's); each says when its reading is stale."""
        super().__init__(runtime, **params)
        self.sonars: tuple[Sonar, ...] = tuple(sonars) if sonars is not None else default_robot().sonars
        if len(self.sonars) > len(SONAR_NAMES):
            raise ValueError(f"module trajectory: {len(self.sonars)} sonars given; the topic table has "
                             f"{len(SONAR_NAMES)}")
        self.mode = 0
        self.route: Polyline | None = None
        self._route_msg: Path | None = None
        self._route_problem = "no route received yet"
        self.tracker: RouteTracker | None = None
        self.layer = SonarObstacleLayer(self.sonars)
        #: the health last published on /sonar/health
        self._health: tuple[tuple[str, str], ...] | None = None
        self._build()
        self._last_cmd = (0.0, 0.0)
        #: the dodge's motion kept by the route follower, and by the last behaviour's command checked
        self._dodging = KeptDodge()
        self._dodging_own = KeptDodge()
        #: until when (runtime clock) the robot keeps to people_speed: someone walking was near
        self._people_near_until = -math.inf
        #: the tracker's last command (None before the first tick on a route)
        self._last_tracking: TrackerCommand | None = None
        #: (along the route, when it got there): the last 0.3 m of progress
        self._progress: tuple[float, float] | None = None
        self._problems: dict[str, str] = {}
        #: why the last behaviour's command checked was cut ('' when it passed)
        self._command_refused = ""
        self._pub = self.bus.advertise(cmd_vel_source(PATH_SOURCE), Twist)
        self._health_pub = self.bus.advertise(SONAR_HEALTH, SonarHealth)
        self._sonar_topics = [sonar_topic(m.name) for m in self.sonars]
        self._origin: tuple[float, float] | None = None
        self.listen(ROUTE, Path, self._on_route)
        self.listen(ORIGIN, NavSatFix, self._on_origin)
        # Fix the types of the topics read through ``latest``: a publisher of
        # anything else then fails at its end, not here mid-control.
        for topic, type_ in [*((t, Range) for t in self._sonar_topics), (ODOM_FILTERED, Odometry), (ODOM, Odometry)]:
            self.bus.subscribe(topic, type_, maxlen=1).close()

    @staticmethod
    def parameters_for(profile: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: its footprint, its sonars, and its top speed as the cruise speed (the
        avoider slows it wherever it must)."""
        return {"robot_length": profile.length, "robot_width": profile.width, "sonars": profile.sonars,
                "max_speed": profile.max_wheel_speed}

    def _build(self) -> None:
        p = self.params
        rear = p["robot_length"] / 2 + p["reference_offset"]
        self.footprint = Footprint.rectangle(p["robot_length"], p["robot_width"], reference_from_rear=rear)
        self.tracker_config = TrackerConfig(
            max_speed=p["max_speed"], min_speed=min(p["min_speed"], p["max_speed"]), max_angular=p["max_angular"],
            lookahead_time=p["lookahead_time"], min_lookahead=p["min_lookahead"],
            max_lookahead=max(p["max_lookahead"], p["min_lookahead"]),
            rotate_threshold=math.radians(p["rotate_threshold_deg"]), goal_tolerance=p["goal_tolerance"])
        self.avoider = ReactiveAvoider(self.footprint, AvoidanceConfig(margin=p["margin"],
                                                                       stop_distance=p["stop_distance"]))
        self.monitor = CollisionMonitor(self.footprint, stop_distance=p["stop_distance"],
                                        margin=min(p["margin"], 0.05), max_reverse=0.3)
        self.dodge_config = DodgeConfig(top_speed=p["max_speed"])
        self.layer.reconfigure(LayerConfig(memory_time=p["memory_time"]))
        if self.route is not None:
            self.tracker = RouteTracker(self.route, self.tracker_config)

    def on_configure(self, changed) -> None:
        self._build()

    # The upper level's interface ---------------------------------------------------

    def set_mode(self, value: int) -> None:
        """The original's ``send_enable_path_follow``: 0 stop, 1/2 follow, 3 camera, 4 free velocity."""
        if isinstance(value, bool) or value not in MODES:
            raise ValueError(f"trajectory mode must be one of {', '.join(f'{k} ({v})' for k, v in MODES.items())};"
                             f" got {value!r}")
        value = int(value)
        was_following = self.mode in FOLLOWING
        if value in FOLLOWING:
            self.enable()
            if not was_following:
                self._progress = None
                if self.tracker is not None:
                    self.tracker.reset()
        elif value == 0 and self.mode != 0:
            self._publish(0.0, 0.0)
        self.mode = value
        self.report(mode=MODES[value])

    @property
    def memory(self) -> ObstacleMemory:
        """What the sonars saw lately (the obstacle layer's memory, in the ``/odom`` frame)."""
        return self.layer.memory

    @property
    def following(self) -> bool:
        return self.enabled and self.mode in FOLLOWING

    def blocked_for(self, now: float) -> float:
        """Seconds the follower has been following without getting 0.3 m further along its route (0 when not
        following, or at the goal): something the map does not show stands in the way."""
        if not self.following or self.tracker is None or self.tracker.goal_reached or self._progress is None:
            return 0.0
        return now - self._progress[1]

    @property
    def goal_reached(self) -> bool:
        return self.tracker is not None and self.tracker.goal_reached

    @property
    def remaining(self) -> float | None:
        """Distance left along the route being followed (m), as of the last tick; None before one."""
        return None if self._last_tracking is None else self._last_tracking.remaining

    def on_disable(self) -> None:
        if self.mode != 0:
            self._publish(0.0, 0.0)
        self.mode = 0

    def check_command(self, linear: float, angular: float) -> MonitorResult:
        """A command none of the controllers made (a behaviour's ``set_velocity``: a back-off, a search
        turning on the spot), checked by the collision monitor against what is known round the robot: the
        sonars' echoes, the ones remembered, and the map's obstacles where the estimate puts them.

        The sonars look ahead: what stands behind the robot, or beside
        its rear corners as it turns, only the map can show (forest_park
        generated-hard-3: backed off from the cone into a mapped tree,
        then turned on the spot against it). The map's obstacles are left
        out while the position's sigma is above ``map_check_sigma``
        (metres off, they would stop the robot where nothing is); as with
        any point, the robot may move away from one it is already nearer
        than the margin to, not nearer still.
        """
        points = self.layer.points()
        mapped = self._mapped_points()
        if len(mapped):
            points = np.vstack((points, mapped)) if len(points) else mapped
        return self.monitor.check(linear, angular, points)

    def _checked(self, linear: float, angular: float) -> tuple[float, float]:
        linear, angular = self._out_of_the_way(linear, angular)
        checked = self.check_command(linear, angular)
        if checked.reason and checked.reason != self._command_refused:
            self.report(command_refused=checked.reason)
        self._command_refused = checked.reason
        return checked.linear, checked.angular

    def _dodge(self, wish: tuple[float, float], movers: Sequence[Mover], points: np.ndarray,
               previous: KeptDodge) -> AvoidanceResult | None:
        """The dodge out of the people's way (None: no one to dodge), against ``points`` but for the people's own
        echoes (:meth:`~.obstacle_layer.SonarObstacleLayer.without_people`), keeping to ``previous`` while it works."""
        return dodge(wish, movers, self.layer.without_people(points), self.footprint, self.params["margin"],
                     self.dodge_config, previous=previous.motion, elapsed=previous.elapsed(self.clock.now()))

    def _out_of_the_way(self, linear: float, angular: float) -> tuple[float, float]:
        """A behaviour's own command, or the dodge's while someone is about to walk into the robot.

        The behaviour's ``set_velocity`` outranks the route follower's
        request - a search turning on the spot (procurar_cone), a back-off
        (recuar) - and the person walking at the robot does not know it: the
        robot steps out of their way as a stopped or following robot does,
        then the behaviour's command goes on. Through the blind sonars' limit
        here and the collision monitor after, like any command.
        """
        movers = self.layer.movers()
        result = None
        if movers:
            result = self._dodge((linear, angular), movers, self.layer.points(), self._dodging_own)
        self._dodging_own.keep(result, self.clock.now())
        if result is None:
            return linear, angular
        if self._dodging_own.motion is not None:
            self.report(avoidance=result.action, people=len(self.layer.people))
        linear, angular, _ = self._blind_limits(result.linear, result.angular, list(self.layer.blind))
        return linear, angular

    def _mapped_points(self) -> np.ndarray:
        """Body-frame points of the map's obstacles near the robot (of each map cell, its point nearest the
        robot); none without a map, without a fresh estimate in the map frame, or with a position sigma above
        ``map_check_sigma``."""
        estimate = self._fresh_estimate(self.clock.now())
        if estimate is None or estimate.frame_id != "map" or not self.runtime.has_module(PlannerModule):
            return _NO_POINTS
        if not estimate.position_sigma <= self.params["map_check_sigma"]:
            return _NO_POINTS
        pose = estimate.pose
        reach = self.footprint.radius + self.monitor.stop_distance + 0.5
        cells = self.runtime.module(PlannerModule).mapped_obstacles_near(pose.x, pose.y, reach)
        if cells is None or not len(cells):
            return _NO_POINTS
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        dx, dy = cells[:, 0] - pose.x, cells[:, 1] - pose.y
        return np.column_stack([c * dx + s * dy, -s * dx + c * dy])

    # Inputs ----------------------------------------------------------------------------

    def _on_route(self, msg: Path) -> None:
        previous = self._route_msg
        if previous is not None and msg.poses == previous.poses and msg.frame_id == previous.frame_id:
            self._progress = None  # a replan answered: the blocked clock starts again
            return  # the same route again: keep the progress
        self._route_msg = msg
        pts = msg.points
        if msg.frame_id != "map":
            self._set_route(None, f"the route is in frame '{msg.frame_id}'; routes must be in 'map'")
        elif len(pts) == 0:
            self._set_route(None, "the route is empty (the planner found none?)")
        elif not np.all(np.isfinite(pts)):
            self._set_route(None, "the route has non-finite points")
        else:
            self._set_route(Polyline(pts), "")

    def _on_origin(self, msg: NavSatFix) -> None:
        """A new origin moves the map frame: a route planned in the old one is void."""
        origin = (msg.latitude, msg.longitude)
        if self._origin is not None and origin != self._origin and self.route is not None:
            self._route_msg = None
            self._set_route(None, "the local frame's origin changed: waiting for a route planned in the new frame")
        self._origin = origin

    def _set_route(self, route: Polyline | None, problem: str) -> None:
        self.route = route
        self._progress = None
        self._route_problem = problem
        self.tracker = RouteTracker(route, self.tracker_config) if route is not None else None
        self._last_tracking = None
        self.avoider.reset()

    def _readings(self) -> list[SonarEcho]:
        """What each sonar's latest reading says now (``robot.sonar_echo``: echo, no echo or blind)."""
        latest = self.bus.latest
        return [sonar_echo(latest(topic), sonar.timeout) for sonar, topic in zip(self.sonars, self._sonar_topics)]

    def _sense(self, now: float, estimate: Odometry | None) -> bool:
        """Bring the obstacle layer up to date: the readings with the pose in the memory's frame (/odom while
        it is fresh, else the estimate's); False when there is no pose at all."""
        latest = self.bus.latest(ODOM)
        if latest is not None and latest.age <= self.params["odom_timeout"]:
            p = latest.message.pose
            if math.isfinite(p.x) and math.isfinite(p.y) and math.isfinite(p.theta):
                self.layer.update(now, self._readings(), "odom", latest.stamp, p)
                self._publish_health(now)
                return True
        if estimate is None:
            return False
        self.layer.update(now, self._readings(), "estimate", estimate.stamp, estimate.pose)
        self._publish_health(now)
        return True

    def _fresh_estimate(self, now: float) -> Odometry | None:
        latest = self.bus.latest(ODOM_FILTERED)
        if latest is None or latest.age > self.params["pose_timeout"]:
            return None
        p = latest.message.pose
        return latest.message if math.isfinite(p.x) and math.isfinite(p.y) and math.isfinite(p.theta) else None

    def _publish_health(self, now: float) -> None:
        health = tuple(sorted(self.layer.blind.items()))
        if health != self._health:
            self._health = health
            self._health_pub.publish(SonarHealth(blind=health, stamp=now))

    # The loop ------------------------------------------------------------------------

    async def run(self) -> None:
        if self.runtime.has_module(VelocityArbiter):
            arbiter = self.runtime.module(VelocityArbiter)
            for source in GUARDED_SOURCES:
                arbiter.guard(source, self._checked)
        if self.runtime.has_module(PlannerModule):  # people walking are no obstacles for the map
            self.runtime.module(PlannerModule).leave_out_people(self.layer.echoes_of_people)
        period = 1.0 / self.params["rate"]
        k = 0
        async for now in self.clock.rate(self.params["rate"]):
            if not self.following:
                # The sonars are watched all the same: what they saw, and which of them lie, is known when
                # following starts (and on /sonar/health for everyone else).
                sensed = self._sense(now, self._fresh_estimate(now))
                if self.enabled and self.mode == 0:
                    self._stand_clear(sensed)
                self._last_cmd = (0.0, 0.0)
                continue
            self._step(now, period, report=k % max(1, round(0.2 / period)) == 0)
            k += 1

    def _hold(self, why: str, key: str) -> None:
        """Publish a zero request and say why (once per distinct reason)."""
        self._publish(0.0, 0.0)
        if self._problems.get(key) != why:
            self._problems[key] = why
            self.runtime.diagnose(self.name, Level.WARN, f"holding still: {why}")
            self.report(mode=MODES[self.mode], holding=why)

    def _clear_problem(self, key: str, back: str) -> None:
        if key in self._problems:
            del self._problems[key]
            self.runtime.diagnose(self.name, Level.OK, back)

    def _step(self, now: float, dt: float, report: bool) -> None:
        p = self.params
        if self.tracker is None:
            self._hold(self._route_problem, "route")
            return
        self._clear_problem("route", "following the route")
        latest = self.bus.latest(ODOM_FILTERED)
        if latest is None or latest.age > p["pose_timeout"]:
            self._hold("no pose estimate" if latest is None else f"the pose estimate is {latest.age:.1f} s old",
                       "pose")
            return
        est: Odometry = latest.message
        pose = est.pose
        if not (math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.theta)):
            self._hold("the pose estimate is not a number", "pose")
            return
        if est.frame_id != "map":
            self._hold(f"the pose is in frame '{est.frame_id}', the route in 'map' (no localization origin yet?)",
                       "pose")
            return
        self._clear_problem("pose", "pose estimate back")
        self._sense(now, est)
        blind = list(self.layer.blind)
        points = self.layer.points()
        cmd = self.tracker.command(pose.x, pose.y, pose.theta, est.linear, allow_rotation=not self.avoider.engaged)
        self._last_tracking = cmd
        if self._progress is None or cmd.along >= self._progress[0] + 0.3:
            self._progress = (cmd.along, now)
        linear, angular = self._limit_rates(cmd.linear, cmd.angular, dt)
        linear, angular, action, clearance = self._avoid(cmd, linear, angular, points)
        linear, angular, blind_note = self._blind_limits(linear, angular, blind)
        checked = self.monitor.check(linear, angular, points)
        linear, angular = checked.linear, checked.angular
        self._publish(linear, angular)
        if blind:
            self._problems.setdefault("sonar", "")
            if self._problems["sonar"] != ",".join(blind):
                self._problems["sonar"] = ",".join(blind)
                why = ", ".join(f"{name} ({self.layer.blind[name]})" for name in blind)
                self.runtime.diagnose(self.name, Level.STALE, f"sonar blind: {why}; {blind_note}")
        else:
            self._clear_problem("sonar", "all sonars reading")
        if report or cmd.goal_reached:
            self._report(cmd, action, clearance, blind, checked.reason)

    def _avoid(self, cmd: TrackerCommand, linear: float, angular: float,
               points: np.ndarray) -> tuple[float, float, str, float]:
        if cmd.goal_reached:
            return 0.0, 0.0, "goal", math.inf
        movers = self.layer.movers()
        now = self.clock.now()
        if any(math.hypot(m.x, m.y) <= self.params["people_distance"] for m in movers):
            self._people_near_until = now + self.params["people_hold"]
        if now <= self._people_near_until and abs(linear) > self.params["people_speed"]:
            slow = self.params["people_speed"] / abs(linear)  # the same arc, slower
            linear, angular = linear * slow, angular * slow
        # the avoider steers by what stands round the robot, not by the echoes a walker left as they passed
        # (the collision monitor after it keeps every point)
        steer_by = self.layer.points(leave_trails=True) if self.layer.walked else points
        result = self._dodge((linear, angular), movers, points, self._dodging) \
            or self.avoider.adjust(linear, angular, steer_by, self.params["max_speed"], 1.0 / self.params["rate"])
        self._dodging.keep(result, self.clock.now())  # stepping out of someone's way: keep to it while it works
        return result.linear, result.angular, result.action, result.clearance

    def _stand_clear(self, sensed: bool) -> None:
        """Stopped (mode 0), out of the way of someone about to walk into the robot, and still again once they
        have passed.

        A stop is "do not follow", not "stand in a walker's way": the
        behaviour stops the robot to replan, to wait, to give up a goal, and
        people do not know that. The dodge moves it only while someone would
        otherwise come within its safe gap, checked by the collision monitor
        and the blind sonars' limit as any command; without a pose the layer
        can trust (stale odometry and estimate) it stays still. A behaviour's
        own ``set_velocity`` and the camera approach outrank this request
        (and step aside themselves: :meth:`_out_of_the_way`, the approach's
        own dodge).
        """
        points = self.layer.points() if sensed else None
        result = self._dodge((0.0, 0.0), self.layer.movers(), points, self._dodging) if points is not None else None
        if result is None:
            if self._dodging.motion is not None:
                self._dodging.keep(None, self.clock.now())
                self._publish(0.0, 0.0)  # they have passed: still again, now
            return
        self._dodging.keep(result, self.clock.now())
        linear, angular, _ = self._blind_limits(result.linear, result.angular, list(self.layer.blind))
        checked = self.monitor.check(linear, angular, points)
        self._publish(checked.linear, checked.angular)
        self.report(mode=MODES[self.mode], avoidance=result.action, stopped_by=checked.reason,
                    people=len(self.layer.people))

    def _blind_limits(self, linear: float, angular: float, blind: list[str]) -> tuple[float, float, str]:
        if not blind:
            return linear, angular, ""
        if len(blind) == len(self.sonars):
            return 0.0, 0.0, "every sonar blind: stopped"
        limit = blind_speed_limit(self.sonars, blind, self.params["max_speed"], smallest=self.params["blind_object"],
                                  stop_distance=self.params["stop_distance"])
        return min(linear, limit), angular, f"at most {limit:.2f} m/s"

    def _limit_rates(self, linear: float, angular: float, dt: float) -> tuple[float, float]:
        p = self.params
        return limit_rates((linear, angular), self._last_cmd, p["max_accel"], p["max_angular_accel"], dt)

    def _publish(self, linear: float, angular: float) -> None:
        self._last_cmd = (linear, angular)
        self._pub.publish(Twist(linear=linear, angular=angular, stamp=self.clock.now()))

    def _report(self, cmd: TrackerCommand, action: str, clearance: float, blind: list[str], stop: str) -> None:
        self.report(mode=MODES[self.mode], along=cmd.along, remaining=cmd.remaining, cross_track=cmd.cross_track,
                    heading_error=cmd.heading_error, goal_reached=cmd.goal_reached, rotating=cmd.rotating,
                    avoidance=action, clearance=clearance, blind=tuple(blind), stopped_by=stop, holding="",
                    remembered=len(self.layer.memory), people_coming=len(self.layer.approaching),
                    people=len(self.layer.people))
