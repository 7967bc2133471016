"""Real-time factor of the simulator: simulated seconds per wall-clock second, headless.

Every sensor is on (11 sonars, GPS, IMU, encoders/odometry, bumper, panel);
the camera is switched on or off. A driver publishes ``/cmd_vel`` at 20 Hz
(a slow weave across the default course), as a controller would. Each
configuration runs in its own process, pinned to one CPU where the system
allows, so its peak memory (``ru_maxrss``) is its own and it uses one core.

    python benchmarks/sim_realtime.py [--seconds 120] [--course competition_field/default]

Goal (issue #3): at least 50x real time with the camera on.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_one(robot: str, camera: bool, seconds: float, course: str) -> dict:
    sys.path.insert(0, str(ROOT))
    import cv2

    cv2.setNumThreads(1)  # one core: OpenCV would otherwise spread remap/copy over threads
    from robomagellan.executive import topics
    from robomagellan.runtime import Runtime
    from robomagellan.runtime.messages import Image, Twist
    from robomagellan.sim.backend import SimBackend

    t0 = time.perf_counter()
    backend = SimBackend(course, robot, camera=camera)
    runtime = Runtime(seed=1)
    backend.install(runtime)
    build = time.perf_counter() - t0
    cmd = runtime.bus.advertise(topics.CMD_VEL, Twist)
    frames = runtime.bus.subscribe(topics.CAMERA_IMAGE, Image, maxlen=1)

    async def drive(rt: Runtime) -> None:
        async for t in rt.clock.rate(20.0):
            if t >= seconds:
                return
            cmd.publish(Twist(linear=0.5, angular=0.3 * math.sin(0.2 * t), stamp=t))

    wall0, cpu0 = time.perf_counter(), time.process_time()
    runtime.run(drive)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return {
        "robot": robot, "camera": camera, "sim_seconds": seconds, "wall": wall, "cpu": cpu, "build": build,
        "rtf_wall": seconds / wall, "rtf_cpu": seconds / cpu,
        "frames": frames.received, "distance": backend.world.distance,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per configuration")
    parser.add_argument("--course", default="competition_field/default")
    parser.add_argument("--one", nargs=2, metavar=("ROBOT", "CAMERA"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one[0], args.one[1] == "on", args.seconds, args.course)))
        return
    rows = []
    for robot in ("bruce", "pioneer3at"):
        for camera in ("off", "on"):
            cmd = [sys.executable, __file__, "--one", robot, camera, "--seconds", str(args.seconds),
                   "--course", args.course]
            if hasattr(os, "sched_setaffinity"):
                cpu = sorted(os.sched_getaffinity(0))[0]
                cmd = ["taskset", "-c", str(cpu), *cmd] if _has_taskset() else cmd
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
            rows.append(json.loads(out))
    print(f"course {args.course}, {args.seconds:.0f} simulated s per run, all sensors on, seed 1, one core")
    print(f"{'robot':<11} {'camera':<7} {'RTF (wall)':>10} {'RTF (cpu)':>10} {'frames':>7} {'build s':>8} "
          f"{'peak MB':>8}")
    for r in rows:
        print(f"{r['robot']:<11} {'on' if r['camera'] else 'off':<7} {r['rtf_wall']:>9.1f}x {r['rtf_cpu']:>9.1f}x "
              f"{r['frames']:>7d} {r['build']:>8.2f} {r['peak_mb']:>8.0f}")
    print("RTF = simulated seconds per second (wall clock; and per second of this process's CPU time, which is "
          "what counts on a shared machine). Goal: >= 50x with the camera on.")


def _has_taskset() -> bool:
    from shutil import which

    return which("taskset") is not None


if __name__ == "__main__":
    main()
