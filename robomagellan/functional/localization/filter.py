"""An extended Kalman filter for a planar ground robot: wheels, gyro, compass, GPS.

State ``[x, y, theta, v, omega, gyro_bias, gps_bias_east, gps_bias_north]``:
position (m, local east-north frame), heading (rad, counter-clockwise from
east), forward speed (m/s), yaw rate (rad/s), the gyro's additive bias
(rad/s) and the GPS receiver's slowly wandering error (m, a first-order
Gauss-Markov process: multipath and atmosphere move a hobby receiver's fix
by metres over minutes, and treating that as white noise makes a filter
claim centimetres it does not have). The motion model is a constant-velocity
unicycle; wheel odometry measures ``(v, omega)``, the gyro
``omega + gyro_bias``, a compass/AHRS ``theta`` and GPS ``(x, y) + gps_bias``.

What the original robot's filter lacked, this one does:

* GPS keeps correcting the pose after setup (the original used it only to
  pick the origin, then dead-reckoned for the whole run);
* each GPS fix and compass reading is gated on its innovation's Mahalanobis
  distance, so an outlier does not yank the pose; a run of consistent
  rejections (the estimate, not the sensor, is wrong) resets the position;
* a reading that arrives late is fused at its own stamp: the filter rewinds
  to the snapshot before it and replays what came after (bounded history);
* readings that are not finite, or too old, are refused with a reason;
* with no absolute heading sensor, the heading is found from GPS motion.

The filter is pure: no clock, no bus, no logging. ``fuse()`` returns what it
did with each reading; the module turns that into diagnostics.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ...geo.planar import wrap_angle

X, Y, THETA, V, OMEGA, BIAS, GPS_E, GPS_N = range(8)
STATE_SIZE = 8

#: chi-square thresholds (99.9 % and 99 %), by dimension
CHI2_999 = {1: 10.83, 2: 13.82}
CHI2_99 = {1: 6.63, 2: 9.21}


# Measurements -----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WheelTwist:
    """Body speed measured by the wheel encoders."""

    stamp: float
    linear: float
    angular: float


@dataclass(frozen=True, slots=True)
class GyroRate:
    """Yaw rate from the IMU's gyro (bias included). ``variance`` 0 = use the default."""

    stamp: float
    rate: float
    variance: float = 0.0


@dataclass(frozen=True, slots=True)
class CompassHeading:
    """Absolute heading (rad CCW from east) from a magnetometer-aided IMU."""

    stamp: float
    yaw: float
    variance: float = 0.0


@dataclass(frozen=True, slots=True)
class PositionFix:
    """A GPS position in the local frame. ``covariance`` (ee, en, ne, nn); zeros = default."""

    stamp: float
    east: float
    north: float
    covariance: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class MapFix:
    """The position found by matching what the sonars see against the site's map, in the local frame.

    Unlike a GPS fix it carries no receiver bias: it says where the robot
    is relative to the map's obstacles, which is what matters near them -
    and, fused beside the GPS fixes, it tells the filter what the receiver's
    bias is. ``covariance`` (ee, en, ne, nn) is the match's own: narrow
    across a corridor, wide along it.
    """

    stamp: float
    east: float
    north: float
    covariance: tuple[float, float, float, float]


Measurement = WheelTwist | GyroRate | CompassHeading | PositionFix | MapFix


def _values(m: Measurement) -> tuple[float, ...]:
    if isinstance(m, WheelTwist):
        return (m.stamp, m.linear, m.angular)
    if isinstance(m, GyroRate):
        return (m.stamp, m.rate, m.variance)
    if isinstance(m, CompassHeading):
        return (m.stamp, m.yaw, m.variance)
    return (m.stamp, m.east, m.north, *m.covariance)  # PositionFix, MapFix


# Configuration and results ---------------------------------------------------


