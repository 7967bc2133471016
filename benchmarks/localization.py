"""Localization error over a 5-minute drive (median, p95), in the simulator and the synthetic world.

The robot drives laps of a 40 x 30 m rectangle, steered by the trajectory
controller on the localization's own estimate (closed loop). The error is
the estimate against ground truth in the localization's frame, sampled once
a second after the origin is set; "raw GPS" is the fixes' own error.

* ``sim``: the pymunk simulator, robot Bruce with its profile's sensors (GPS
  CEP 2.5 m, 80 % of the variance a bias wandering over a minute; IMU with a
  compass heading; skid-steer wheels whose radius and track differ from
  what the robot believes), on an open field generated for the run. "no
  compass" switches the localization's use of the IMU heading off.
* ``synthetic``: the kinematic test world (``robomagellan.sim.synthetic``):
  GPS 1.5 m per axis with the same bias model; odometry 2 % long and 15 %
  short in yaw rate; two outlier fixes injected per run without outage.

    python benchmarks/localization.py [--world sim|synthetic|both] [--seconds 300] [--seeds 2]

Figures only; nothing here is a test.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path as FilePath

import cv2
import numpy as np

sys.path.insert(0, str(FilePath(__file__).resolve().parents[1]))

from robomagellan.executive.topics import GPS_FIX, ROUTE, cmd_vel_source  # noqa: E402
from robomagellan.functional.localization import LocalizationModule  # noqa: E402
from robomagellan.sim.synthetic import SITE, SensorNoise, SyntheticRobot, UnicycleTruth  # noqa: E402
from robomagellan.functional.trajectory import TrajectoryModule  # noqa: E402
from robomagellan.functional.velocity import VelocityArbiter  # noqa: E402
from robomagellan.geo.geodesy import LocalFrame, geodesic_distance  # noqa: E402
from robomagellan.runtime import Runtime  # noqa: E402
from robomagellan.runtime.messages import NavSatFix, Path, Pose2D  # noqa: E402
from robomagellan.sim.backend import SimBackend  # noqa: E402


@dataclass(frozen=True)
class Scenario:
    name: str
    compass: bool
    outage: tuple[float, float] | None = None


def laps(x0: float, y0: float, width: float = 40.0, height: float = 30.0, count: int = 4) -> tuple[Pose2D, ...]:
    corners = [(width, 0.0), (width, height), (0.0, height), (0.0, 0.0)]
    return tuple(Pose2D(x=x0 + x, y=y0 + y) for x, y in [(0.0, 0.0)] + corners * count)


@dataclass
class Run:
    raw: list[float]
    rows: list[tuple[float, float, float, float]]  # time, position error, heading error, sigma
    distance: float
    wall: float
    rejected: int


def measure(rt: Runtime, loc: LocalizationModule, traj: TrajectoryModule, seconds: float,
            truth: Callable[[], tuple[float, float, float]], rows: list) -> None:
    """Wait for the origin, publish the laps from there, sample the error once a second.

    ``truth()`` gives the true (latitude, longitude, heading CCW from east).
    """

    async def main(rt: Runtime) -> None:
        while not loc.origin_received:
            await rt.clock.sleep(0.1)
        est = loc.estimate()
        rt.bus.publish(ROUTE, Path(poses=laps(est.x, est.y), frame_id="map"))
        traj.set_mode(1)
        async for now in rt.clock.rate(1.0):
            if now > seconds:
                return
            est = loc.estimate()
            lat, lon, heading = truth()
            tx, ty = loc.frame.to_xy(lat, lon)
            rows.append((now, math.hypot(est.x - tx, est.y - ty),
                         abs(math.remainder(est.theta - heading, 2 * math.pi)), est.position_sigma))

    rt.run(main)


def raw_fix_errors(rt: Runtime, truth: Callable[[], tuple[float, float, float]]) -> list[float]:
    raw: list[float] = []

    def on_fix(fix: NavSatFix) -> None:
        if math.isfinite(fix.latitude):
            lat, lon, _ = truth()
            raw.append(geodesic_distance(fix.latitude, fix.longitude, lat, lon))

    rt.bus.listen(GPS_FIX, NavSatFix, on_fix)
    return raw


def synthetic_drive(scenario: Scenario, seconds: float, seed: int) -> Run:
    noise = SensorNoise(compass_sigma=math.radians(2.0) if scenario.compass else None,
                        gps_outages=(scenario.outage,) if scenario.outage else (),
                        gps_outlier_times=() if scenario.outage else (0.2 * seconds, 0.65 * seconds))
    rt = Runtime(seed=seed)
    robot = rt.add_module(SyntheticRobot, truth=UnicycleTruth(x=12.0, y=-7.0, theta=0.05), noise=noise,
                          command_topic=cmd_vel_source("path"))
    loc = rt.add_module(LocalizationModule)
    traj = rt.add_module(TrajectoryModule, max_speed=1.2)

    def truth() -> tuple[float, float, float]:
        lat, lon = SITE.to_lat_lon(robot.truth.x, robot.truth.y)
        return lat, lon, robot.truth.theta

    raw = raw_fix_errors(rt, truth)
    rows: list = []
    started = time.perf_counter()
    measure(rt, loc, traj, seconds, truth, rows)
    return Run(raw, rows, sum(abs(s.linear) * 0.01 for s in robot.truth.history), time.perf_counter() - started,
               loc.counts["rejected_fixes"])


def open_field(directory: FilePath, scenario: Scenario, seconds: float) -> FilePath:
    """A 100 x 80 m empty site and a course on it; returns the course file."""
    resolution, width, height = 0.2, 100.0, 80.0
    cv2.imwrite(str(directory / "map.png"), np.full((int(height / resolution), int(width / resolution)), 255,
                                                    np.uint8))
    bl = (37.6583, -121.888)
    frame = LocalFrame(*bl)
    corners = {"bottom_left": bl, "bottom_right": frame.to_lat_lon(width, 0.0),
               "top_left": frame.to_lat_lon(0.0, height), "top_right": frame.to_lat_lon(width, height)}
    (directory / "map.yaml").write_text(
        f"image: map.png\nresolution: {resolution}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
        "free_thresh: 0.196\ngeo:\n" + "".join(f"  {k}: [{a!r}, {b!r}]\n" for k, (a, b) in corners.items()))
    course = directory / "courses" / "laps"
    course.mkdir(parents=True)
    outages = f"gps: {{outages: [[{scenario.outage[0]}, {scenario.outage[1]}]]}}\n" if scenario.outage else ""
    (course / "world.yaml").write_text(
        f"coordinates: map\ntime_limit: {seconds + 60}\nstart: {{x: 25.0, y: 20.0, heading: 90}}\n"
        "cones:\n  - {name: final, x: 95.0, y: 75.0, final: true}\n" + outages)
    return course / "world.yaml"


def sim_drive(scenario: Scenario, seconds: float, seed: int) -> Run:
    with tempfile.TemporaryDirectory() as tmp:
        backend = SimBackend(open_field(FilePath(tmp), scenario, seconds), "bruce", camera=False)
    rt = Runtime(seed=seed)
    backend.install(rt)
    rt.add_module(VelocityArbiter)
    loc = rt.add_module(LocalizationModule, use_compass=scenario.compass)
    traj = rt.add_module(TrajectoryModule, max_speed=1.0, **TrajectoryModule.parameters_for(backend.robot))

    def truth() -> tuple[float, float, float]:
        lat, lon = backend.truth.lat_lon()
        return lat, lon, backend.truth.pose().theta

    raw = raw_fix_errors(rt, truth)
    rows: list = []
    started = time.perf_counter()
    measure(rt, loc, traj, seconds, truth, rows)
    return Run(raw, rows, backend.truth.distance, time.perf_counter() - started, loc.counts["rejected_fixes"])


def pooled(runs: list[Run], outage: tuple[float, float] | None) -> dict:
    """Figures over every sample of every run."""
    err = np.array([r[1] for run in runs for r in run.rows])
    sigma = np.array([r[3] for run in runs for r in run.rows])
    out = {"raw": float(np.median(np.concatenate([run.raw for run in runs]))), "median": float(np.median(err)),
           "p95": float(np.percentile(err, 95)), "max": float(err.max()),
           "heading_p95": float(np.degrees(np.percentile([r[2] for run in runs for r in run.rows], 95))),
           "sigma": float(np.median(sigma)), "within_3_sigma": float(np.mean(err < 3 * sigma)),
           "distance": float(np.mean([run.distance for run in runs])), "wall": sum(run.wall for run in runs),
           "rejected": sum(run.rejected for run in runs)}
    if outage is not None:
        out["outage_max"] = max(r[1] for run in runs for r in run.rows if outage[0] <= r[0] < outage[1])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", choices=("sim", "synthetic", "both"), default="both")
    parser.add_argument("--seconds", type=float, default=300.0, help="drive length, simulated seconds")
    parser.add_argument("--seeds", type=int, default=2, help="runs per scenario (seeds 1..N), pooled")
    args = parser.parse_args()
    logging.getLogger("robomagellan").setLevel(logging.ERROR)  # diagnostics are expected here
    start = min(120.0, 0.4 * args.seconds)
    outage = (start, start + min(30.0, 0.3 * args.seconds))
    scenarios = [Scenario("GPS + compass", True), Scenario("GPS, no compass", False),
                 Scenario("GPS + compass, 30 s outage", True, outage),
                 Scenario("GPS, no compass, 30 s outage", False, outage)]
    worlds = {"sim": sim_drive, "synthetic": synthetic_drive}
    chosen = list(worlds) if args.world == "both" else [args.world]
    print(f"localization error over a {args.seconds:.0f} s drive, {args.seeds} seeds pooled; metres unless said")
    print(f"{'world':9} {'scenario':30} {'raw GPS':>7} {'median':>7} {'p95':>6} {'max':>6} {'head p95':>9} "
          f"{'sigma':>6} {'<3sig':>6} {'outage max':>10} {'rejected':>8} {'driven':>7} {'wall s':>7}")
    for world in chosen:
        for sc in scenarios:
            r = pooled([worlds[world](sc, args.seconds, seed) for seed in range(1, args.seeds + 1)], sc.outage)
            outage_max = f"{r['outage_max']:10.2f}" if "outage_max" in r else f"{'-':>10}"
            print(f"{world:9} {sc.name:30} {r['raw']:7.2f} {r['median']:7.2f} {r['p95']:6.2f} {r['max']:6.2f} "
                  f"{r['heading_p95']:8.1f}° {r['sigma']:6.2f} {r['within_3_sigma']:6.0%} {outage_max} "
                  f"{r['rejected']:8d} {r['distance']:6.0f}m {r['wall']:7.1f}", flush=True)
    print("raw GPS = median error of the fixes themselves; median/p95/max = the filter's position error; head p95 = "
          "its heading error; sigma = its median 1-sigma;")
    print("<3sig = share of samples with error < 3 sigma; outage max = largest error during the outage; rejected = "
          "fixes rejected as outliers (synthetic: 2 injected per run without outage); driven = per run.")


if __name__ == "__main__":
    main()
