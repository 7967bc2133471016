"""Shared scaffolding for the functional tests: a synthetic robot on a runtime, driven by a script."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from robomagellan.executive.backend import SiteMap
from robomagellan.executive.topics import CMD_VEL, DIAGNOSTICS, GPS_FIX
from robomagellan.functional.localization import LocalizationModule
from robomagellan.sim.synthetic import SITE, SensorNoise, SyntheticRobot, UnicycleTruth
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Diagnostic, NavSatFix, Twist

if TYPE_CHECKING:
    from robomagellan.functional.trajectory import TrajectoryModule


@dataclass
class Sample:
    time: float
    error: float  # m, estimate vs truth, in the localization's frame
    heading_error: float  # rad
    sigma: float
    mode: str


@dataclass
class DriveResult:
    samples: list[Sample]
    diagnostics: list[Diagnostic]
    robot: SyntheticRobot
    localization: LocalizationModule
    #: (stamp, error) of every GPS fix itself, against the truth
    raw_fixes: list[tuple[float, float]] = field(default_factory=list)

    def raw_errors(self, start: float = 0.0, end: float = math.inf) -> np.ndarray:
        return np.array([e for t, e in self.raw_fixes if start <= t < end])

    def errors(self, start: float = 0.0, end: float = math.inf) -> np.ndarray:
        return np.array([s.error for s in self.samples if start <= s.time < end])

    def at(self, t: float) -> Sample:
        return min(self.samples, key=lambda s: abs(s.time - t))

    def messages(self, name: str = "localization") -> list[str]:
        return [d.message for d in self.diagnostics if d.name == name]


def truth_in_frame(loc: LocalizationModule, robot: SyntheticRobot) -> tuple[float, float]:
    """The robot's true position in the localization's frame (through the geodesy)."""
    lat, lon = SITE.to_lat_lon(robot.truth.x, robot.truth.y)
    return loc.frame.to_xy(lat, lon)


def weave(t: float) -> tuple[float, float]:
    """Stand still for 3 s (origin averaging), then drive at 1 m/s weaving gently."""
    return (0.0, 0.0) if t < 3.0 else (1.0, 0.3 * math.sin(0.2 * t))


def drive_with_localization(seed: int, seconds: float, *, noise: SensorNoise | None = None,
                            command: Callable[[float], tuple[float, float]] = weave,
                            truth: UnicycleTruth | None = None, during: Callable | None = None,
                            muted: tuple[str, ...] = (), **loc_params) -> DriveResult:
    """Run the synthetic robot and the localization; sample the error once a second.

    ``during(rt, t)`` is called every control tick (20 Hz) for tests that poke at the module.
    """
    rt = Runtime(seed=seed)
    robot = rt.add_module(SyntheticRobot, truth=truth or UnicycleTruth(x=3.0, y=-2.0, theta=0.7),
                          noise=noise or SensorNoise(), muted=muted)
    loc = rt.add_module(LocalizationModule, **loc_params)
    samples: list[Sample] = []
    raw: list[tuple[float, float]] = []

    def raw_fix(fix: NavSatFix) -> None:
        if math.isfinite(fix.latitude) and abs(fix.latitude) <= 90:
            e, n = SITE.to_xy(fix.latitude, fix.longitude)
            raw.append((fix.stamp, math.hypot(e - robot.truth.x, n - robot.truth.y)))

    rt.bus.listen(GPS_FIX, NavSatFix, raw_fix)

    async def main(rt):
        diags = rt.bus.subscribe(DIAGNOSTICS, Diagnostic, maxlen=10_000)
        pub = rt.bus.advertise(CMD_VEL, Twist)
        k = 0
        async for now in rt.clock.rate(20):
            if now > seconds:
                break
            v, w = command(now)
            pub.publish(Twist(linear=v, angular=w, stamp=now))
            if during is not None:
                during(rt, now)
            if loc.frame is not None and k % 20 == 0:
                est = loc.estimate()
                tx, ty = truth_in_frame(loc, robot)
                samples.append(Sample(now, math.hypot(est.x - tx, est.y - ty),
                                      abs(math.remainder(est.theta - robot.truth.theta, 2 * math.pi)),
                                      est.position_sigma, loc.mode))
            k += 1
        return diags.drain()

    diagnostics = rt.run(main)
    return DriveResult(samples, diagnostics, robot, loc, raw)


@dataclass
class FollowResult:
    robot: SyntheticRobot
    trajectory: "TrajectoryModule"
    diagnostics: list[Diagnostic]
    commands: list[tuple[float, float, float]]  # (t, linear, angular) on /cmd_vel/path
    ended: float

    def messages(self, name: str = "trajectory") -> list[str]:
        return [d.message for d in self.diagnostics if d.name == name]


def follow_route(seed: int, route: list[tuple[float, float]] | None, *, boxes=(), truth: UnicycleTruth | None = None,
                 seconds: float = 60.0, during: Callable | None = None, stop_at_goal: bool = True,
                 noise: SensorNoise | None = None, sonars=None, **traj_params) -> FollowResult:
    """The synthetic robot obeying /cmd_vel/path, a perfect pose, the trajectory module in mode 1.

    ``sonars`` (mounts) replace bruce's fan on the robot and in the module alike.
    """
    from robomagellan.executive.topics import ROUTE, cmd_vel_source
    from robomagellan.sim.synthetic import PerfectLocalization
    from robomagellan.functional.trajectory import TrajectoryModule
    from robomagellan.runtime.messages import Path, Pose2D

    rt = Runtime(seed=seed)
    robot = rt.add_module(SyntheticRobot, truth=truth or UnicycleTruth(), boxes=tuple(boxes), noise=noise,
                          sonars=sonars, command_topic=cmd_vel_source("path"))
    rt.add_module(PerfectLocalization, robot=robot)
    traj = rt.add_module(TrajectoryModule, sonars=sonars, **traj_params)
    commands: list[tuple[float, float, float]] = []
    rt.bus.listen(cmd_vel_source("path"), Twist, lambda m: commands.append((m.stamp, m.linear, m.angular)))

    async def main(rt):
        diags = rt.bus.subscribe(DIAGNOSTICS, Diagnostic, maxlen=10_000)
        if route is not None:
            rt.bus.publish(ROUTE, Path(poses=tuple(Pose2D(x=x, y=y) for x, y in route), frame_id="map"))
        await rt.clock.sleep(0.1)
        traj.set_mode(1)
        async for now in rt.clock.rate(20):
            if during is not None:
                during(rt, now)
            if (stop_at_goal and traj.goal_reached) or now > seconds:
                return diags.drain(), now

    diagnostics, ended = rt.run(main)
    return FollowResult(robot, traj, diagnostics, commands, ended)


class FakeContext:
    """The CallContext an action (or a variable's reader) sees, minus the controller: warnings collected."""

    def __init__(self, runtime: Runtime) -> None:
        self.runtime = runtime
        self.world = None
        self.warnings: list[str] = []
        self.transitions: list[str] = []

    def module(self, kind):
        return self.runtime.module(kind)

    def change_state(self, target: str) -> None:
        self.transitions.append(target)

    def warn(self, message: str) -> None:
        self.warnings.append(message)


class SyntheticBackend:
    """A Backend (the executive level) made of the synthetic robot: for behaviour runs without the simulator.

    It describes no robot of its own (the modules keep their defaults, the synthetic robot's geometry too),
    has no map and keeps its ground truth to itself (the test reads it from ``synthetic``).
    """

    name = "synthetic"
    simulated = True
    robot = None
    camera = False
    course_name = None
    course_file = None

    def __init__(self, *, boxes=(), truth: UnicycleTruth | None = None, noise: SensorNoise | None = None) -> None:
        self._kwargs = {"boxes": tuple(boxes), "truth": truth or UnicycleTruth(), "noise": noise}
        self.synthetic: SyntheticRobot | None = None

    def install(self, runtime: Runtime) -> None:
        self.synthetic = runtime.add_module(SyntheticRobot, **self._kwargs)

    def course_variables(self) -> dict:
        return {}

    def site(self) -> SiteMap:
        return SiteMap()

    def ground_truth(self) -> None:
        return None

    def summary(self) -> dict:
        t = self.synthetic.truth
        return {"pose": {"x": t.x, "y": t.y}, "min_clearance_m": self.synthetic.min_clearance}


@dataclass
class SimFollowResult:
    backend: "SimBackend"  # noqa: F821
    trajectory: "TrajectoryModule"  # noqa: F821
    localization: LocalizationModule
    ended: float
    diagnostics: list[Diagnostic]

    def min_clearance(self, obstacle) -> float:
        """Smallest ground-truth distance (m) between the robot's footprint and a box obstacle of the course."""
        from robomagellan.sim.synthetic import Box, polygon_distance

        box = Box(obstacle.place.x, obstacle.place.y, obstacle.length / 2, obstacle.width / 2, obstacle.theta)
        p = self.backend.robot
        best = math.inf
        for _, x, y, th in self.backend.truth.trajectory:
            body = UnicycleTruth(x=x, y=y, theta=th).footprint(p.length, p.width)
            best = min(best, polygon_distance(box.corners(), body))
        return best


def follow_in_simulator(course, seed: int, *, robot: str = "bruce", route_length: float = 16.0,
                        seconds: float = 60.0) -> SimFollowResult:
    """The simulator, the localization, the trajectory (the profile's geometry) and the velocity arbiter.

    Once localized, a straight route of ``route_length`` metres along the estimated heading is
    published and followed until its end or ``seconds``.
    """
    from robomagellan.executive.topics import ROUTE
    from robomagellan.functional.trajectory import TrajectoryModule
    from robomagellan.functional.velocity import VelocityArbiter
    from robomagellan.runtime.messages import Path, Pose2D
    from robomagellan.sim.backend import SimBackend

    backend = SimBackend(course, robot, camera=False)
    rt = Runtime(seed=seed)
    backend.install(rt)
    rt.add_module(VelocityArbiter)
    loc = rt.add_module(LocalizationModule)
    traj = rt.add_module(TrajectoryModule, **TrajectoryModule.parameters_for(backend.robot))

    async def main(rt):
        diags = rt.bus.subscribe(DIAGNOSTICS, Diagnostic, maxlen=10_000)
        while not loc.origin_received:
            await rt.clock.sleep(0.1)
        est = loc.estimate()
        end = (est.x + route_length * math.cos(est.theta), est.y + route_length * math.sin(est.theta))
        rt.bus.publish(ROUTE, Path(poses=(Pose2D(x=est.x, y=est.y), Pose2D(x=end[0], y=end[1]))))
        traj.set_mode(1)
        async for now in rt.clock.rate(10):
            if traj.goal_reached or now > seconds:
                return now, diags.drain()

    ended, diagnostics = rt.run(main)
    return SimFollowResult(backend, traj, loc, ended, diagnostics)
