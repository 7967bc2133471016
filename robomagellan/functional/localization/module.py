"""The localization module: fuses /odom, /imu and /gps/fix into /odom/filtered.

The thesis's ``filtro``, done properly (see :mod:`.filter`). It publishes the
estimate in the ``map`` frame — the local east-north frame whose origin is
``/localization/origin`` — at a fixed rate, extrapolated to the publishing
instant.

The origin. ``request_set_origin()`` averages the next ``origin_fixes`` GPS
fixes and makes that point the origin (the robot is assumed to stand still
meanwhile); ``origin_received`` is False from the request until it is set.
With ``auto_origin`` (the default) the first good fixes after start-up set
an origin by themselves, so a behaviour that never asks still gets one. A
request repeated within ``origin_hold_off`` seconds of an origin it set is
ignored: a behaviour line that asks on every tick does not restart the
averaging forever. Before any origin exists the estimate is relative to the
start pose (``frame_id`` ``odom``) and GPS cannot be used.

Heading. With no compass and no ``initial_heading``, the heading starts at
0 relative to the start pose (the estimate is then plain dead reckoning in
the ``odom`` frame, as on a robot without GPS); when the GPS origin is
adopted it becomes unknown and is found from the GPS track. A compass
reading, whenever the first one comes, sets the absolute heading.

Bad inputs never stop the module: a NaN reading, a fix without a solution,
a late or outlying reading is refused and counted, and a diagnostic says
so. A sensor that goes quiet is reported stale (one never heard from is not: the
report's ``inputs_seen`` lists what the robot has); without GPS the filter dead
reckons and says so (``mode`` ``dead_reckoning`` in the report, a warning
on /diagnostics), its covariance visibly growing.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...executive.topics import GPS_FIX, IMU, MAP_MATCH, ODOM, ODOM_FILTERED, ORIGIN, ROUTE
from ...geo.geodesy import LocalFrame
from ...runtime.messages import FixStatus, Imu, Level, MapMatch, NavSatFix, Odometry, Path, Pose2D
from ...runtime.module import Module, Param
from ...runtime.params import STALE_LIMIT, ParamType
from ..polyline import Polyline
from .filter import (CompassHeading, Estimate, FilterConfig, FusionResult, GyroRate, MapFix, PoseFilter, PositionFix,
                     WheelTwist)
from .origin import OriginAverager, OriginFix

N = ParamType.NUMBER
#: the filter's defaults, declared once in its configuration
_FILTER = FilterConfig()
#: the module's parameters that are the filter's configuration, under the same names
FILTER_PARAMETERS = ("gps_sigma", "gps_bias_fraction", "gps_bias_time", "gps_gate", "history")
#: odom_ok's default: a hobby GPS's circular error probable. A 1-sigma below
#: 1 m needs a better receiver (RTK, SBAS) than the robot carries.
DEFAULT_MAX_SIGMA = 2.5


class LocalizationModule(Module):
    """EKF localization (wheels + IMU + GPS); the thesis's ``filtro``."""

    name = "localization"
    description = "pose estimate from wheel odometry, IMU and GPS (EKF), and the local frame's origin"
    enabled_at_start = True
    PARAMETERS = (
        Param("rate", N, 20.0, "publishing rate of /odom/filtered, Hz", minimum=1.0, maximum=200.0),
        Param("origin_fixes", ParamType.INTEGER, 10, "GPS fixes averaged into the origin", minimum=1, maximum=1000),
        Param("auto_origin", ParamType.BOOLEAN, True, "set the origin from the first good fixes if none is requested"),
        Param("origin_hold_off", N, 1.0, "a new origin request this soon after one was set is ignored, s",
              minimum=0.0, maximum=600.0),
        Param("odom_ok_sigma", N, DEFAULT_MAX_SIGMA, "odom_ok: position 1-sigma must be below this, m", minimum=0.0,
              maximum=1000.0),
        Param("gps_sigma", N, _FILTER.gps_sigma, "GPS 1-sigma when a fix reports no covariance, m", minimum=0.01,
              maximum=50.0),
        Param("gps_bias_fraction", N, _FILTER.gps_bias_fraction,
              "share of a fix's error variance that wanders slowly (the rest is white)", minimum=0.0, maximum=0.99),
        Param("gps_bias_time", N, _FILTER.gps_bias_time, "correlation time of that wandering, s", minimum=1.0,
              maximum=3600.0),
        Param("gps_gate", N, _FILTER.gps_gate, "squared Mahalanobis distance above which a fix is an outlier",
              minimum=1.0, maximum=1000.0),
        Param("use_compass", ParamType.BOOLEAN, True, "fuse the IMU's absolute heading when it gives one"),
        Param("history", N, _FILTER.history, "readings up to this late are fused at their stamp, s", minimum=0.0,
              maximum=10.0),
        Param("odom_timeout", N, 0.5, "wheel odometry older than this is stale, s", minimum=0.01, maximum=STALE_LIMIT),
        Param("imu_timeout", N, 0.5, "IMU readings older than this are stale, s", minimum=0.01, maximum=STALE_LIMIT),
        Param("gps_timeout", N, 2.0, "no accepted fix for this long = dead reckoning, s", minimum=0.01, maximum=60.0),
        Param("initial_heading", N, math.nan, "heading at start (rad CCW from east); leave out if unknown "
              "(then the start heading is 0 until a compass or GPS motion says)", minimum=-math.tau, maximum=math.tau),
    )

    def __init__(self, runtime, **params: Any) -> None:
        super().__init__(runtime, **params)
        self.frame: LocalFrame | None = None
        self.filter = self._new_filter()
        self._averager: OriginAverager | None = None
        self._requested = False
        self._origin_set_at = -math.inf
        self._origin_by_request = False
        self._route: Polyline | None = None
        self._last_fix_accepted = -math.inf
        self._last_input: dict[str, float] = {"odom": -math.inf, "imu": -math.inf, "gps": -math.inf}
        self._stale: dict[str, bool] = {"odom": False, "imu": False, "gps": False}
        self.counts: dict[str, int] = {"odom": 0, "imu": 0, "gps": 0, "rejected_fixes": 0, "rejected_headings": 0,
                                       "refused": 0, "late": 0, "before_reset": 0, "resets": 0, "no_fix": 0,
                                       "fused_fixes": 0, "origin_fixes": 0, "map_matches": 0,
                                       "rejected_map_matches": 0, "withdrawn_map_fixes": 0}
        self._pub = self.bus.advertise(ODOM_FILTERED, Odometry)
        self._pub_origin = self.bus.advertise(ORIGIN, NavSatFix)
        self._warned: set[str] = set()
        self.listen(ODOM, Odometry, self._on_odom)
        self.listen(IMU, Imu, self._on_imu)
        self.listen(GPS_FIX, NavSatFix, self._on_fix)
        self.listen(ROUTE, Path, self._on_route)
        self.listen(MAP_MATCH, MapMatch, self._on_map_match)
        if self.params["auto_origin"]:
            self._averager = OriginAverager(self.params["origin_fixes"])
        #: (time, position 1-sigma) of the estimates published since the origin: is it still improving?
        self._sigmas: deque[tuple[float, float]] = deque()

    def _filter_config(self) -> FilterConfig:
        return FilterConfig(**{name: self.params[name] for name in FILTER_PARAMETERS})

    def _new_filter(self) -> PoseFilter:
        heading = self.params["initial_heading"]
        #: the heading is absolute (map frame), not just relative to the start pose
        self._heading_absolute = not math.isnan(heading)
        return PoseFilter(self._filter_config(), time=0.0, heading=heading if self._heading_absolute else 0.0)

    def on_configure(self, changed: Mapping[str, Any]) -> None:
        if changed.keys() & set(FILTER_PARAMETERS):
            self.filter.config = self._filter_config()

    # The upper level's interface -------------------------------------------------

    def request_set_origin(self) -> bool:
        """Make the current GPS position (averaged) the origin; True if a new averaging started."""
        now = self.clock.now()
        if self._averager is not None:
            self._requested = True  # an averaging under way now answers this request
            return False
        if self._origin_by_request and now - self._origin_set_at < self.params["origin_hold_off"]:
            return False
        self._averager = OriginAverager(self.params["origin_fixes"])
        self._requested = True
        self.runtime.diagnose(self.name, Level.OK, f"origin requested: averaging {self.params['origin_fixes']} fixes")
        return True

    @property
    def origin_received(self) -> bool:
        """An origin is set and no requested one is still being averaged."""
        return self.frame is not None and self._averager is None

    def set_origin(self, latitude: float, longitude: float, altitude: float = 0.0) -> None:
        """Use a known point (the course's announced origin) as the origin, now."""
        frame = LocalFrame(latitude, longitude, altitude)
        if self.frame is not None:
            est = self.filter.estimate()
            lat, lon = self.frame.to_lat_lon(est.x, est.y)
            e, n = frame.to_xy(lat, lon)
            self.filter.translate(e - est.x, n - est.y)
        self._averager = None
        self._adopt(frame, by_request=False)

    def estimate(self) -> Estimate:
        """The current belief (extrapolated to now)."""
        return self.filter.estimate(self.clock.now())

    @property
    def position_sigma(self) -> float:
        """1-sigma position uncertainty now, m."""
        return self.estimate().position_sigma

    def odom_ok(self, max_sigma: float | None = None) -> bool:
        """The origin is set and the position 1-sigma is below ``max_sigma`` (default: parameter)."""
        limit = self.params["odom_ok_sigma"] if max_sigma is None else max_sigma
        return self.origin_received and self.position_sigma < limit

    def settled(self, window: float = 2.0, fraction: float = 0.02) -> bool:
        """The origin is set and the position's uncertainty has stopped shrinking: it fell by less than
        ``fraction`` over the last ``window`` seconds.

        Standing at the start line, a hobby receiver's error is mostly its
        slowly wandering bias: after the first few fixes have averaged away
        the white part, waiting shrinks the uncertainty by a few per cent a
        minute (a 5 m CEP receiver needs minutes to reach a 2.5 m sigma).
        Once settled, the position is as good as waiting will make it soon.
        """
        if not self.origin_received or not self._sigmas:
            return False
        now, sigma = self._sigmas[-1]
        then = next((s for t, s in self._sigmas if t >= now - window), None)
        return self._sigmas[0][0] <= now - window and then is not None and sigma >= (1.0 - fraction) * then

    def distance_from_route(self) -> float:
        """Cross-track distance (m) from the estimate to ``/route``; NaN without a route."""
        if self._route is None or self.frame is None:
            return math.nan
        est = self.estimate()
        return self._route.distance_to(est.x, est.y)

    @property
    def mode(self) -> str:
        """``no_origin``, ``gps`` (fixes are being fused) or ``dead_reckoning``."""
        if self.frame is None:
            return "no_origin"
        if self.clock.now() - self._last_fix_accepted > self.params["gps_timeout"]:
            return "dead_reckoning"
        return "gps"

    # Inputs ----------------------------------------------------------------------------

    def _fuse(self, source: str, reading) -> FusionResult | None:
        if not self.enabled:
            return None
        result = self.filter.fuse(reading)
        if not result.accepted:
            if result.reason.startswith("reading is not finite"):
                self.counts["refused"] += 1
                self._warn_once(f"nan-{source}", f"{source}: refused a reading that is not a number ({reading})")
            elif "late" in result.reason:
                self.counts["late"] += 1
                self._warn_once(f"late-{source}", f"{source}: {result.reason}; dropped")
            elif "before the estimate's reset" in result.reason:
                self.counts["before_reset"] += 1
        if result.reset:
            initialised = "initialised" in result.reason
            self.counts["resets"] += not initialised
            self.runtime.diagnose(self.name, Level.OK if initialised else Level.WARN, f"{source}: {result.reason}")
        return result

    def _on_odom(self, msg: Odometry) -> None:
        self._last_input["odom"] = self.clock.now()
        self.counts["odom"] += 1
        self._fuse("odometry", WheelTwist(msg.stamp, msg.linear, msg.angular))

    def _on_imu(self, msg: Imu) -> None:
        self._last_input["imu"] = self.clock.now()
        self.counts["imu"] += 1
        self._fuse("imu", GyroRate(msg.stamp, msg.yaw_rate, msg.yaw_rate_variance))
        if self.params["use_compass"] and not math.isnan(msg.yaw):
            if not self._heading_absolute and math.isfinite(msg.yaw):
                self.filter.forget_heading()  # the first compass reading sets it
                self._heading_absolute = True
            result = self._fuse("compass", CompassHeading(msg.stamp, msg.yaw, msg.yaw_variance))
            if result is not None and not result.accepted and result.reason.startswith("outlier"):
                self.counts["rejected_headings"] += 1

    def _on_fix(self, msg: NavSatFix) -> None:
        if not self.enabled:
            return
        self._last_input["gps"] = self.clock.now()
        self.counts["gps"] += 1
        if msg.status is FixStatus.NO_FIX:
            self.counts["no_fix"] += 1
            return
        if not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)
                and abs(msg.latitude) <= 90 and abs(msg.longitude) <= 180):
            self.counts["refused"] += 1
            self._warn_once("gps-bad", f"gps: refused a fix that is not a valid position "
                                       f"(latitude {msg.latitude}, longitude {msg.longitude})")
            return
        variance = self._fix_variance(msg)
        if self._averager is not None:
            self.counts["origin_fixes"] += 1
            est = self.filter.estimate(msg.stamp)
            origin = self._averager.add(OriginFix(msg.latitude, msg.longitude, msg.altitude if math.isfinite(
                msg.altitude) else 0.0, est.x, est.y, variance))
            if origin is not None:
                self.filter.translate(*origin.shift)
                est = self.filter.estimate()
                self.filter.set_position_from_gps(est.x, est.y, np.eye(2) * origin.variance, origin.fixes)
                self._averager = None
                self._adopt(origin.frame, by_request=self._requested)
            return
        if self.frame is None:
            return
        e, n = self.frame.to_xy(msg.latitude, msg.longitude)
        c = msg.position_covariance
        result = self._fuse("gps", PositionFix(msg.stamp, e, n, (c[0], c[1], c[3], c[4])))
        if result is None:
            return
        if result.accepted:
            self._last_fix_accepted = self.clock.now()
            self.counts["fused_fixes"] += 1
        elif result.reason.startswith("outlier"):
            self.counts["rejected_fixes"] += 1
            self.runtime.diagnose(self.name, Level.WARN, f"gps: fix rejected as an outlier ({result.reason})")

    def _on_map_match(self, msg: MapMatch) -> None:
        """Where the sonars' echoes put the robot on the map: a position without the GPS receiver's bias."""
        if self.frame is None:
            return
        if msg.withdraw:
            if not self.enabled:
                return
            before = self.filter.estimate()
            self.filter.forget_map_fixes()
            after = self.filter.estimate()
            self.counts["withdrawn_map_fixes"] += 1
            self.runtime.diagnose(self.name, Level.WARN,
                                  f"map match: the echoes fit the map {math.hypot(msg.x - before.x, msg.y - before.y):.1f} m "
                                  f"from the estimate, not where it is: the map fixes are withdrawn, the position "
                                  f"is the GPS's again ({math.hypot(after.x - before.x, after.y - before.y):.1f} m away, "
                                  f"sigma {after.position_sigma:.1f} m)")
            return
        result = self._fuse("map match", MapFix(msg.stamp, msg.x, msg.y, msg.covariance))
        if result is None:
            return
        self.counts["map_matches" if result.accepted else "rejected_map_matches"] += 1

    def _fix_variance(self, msg: NavSatFix) -> float:
        c = msg.position_covariance
        if c[0] > 0 and c[4] > 0 and math.isfinite(c[0]) and math.isfinite(c[4]):
            return 0.5 * (c[0] + c[4])
        return self.params["gps_sigma"] ** 2

    def _on_route(self, msg: Path) -> None:
        if msg.frame_id != "map":
            self._warn_once("route-frame", f"/route is in frame {msg.frame_id!r}, not 'map': ignored")
            self._route = None
            return
        pts = msg.points
        if len(pts) == 0 or not np.all(np.isfinite(pts)):
            self._route = None
            self._warn_once("route-empty", "/route is empty or not finite: distance_from_route is undefined")
            return
        self._route = Polyline(pts)

    def _adopt(self, frame: LocalFrame, *, by_request: bool) -> None:
        if self.frame is not None and frame != self.frame:
            self._route = None  # planned in the old frame
        if not self._heading_absolute:
            # The start-relative heading means nothing in the east-north frame:
            # the GPS track will tell (or a compass, if one speaks up).
            self.filter.forget_heading()
            self._heading_absolute = True
        self.frame = frame
        self._origin_set_at = self.clock.now()
        self._origin_by_request = by_request
        self._requested = False
        self._last_fix_accepted = self.clock.now()
        self._pub_origin.publish(NavSatFix(latitude=frame.latitude, longitude=frame.longitude,
                                           altitude=frame.altitude, frame_id="map", stamp=self.clock.now()))
        how = "as requested" if by_request else "automatically"
        self.runtime.diagnose(self.name, Level.OK,
                              f"origin set {how} at {frame.latitude:.7f}, {frame.longitude:.7f}")

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.runtime.diagnose(self.name, Level.WARN, message)

    # The loop ----------------------------------------------------------------------------

    async def run(self) -> None:
        report_every = max(1, round(self.params["rate"]))
        k = 0
        async for now in self.clock.rate(self.params["rate"]):
            if not self.enabled:
                continue
            est = self.filter.estimate(now)
            self._pub.publish(self._message(est, now))
            self._keep_sigma(now, est.position_sigma)
            self._watch_inputs(now)
            if k % report_every == 0:
                self._report(est)
            k += 1

    def _keep_sigma(self, now: float, sigma: float) -> None:
        if not self.origin_received:
            self._sigmas.clear()
            return
        self._sigmas.append((now, sigma))
        while self._sigmas and self._sigmas[0][0] < now - 5.0:
            self._sigmas.popleft()

    def _message(self, est: Estimate, now: float) -> Odometry:
        return Odometry(pose=Pose2D(x=est.x, y=est.y, theta=est.theta), linear=est.linear, angular=est.angular,
                        covariance=est.pose_covariance_row_major,
                        frame_id="map" if self.frame is not None else "odom", stamp=now)

    def _watch_inputs(self, now: float) -> None:
        p = self.params
        timeouts = {"odom": p["odom_timeout"], "imu": p["imu_timeout"], "gps": p["gps_timeout"]}
        for source, timeout in timeouts.items():
            if self._last_input[source] == -math.inf:
                continue  # never heard from: this robot may not have one (the report lists what it has)
            if source == "gps":
                age = now - (self._last_fix_accepted if self.frame is not None else self._last_input["gps"])
            else:
                age = now - self._last_input[source]
            stale = age > timeout
            if stale and not self._stale[source]:
                if source == "gps":
                    what = "no GPS fix fused" if self.frame is not None else "no GPS fix (no origin yet)"
                    self.runtime.diagnose(self.name, Level.WARN, f"{what} for {age:.1f} s: dead reckoning; "
                                          "position uncertainty grows")
                else:
                    self.runtime.diagnose(self.name, Level.STALE, f"{source} input stale ({age:.1f} s); "
                                          "the estimate's covariance grows")
            elif not stale and self._stale[source]:
                self.runtime.diagnose(self.name, Level.OK, f"{source} input back")
            self._stale[source] = stale

    def _report(self, est: Estimate) -> None:
        self.report(mode=self.mode, origin_received=self.origin_received, position_sigma=est.position_sigma,
                    heading_sigma=est.heading_sigma, heading_known=est.heading_known,
                    gyro_bias=est.gyro_bias, stale=tuple(s for s, v in self._stale.items() if v),
                    inputs_seen=tuple(s for s, t in self._last_input.items() if t > -math.inf),
                    **{k: v for k, v in self.counts.items()})
