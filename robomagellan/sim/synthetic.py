"""A small kinematic world with noisy sensors, for testing functional modules.

Not the simulator: no physics, no map, no camera. A first-order unicycle
(the commanded twist is reached with a time lag and bounded acceleration)
drives among boxes, and sensor models publish what the real executive level
publishes — ``/odom`` (wheel twist with a scale error), ``/imu`` (gyro with
bias, compass), ``/gps/fix`` (white noise plus a slowly wandering bias,
scheduled outages and outliers) and the 11 sonars as 20-degree cones.
Ground truth stays here, for tests and benchmarks to assert on; modules see
only the bus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..executive.drive import CommandGate
from ..executive.topics import CMD_VEL, GPS_FIX, IMU, ODOM, ODOM_FILTERED, SONAR_NAMES, sonar_topic
from ..geo.geodesy import LocalFrame
from ..geo.planar import body_to_world
from ..robot import Sonar, default_robot
from ..runtime.messages import Imu, NavSatFix, Odometry, Pose2D, Range, Twist
from ..runtime.module import Module, Param
from ..runtime.params import ParamType

#: the synthetic site: a point on the UnB campus, Brasília
SITE = LocalFrame(-15.7639, -47.8713)


@dataclass(frozen=True)
class Box:
    """A rectangular obstacle: centre, half-sizes and rotation (rad)."""

    x: float
    y: float
    half_length: float
    half_width: float
    angle: float = 0.0

    def __post_init__(self) -> None:
        c, s = math.cos(self.angle), math.sin(self.angle)
        local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [self.half_length, self.half_width]
        object.__setattr__(self, "_corners", local @ np.array([[c, s], [-s, c]]) + [self.x, self.y])

    def corners(self) -> np.ndarray:
        return self._corners  # type: ignore[attr-defined]

    @property
    def radius(self) -> float:
        return math.hypot(self.half_length, self.half_width)


def _inside(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Which points (N x 2) lie inside the convex polygon (vertices in order)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = ((b[None, :, 0] - a[None, :, 0]) * (points[:, None, 1] - a[None, :, 1])
             - (b[None, :, 1] - a[None, :, 1]) * (points[:, None, 0] - a[None, :, 0]))
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def _points_to_edges(points: np.ndarray, poly: np.ndarray) -> float:
    """Smallest distance from any of the points to any edge of the polygon."""
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    rel = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nij,ij->ni", rel, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    foot = a[None] + t[..., None] * d[None]
    return float(np.min(np.hypot(*(points[:, None, :] - foot).transpose(2, 0, 1))))


def polygon_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Distance between two convex polygons (vertices in order); 0 if they overlap."""
    if _inside(p, q).any() or _inside(q, p).any():
        return 0.0
    return min(_points_to_edges(p, q), _points_to_edges(q, p))


def ray_distances(origins: np.ndarray, directions: np.ndarray, boxes: tuple[Box, ...]) -> np.ndarray:
    """Distance along each unit ray (R x 2 origins and directions) to the nearest box edge (inf: none)."""
    if not boxes:
        return np.full(len(origins), math.inf)
    a = np.concatenate([b.corners() for b in boxes])
    e = np.concatenate([np.roll(b.corners(), -1, axis=0) for b in boxes]) - a
    ox, oy = origins[:, 0:1], origins[:, 1:2]
    dx, dy = directions[:, 0:1], directions[:, 1:2]
    denom = dx * e[None, :, 1] - dy * e[None, :, 0]
    rx, ry = a[None, :, 0] - ox, a[None, :, 1] - oy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rx * e[None, :, 1] - ry * e[None, :, 0]) / denom
        u = (rx * dy - ry * dx) / denom
    hit = (np.abs(denom) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf).min(axis=1)


