"""The trajectory module: follows /route with reactive avoidance (the thesis's ``robo_virtual``).

Modes, as the original's ``send_enable_path_follow`` values:

====  =====================================================================
0     stop: one zero request on ``/cmd_vel/path`` (the robot stops now, not
      when the arbiter's timeout lapses), then silent
1     follow ``/route``
2     follow ``/route`` to the camera goal (the same tracking)
3     camera approach: silent, the approach module drives
4     free velocity: silent, the behaviour's ``set_velocity`` drives
====  =====================================================================

While following, every tick: the tracker's command for the pose on
``/odom/filtered``, bent or slowed by the avoider for the sonar echoes (and
the ones remembered in the ``/odom`` frame), limited in acceleration, and
finally checked by the collision monitor, published on ``/cmd_vel/path``.
The sonars read slower than the module ticks (10 Hz against 20 Hz in the
simulator, 5 Hz on the original board): each reading enters the memory once,
placed with the pose at its stamp (interpolated between /odom poses), not
again at every tick from wherever the robot has got to since.
Bad input holds the robot (a zero request) with a diagnostic saying why:
no route or an empty one, no pose or a stale one, a pose not in the route's
frame. A sonar that is silent, stale, NaN or stuck (the same finite reading while
the robot drives toward it) counts as blind: blind ahead
means no forward motion, blind at the side means ``blind_speed`` at most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...executive.topics import ODOM, ODOM_FILTERED, ORIGIN, ROUTE, SONAR_NAMES, cmd_vel_source, sonar_topic
from ...robot import RobotProfile, Sonar, default_robot, sonar_echo
from ...runtime.messages import Level, NavSatFix, Odometry, Path, Pose2D, Range, Twist
from ...runtime.module import Module, Param
from ...runtime.params import STALE_LIMIT, ParamType
from ..polyline import Polyline
from ..pose_history import PoseHistory
from ..sonar import StuckSonarDetector, echo_points
from .avoidance import AvoidanceConfig, CollisionMonitor, Footprint, ObstacleMemory, ReactiveAvoider
from .pursuit import RouteTracker, TrackerCommand, TrackerConfig

N = ParamType.NUMBER
#: the defaults the module's parameters take, declared once in what they configure (and the default robot's size)
_TRACKER, _AVOIDANCE, _MEMORY, _ROBOT = TrackerConfig(), AvoidanceConfig(), ObstacleMemory(), default_robot()
PATH_SOURCE = "path"
MODES = {0: "stop", 1: "follow", 2: "follow_to_camera_goal", 3: "camera_approach", 4: "free_velocity"}
FOLLOWING = (1, 2)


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
        Param("blind_speed", N, 0.25, "speed limit while a side sonar is blind, m/s", minimum=0.0, maximum=5.0),
        Param("blind_sector_deg", N, 45.0, "sonars within this of straight ahead are 'ahead', degrees",
              minimum=0.0, maximum=90.0),
        Param("memory_time", N, _MEMORY.lifetime, "echoes are remembered this long, s", minimum=0.0, maximum=600.0),
        Param("pose_timeout", N, 0.5, "a pose estimate older than this stops the robot, s", minimum=0.01,
              maximum=STALE_LIMIT),
        Param("odom_timeout", N, 0.5, "/odom older than this: remember echoes in the estimate's frame, s",
              minimum=0.01, maximum=STALE_LIMIT),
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
        self.memory = ObstacleMemory()
        self.stuck_detector = StuckSonarDetector()
        self._memory_frame = ""
        #: the poses the memory's frame had, by their stamps: where the robot was at a reading's stamp
        self._memory_poses = PoseHistory(horizon=1.0, tolerance=0.25)
        self._kept_stamp = -math.inf
        #: per sonar, the stamp of its last reading in the memory (each goes in once)
        self._remembered = [-math.inf] * len(self.sonars)
        self._build()
        self._last_cmd = (0.0, 0.0)
        #: the tracker's last command (None before the first tick on a route)
        self._last_tracking: TrackerCommand | None = None
        self._problems: dict[str, str] = {}
        self._pub = self.bus.advertise(cmd_vel_source(PATH_SOURCE), Twist)
        self._sonar_topics = [sonar_topic(m.name) for m in self.sonars]
        #: the last ranges given to echo_points and its points (see _echoes)
        self._echo_key: tuple[float, ...] | None = None
        self._echo_points = np.zeros((0, 2))
        self._origin: tuple[float, float] | None = None
        self.listen(ROUTE, Path, self._on_route)
        self.listen(ORIGIN, NavSatFix, self._on_origin)
        # Fix the types of the topics read through ``latest``: a publisher of
        # anything else then fails at its end, not here mid-control.
        for topic, type_ in [*((t, Range) for t in self._sonar_topics), (ODOM_FILTERED, Odometry), (ODOM, Odometry)]:
            self.bus.subscribe(topic, type_, maxlen=1).close()

    @staticmethod
    def parameters_for(profile: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: its footprint and its sonars."""
        return {"robot_length": profile.length, "robot_width": profile.width, "sonars": profile.sonars}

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
                                        margin=min(p["margin"], 0.05))
        self.memory.lifetime = p["memory_time"]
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
            if not was_following and self.tracker is not None:
                self.tracker.reset()
        elif value == 0 and self.mode != 0:
            self._publish(0.0, 0.0)
        self.mode = value
        self.report(mode=MODES[value])

    @property
    def following(self) -> bool:
        return self.enabled and self.mode in FOLLOWING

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

    # Inputs ----------------------------------------------------------------------------

    def _on_route(self, msg: Path) -> None:
        previous = self._route_msg
        if previous is not None and msg.poses == previous.poses and msg.frame_id == previous.frame_id:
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
        self._route_problem = problem
        self.tracker = RouteTracker(route, self.tracker_config) if route is not None else None
        self._last_tracking = None
        self.avoider.reset()

    def _sonar_ranges(self) -> tuple[list[float], list[float], list[str]]:
        """Ranges (``sonar_echo``'s: inf = no echo, NaN = blind), their readings' stamps (-inf: none) and the
        names of blind sonars."""
        ranges, stamps, blind = [], [], []
        latest = self.bus.latest
        for sonar, topic in zip(self.sonars, self._sonar_topics):
            echo = sonar_echo(latest(topic), sonar.timeout)
            stamps.append(echo.stamp)
            if echo.blind:
                blind.append(sonar.name)
            ranges.append(echo.range)
        return ranges, stamps, blind

    def _echoes(self, ranges: list[float]) -> np.ndarray:
        """``echo_points`` of the ranges, kept while they repeat.

        The sonars read at half the tick rate, so every other tick sees the
        ranges of the one before; the points are a function of the ranges
        alone (the mounts are fixed). Read-only: they are shared between ticks.
        """
        key = tuple(ranges)
        if key != self._echo_key:
            points = echo_points(self.sonars, ranges)
            points.flags.writeable = False
            self._echo_key, self._echo_points = key, points
        return self._echo_points

    def _memory_pose(self, estimate: Odometry) -> tuple[float, float, float]:
        """The pose in the memory's frame (/odom while it is fresh, else the estimate's), kept by its stamp."""
        latest = self.bus.latest(ODOM)
        if latest is not None and latest.age <= self.params["odom_timeout"]:
            p = latest.message.pose
            if math.isfinite(p.x) and math.isfinite(p.y) and math.isfinite(p.theta):
                self._memory_in("odom")
                self._keep_pose(latest.stamp, p)
                return p.x, p.y, p.theta
        self._memory_in("estimate")
        p = estimate.pose
        self._keep_pose(estimate.stamp, p)
        return p.x, p.y, p.theta

    def _keep_pose(self, stamp: float, pose: Pose2D) -> None:
        if stamp > self._kept_stamp:  # the same message is read again at the next tick
            self._kept_stamp = stamp
            self._memory_poses.add(stamp, pose)

    def _memory_in(self, frame: str) -> None:
        if self._memory_frame != frame:  # points and poses of another frame mean nothing in this one
            self.memory.clear()
            self._memory_poses.clear()
            self._kept_stamp = -math.inf
            self._memory_frame = frame

    def _remember_new_readings(self, ranges: list[float], stamps: list[float],
                               pose: tuple[float, float, float], now: float) -> None:
        """The readings not yet in the memory, placed with the pose at the newest one's stamp.

        (One pose for the batch: the simulator's sonars read together, and a board that reads them in
        turn stamps them within a period, a few centimetres of travel.) The others are NaN: they neither
        add nor clear. Without a new reading the old points still expire (silent sonars keep nothing).
        """
        fresh = [r if stamp > seen else math.nan for r, stamp, seen in zip(ranges, stamps, self._remembered)]
        new = [stamp for stamp, seen in zip(stamps, self._remembered) if stamp > seen]
        if not new:
            self.memory.expire(now)
            return
        self._remembered = [max(stamp, seen) for stamp, seen in zip(stamps, self._remembered)]
        stamp = max(new)
        then: Pose2D | None = self._memory_poses.at(stamp)
        at = pose if then is None else (then.x, then.y, then.theta)
        self.memory.remember(at, self.sonars, fresh, echo_points(self.sonars, fresh), stamp)

    # The loop ------------------------------------------------------------------------

    async def run(self) -> None:
        period = 1.0 / self.params["rate"]
        k = 0
        async for now in self.clock.rate(self.params["rate"]):
            if not self.following:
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
        ranges, stamps, blind = self._sonar_ranges()
        mpose = self._memory_pose(est)
        for k, mount in enumerate(self.sonars):
            if self.stuck_detector.stuck(mount, ranges[k], mpose):
                ranges[k] = math.nan
                blind.append(mount.name)
        echoes = self._echoes(ranges)
        self._remember_new_readings(ranges, stamps, mpose, now)
        points = self.memory.body_points(mpose)
        if len(echoes):
            points = np.vstack((points, echoes))
        cmd = self.tracker.command(pose.x, pose.y, pose.theta, est.linear, allow_rotation=not self.avoider.engaged)
        self._last_tracking = cmd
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
                self.runtime.diagnose(self.name, Level.STALE, f"sonar blind (silent, stale, NaN or stuck): "
                                      f"{', '.join(blind)}; {blind_note}")
        else:
            self._clear_problem("sonar", "all sonars reading")
        if report or cmd.goal_reached:
            self._report(cmd, action, clearance, blind, checked.reason)

    def _avoid(self, cmd: TrackerCommand, linear: float, angular: float,
               points: np.ndarray) -> tuple[float, float, str, float]:
        if cmd.goal_reached:
            return 0.0, 0.0, "goal", math.inf
        result = self.avoider.adjust(linear, angular, points, self.params["max_speed"], 1.0 / self.params["rate"])
        return result.linear, result.angular, result.action, result.clearance

    def _blind_limits(self, linear: float, angular: float, blind: list[str]) -> tuple[float, float, str]:
        if not blind:
            return linear, angular, ""
        if len(blind) == len(self.sonars):
            return 0.0, 0.0, "every sonar blind: stopped"
        sector = math.radians(self.params["blind_sector_deg"])
        ahead = [m.name for m in self.sonars if m.name in blind and abs(m.yaw) <= sector]
        if ahead:
            return 0.0, angular, f"blind ahead ({', '.join(ahead)}): no forward motion"
        return min(linear, self.params["blind_speed"]), angular, f"blind at the side: at most " \
                                                                 f"{self.params['blind_speed']:.2f} m/s"

    def _limit_rates(self, linear: float, angular: float, dt: float) -> tuple[float, float]:
        """Speed up gently, keeping the arc's curvature; slowing down is never delayed."""
        last_v, last_w = self._last_cmd
        p = self.params
        scale = 1.0
        if linear > last_v + p["max_accel"] * dt:
            scale = (last_v + p["max_accel"] * dt) / linear
        dw = p["max_angular_accel"] * dt
        if abs(angular) > abs(last_w) + dw:
            scale = min(scale, (abs(last_w) + dw) / abs(angular))
        return linear * scale, angular * scale

    def _publish(self, linear: float, angular: float) -> None:
        self._last_cmd = (linear, angular)
        self._pub.publish(Twist(linear=linear, angular=angular, stamp=self.clock.now()))

    def _report(self, cmd: TrackerCommand, action: str, clearance: float, blind: list[str], stop: str) -> None:
        self.report(mode=MODES[self.mode], along=cmd.along, remaining=cmd.remaining, cross_track=cmd.cross_track,
                    heading_error=cmd.heading_error, goal_reached=cmd.goal_reached, rotating=cmd.rotating,
                    avoidance=action, clearance=clearance, blind=tuple(blind), stopped_by=stop, holding="",
                    remembered=len(self.memory))
