"""CPU cost of the localization EKF per simulated second, on the robot's reading rates.

The stream is what the simulator sends: wheel odometry, gyro and compass at
the same 50 Hz instants, GPS at 5 Hz (every fifth fix 60 ms late, fused by
rewinding), and the estimate read twice at 20 Hz (the module's publisher and
a behaviour condition at the same instant), its position sigma once a second.
The robot drives 50 s and stands 10 s of every minute (at rest the wheels
calibrate the gyro). Prints CPU milliseconds per simulated second, and the
cost of each kind of step in microseconds.

    python benchmarks/localization_cost.py [--seconds 120] [--repeats 3]

Figures only; nothing here is a test.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from robomagellan.functional.localization.filter import (
    CompassHeading, FilterConfig, GyroRate, PoseFilter, PositionFix, WheelTwist,
)


def readings(seconds: float, seed: int = 1) -> list:
    """The stream: measurements, and ``("estimate", t)`` / ``("sigma", t)`` requests, in arrival order."""
    rng = np.random.default_rng(seed)
    out: list = []
    x = y = theta = 0.0
    for k in range(int(seconds * 100)):
        t = k * 0.01
        moving = 10.0 < t % 60.0
        v, w = (1.0, 0.3 * math.sin(0.2 * t)) if moving else (0.0, 0.0)
        theta += w * 0.01
        x += v * math.cos(theta) * 0.01
        y += v * math.sin(theta) * 0.01
        if k % 2 == 0:
            out.append(WheelTwist(t, v + (rng.normal(0, 0.02) if moving else 0.0),
                                  w + (rng.normal(0, 0.05) if moving else 0.0)))
            out.append(GyroRate(t, w + 0.01 + rng.normal(0, 0.01)))
            out.append(CompassHeading(t, math.remainder(theta + rng.normal(0, 0.03), math.tau)))
        if k % 20 == 0:
            out.append(PositionFix(t - 0.06 if k % 100 == 0 else t, x + rng.normal(0, 1.0), y + rng.normal(0, 1.0)))
        if k % 5 == 0:
            out += [("estimate", t), ("estimate", t)]
        if k % 100 == 0:
            out.append(("sigma", t))
    return out


def run(stream: list) -> float:
    """CPU seconds to fuse ``stream`` with a fresh filter."""
    filt = PoseFilter(FilterConfig(), heading=0.0)
    start = time.process_time()
    for item in stream:
        if isinstance(item, tuple):
            est = filt.estimate(item[1])
            if item[0] == "sigma":
                est.position_sigma
            else:
                est.x, est.y, est.theta, est.pose_covariance
        else:
            filt.fuse(item)
    return time.process_time() - start


def per_call(label: str, fn, n: int = 20000) -> None:
    start = time.process_time()
    for _ in range(n):
        fn()
    print(f"  {label:<44} {(time.process_time() - start) / n * 1e6:7.2f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    stream = readings(args.seconds)
    best = min(run(stream) for _ in range(args.repeats))
    print(f"PoseFilter: {best / args.seconds * 1e3:.2f} ms CPU per simulated second "
          f"(best of {args.repeats}, {len(stream) / args.seconds:.0f} calls per simulated second)")

    filt = PoseFilter(FilterConfig(), heading=0.0)
    for item in readings(5.0):
        if not isinstance(item, tuple):
            filt.fuse(item)
    s = filt._state
    print("per step:")
    per_call("prediction over 20 ms", lambda: filt._predicted(s.x, s.P, 0.02, True, s.gps_bias_var))
    t0 = filt.time
    stamps = iter(t0 + 0.02 * (k + 1) for k in range(10**7))

    def instant() -> None:
        t = next(stamps)
        filt.fuse(WheelTwist(t, 1.0, 0.1))
        filt.fuse(GyroRate(t, 0.11))
        filt.fuse(CompassHeading(t, filt.estimate().theta))

    per_call("one instant: wheels + gyro + compass", instant)
    at = iter(filt.time + 0.01 + 1e-7 * k for k in range(10**7))
    per_call("estimate 10 ms ahead (a new instant)", lambda: filt.estimate(next(at)))
    when = filt.time + 0.01
    filt.estimate(when)
    per_call("estimate at the same instant again", lambda: filt.estimate(when))


if __name__ == "__main__":
    main()