@dataclass(frozen=True, slots=True)
class FilterConfig:
    """Noise model and policies. Defaults suit a 1-2 m/s skid-steer robot with a hobby GPS."""

    #: process noise: white acceleration (m/s^2/sqrt(s)), yaw acceleration
    #: (rad/s^2/sqrt(s)) and gyro bias random walk (rad/s/sqrt(s))
    accel_noise: float = 0.8
    yaw_accel_noise: float = 1.5
    bias_walk: float = 0.0003
    #: wheel slip: position (m/sqrt(m)) and heading (rad/sqrt(m)) noise per metre travelled
    slip_noise: float = 0.1
    heading_slip_noise: float = 0.02
    #: wheel odometry: speed sigma = base + fraction * |reading|
    odom_linear_sigma: float = 0.03
    odom_linear_fraction: float = 0.03
    #: skid-steer wheels measure yaw rate poorly (scrubbing): a loose sigma
    odom_angular_sigma: float = 0.1
    odom_angular_fraction: float = 0.2
    #: wheels at rest (both speeds below this, m/s and rad/s) = the robot is
    #: not turning either: a tight zero-rate update that calibrates the gyro
    stationary_threshold: float = 0.005
    stationary_sigma: float = 0.002
    #: a gyro reading this recent (s) makes the wheels' yaw rate redundant
    gyro_fresh: float = 0.5
    gyro_sigma: float = 0.02
    heading_sigma: float = math.radians(3.0)
    #: a fix's total 1-sigma (m) when it reports no covariance
    gps_sigma: float = 1.5
    #: the share of a fix's error variance that wanders slowly (multipath,
    #: atmosphere: a hobby receiver's error is mostly this), and its correlation
    #: time (s); the rest is white
    gps_bias_fraction: float = 0.8
    gps_bias_time: float = 60.0
    #: gates: squared Mahalanobis distances above these are rejected (the fixes' the 99.9 % chi-square of 2
    #: degrees of freedom, 13.82, as the localization module has always rounded it)
    gps_gate: float = 13.8
    heading_gate: float = CHI2_999[1]
    #: this many consecutive rejected fixes (headings) reset the position (heading)
    reset_after: int = 10
    #: consistency: the fixes' innovations should be white. When their running
    #: mean (smoothing factor ``drift_smoothing`` per fix) is significant
    #: (its chi-square above ``drift_limit``), the model is wrong - the robot
    #: slides sideways, is pushed, slips - and the position's covariance is
    #: grown by that mean, so GPS moves the position instead of the bias
    drift_smoothing: float = 0.2
    drift_limit: float = CHI2_99[2]
    #: late readings up to this old (s) are fused at their stamp
    history: float = 1.0
    #: the longest single prediction step (s); longer gaps are sub-stepped
    max_step: float = 0.05
    #: GPS-motion heading: fixes spread this much (RMS, m) along the driven track fix the heading
    heading_init_spread: float = 2.0
    heading_init_min_speed: float = 0.2
    heading_init_min_sigma: float = math.radians(3.0)
    #: while the heading is unknown, odometry motion makes the position this
    #: many seconds' worth of travel uncertain (a direction-free random walk)
    unknown_heading_coherence: float = 5.0
    #: the initial gyro-bias sigma (rad/s)
    initial_bias_sigma: float = 0.02


class FusionResult(NamedTuple):
    """What ``fuse`` did with a reading.

    A named tuple rather than a frozen dataclass: every reading makes one,
    and a tuple is built in a third of the time.
    """

    accepted: bool
    reason: str = ""
    #: Mahalanobis distance of the innovation (gated readings; NaN otherwise)
    mahalanobis: float = math.nan
    #: the reading reset the position or heading (the estimate was wrong)
    reset: bool = False
    #: the reading arrived late and was fused by rewinding and replaying
    replayed: bool = False


#: flat indices (in the 8x8 covariance) of the (x, y, theta) block, row-major
_POSE_COVARIANCE_ENTRIES = np.array([r * STATE_SIZE + c for r in (X, Y, THETA) for c in (X, Y, THETA)])


@dataclass(frozen=True, slots=True)
class Estimate:
    """The filter's belief at ``time``."""

    time: float
    state: np.ndarray
    covariance: np.ndarray
    heading_known: bool

    @property
    def x(self) -> float:
        return self.state.item(X)

    @property
    def y(self) -> float:
        return self.state.item(Y)

    @property
    def theta(self) -> float:
        return self.state.item(THETA)

    @property
    def linear(self) -> float:
        return self.state.item(V)

    @property
    def angular(self) -> float:
        return self.state.item(OMEGA)

    @property
    def gyro_bias(self) -> float:
        return self.state.item(BIAS)

    @property
    def pose_covariance(self) -> np.ndarray:
        """3x3 covariance of (x, y, theta)."""
        return self.covariance[:3, :3].copy()

    @property
    def pose_covariance_row_major(self) -> tuple[float, ...]:
        """``pose_covariance`` as the 9 numbers a message carries (taken straight, no 3x3 copy)."""
        return tuple(self.covariance.take(_POSE_COVARIANCE_ENTRIES).tolist())

    @property
    def position_sigma(self) -> float:
        """1-sigma radius (m): square root of the position covariance's larger eigenvalue."""
        return math.sqrt(max(0.0, float(np.linalg.eigvalsh(self.covariance[:2, :2])[-1])))

    @property
    def heading_sigma(self) -> float:
        return math.sqrt(max(0.0, self.covariance.item(THETA, THETA)))


