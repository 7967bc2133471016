"""Localization error over a 5-minute drive (median, p95), on the synthetic world.

The robot drives laps of a 40 x 30 m rectangle, steered by the trajectory
controller on the localization's own estimate (closed loop), with the
synthetic sensors: wheel odometry 2 % long and 15 % short in yaw rate, a
biased gyro, a compass (or none), GPS at 5 Hz with 0.8 m white noise plus a
0.6 m wandering bias. The error is the estimate against ground truth in the
localization's frame, sampled once a second after the origin is set.

    python benchmarks/localization.py [--seconds 300] [--seeds 3]

Figures only; nothing here is a test. (The simulator's version replaces the
synthetic world when the simulator backend is merged.)
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

sys.path.insert(0, str(FilePath(__file__).resolve().parents[1]))

from robomagellan.executive.topics import GPS_FIX, ROUTE, cmd_vel_source  # noqa: E402
from robomagellan.functional.localization import LocalizationModule  # noqa: E402
from robomagellan.functional.synthetic import SITE, SensorNoise, SyntheticRobot, UnicycleTruth  # noqa: E402
from robomagellan.functional.trajectory import TrajectoryModule  # noqa: E402
from robomagellan.runtime import Runtime  # noqa: E402
from robomagellan.runtime.messages import NavSatFix, Path, Pose2D  # noqa: E402


@dataclass
class Scenario:
    name: str
    noise: SensorNoise
    outage: tuple[float, float] | None = None


def laps(width: float = 40.0, height: float = 30.0, count: int = 3) -> list[tuple[float, float]]:
    corners = [(width, 0.0), (width, height), (0.0, height), (0.0, 0.0)]
    return [(0.0, 0.0)] + corners * count


def drive(scenario: Scenario, seconds: float, seed: int) -> dict:
    rt = Runtime(seed=seed)
    robot = rt.add_module(SyntheticRobot, truth=UnicycleTruth(x=12.0, y=-7.0, theta=0.05), noise=scenario.noise,
                          command_topic=cmd_vel_source("path"))
    loc = rt.add_module(LocalizationModule)
    traj = rt.add_module(TrajectoryModule, max_speed=1.2)
    rows: list[tuple[float, float, float, float, str]] = []
    raw: list[float] = []

    def raw_fix_error(fix: NavSatFix) -> None:
        e, n = SITE.to_xy(fix.latitude, fix.longitude)
        raw.append(math.hypot(e - robot.truth.x, n - robot.truth.y))

    rt.bus.listen(GPS_FIX, NavSatFix, raw_fix_error)

    async def main(rt):
        while not loc.origin_received:
            await rt.clock.sleep(0.1)
        rt.bus.publish(ROUTE, Path(poses=tuple(Pose2D(x=x, y=y) for x, y in laps()), frame_id="map"))
        traj.set_mode(1)
        async for now in rt.clock.rate(1.0):
            if now > seconds:
                return
            est = loc.estimate()
            lat, lon = SITE.to_lat_lon(robot.truth.x, robot.truth.y)
            tx, ty = loc.frame.to_xy(lat, lon)
            rows.append((now, math.hypot(est.x - tx, est.y - ty),
                         abs(math.remainder(est.theta - robot.truth.theta, 2 * math.pi)), est.position_sigma, loc.mode))


    started = time.perf_counter()
    rt.run(main)
    wall = time.perf_counter() - started
    err = np.array([r[1] for r in rows])
    head = np.degrees([r[2] for r in rows])
    out = {"raw": raw, "error": err, "heading": head, "sigma": [r[3] for r in rows],
           "distance": sum(abs(s.linear) * 0.01 for s in robot.truth.history), "wall": wall,
           "rejected": loc.counts["rejected_fixes"]}
    if scenario.outage is not None:
        a, b = scenario.outage
        out["outage"] = [r[1] for r in rows if a <= r[0] < b]
    return out


def pooled(runs: list[dict]) -> dict:
    """Figures over every sample of every run."""
    err = np.concatenate([r["error"] for r in runs])
    sigma = np.concatenate([r["sigma"] for r in runs])
    out = {"raw": float(np.median(np.concatenate([r["raw"] for r in runs]))), "median": float(np.median(err)),
           "p95": float(np.percentile(err, 95)), "max": float(err.max()),
           "heading_p95": float(np.percentile(np.concatenate([r["heading"] for r in runs]), 95)),
           "sigma_median": float(np.median(sigma)), "within_3_sigma": float(np.mean(err < 3 * sigma)),
           "distance": float(np.mean([r["distance"] for r in runs])), "wall": float(sum(r["wall"] for r in runs)),
           "rejected": sum(r["rejected"] for r in runs)}
    if "outage" in runs[0]:
        out["outage_max"] = float(max(max(r["outage"]) for r in runs))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=300.0, help="drive length, simulated seconds")
    parser.add_argument("--seeds", type=int, default=3, help="runs per scenario (seeds 1..N), pooled")
    args = parser.parse_args()
    logging.getLogger("robomagellan").setLevel(logging.ERROR)  # diagnostics are expected here
    start = min(120.0, 0.4 * args.seconds)
    outage = (start, start + min(30.0, 0.3 * args.seconds))
    scenarios = [
        Scenario("GPS + compass", SensorNoise(gps_outlier_times=(60.0, 200.0))),
        Scenario("GPS, no compass", SensorNoise(compass_sigma=None, gps_outlier_times=(60.0, 200.0))),
        Scenario("GPS + compass, 30 s outage", SensorNoise(gps_outages=(outage,)), outage),
        Scenario("GPS, no compass, 30 s outage", SensorNoise(compass_sigma=None, gps_outages=(outage,)), outage),
    ]
    print(f"localization error over a {args.seconds:.0f} s drive (synthetic world, {args.seeds} seeds pooled); "
          "metres unless said")
    header = (f"{'scenario':30} {'raw GPS':>7} {'median':>7} {'p95':>6} {'max':>6} {'head p95':>9} {'sigma':>6} {'<3sig':>6} "
              f"{'outage max':>10} {'rejected':>8} {'driven':>7} {'wall s':>7}")
    print(header)
    for sc in scenarios:
        r = pooled([drive(sc, args.seconds, seed) for seed in range(1, args.seeds + 1)])
        outage_max = f"{r['outage_max']:10.2f}" if "outage_max" in r else f"{'-':>10}"
        print(f"{sc.name:30} {r['raw']:7.2f} {r['median']:7.2f} {r['p95']:6.2f} {r['max']:6.2f} {r['heading_p95']:8.1f}° "
              f"{r['sigma_median']:6.2f} {r['within_3_sigma']:6.0%} {outage_max} {r['rejected']:8d} "
              f"{r['distance']:6.0f}m {r['wall']:7.1f}")
    print("raw GPS = median error of the fixes themselves; median/p95/max = the filter's position error; "
          "head p95 = its heading error;")
    print("sigma = the filter's median 1-sigma; <3sig = share of samples with error < 3 sigma; outage max = "
          "largest error during the outage;")
    print(f"rejected = fixes rejected as outliers (2 injected per run without outage); driven = per run; "
          f"GPS: {SensorNoise().gps_sigma} m per axis, {SensorNoise().gps_bias_fraction:.0%} of the variance a "
          f"bias wandering over {SensorNoise().gps_bias_time:.0f} s.")


if __name__ == "__main__":
    main()