@dataclass
class SensorNoise:
    """The sensors' error model (defaults: a hobby robot's)."""

    odom_rate: float = 20.0
    odom_scale_error: float = 0.02  # wheel radius error: odometry reads 2 % long
    odom_speed_sigma: float = 0.02
    odom_yaw_rate_sigma: float = 0.05
    #: skid-steer scrubbing: wheels report this fraction of the true yaw rate
    odom_yaw_rate_gain: float = 0.85
    imu_rate: float = 50.0
    gyro_bias: float = 0.01  # rad/s
    gyro_sigma: float = 0.01
    #: None = the IMU reports no absolute heading
    compass_sigma: float | None = math.radians(2.0)
    compass_bias: float = math.radians(1.0)
    gps_rate: float = 5.0
    #: per-axis 1-sigma of a fix's error (CEP = 1.18 sigma), of which
    #: ``gps_bias_fraction`` of the variance wanders slowly (correlation time
    #: ``gps_bias_time``) and the rest is white: the simulator's model. The
    #: receiver reports the total as its covariance.
    gps_sigma: float = 1.5
    gps_bias_fraction: float = 0.8
    gps_bias_time: float = 60.0
    #: (start, end) windows without fixes, s
    gps_outages: tuple[tuple[float, float], ...] = ()
    #: times at which one fix is off by ``gps_outlier_offset`` metres
    gps_outlier_times: tuple[float, ...] = ()
    gps_outlier_offset: tuple[float, float] = (25.0, -15.0)
    sonar_rate: float = 10.0
    sonar_sigma: float = 0.02
    sonar_rays: int = 7


@dataclass
class TruthSample:
    time: float
    x: float
    y: float
    theta: float
    linear: float
    angular: float


@dataclass
class UnicycleTruth:
    """The true robot: a unicycle reaching its command with a first-order lag."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    linear: float = 0.0
    angular: float = 0.0
    time_constant: float = 0.15
    max_accel: float = 1.5
    max_yaw_accel: float = 4.0
    history: list[TruthSample] = field(default_factory=list)

    def step(self, v_cmd: float, w_cmd: float, dt: float) -> None:
        k = 1.0 - math.exp(-dt / self.time_constant)
        dv = np.clip(k * (v_cmd - self.linear), -self.max_accel * dt, self.max_accel * dt)
        dw = np.clip(k * (w_cmd - self.angular), -self.max_yaw_accel * dt, self.max_yaw_accel * dt)
        self.linear += float(dv)
        self.angular += float(dw)
        mid = self.theta + 0.5 * self.angular * dt
        self.x += self.linear * dt * math.cos(mid)
        self.y += self.linear * dt * math.sin(mid)
        self.theta = (self.theta + self.angular * dt + math.pi) % (2 * math.pi) - math.pi

    def footprint(self, length: float, width: float, rear: float | None = None) -> np.ndarray:
        """The robot's rectangle (corners, world frame); ``rear`` defaults to half the length."""
        rear = length / 2 if rear is None else rear
        front = length - rear
        c, s = math.cos(self.theta), math.sin(self.theta)
        local = np.array([[front, width / 2], [-rear, width / 2], [-rear, -width / 2], [front, -width / 2]])
        return local @ np.array([[c, s], [-s, c]]) + [self.x, self.y]