# The filter ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _MotionTrack:
    """The driven track twice: dead-reckoned with the relative heading, and by GPS.

    While the absolute heading is unknown the filter still integrates the
    heading's changes; the rotation that best maps the dead-reckoned track
    onto the GPS track is the missing heading offset (straight or curved).
    """

    reckoned: tuple[tuple[float, float], ...] = ()
    gps: tuple[tuple[float, float], ...] = ()
    #: the current dead-reckoned point
    here: tuple[float, float] = (0.0, 0.0)

    def moved(self, x: np.ndarray, dt: float) -> "_MotionTrack":
        mid = x[THETA] + 0.5 * x[OMEGA] * dt
        step = x[V] * dt
        return replace(self, here=(self.here[0] + step * math.cos(mid), self.here[1] + step * math.sin(mid)))

    def with_fix(self, east: float, north: float) -> "_MotionTrack":
        return replace(self, reckoned=(*self.reckoned, self.here), gps=(*self.gps, (east, north)))

    def spread(self) -> float:
        a = np.array(self.reckoned)
        return math.sqrt(float(np.mean(np.sum((a - a.mean(axis=0)) ** 2, axis=1))))

    def rotation(self) -> tuple[float, float]:
        """(angle, sigma): the rotation from the dead-reckoned track to the GPS track."""
        a = np.array(self.reckoned)
        b = np.array(self.gps)
        a = a - a.mean(axis=0)
        b = b - b.mean(axis=0)
        angle = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])), float(np.sum(a * b)))
        c, s = math.cos(angle), math.sin(angle)
        residual = b - a @ np.array([[c, s], [-s, c]])
        dof = max(1, 2 * len(a) - 3)
        sigma = math.sqrt(float(np.sum(residual**2)) / dof / max(float(np.sum(a**2)), 1e-9))
        return angle, sigma


@dataclass(slots=True)
class _Snapshot:
    """Everything ``fuse`` changes, so a late reading can rewind to it."""

    time: float
    x: np.ndarray
    P: np.ndarray
    heading_known: bool
    #: stationary variance (m^2 per axis) of the GPS bias, from the latest fix's covariance
    gps_bias_var: float = 1.0
    last_gyro: float = -math.inf
    gps_rejections: int = 0
    heading_rejections: int = 0
    #: running mean of the fixes' innovations (expected: zero)
    drift: tuple[float, float] = (0.0, 0.0)
    track: _MotionTrack | None = None
    #: when the last map fix was accepted
    last_map_fix: float = -math.inf

    def copy(self) -> "_Snapshot":
        # Field by field (every reading takes one): dataclasses.replace inspects the fields each call.
        return _Snapshot(self.time, self.x.copy(), self.P.copy(), self.heading_known, self.gps_bias_var,
                         self.last_gyro, self.gps_rejections, self.heading_rejections, self.drift, self.track,
                         self.last_map_fix)

    def handed_over(self) -> "_Snapshot":
        """A snapshot that takes this one's arrays (no copies): for a state about to predict.

        The prediction gives the state new arrays before anything changes
        one in place, so the old ones can be the snapshot's own.
        """
        return _Snapshot(self.time, self.x, self.P, self.heading_known, self.gps_bias_var,
                         self.last_gyro, self.gps_rejections, self.heading_rejections, self.drift, self.track,
                         self.last_map_fix)


_IDENTITY = np.eye(STATE_SIZE)
_H_TWIST = np.zeros((2, STATE_SIZE))
_H_TWIST[0, V] = 1.0
_H_TWIST[1, OMEGA] = 1.0
_H_POSITION = np.zeros((2, STATE_SIZE))
_H_POSITION[0, X] = _H_POSITION[0, GPS_E] = 1.0
_H_POSITION[1, Y] = _H_POSITION[1, GPS_N] = 1.0
_H_MAP = np.zeros((2, STATE_SIZE))
_H_MAP[0, X] = _H_MAP[1, Y] = 1.0

#: where the motion model's Jacobian has entries that are not the identity's, in
#: the order ``_predicted`` lists their values (flat indices of the 8x8)
_JACOBIAN_ENTRIES = np.array([
    X * STATE_SIZE + THETA, X * STATE_SIZE + V, X * STATE_SIZE + OMEGA,
    Y * STATE_SIZE + THETA, Y * STATE_SIZE + V, Y * STATE_SIZE + OMEGA,
    THETA * STATE_SIZE + OMEGA, GPS_E * STATE_SIZE + GPS_E, GPS_N * STATE_SIZE + GPS_N,
])


@dataclass(slots=True)
class _Instant:
    """The readings fused at one stamp, and the filter's state after the last of them.

    Odometry, gyro and compass arrive at the same instants: one snapshot per
    instant (not per reading) is all a late reading needs to rewind to, as it
    is fused after every reading of its own stamp. ``after`` is filled in when
    the next instant begins (the newest instant's state is the filter's own).
    """

    stamp: float
    readings: list
    after: _Snapshot | None = None


#: the state elements a scalar reading measures (``h`` is ones there): see ``_update_unit``
_SPEED_READS, _GYRO_READS, _HEADING_READS = (V,), (OMEGA, BIAS), (THETA,)


