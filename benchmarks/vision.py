"""Cone vision: speed on one core and detection quality against ground truth.

Prints frames per second of ``ConeDetector`` at 320x240 and 640x480 (OpenCV
limited to one thread), then precision and recall by distance band, bearing
and distance errors, and false positives on frames that hold only orange
distractors, for every lighting condition.

The frames come from the synthetic renderer of the vision tests
(``tests/functional/vision/cone_scenes.py``): a perspective cone of known
size at a known bearing and distance on a textured ground, distractors of the
wrong shape, and lighting, colour-temperature, noise and blur changes.

    python benchmarks/vision.py [--frames N] [--seed S]

Goals (issue 5): >= 200 frames/s at 320x240; recall >= 0.95 within 10 m;
no false positive on distractors.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.functional.vision.camera import CameraMount  # noqa: E402
from robomagellan.functional.vision.detector import ConeDetector  # noqa: E402
# the synthetic renderer lives with the tests that also use it (it is not product code)
from tests.functional.vision.cone_scenes import LIGHTINGS, SceneCamera, SceneRenderer, random_scene  # noqa: E402

BANDS = ((0.8, 3.0), (3.0, 6.0), (6.0, 10.0), (10.0, 15.0))
#: the confidence at which the vision module reports a cone as found
FOUND_CONFIDENCE = 0.5
#: a detection is of the cone if it is this close to the truth
MATCH_BEARING = math.radians(2.5)
MATCH_DISTANCE = 0.35  # relative
MOUNTS = (("low, level", SceneCamera(mount_height=0.2, pitch=0.0)),
          ("high, 8 deg down", SceneCamera(mount_height=0.4, pitch=math.radians(8.0))))


@dataclass
class Tally:
    frames: int = 0
    hits: int = 0
    false_positives: int = 0
    bearing_errors: list[float] | None = None
    distance_errors: list[float] | None = None

    def __post_init__(self) -> None:
        self.bearing_errors = []
        self.distance_errors = []


def detector_for(cam: SceneCamera) -> ConeDetector:
    return ConeDetector(CameraMount(height=cam.mount_height, pitch=cam.pitch))


def frames_per_second(width: int, height: int, repeats: int, rng: np.random.Generator) -> float:
    cam = SceneCamera(width=width, height=height)
    renderer = SceneRenderer(seed=1)
    frames = []
    for k in range(8):
        scene = random_scene(rng, camera=cam, lighting=LIGHTINGS[k % len(LIGHTINGS)],
                             distance=float(rng.uniform(1.0, 12.0)), n_distractors=2)
        frames.append(renderer.render(scene, rng)[0])
    detector = detector_for(cam)
    for f in frames:
        detector.detect(f, cam.horizontal_fov)  # warm up the buffers
    start = time.perf_counter()
    for k in range(repeats):
        detector.detect(frames[k % len(frames)], cam.horizontal_fov)
    return repeats / (time.perf_counter() - start)


def evaluate(frames_per_cell: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    renderer = SceneRenderer(seed=seed)
    by_band: dict[tuple[float, float], Tally] = defaultdict(Tally)
    by_light: dict[str, Tally] = defaultdict(Tally)
    distractor_frames: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for _, cam in MOUNTS:
        detector = detector_for(cam)
        for lighting in LIGHTINGS:
            for band in BANDS:
                for _ in range(frames_per_cell):
                    distance = float(rng.uniform(*band))
                    scene = random_scene(rng, camera=cam, lighting=lighting, distance=distance,
                                         n_distractors=int(rng.integers(0, 3)))
                    frame, truth = renderer.render(scene, rng)
                    best = detector.detect(frame, cam.horizontal_fov).best
                    cone = truth[0]
                    for tally in (by_band[band], by_light[lighting.name]) if band[1] <= 10.0 else (by_band[band],):
                        tally.frames += 1
                        if best is None or best.confidence < FOUND_CONFIDENCE:
                            continue
                        db = abs(best.bearing - cone.bearing)
                        dd = abs(best.distance - cone.distance) / cone.distance
                        if db <= MATCH_BEARING and dd <= MATCH_DISTANCE:
                            tally.hits += 1
                            tally.bearing_errors.append(math.degrees(db))
                            tally.distance_errors.append(dd)
                        else:
                            tally.false_positives += 1
            for _ in range(frames_per_cell):
                scene = random_scene(rng, camera=cam, lighting=lighting, distance=None, n_distractors=3)
                frame, _ = renderer.render(scene, rng)
                best = detector.detect(frame, cam.horizontal_fov).best
                counts = distractor_frames[lighting.name]
                counts[0] += 1
                counts[1] += int(best is not None and best.confidence >= FOUND_CONFIDENCE)

    def line(label: str, t: Tally) -> str:
        found = t.hits + t.false_positives
        precision = t.hits / found if found else float("nan")
        be = np.array(t.bearing_errors or [math.nan])
        de = np.array(t.distance_errors or [math.nan]) * 100
        return (f"{label:>14} {t.frames:6d} {t.hits / t.frames:7.3f} {precision:9.3f} "
                f"{np.median(be):8.2f} {np.percentile(be, 95):7.2f} {np.median(de):8.1f} {np.percentile(de, 95):7.1f}")

    header = f"{'':>14} {'frames':>6} {'recall':>7} {'precision':>9} {'brg med':>8} {'brg p95':>7} {'dist med':>8} {'dist p95':>7}"
    units = f"{'':>14} {'':>6} {'':>7} {'':>9} {'(deg)':>8} {'(deg)':>7} {'(%)':>8} {'(%)':>7}"
    print(f"\ndetection (found = confidence >= {FOUND_CONFIDENCE}; {len(MOUNTS)} camera mounts: "
          + ", ".join(name for name, _ in MOUNTS) + ")")
    print("by distance band (all lightings)")
    print(header)
    print(units)
    for band in BANDS:
        print(line(f"{band[0]:g}-{band[1]:g} m", by_band[band]))
    within = Tally()
    for band in BANDS:
        if band[1] <= 10.0:
            t = by_band[band]
            within.frames += t.frames
            within.hits += t.hits
            within.false_positives += t.false_positives
            within.bearing_errors += t.bearing_errors
            within.distance_errors += t.distance_errors
    print(line("within 10 m", within))
    print("by lighting (cones within 10 m)")
    print(header)
    for name, t in by_light.items():
        print(line(name, t))
    print("distractor-only frames (3 orange distractors each)")
    total = [0, 0]
    for name, (n, fp) in distractor_frames.items():
        total[0] += n
        total[1] += fp
        print(f"{name:>14} {n:6d} frames, {fp} with a false cone")
    print(f"{'all':>14} {total[0]:6d} frames, {total[1]} with a false cone")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30, help="frames per (mount, lighting, band) cell")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=2000, help="timed detections per resolution")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    rng = np.random.default_rng(args.seed)
    print(f"ConeDetector speed, one core (cv2.setNumThreads(1)), OpenCV {cv2.__version__}")
    small = frames_per_second(320, 240, args.repeats, rng)
    large = frames_per_second(640, 480, max(1, args.repeats // 4), rng)
    print(f"  320x240: {small:7.0f} frames/s ({1000.0 / small:.2f} ms/frame)  goal >= 200")
    print(f"  640x480: {large:7.0f} frames/s ({1000.0 / large:.2f} ms/frame)  ratio {small / large:.1f}x")
    evaluate(args.frames, args.seed)


if __name__ == "__main__":
    main()
