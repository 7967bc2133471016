"""Real robots' bags replayed through this project's localization, against robot_localization's own bar.

    python benchmarks/replay_real.py [--logs ../shared/real-logs]

robot_localization (the most used ROS EKF) tests itself on two bags: a
Clearpath Husky driving 395 s outdoors (``test1.bag``: IMU, wheel odometry,
GPS) and a Jackal for 61 s (``test2.bag``: IMU, odometry). Its tests fuse
the odometry's velocities and the IMU's orientation and rates, and require
the final position within a tolerance of a stated point (``final_x``,
``final_y``, ``tolerance`` in the yaml files beside the bags). Here the same
inputs go through ``replay`` - the bag read by rosbags, mapped by
``benchmarks/replay/*.yaml`` onto this robot's /odom and /imu, the modules
on the virtual clock - and the localization's final planar position is
compared with that point, within the same tolerance. test1.bag is replayed
a second time with its GPS fused too: the track against the fixes.

Speed is simulated seconds per wall second for the whole replay (reading
and decoding the bag, every module, the loop): goal >= 100x. Figures on a
shared machine are noisy; the lead re-runs them on a quiet one.
"""

from __future__ import annotations

import argparse
import io
import logging
import math
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.app import RunConfig, run
from robomagellan.bag.cli import IDLE_BEHAVIOUR
from robomagellan.bag.mapping import read_topic_map
from robomagellan.bag.reader import open_bag
from robomagellan.bag.replay import ReplayBackend
from robomagellan.executive import topics
from robomagellan.functional.localization import LocalizationModule
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.runtime.messages import NavSatFix, Odometry

MAPPINGS = ROOT / "benchmarks" / "replay"
#: the shared folder's real logs, beside the project (a worktree sits one level deeper)
REAL_LOGS = next((p / "shared" / "real-logs" for p in (ROOT.parent, ROOT.parents[1])
                  if (p / "shared" / "real-logs").is_dir()), ROOT.parent / "shared" / "real-logs")


def expected_point(yaml_path: Path) -> tuple[float, float, float]:
    """(final_x, final_y, tolerance) of robot_localization's test yaml."""
    doc = yaml.safe_load(yaml_path.read_text())
    pose = next(v["ros__parameters"] for k, v in doc.items() if k.endswith("_pose"))
    return float(pose["final_x"]), float(pose["final_y"]), float(pose["tolerance"])


def replay(bag_path: Path, mapping_path: Path, without: set[str] = frozenset()) -> dict:
    """Replay one bag through the modules; the track, the origin, the fixes, and the speed."""
    bag = open_bag(bag_path)
    mapping = read_topic_map(mapping_path)
    for source in without:
        mapping.topics.pop(source)
    backend = ReplayBackend(bag, mapping)
    seen: dict[str, list] = {"track": [], "origin": [], "fixes": []}

    def listen(rt, _controller) -> None:
        seen["loop_cpu"] = time.process_time()
        rt.bus.listen(topics.ODOM_FILTERED, Odometry, lambda m: seen["track"].append(m), passive=True)
        rt.bus.listen(topics.ORIGIN, NavSatFix, lambda m: seen["origin"].append(m), passive=True)
        rt.bus.listen(topics.GPS_FIX, NavSatFix, lambda m: seen["fixes"].append(m), passive=True)

    config = RunConfig(behaviour=str(IDLE_BEHAVIOUR), time_limit=bag.duration + 1.0, settle=math.inf)
    started = time.perf_counter()
    outcome = run(config, backend=backend, on_start=listen, out=io.StringIO())  # its diagnostics: not the figures
    wall, cpu = time.perf_counter() - started, time.process_time() - seen["loop_cpu"]
    replayed = backend.module.last_time
    seen["speed"] = replayed / outcome.as_dict()["wall_time_s"]  # the replay itself: read, decode, every module
    seen["cpu_speed"] = replayed / cpu
    seen["whole_speed"] = replayed / wall  # with the run's assembly (the modules' construction)
    seen["duration"] = backend.module.last_time
    seen["fused"] = sorted({m.target for m in mapping.topics.values()})
    return seen


def against_fixes(result: dict) -> tuple[float, float, int]:
    """(RMS, largest) distance from each fix to the estimate published next, m, and how many fixes."""
    if not result["origin"]:
        return math.nan, math.nan, 0
    o = result["origin"][-1]
    frame = LocalFrame(o.latitude, o.longitude, o.altitude)
    track = [m for m in result["track"] if m.frame_id == "map"]
    stamps = [m.stamp for m in track]
    import bisect

    d = []
    for fix in result["fixes"]:
        if not math.isfinite(fix.latitude) or fix.stamp < o.stamp:
            continue
        i = bisect.bisect_left(stamps, fix.stamp)
        if i >= len(track):
            break
        e, n = frame.to_xy(fix.latitude, fix.longitude)
        d.append(math.hypot(track[i].pose.x - e, track[i].pose.y - n))
    if not d:
        return math.nan, math.nan, 0
    return math.sqrt(sum(v * v for v in d) / len(d)), max(d), len(d)