def _inverse_2x2(S: np.ndarray) -> np.ndarray:
    """``numpy.linalg.inv`` of a 2x2 in a third of the time.

    LAPACK's steps written out on floats: LU with partial pivoting (the
    larger entry of the first column pivots; the column is scaled by the
    pivot's reciprocal), then the two triangular solves against the permuted
    identity, each through the reciprocal of the diagonal. The tests check
    it against the exact (rational) inverse to rounding; it is not LAPACK's
    to the last bit in every numpy build (some fuse multiply-adds), which
    a run does not need: its numbers are its own, the same on every run. A
    zero pivot (a singular S) goes to LAPACK, which says so.
    """
    (a, b), (c, d) = S.tolist()
    swapped = abs(c) > abs(a)
    if swapped:
        a, b, c, d = c, d, a, b
    if a == 0.0:
        return np.linalg.inv(S)
    r0 = 1.0 / a
    lower = c * r0
    upper = d - lower * b
    if upper == 0.0:
        return np.linalg.inv(S)
    r1 = 1.0 / upper
    # the solution of L U x = e for the permuted identity's columns e = (1, 0) and (0, 1)
    x1 = (0.0 - lower) * r1
    first = ((1.0 - b * x1) * r0, x1)
    second = ((0.0 - b * r1) * r0, r1)
    (p, q), (r, t) = (second, first) if swapped else (first, second)
    return np.array([[p, r], [q, t]])


def _squared_distance_2x2(S: list[list[float]], v) -> float:
    """``v' S^-1 v`` for a 2x2 ``S`` in closed form (``numpy.linalg.solve`` costs ~20 us on a 2x2).

    Only compared with gates: it may differ from LAPACK's in the last digit.
    """
    (a, b), (c, d) = S
    v0, v1 = v
    return (v0 * (d * v0 - b * v1) + v1 * (a * v1 - c * v0)) / (a * d - b * c)