class SyntheticRobot(Module):
    """Publishes the executive topics of a kinematic robot among boxes.

    Obeys ``/cmd_vel`` through the same :class:`CommandGate` as the real
    conversion layer (stale command -> stop). ``command_topic`` lets a test
    drive it straight from a module's own request topic.
    """

    name = "synthetic_robot"
    enabled_at_start = True
    PARAMETERS = (
        Param("step", ParamType.NUMBER, 0.01, "integration step, s", minimum=1e-4, maximum=0.1),
        Param("command_topic", ParamType.TEXT, CMD_VEL, "the Twist topic the robot obeys"),
        Param("length", ParamType.NUMBER, 0.43, "robot length, m", minimum=0.05, maximum=5.0),
        Param("width", ParamType.NUMBER, 0.30, "robot width, m", minimum=0.05, maximum=5.0),
    )

    def __init__(self, runtime, *, truth: UnicycleTruth | None = None, noise: SensorNoise | None = None,
                 boxes: tuple[Box, ...] = (), sonars: tuple[Sonar, ...] | None = None,
                 muted: tuple[str, ...] = (), **params) -> None:
        super().__init__(runtime, **params)
        self.truth = truth or UnicycleTruth()
        self.noise = noise or SensorNoise()
        self.boxes = tuple(boxes)
        self.sonars = default_robot().sonars if sonars is None else tuple(sonars)
        self.gate = CommandGate(timeout=0.5)
        self.min_clearance = math.inf
        self._gyro_bias = self.noise.gyro_bias
        # One noise stream per sensor: turning one off leaves the others' noise unchanged.
        self._noise_rng = {k: runtime.rng(f"{self.name}/{k}") for k in ("odom", "imu", "compass", "gps", "sonar")}
        # The receiver's wandering error, stationary from the start.
        bias_sigma = self.noise.gps_sigma * math.sqrt(self.noise.gps_bias_fraction)
        self._gps_bias = self._noise_rng["gps"].normal(0.0, bias_sigma, 2)
        self._pub_odom = self.bus.advertise(ODOM, Odometry)
        self._pub_imu = self.bus.advertise(IMU, Imu)
        self._pub_gps = self.bus.advertise(GPS_FIX, NavSatFix)
        self._pub_sonar = [self.bus.advertise(sonar_topic(n), Range) for n in SONAR_NAMES[: len(self.sonars)]]
        self._odom_pose = [self.truth.x, self.truth.y, self.truth.theta]
        self.listen(self.params["command_topic"], Twist, self._on_command)
        self._push: tuple[float, float, float] | None = None
        #: sensors that stay silent ("odom", "imu", "gps", "sonar"): a test's stale input
        self.muted: set[str] = set(muted)

    def _on_command(self, twist: Twist) -> None:
        self.gate.accept(twist, self.clock.now())

    def push(self, vx: float, vy: float, duration: float) -> None:
        """A disturbance: slide the robot at (vx, vy) m/s in the world for ``duration`` s."""
        self._push = (vx, vy, self.clock.now() + duration)

    def clearance(self) -> float:
        """Distance (m) from the robot's footprint to the nearest box (inf without boxes)."""
        t = self.truth
        reach = 0.5 * math.hypot(self.params["length"], self.params["width"])
        best = math.inf
        body = None
        for box in self.boxes:
            rough = math.hypot(box.x - t.x, box.y - t.y) - box.radius - reach
            if rough >= best:
                continue
            if rough > 1.0:
                best = min(best, rough)  # far away: the bound is good enough
                continue
            if body is None:
                body = t.footprint(self.params["length"], self.params["width"])
            best = min(best, polygon_distance(box.corners(), body))
        return best

    async def run(self) -> None:
        dt = self.params["step"]
        n = self.noise
        periods = {"odom": 1 / n.odom_rate, "imu": 1 / n.imu_rate, "gps": 1 / n.gps_rate, "sonar": 1 / n.sonar_rate}
        due = dict.fromkeys(periods, 0.0)
        outliers = sorted(n.gps_outlier_times)
        truth = self.truth
        async for now in self.clock.rate(1.0 / dt):
            v, w = self.gate.command(now)
            truth.step(v, w, dt)
            if self._push is not None:
                vx, vy, until = self._push
                truth.x += vx * dt
                truth.y += vy * dt
                if now >= until:
                    self._push = None
            truth.history.append(TruthSample(now, truth.x, truth.y, truth.theta, truth.linear, truth.angular))
            self._integrate_odometry(dt)
            if self.boxes:
                self.min_clearance = min(self.min_clearance, self.clearance())
            if now + 1e-9 >= due["odom"]:
                due["odom"] += periods["odom"]
                if "odom" not in self.muted:
                    self._publish_odom(now)
            if now + 1e-9 >= due["imu"]:
                due["imu"] += periods["imu"]
                if "imu" not in self.muted:
                    self._publish_imu(now)
            if now + 1e-9 >= due["gps"]:
                due["gps"] += periods["gps"]
                self._advance_gps_bias(periods["gps"])
                outlier = bool(outliers) and now + 1e-9 >= outliers[0]
                if outlier:
                    outliers.pop(0)
                if not any(a <= now < b for a, b in n.gps_outages) and "gps" not in self.muted:
                    self._publish_gps(now, outlier)
            if now + 1e-9 >= due["sonar"]:
                due["sonar"] += periods["sonar"]
                if "sonar" not in self.muted:
                    self._publish_sonar(now)

    def _odom_twist(self) -> tuple[float, float]:
        t, n = self.truth, self.noise
        rng = self._noise_rng["odom"]
        v = t.linear * (1 + n.odom_scale_error) + rng.normal(0, n.odom_speed_sigma) * (abs(t.linear) > 1e-3)
        w = t.angular * n.odom_yaw_rate_gain + rng.normal(0, n.odom_yaw_rate_sigma) * (abs(t.angular) > 1e-3)
        return v, w

    def _integrate_odometry(self, dt: float) -> None:
        t, n = self.truth, self.noise
        p = self._odom_pose
        v = t.linear * (1 + n.odom_scale_error)
        p[2] += t.angular * n.odom_yaw_rate_gain * dt
        p[0] += v * dt * math.cos(p[2])
        p[1] += v * dt * math.sin(p[2])

    def _publish_odom(self, now: float) -> None:
        v, w = self._odom_twist()
        x, y, th = self._odom_pose
        self._pub_odom.publish(Odometry(pose=Pose2D(x=x, y=y, theta=th), linear=v, angular=w, stamp=now))

    def _publish_imu(self, now: float) -> None:
        t, n = self.truth, self.noise
        rate = t.angular + self._gyro_bias + self._noise_rng["imu"].normal(0, n.gyro_sigma)
        yaw = math.nan
        if n.compass_sigma is not None:
            noisy = t.theta + n.compass_bias + self._noise_rng["compass"].normal(0, n.compass_sigma)
            yaw = (noisy + math.pi) % (2 * math.pi) - math.pi
        self._pub_imu.publish(Imu(yaw=yaw, yaw_rate=rate, yaw_variance=(n.compass_sigma or 0.0) ** 2,
                                  yaw_rate_variance=n.gyro_sigma**2, stamp=now))

    def _advance_gps_bias(self, dt: float) -> None:
        n = self.noise
        a = math.exp(-dt / n.gps_bias_time)
        sigma = n.gps_sigma * math.sqrt(n.gps_bias_fraction)
        self._gps_bias = a * self._gps_bias + math.sqrt(1 - a * a) * sigma * self._noise_rng["gps"].normal(size=2)

    def _publish_gps(self, now: float, outlier: bool) -> None:
        n = self.noise
        white = n.gps_sigma * math.sqrt(1.0 - n.gps_bias_fraction)
        e = self.truth.x + self._gps_bias[0] + self._noise_rng["gps"].normal(0, white)
        nn = self.truth.y + self._gps_bias[1] + self._noise_rng["gps"].normal(0, white)
        if outlier:
            e += n.gps_outlier_offset[0]
            nn += n.gps_outlier_offset[1]
        lat, lon = SITE.to_lat_lon(e, nn)
        var = n.gps_sigma**2
        self._pub_gps.publish(NavSatFix(latitude=lat, longitude=lon, stamp=now,
                                        position_covariance=(var, 0, 0, 0, var, 0, 0, 0, 4 * var)))

    def sonar_ranges(self) -> list[float]:
        """What each sonar sees now: the nearest box within its cone (within its range), or inf."""
        t, n = self.truth, self.noise
        c, s = math.cos(t.theta), math.sin(t.theta)
        spread = np.linspace(-0.5, 0.5, n.sonar_rays)
        origins, angles = [], []
        for mount in self.sonars:
            origins.append(np.broadcast_to(body_to_world(t.x, t.y, c, s, mount.x, mount.y), (n.sonar_rays, 2)))
            angles.append(t.theta + mount.yaw + spread * mount.field_of_view)
        ang = np.concatenate(angles)
        hits = ray_distances(np.concatenate(origins), np.stack((np.cos(ang), np.sin(ang)), axis=1), self.boxes)
        out = []
        for sonar, best in zip(self.sonars, hits.reshape(len(self.sonars), n.sonar_rays).min(axis=1)):
            if best <= sonar.max_range:
                best = max(sonar.min_range, best + self._noise_rng["sonar"].normal(0, n.sonar_sigma))
            out.append(float(best) if best <= sonar.max_range else math.inf)
        return out

    def _publish_sonar(self, now: float) -> None:
        ranges = self.sonar_ranges()
        for pub, mount, r in zip(self._pub_sonar, self.sonars, ranges):
            pub.publish(mount.reading(r, now))


class PerfectLocalization(Module):
    """Publishes the robot's true pose on /odom/filtered: a test double that
    isolates the trajectory controller from localization error."""

    name = "perfect_localization"
    enabled_at_start = True
    PARAMETERS = (Param("rate", ParamType.NUMBER, 50.0, "Hz", minimum=1.0, maximum=1000.0),)

    def __init__(self, runtime, *, robot: SyntheticRobot, **params) -> None:
        super().__init__(runtime, **params)
        self.robot = robot
        self._pub = self.bus.advertise(ODOM_FILTERED, Odometry)

    async def run(self) -> None:
        async for now in self.clock.rate(self.params["rate"]):
            if self.enabled:
                t = self.robot.truth
                self._pub.publish(Odometry(pose=Pose2D(x=t.x, y=t.y, theta=t.theta), linear=t.linear,
                                           angular=t.angular, frame_id="map", stamp=now))