def nmea_replay(log: Path) -> dict:
    """A receiver's log replayed through the GPS module (its serial stream at 9600 baud) and the localization."""
    from robomagellan.bag.nmea_replay import NmeaReplayBackend

    backend = NmeaReplayBackend(log)
    config = RunConfig(behaviour=str(IDLE_BEHAVIOUR), time_limit=backend.duration + 5.0, settle=math.inf)
    kept = {}
    started = time.perf_counter()
    run(config, backend=backend, on_start=lambda rt, _c: kept.update(rt=rt), out=io.StringIO())
    wall = time.perf_counter() - started
    counts = kept["rt"].module(LocalizationModule).counts
    return {"log": log.name, "gps": backend.gps.summary(), "wall": wall, "seconds": backend.duration, **counts}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", default=str(REAL_LOGS), metavar="FOLDER",
                        help="the real logs' folder (default ../shared/real-logs)")
    args = parser.parse_args()
    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)  # the replays' diagnostics are not the figures
    folder = Path(args.logs) / "robot_localization"
    if not folder.is_dir():
        print(f"{folder}: not found (give --logs FOLDER)", file=sys.stderr)
        return 2
    rows = []
    for name, yaml_name, without in (("test1.bag", "test_ekf_localization_node_bag1.yaml", {"/fix"}),
                                     ("test2.bag", "test_ekf_localization_node_bag2.yaml", set())):
        fx, fy, tol = expected_point(folder / yaml_name)
        mapping = MAPPINGS / f"robot_localization_{name.replace('.bag', '')}.yaml"
        r = replay(folder / name, mapping, without)
        final = r["track"][-1]
        error = math.hypot(final.pose.x - fx, final.pose.y - fy)
        rows.append((name, "+".join(r["fused"]), final.pose.x, final.pose.y, fx, fy, error, tol, r["duration"],
                     r["speed"], r["cpu_speed"], r["whole_speed"]))
    print("final planar position against robot_localization's expected point (its own tolerance). Speed: the bag's")
    print("seconds per second of the replay (reading, decoding, every module, the loop) on the wall clock and in this")
    print("process's CPU time, and on the wall clock with the run's assembly (the modules' construction) too")
    print(f"{'bag':<10} {'fused':<12} {'x (m)':>9} {'y (m)':>9} {'want x':>9} {'want y':>9} {'error':>7} "
          f"{'toler.':>7} {'within':>6} {'bag (s)':>8} {'wall':>6} {'CPU':>6} {'+set-up':>8}")
    for name, fused, x, y, fx, fy, err, tol, dur, speed, cpu_speed, whole in rows:
        print(f"{name:<10} {fused:<12} {x:9.3f} {y:9.3f} {fx:9.3f} {fy:9.3f} {err:7.3f} {tol:7.3f} "
              f"{'yes' if err <= tol else 'NO':>6} {dur:8.1f} {speed:5.0f}x {cpu_speed:5.0f}x {whole:7.0f}x")
    r = replay(folder / "test1.bag", MAPPINGS / "robot_localization_test1.yaml")
    rms, worst, n = against_fixes(r)
    loc_counts = r["track"][-1]
    print()
    print("test1.bag with its GPS fused (/odom + /imu + /gps/fix): the track against the fixes")
    print(f"{'fixes':>6} {'RMS (m)':>8} {'largest (m)':>12} {'final sigma (m)':>16} {'wall':>6} {'CPU':>6} "
          f"{'+set-up':>8}")
    print(f"{n:6d} {rms:8.2f} {worst:12.2f} {loc_counts.position_sigma:16.2f} {r['speed']:5.0f}x "
          f"{r['cpu_speed']:5.0f}x {r['whole_speed']:7.0f}x")
    nmea = Path(args.logs) / "nmea"
    if nmea.is_dir():
        rows = [nmea_replay(log) for log in sorted(nmea.glob("*.log"))]
        total = {k: sum(r[k] for r in rows) for k in ("gps", "fused_fixes", "rejected_fixes", "origin_fixes", "no_fix",
                                                       "resets")}
        seconds, wall = sum(r["seconds"] for r in rows), sum(r["wall"] for r in rows)
        print()
        print(f"{len(rows)} real receivers' NMEA logs replayed through the GPS module (a serial stream at 9600 baud) "
              "and the localization")
        print(f"{'':<30} {'fixes':>6} {'origin':>7} {'fused':>6} {'outliers':>9} {'no fix':>7} {'resets':>7} "
              f"{'speed':>7}")
        print(f"{'all logs':<30} {total['gps']:6d} {total['origin_fixes']:7d} {total['fused_fixes']:6d} "
              f"{total['rejected_fixes']:9d} {total['no_fix']:7d} {total['resets']:7d} {seconds / wall:6.0f}x")
        for r in rows:
            if r["rejected_fixes"] or r["resets"]:
                print(f"  {r['log']:<28} {r['gps']:6d} {r['origin_fixes']:7d} {r['fused_fixes']:6d} "
                      f"{r['rejected_fixes']:9d} {r['no_fix']:7d} {r['resets']:7d} {r['seconds'] / r['wall']:6.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