class PoseFilter:
    """The localization EKF. Feed readings with ``fuse``; read ``estimate(t)``.

    ``position`` and ``position_sigma`` set where the robot starts (the
    local frame's origin until the localization module aligns it with GPS);
    ``heading`` None means unknown (found later from a compass or GPS motion).
    """

    def __init__(
        self,
        config: FilterConfig | None = None,
        *,
        time: float = 0.0,
        position: tuple[float, float] = (0.0, 0.0),
        position_sigma: float = 0.05,
        heading: float | None = None,
        heading_sigma: float = math.radians(5.0),
    ) -> None:
        self._config = config or FilterConfig()
        x = np.zeros(STATE_SIZE)
        x[X], x[Y] = position
        b2 = self.config.gps_bias_fraction * self.config.gps_sigma**2
        P = np.diag([position_sigma**2, position_sigma**2, 0.0, 0.05**2, 0.05**2,
                     self.config.initial_bias_sigma**2, b2, b2])
        known = heading is not None
        if known:
            x[THETA] = wrap_angle(heading)
            P[THETA, THETA] = heading_sigma**2
        else:
            P[THETA, THETA] = math.pi**2 / 3.0  # uniform over the circle
        self._state = _Snapshot(time=time, x=x, P=P, heading_known=known, gps_bias_var=b2)
        #: the instants fused within ``history``, oldest first
        self._log: deque[_Instant] = deque()
        self._base = self._state.copy()
        #: the latest ``estimate()``: several readers ask for the same instant
        #: (the module's publisher, the behaviour's conditions), the state unchanged
        self._estimate: Estimate | None = None

    @property
    def config(self) -> FilterConfig:
        return self._config

    @config.setter
    def config(self, config: FilterConfig) -> None:
        self._config = config
        self._estimate = None  # the prediction's noise model changed

    # Reading the belief --------------------------------------------------------

    @property
    def time(self) -> float:
        """Stamp of the newest reading fused."""
        return self._state.time

    @property
    def heading_known(self) -> bool:
        return self._state.heading_known

    def estimate(self, at: float | None = None) -> Estimate:
        """The belief extrapolated to ``at`` (never earlier than the last reading).

        The estimate's arrays are read-only: one estimate is handed to every
        reader of the same instant until a reading or a frame change comes.
        """
        s = self._state
        when = s.time if at is None or at <= s.time else at
        cached = self._estimate
        if cached is not None and cached.time == when:
            return cached
        if when > s.time:
            x, P = self._predicted(s.x, s.P, when - s.time, s.heading_known, s.gps_bias_var)
        else:
            x, P = s.x.copy(), s.P.copy()
        x.flags.writeable = False
        P.flags.writeable = False
        self._estimate = Estimate(time=when, state=x, covariance=P, heading_known=s.heading_known)
        return self._estimate

    # Changing the frame ----------------------------------------------------------

    def translate(self, dx: float, dy: float) -> None:
        """Shift the position (the local frame moved); the history moves with it."""
        self._estimate = None
        snaps = [self._state, self._base, *(i.after for i in self._log if i.after is not None)]
        for snap in snaps:
            snap.x[X] += dx
            snap.x[Y] += dy
            if snap.track is not None:
                snap.track = replace(snap.track, gps=tuple((e + dx, n + dy) for e, n in snap.track.gps))

    def forget_heading(self) -> None:
        """The heading becomes unknown (a relative heading meets an absolute frame).

        The filter keeps integrating the heading's changes; a compass reading
        or the GPS track then fixes the offset.
        """
        self._estimate = None
        s = self._state
        s.P[THETA, :] = 0.0
        s.P[:, THETA] = 0.0
        s.P[THETA, THETA] = math.pi**2 / 3.0
        s.heading_known = False
        s.track = None
        self._forget_history()

    def set_position_from_gps(self, east: float, north: float, covariance: np.ndarray, fixes: int = 1) -> None:
        """Reset the position to the mean of ``fixes`` GPS fixes of ``covariance`` (each).

        Averaging shrinks only the white part of their error; the slowly
        wandering part (the bias) stays unknown, and the position is uncertain
        by as much, the two anti-correlated: their sum is what GPS said.
        """
        self._estimate = None
        s = self._state
        R = self._split_fix_covariance(s, np.asarray(covariance, float))
        self._reset_to_gps(s, np.array([east, north]), R / max(1, fixes))
        self._forget_history()

    def forget_map_fixes(self) -> None:
        """Withdraw what the map fixes said: the position goes back to where the GPS puts it, as uncertain.

        A map fix moved the position and the receiver's bias the other way
        (the GPS said their sum); two wrong matches that agree - a fence one
        post off, an unmapped thing fitted to a mapped one - leave the
        position metres off with a sigma of decimetres, and the fixes to come
        agree with it (the bias took the difference). The sum is what the GPS
        says: it becomes the position again, with the bias's uncertainty, so
        that a search within the position's uncertainty reaches the truth.
        """
        self._estimate = None
        s = self._state
        c = self._config
        white = max(1.0 - c.gps_bias_fraction, 0.01) / max(c.gps_bias_fraction, 0.01) * s.gps_bias_var
        self._reset_to_gps(s, s.x[X:Y + 1] + s.x[GPS_E:GPS_N + 1], white * np.eye(2))
        s.last_map_fix = -math.inf
        s.drift = (0.0, 0.0)
        s.gps_rejections = 0
        self._forget_history()

    # Fusing ------------------------------------------------------------------------

    def fuse(self, m: Measurement) -> FusionResult:
        """Fuse one reading (at its stamp, rewinding if it is late)."""
        if not all(map(math.isfinite, _values(m))):
            return FusionResult(False, "reading is not finite (NaN or infinity)")
        estimate, self._estimate = self._estimate, None
        s = self._state
        if m.stamp >= s.time:
            log = self._log
            # the newest instant's stamp is the state's time
            if log and log[-1].stamp == m.stamp:
                result = self._apply(s, m)
                log[-1].readings.append(m)
                return result
            if log:
                # the state moves on to m.stamp: _apply's prediction (or the reused
                # estimate's copies) gives it new arrays, and the old ones are the snapshot's
                log[-1].after = s.handed_over() if m.stamp > s.time else s.copy()
            log.append(_Instant(m.stamp, [m]))
            if estimate is not None and estimate.time == m.stamp and m.stamp > s.time:
                # The publisher often asks for the very instant the next readings
                # then come at: its estimate is the prediction _apply would make.
                self._advance(s, m.stamp, estimate.state.copy(), estimate.covariance.copy())
            result = self._apply(s, m)
            self._prune()  # the time moved on: instants may have fallen out of the history
            return result
        if m.stamp < s.time - self._config.history:
            return FusionResult(False, f"reading is {s.time - m.stamp:.2f} s late (history is "
                                       f"{self._config.history:.2f} s)")
        if m.stamp < self._base.time:
            # A reset (the origin, a heading made unknown) drops the history it would be replayed on; a
            # reading in flight across it belongs to the estimate before - dropping it is the design, not a fault.
            return FusionResult(False, f"reading is from before the estimate's reset "
                                       f"({self._base.time - m.stamp:.3f} s before it)")
        return self._replay_with(m)

    def _replay_with(self, late: Measurement) -> FusionResult:
        """Rewind to the last instant not after ``late``, fuse it there (after that instant's readings), replay
        the rest."""
        instants = list(self._log)
        split = len(instants)
        while split > 0 and instants[split - 1].stamp > late.stamp:
            split -= 1
        # late.stamp < the newest instant's stamp: that one is replayed, its missing ``after`` never a start
        state = (instants[split - 1].after if split > 0 else self._base).copy()
        rebuilt = instants[:split]
        result = self._apply(state, late)
        if rebuilt and rebuilt[-1].stamp == late.stamp:
            rebuilt[-1] = _Instant(late.stamp, [*rebuilt[-1].readings, late])
        else:
            rebuilt.append(_Instant(late.stamp, [late]))
        for instant in instants[split:]:
            rebuilt[-1].after = state.copy()
            for m in instant.readings:
                self._apply(state, m)
            rebuilt.append(_Instant(instant.stamp, list(instant.readings)))
        self._state = state
        self._log = deque(rebuilt)
        return result._replace(replayed=True)

    def _prune(self) -> None:
        horizon = self._state.time - self._config.history
        log = self._log
        while len(log) > 1 and log[0].stamp < horizon:
            self._base = log.popleft().after

    def _forget_history(self) -> None:
        self._log.clear()
        self._base = self._state.copy()

    # One step: predict to the reading, then update -----------------------------------

    def _predicted(self, x: np.ndarray, P: np.ndarray, dt: float, heading_known: bool, gps_bias_var: float):
        """The EKF's prediction over ``dt`` (sub-stepped): the unicycle moves the mean, its Jacobian the covariance.

        The motion model (constant speed and yaw rate over each sub-step, at
        the midpoint heading), its Jacobian and ``_process_noise`` written out
        on Python floats (a numpy call per element costs more than the
        arithmetic): the same numbers, in the same order, as their general
        forms (``propagate``, ``motion_jacobian`` in
        tests/functional/localization/reference_ekf.py). Returns new arrays.
        """
        c = self._config
        remaining = dt
        if not remaining > 1e-12:
            return x.copy(), P.copy()
        slip2, heading_slip2 = c.slip_noise**2, c.heading_slip_noise**2
        accel2, yaw_accel2, bias_walk2 = c.accel_noise**2, c.yaw_accel_noise**2, c.bias_walk**2
        px, py, th, v, om, bias, ge, gn = x.tolist()
        while remaining > 1e-12:
            step = min(remaining, c.max_step)
            remaining -= step
            decay = math.exp(-step / c.gps_bias_time)
            F = _IDENTITY.copy()  # contiguous: ravel() below is a view
            travelled = abs(v) * step
            q_pos = slip2 * travelled
            if heading_known:
                mid = th + 0.5 * om * step
                cm, sm = math.cos(mid), math.sin(mid)
                vdt = v * step
                F.ravel()[_JACOBIAN_ENTRIES] = (-vdt * sm, step * cm, -vdt * sm * 0.5 * step,
                                                vdt * cm, step * sm, vdt * cm * 0.5 * step, step, decay, decay)
                px += v * step * cm
                py += v * step * sm
            else:
                F.ravel()[_JACOBIAN_ENTRIES[6:]] = (step, decay, decay)
                q_pos += v**2 * step * c.unknown_heading_coherence
            q_bias = gps_bias_var * (1.0 - decay * decay)
            P = F.dot(P).dot(F.T)  # F @ P @ F.T: the same numbers, in half the time on an 8x8
            # the diagonal through a view of the flat array (dot's result is contiguous; .flat is slower)
            diagonal = P.ravel()[::STATE_SIZE + 1]
            diagonal += (q_pos, q_pos, heading_slip2 * (travelled + abs(om) * step), accel2 * step,
                         yaw_accel2 * step, bias_walk2 * step, q_bias, q_bias)
            th = wrap_angle(th + om * step)
            ge *= decay
            gn *= decay
        return np.array([px, py, th, v, om, bias, ge, gn]), P

    def _process_noise(self, x: np.ndarray, dt: float, heading_known: bool, gps_bias_var: float) -> np.ndarray:
        """Q over ``dt`` (the general form ``_predicted`` writes out; the tests compare the two)."""
        c = self._config
        travelled = abs(x[V]) * dt
        Q = np.zeros((STATE_SIZE, STATE_SIZE))
        decay = math.exp(-dt / c.gps_bias_time)
        Q[GPS_E, GPS_E] = Q[GPS_N, GPS_N] = gps_bias_var * (1.0 - decay * decay)
        Q[V, V] = c.accel_noise**2 * dt
        Q[OMEGA, OMEGA] = c.yaw_accel_noise**2 * dt
        Q[BIAS, BIAS] = c.bias_walk**2 * dt
        q_pos = c.slip_noise**2 * travelled
        if not heading_known:
            q_pos += x[V] ** 2 * dt * c.unknown_heading_coherence
        Q[X, X] = Q[Y, Y] = q_pos
        Q[THETA, THETA] = c.heading_slip_noise**2 * (travelled + abs(x[OMEGA]) * dt)
        return Q

    @staticmethod
    def _advance(s: _Snapshot, time: float, x: np.ndarray, P: np.ndarray) -> None:
        """Move ``s`` on to ``time``, where the prediction from ``s`` is ``x``, ``P``."""
        if s.track is not None:
            s.track = s.track.moved(s.x, time - s.time)
        s.x, s.P, s.time = x, P, time

    def _apply(self, s: _Snapshot, m: Measurement) -> FusionResult:
        if m.stamp > s.time:
            self._advance(s, m.stamp, *self._predicted(s.x, s.P, m.stamp - s.time, s.heading_known, s.gps_bias_var))
        c = self._config
        if isinstance(m, WheelTwist):
            return self._fuse_wheels(s, m)
        if isinstance(m, GyroRate):
            s.last_gyro = m.stamp
            var = m.variance if m.variance > 0 else c.gyro_sigma**2
            return self._update_unit(s, m.rate, _GYRO_READS, var)
        if isinstance(m, CompassHeading):
            return self._fuse_heading(s, m)
        if isinstance(m, MapFix):
            return self._fuse_map(s, m)
        return self._fuse_position(s, m)

    def _update(self, s: _Snapshot, z: np.ndarray, H: np.ndarray, R: np.ndarray, *,
                gate: float | None = None) -> FusionResult:
        """A two-element reading (the wheels' speed and yaw rate, a GPS fix): the Kalman update, Joseph form.

        One-element readings take ``_update_unit``.
        """
        y = z - H @ s.x
        PHt = s.P @ H.T
        S_inv = _inverse_2x2(H @ PHt + R)
        d2 = float(y @ S_inv @ y)
        if gate is not None and d2 > gate:
            return FusionResult(False, f"outlier: innovation {math.sqrt(d2):.1f} sigma", math.sqrt(d2))
        # The Joseph form of the covariance stays positive semi-definite.
        K = PHt @ S_inv
        I_KH = _IDENTITY - K @ H
        s.x = s.x + K @ y
        s.x[THETA] = wrap_angle(s.x[THETA])
        P = I_KH @ s.P @ I_KH.T + K @ R @ K.T
        s.P = 0.5 * (P + P.T)
        return FusionResult(True, "", math.sqrt(d2))

    def _update_unit(self, s: _Snapshot, z: float, reads: tuple[int, ...], r: float, gate: float | None = None,
                     angular: bool = False) -> FusionResult:
        """The Kalman update of a reading of one state element or the sum of two (the gyro, the compass, the
        wheels' speed alone).

        Its ``h`` is ones at ``reads``: ``P h`` is a column of P (or the sum of
        two) and ``h' x`` an element, no products with ``h``. Updates the
        state's arrays in place (they are the state's own: snapshots copy).
        """
        x, P = s.x, s.P
        if len(reads) == 1:
            i = reads[0]
            y = z - x.item(i)
            Ph = P[:, i]  # a view: read before P changes (K below is a new array)
            S = Ph.item(i) + r
        else:
            i, j = reads
            y = z - (x.item(i) + x.item(j))
            Ph = P[:, i] + P[:, j]
            S = Ph.item(i) + Ph.item(j) + r
        if angular:
            y = wrap_angle(y)
        d2 = y * y / S
        if gate is not None and d2 > gate:
            return FusionResult(False, f"outlier: innovation {math.sqrt(d2):.1f} sigma", math.sqrt(d2))
        # the same operations as the scalar update's general form (tests/functional/localization/
        # reference_ekf.py: the same numbers to the last digit, as a closed loop amplifies any difference)
        K = Ph / S
        x += K * y
        theta = x.item(THETA)
        if not -math.pi <= theta <= math.pi:  # wrap_angle leaves these as they are
            x[THETA] = wrap_angle(theta)
        KKt = K[:, None] * K
        KKt *= S
        P -= KKt
        return FusionResult(True, "", math.sqrt(d2))

    def _fuse_wheels(self, s: _Snapshot, m: WheelTwist) -> FusionResult:
        """Speed from the wheels; their yaw rate only at rest or without a gyro.

        A skid-steer robot's wheels misjudge its yaw rate by tens of percent
        (the middle wheels scrub), and fusing that next to a gyro would teach
        the filter a wrong gyro bias. At rest, though, they are exact: a robot
        whose wheels stand still is not turning.
        """
        c = self._config
        if abs(m.linear) < c.stationary_threshold and abs(m.angular) < c.stationary_threshold:
            sig = c.stationary_sigma
            return self._update(s, np.array([m.linear, m.angular]), _H_TWIST, np.diag([sig * sig, sig * sig]))
        sv = c.odom_linear_sigma + c.odom_linear_fraction * abs(m.linear)
        if m.stamp - s.last_gyro <= c.gyro_fresh:
            return self._update_unit(s, m.linear, _SPEED_READS, sv * sv)
        sw = c.odom_angular_sigma + c.odom_angular_fraction * abs(m.angular)
        return self._update(s, np.array([m.linear, m.angular]), _H_TWIST, np.diag([sv * sv, sw * sw]))

    def _fuse_heading(self, s: _Snapshot, m: CompassHeading) -> FusionResult:
        c = self._config
        var = m.variance if m.variance > 0 else c.heading_sigma**2
        if not s.heading_known:
            self._reset_block(s, slice(THETA, THETA + 1), np.array([wrap_angle(m.yaw)]), np.array([[var]]))
            s.heading_known = True
            s.track = None
            return FusionResult(True, "heading initialised from the compass", reset=True)
        result = self._update_unit(s, m.yaw, _HEADING_READS, var, gate=c.heading_gate, angular=True)
        if result.accepted:
            s.heading_rejections = 0
            return result
        s.heading_rejections += 1
        if s.heading_rejections >= c.reset_after:
            self._reset_block(s, slice(THETA, THETA + 1), np.array([wrap_angle(m.yaw)]), np.array([[var]]))
            s.heading_rejections = 0
            return FusionResult(True, f"heading reset to the compass after {c.reset_after} disagreeing readings",
                                result.mahalanobis, reset=True)
        return result

    def _split_fix_covariance(self, s: _Snapshot, total: np.ndarray) -> np.ndarray:
        """The white part of a fix's covariance; the bias part sets the bias's variance."""
        c = self._config
        (ee, en), (ne, nn) = total.tolist()
        if not (ee > 0 and nn > 0 and ee * nn - en * ne > 0):  # positive definite
            total = np.eye(2) * c.gps_sigma**2
        s.gps_bias_var = c.gps_bias_fraction * 0.5 * float(total[0, 0] + total[1, 1])
        return np.maximum(1.0 - c.gps_bias_fraction, 0.01) * total

    def _fuse_position(self, s: _Snapshot, m: PositionFix) -> FusionResult:
        c = self._config
        R = self._split_fix_covariance(s, np.array(m.covariance, dtype=float).reshape(2, 2))
        z = np.array([m.east, m.north])
        self._keep_consistent(s, z, R)
        result = self._update(s, z, _H_POSITION, R, gate=c.gps_gate)
        if result.accepted:
            s.gps_rejections = 0
            if not s.heading_known:
                self._heading_from_motion(s, m, R)
            return result
        s.gps_rejections += 1
        if s.gps_rejections >= c.reset_after:
            self._reset_to_gps(s, z, R)
            s.gps_rejections = 0
            s.track = None
            return FusionResult(True, f"position reset to GPS after {c.reset_after} disagreeing fixes",
                                result.mahalanobis, reset=True)
        return result

    def _fuse_map(self, s: _Snapshot, m: MapFix) -> FusionResult:
        """The position itself, no receiver bias in it: gated like a fix (a wrong match is an outlier)."""
        R = np.array(m.covariance, dtype=float).reshape(2, 2)
        if not (R[0, 0] > 0 and R[1, 1] > 0 and R[0, 0] * R[1, 1] - R[0, 1] * R[1, 0] > 0):
            return FusionResult(False, "map fix covariance is not positive definite")
        position, bias = s.x[X:Y + 1].copy(), s.x[GPS_E:GPS_N + 1].copy()
        result = self._update(s, np.array([m.east, m.north]), _H_MAP, R, gate=self._config.gps_gate)
        if result.accepted:
            # The GPS said position + bias; the map says the position: what moved the position was the
            # receiver's bias, and the fixes to come agree with the moved position (no slide to suspect).
            s.x[GPS_E:GPS_N + 1] = bias - (s.x[X:Y + 1] - position)
            s.last_map_fix = m.stamp
            s.drift = (0.0, 0.0)
        return result

    def _keep_consistent(self, s: _Snapshot, z: np.ndarray, R: np.ndarray) -> None:
        """Grow the position covariance while the fixes keep disagreeing the same way."""
        c = self._config
        y = z - _H_POSITION @ s.x
        S = _H_POSITION @ s.P @ _H_POSITION.T + R
        S2 = S.tolist()
        if _squared_distance_2x2(S2, y.tolist()) > c.gps_gate:
            return  # an outlier (or a jump): the gate and the reset deal with it
        a = c.drift_smoothing
        drift = (1.0 - a) * np.array(s.drift) + a * y
        s.drift = (float(drift[0]), float(drift[1]))
        # For white innovations the running mean has covariance S * a / (2 - a).
        if _squared_distance_2x2(S2, s.drift) * (2.0 - a) / a > c.drift_limit:
            s.P[X:Y + 1, X:Y + 1] += np.outer(drift, drift)

    def _heading_from_motion(self, s: _Snapshot, m: PositionFix, R: np.ndarray) -> None:
        """Find the heading by fitting the dead-reckoned track onto the GPS track."""
        c = self._config
        if s.track is None:
            if abs(s.x[V]) < c.heading_init_min_speed:
                return
            s.track = _MotionTrack()
        s.track = s.track.with_fix(m.east, m.north)
        if len(s.track.gps) < 5 or s.track.spread() < c.heading_init_spread:
            return
        angle, sigma = s.track.rotation()
        sigma = max(sigma, c.heading_init_min_sigma)
        theta = wrap_angle(s.x[THETA] + angle)
        self._reset_block(s, slice(THETA, THETA + 1), np.array([theta]), np.array([[sigma * sigma]]))
        s.heading_known = True
        s.track = None

    def _reset_to_gps(self, s: _Snapshot, z: np.ndarray, R: np.ndarray) -> None:
        b2 = s.gps_bias_var
        s.x[[X, Y, GPS_E, GPS_N]] = [z[0], z[1], 0.0, 0.0]
        for block in (slice(X, Y + 1), slice(GPS_E, GPS_N + 1)):
            s.P[block, :] = 0.0
            s.P[:, block] = 0.0
        s.P[X:Y + 1, X:Y + 1] = R + b2 * np.eye(2)
        s.P[GPS_E:GPS_N + 1, GPS_E:GPS_N + 1] = b2 * np.eye(2)
        s.P[X:Y + 1, GPS_E:GPS_N + 1] = s.P[GPS_E:GPS_N + 1, X:Y + 1] = -b2 * np.eye(2)

    @staticmethod
    def _reset_block(s: _Snapshot, block: slice, value: np.ndarray, cov: np.ndarray) -> None:
        s.x[block] = value
        s.P[block, :] = 0.0
        s.P[:, block] = 0.0
        s.P[block, block] = cov


__all__ = [
    "CompassHeading",
    "Estimate",
    "FilterConfig",
    "FusionResult",
    "GyroRate",
    "MapFix",
    "Measurement",
    "PoseFilter",
    "PositionFix",
    "WheelTwist",
    "wrap_angle",
]
