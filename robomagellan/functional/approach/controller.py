"""Fine approach to a cone the camera sees (the thesis's ``controle_camera``), as a pure controller.

Each ``update`` takes the time, the latest ``/cone`` message (with when it
arrived), the robot's wheel-odometry pose (and forward speed) and the bumper,
and returns the velocity to command and why.

How it drives:

- **The target lives in the odometry frame.** Each confident detection is
  placed there with the pose at its frame's time and smooths a running
  estimate of where the cone stands. The steering then uses the estimate seen
  from the current pose, every tick: no step between camera frames, no lag
  from the camera's latency. Detections more than ``jump_distance`` from
  the estimate are of something else - another cone, a false one - or the
  estimate was wrong: they take it over only when ``reacquire_frames`` of
  them in a row agree while the estimate itself is out of view, so one
  false sighting does not pull the robot off the cone, and a false target
  does not hide the cone seen instead.
- **Tracking.** Yaw rate proportional to the bearing, saturated; forward
  speed from a profile that slows with distance (and never asks to brake
  harder than ``deceleration``) down to ``touch_speed`` for the last
  ``touch_distance``, reduced while the cone is far off-axis. The approach
  takes over a moving robot (the route follower brought it here): its
  speed starts from the measured one, and while the first sighting is
  being confirmed (``reacquire_frames``) it steers toward it without
  speeding up, instead of braking to wait. It never stops
  short: the bumper must fire, and then the controller (the behaviour file's
  ``check_touch_sensor``) disables it. This controller does not stop on the
  bumper itself, except as a safety net if nobody has after ``push_timeout``.
- **The last half metre.** Close to the cone the camera loses it (it leaves
  the bottom of the frame). Lost within ``creep_distance``, the robot creeps
  at touch speed toward the last estimate, for at most the estimated
  distance plus ``creep_margin`` and a bounded time, then stops. The
  original latched full speed below 1 m and drove blind; this does not.
- **Lost farther away.** It slows to a stop while turning toward where the
  cone was, for at most ``search_angle`` and ``search_time``, then stops.
  Seeing the cone again (``reacquire_frames`` frames in a row) resumes.
  A cone glimpsed once as the approach took over (the robot still turning on
  its route) and then out of view is searched for the same way; no cone at
  all for ``search_time`` after enabling stops it, so the behaviour can look
  elsewhere (``approach_stopped``) instead of waiting for ever.
- **Stale input.** No ``/cone`` message for ``stale_timeout``: stop at once.
  Without odometry it dead-reckons on its own commands.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from ...runtime.messages import ConeDetection, Pose2D
from ..pose_history import PoseHistory


class ApproachMode(enum.Enum):
    WAITING = "waiting"  # enabled, no cone seen yet
    TRACKING = "tracking"
    CREEPING = "creeping"  # lost at close range: the last stretch on the last estimate
    SEARCHING = "searching"  # lost farther away: turning toward where it was
    STOPPED = "stopped"


@dataclass(frozen=True)
class ApproachConfig:
    max_speed: float = 1.2  # m/s, far from the cone (Bruce's top speed)
    #: m/s for the last stretch: fast enough to press the bumper, slow enough that the touch barely moves the
    #: cone (the board's bumper reflex backs away at once: 1.4 cm for Bruce at 0.25 m/s, 1.9 cm at 0.35)
    touch_speed: float = 0.25
    slow_distance: float = 1.6  # m: slowing starts here (at the latest: braking may start earlier)
    touch_distance: float = 0.4  # m from the camera: touch speed from here in
    deceleration: float = 0.8  # m/s^2: the profile never needs harder braking than this
    acceleration: float = 1.0  # m/s^2: how fast the forward command may grow
    yaw_gain: float = 1.5  # rad/s per rad of bearing
    max_yaw_rate: float = 1.0  # rad/s
    #: bearing below which the forward speed is not reduced, and at which it reaches zero
    full_speed_bearing: float = math.radians(8.0)
    turn_in_place_bearing: float = math.radians(40.0)
    min_confidence: float = 0.5
    #: a detection is "current" this long after its frame
    detection_timeout: float = 0.4  # s
    #: no /cone message at all for this long: stop
    stale_timeout: float = 0.5  # s
    #: weight of a new detection in the target estimate (1 = use only the newest)
    smoothing: float = 0.5
    #: a detection this far from the estimate is of something else (another cone, a false one, or the estimate
    #: was wrong): it replaces the estimate once ``reacquire_frames`` such detections in a row agree with each
    #: other while the estimate itself is out of view - never while creeping within ``lock_distance`` of the
    #: camera: so close, the cone has left the frame, and a cone seen far away is another one (the next
    #: waypoint behind the one being touched)
    jump_distance: float = 1.0  # m
    lock_distance: float = 2.5  # m
    creep_distance: float = 1.0  # m
    creep_margin: float = 0.4  # m beyond the estimated distance
    creep_time_margin: float = 2.0  # s beyond the time the estimated distance takes at touch speed
    search_yaw_rate: float = 0.5  # rad/s
    search_deceleration: float = 1.5  # m/s^2: from top speed, stopped within a second
    search_angle: float = math.radians(90.0)
    search_time: float = 6.0  # s
    reacquire_frames: int = 2
    push_timeout: float = 3.0  # s with the bumper pressed before stopping on its own
    #: camera position ahead of the odometry frame's robot origin (the detection's origin)
    camera_forward: float = 0.2


@dataclass(frozen=True, slots=True)
class ApproachCommand:
    linear: float
    angular: float
    mode: ApproachMode
    reason: str
    #: the estimate seen from the current pose (None before any detection)
    target_distance: float | None = None
    target_bearing: float | None = None


class ApproachController:
    """See the module docstring. One instance per approach; ``reset()`` between approaches."""

    def __init__(self, config: ApproachConfig | None = None) -> None:
        self.config = config or ApproachConfig()
        self._poses = PoseHistory(horizon=2.0, tolerance=0.3)
        self.reset()

    def reset(self) -> None:
        self.mode = ApproachMode.WAITING
        self.reason = "no cone seen yet"
        self._poses.clear()
        self._target: tuple[float, float] | None = None
        self._last_stamp = -math.inf  # of the last detection used
        self._seen_at = -math.inf  # frame time of the last confident detection
        self._run = 0  # confident detections in a row
        self._dead_reckoned: Pose2D | None = None
        self._last_time: float | None = None
        self._last_command_time: float | None = None
        self._linear = 0.0
        self._angular = 0.0
        self._phase_start_time: float | None = None
        self._phase_start_pose = Pose2D()
        self._creep_budget = (0.0, 0.0)  # (m, s)
        self._search_direction = 1.0
        self._pressed_since: float | None = None
        #: what the detections far from the target agree on: (x, y), how many in a row, frame time of the last
        self._rival: tuple[tuple[float, float], int, float] | None = None

    # Inputs ------------------------------------------------------------------

    def usable(self, cone: ConeDetection) -> bool:
        """Whether the approach steers on ``cone``: a cone found, sure enough, at a finite place."""
        return cone.found and cone.confidence >= self.config.min_confidence \
            and math.isfinite(cone.distance + cone.bearing)

    def seed(self, cone: ConeDetection, pose: Pose2D) -> None:
        """A sighting from before the approach started (the one that started it: the behaviour's search saw
        the cone), seen from ``pose`` (odometry frame): where to turn or drive while no new frame shows it.

        Reset on enable, the approach forgot it and stood still up to ``search_time`` waiting for another
        (real_conditions seed 0: five rounds of 6 s beside a cone the camera saw only at the frame's edge).
        It is a glimpse, not a confirmed cone: the frames that follow confirm it or the search turns toward
        it."""
        if self.usable(cone):
            self._observe(cone, pose)
            self._last_stamp = max(self._last_stamp, cone.stamp)

    def update(self, now: float, cone: ConeDetection | None, cone_received: float,
               pose: Pose2D | None, bumper: bool = False, speed: float | None = None) -> ApproachCommand:
        """The command for now. ``cone_received``: when the latest /cone arrived (-inf if never);
        ``speed``: the measured forward speed (m/s), if known."""
        c = self.config
        pose = self._track_pose(now, pose)
        if self._phase_start_time is None:  # the first update after a reset: waiting starts now
            self._phase_start_time, self._phase_start_pose = now, pose
            if speed is not None and math.isfinite(speed):
                self._linear = max(0.0, speed)  # taking over a moving robot: speed changes from here
        if cone is not None and cone.stamp > self._last_stamp:
            self._last_stamp = cone.stamp
            if self.usable(cone):
                self._observe(cone, self._poses.at(cone.stamp) or pose)
            else:
                self._run = 0
        if now - cone_received > c.stale_timeout:
            return self._stop(f"no /cone message for {now - cone_received:.1f} s", now, pose)
        if bumper:
            if self._pressed_since is None:
                self._pressed_since = now
            elif now - self._pressed_since > c.push_timeout:
                return self._stop(f"bumper pressed for {c.push_timeout:g} s and still enabled", now, pose)
        else:
            self._pressed_since = None
        seen = now - self._seen_at <= c.detection_timeout
        self._transition(now, pose, seen, bumper)
        return self._command(now, pose)

    def _track_pose(self, now: float, pose: Pose2D | None) -> Pose2D:
        """The pose to steer from: odometry when given, else our own commands integrated."""
        if pose is None:
            previous = self._dead_reckoned or Pose2D()
            dt = 0.0 if self._last_time is None else max(0.0, now - self._last_time)
            heading = previous.theta + 0.5 * self._angular * dt
            pose = Pose2D(x=previous.x + self._linear * dt * math.cos(heading),
                          y=previous.y + self._linear * dt * math.sin(heading),
                          theta=previous.theta + self._angular * dt)
        self._dead_reckoned = pose
        self._last_time = now
        self._poses.add(now, pose)
        return pose

    def _observe(self, cone: ConeDetection, pose: Pose2D) -> None:
        c = self.config
        cam_x = pose.x + c.camera_forward * math.cos(pose.theta)
        cam_y = pose.y + c.camera_forward * math.sin(pose.theta)
        heading = pose.theta + cone.bearing
        z = (cam_x + cone.distance * math.cos(heading), cam_y + cone.distance * math.sin(heading))
        t = self._target
        if t is not None and math.hypot(z[0] - t[0], z[1] - t[1]) > c.jump_distance:
            if self.mode is ApproachMode.CREEPING and math.hypot(t[0] - cam_x, t[1] - cam_y) <= c.lock_distance:
                return  # another cone, farther away: this one is nearly touched
            if not self._rival_wins(z, cone.stamp):
                return
            self._target, self._run = self._rival[0], self._rival[1]  # type: ignore[index]  # it won
            self._rival = None
        elif t is None:
            self._target = z
            self._run += 1
        else:
            k = c.smoothing
            self._target = (t[0] + k * (z[0] - t[0]), t[1] + k * (z[1] - t[1]))
            self._rival = None  # the target seen again: what was seen elsewhere is no longer in a row
            self._run += 1
        self._seen_at = cone.stamp

    def _rival_wins(self, z: tuple[float, float], stamp: float) -> bool:
        """Count a detection far from the target toward the rival it agrees with; True when the rival takes over.

        One sighting of something else does not move the target, nor does the
        target lock out what is seen instead of it: real_conditions seed 0 -
        the approach started from a false cone at 1.4 m (the end of a brick
        wall at the frame's edge), and every frame of the real cone 2.6 m off
        was taken for "another cone, farther away" while the robot searched
        round toward the false one.
        """
        c = self.config
        rival = self._rival
        if rival is not None and math.hypot(z[0] - rival[0][0], z[1] - rival[0][1]) <= c.jump_distance \
                and stamp - rival[2] <= c.detection_timeout:
            k = c.smoothing
            (rx, ry), hits = rival[0], rival[1] + 1
            self._rival = ((rx + k * (z[0] - rx), ry + k * (z[1] - ry)), hits, stamp)
        else:
            self._rival = (z, 1, stamp)
        return self._rival[1] >= c.reacquire_frames and stamp - self._seen_at > c.detection_timeout

    @property
    def target(self) -> tuple[float, float] | None:
        """Where the cone is believed to stand, in the odometry frame (None before any detection)."""
        return self._target

    def target_from(self, pose: Pose2D) -> tuple[float, float] | None:
        """(distance from the camera, bearing) of the target estimate seen from ``pose``."""
        if self._target is None:
            return None
        fwd = self.config.camera_forward
        dx = self._target[0] - (pose.x + fwd * math.cos(pose.theta))
        dy = self._target[1] - (pose.y + fwd * math.sin(pose.theta))
        return math.hypot(dx, dy), math.remainder(math.atan2(dy, dx) - pose.theta, math.tau)

    # Modes -------------------------------------------------------------------

    def _enter(self, mode: ApproachMode, reason: str, now: float, pose: Pose2D) -> None:
        self.mode, self.reason = mode, reason
        self._phase_start_time, self._phase_start_pose = now, pose

    def _transition(self, now: float, pose: Pose2D, seen: bool, bumper: bool) -> None:
        c = self.config
        mode = self.mode
        if mode is ApproachMode.TRACKING and seen:
            return
        if seen and (mode is ApproachMode.CREEPING or self._run >= c.reacquire_frames):
            self._enter(ApproachMode.TRACKING, "cone in view", now, pose)
            return
        if mode is ApproachMode.TRACKING:
            distance, bearing = self.target_from(pose)  # type: ignore[misc]  # tracking implies a target
            if distance <= c.creep_distance:
                self._creep_budget = (distance + c.creep_margin, distance / c.touch_speed + c.creep_time_margin)
                self._enter(ApproachMode.CREEPING, f"cone lost {distance:.2f} m away: creeping on its last estimate",
                            now, pose)
            else:
                self._search_direction = 1.0 if bearing >= 0.0 else -1.0
                self._enter(ApproachMode.SEARCHING, f"cone lost {distance:.1f} m away: turning toward it", now, pose)
        elif mode is ApproachMode.CREEPING and not bumper:  # touching: push until told to stop
            travelled = math.hypot(pose.x - self._phase_start_pose.x, pose.y - self._phase_start_pose.y)
            max_distance, max_time = self._creep_budget
            if travelled >= max_distance or now - self._phase_start_time >= max_time:
                self._enter(ApproachMode.STOPPED, f"crept {travelled:.2f} m without touching: stopped", now, pose)
        elif mode is ApproachMode.WAITING:
            if self._target is not None and now - self._seen_at > c.detection_timeout:
                # Glimpsed, not yet confirmed, and gone: the robot was still turning (on its route) when
                # the approach took over. Turn back toward it rather than wait for it to come back.
                _, bearing = self.target_from(pose)  # type: ignore[misc]
                self._search_direction = 1.0 if bearing >= 0.0 else -1.0
                self._enter(ApproachMode.SEARCHING, "cone glimpsed, then out of view: turning toward it", now, pose)
            elif now - self._phase_start_time >= c.search_time:
                self._enter(ApproachMode.STOPPED, f"no cone seen in {c.search_time:g} s: stopped", now, pose)
        elif mode is ApproachMode.SEARCHING:
            turned = abs(math.remainder(pose.theta - self._phase_start_pose.theta, math.tau))
            elapsed = now - self._phase_start_time
            if turned >= c.search_angle or elapsed >= c.search_time:
                self._enter(ApproachMode.STOPPED,
                            f"cone not found again (searched {math.degrees(turned):.0f} deg, {elapsed:.1f} s): stopped",
                            now, pose)

    def _command(self, now: float, pose: Pose2D) -> ApproachCommand:
        c = self.config
        target = self.target_from(pose)
        mode = self.mode
        linear, angular = 0.0, 0.0
        dt = 0.0 if self._last_command_time is None else max(0.0, now - self._last_command_time)
        if mode is ApproachMode.TRACKING and target is not None:
            distance, bearing = target
            angular = _clamp(c.yaw_gain * bearing, c.max_yaw_rate)
            linear = self.speed_for(distance) * self._heading_factor(bearing)
        elif mode is ApproachMode.WAITING:
            if target is not None and now - self._seen_at <= c.detection_timeout:
                # A sighting not yet confirmed: toward it, no faster than now.
                distance, bearing = target
                angular = _clamp(c.yaw_gain * bearing, c.max_yaw_rate)
                linear = min(self._linear, self.speed_for(distance) * self._heading_factor(bearing))
            else:  # nothing to go to (yet): slow down, not a slam on the brakes
                linear = max(0.0, self._linear - c.search_deceleration * dt)
        elif mode is ApproachMode.CREEPING and target is not None:
            distance, bearing = target
            linear = c.touch_speed
            if abs(bearing) < 0.5 * math.pi and distance > _HOLD_HEADING_WITHIN:
                angular = _clamp(c.yaw_gain * bearing, c.max_yaw_rate)
                linear *= self._heading_factor(bearing)
            # else the estimate is passed (the cone stands a little farther): straight on, within the budget
        if mode is ApproachMode.SEARCHING:
            # slow down (not a slam on the brakes) while turning toward where the cone was
            linear = max(0.0, self._linear - c.search_deceleration * dt)
            angular = self._search_direction * c.search_yaw_rate
        linear = self._rate_limit(linear, dt)
        return self._emit(now, linear, angular, target)

    def _stop(self, reason: str, now: float, pose: Pose2D) -> ApproachCommand:
        """Stop at once (a safety stop: no deceleration ramp)."""
        if self.mode is not ApproachMode.STOPPED:
            self._enter(ApproachMode.STOPPED, reason, now, pose)
        return self._emit(now, 0.0, 0.0, self.target_from(pose))

    def _emit(self, now: float, linear: float, angular: float, target) -> ApproachCommand:
        self._linear, self._angular = linear, angular
        self._last_command_time = now
        distance, bearing = target if target is not None else (None, None)
        return ApproachCommand(linear, angular, self.mode, self.reason, distance, bearing)

    # Profiles ----------------------------------------------------------------

    def speed_for(self, distance: float) -> float:
        """Forward speed at ``distance`` from the cone while tracking it head-on."""
        c = self.config
        span = max(c.slow_distance - c.touch_distance, 1e-6)
        ramp = c.touch_speed + (c.max_speed - c.touch_speed) * _unit((distance - c.touch_distance) / span)
        braking = math.sqrt(c.touch_speed ** 2 + 2.0 * c.deceleration * max(0.0, distance - c.touch_distance))
        return min(ramp, braking)

    def _heading_factor(self, bearing: float) -> float:
        c = self.config
        excess = abs(bearing) - c.full_speed_bearing
        return 1.0 - _unit(excess / max(c.turn_in_place_bearing - c.full_speed_bearing, 1e-6))

    def _rate_limit(self, linear: float, dt: float) -> float:
        """Forward speed grows at most at ``acceleration``; it may always fall (stopping is never delayed)."""
        previous = self._linear
        if linear > previous:
            return min(linear, previous + self.config.acceleration * dt)
        return linear


#: this close to the estimate its bearing swings wildly: hold the heading instead (m)
_HOLD_HEADING_WITHIN = 0.2


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def _unit(x: float) -> float:
    return 0.0 if x <= 0.0 else 1.0 if x >= 1.0 else x
