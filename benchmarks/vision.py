"""Cone vision: speed on one core and detection quality against ground truth.

Prints frames per second of ``ConeDetector`` at 320x240 and 640x480 (OpenCV
limited to one thread), then, for two sources of labelled frames, precision
and recall by distance band, bearing and distance errors by lighting, and
false cones on frames that hold only orange distractors:

- the simulator's camera (``robomagellan.sim``): the ``fine_approach`` and
  ``distractors`` courses, both robot profiles, six lights; its own truth;
- the synthetic renderer of the vision tests
  (``tests/functional/vision/cone_scenes.py``), written independently of
  both: a perspective cone on a textured ground, distractors of the wrong
  shape, lighting, colour-temperature, noise and blur changes.

    python benchmarks/vision.py [--frames N] [--seed S] [--repeats R]

Goals (issue 5): >= 200 frames/s at 320x240; recall >= 0.95 within 10 m;
no false positive on distractors.
"""

from __future__ import annotations

import os

# one core, honestly: numpy's BLAS would otherwise spread its products over every core (set before numpy loads)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import sys
import time
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.functional.vision.camera import CameraMount  # noqa: E402
from robomagellan.functional.vision.detector import ConeDetector  # noqa: E402
# the labelled-frame makers live with the tests that also use them (they are not product code)
from tests.functional.vision.cone_scenes import LIGHTINGS, SceneCamera, SceneRenderer, random_scene  # noqa: E402
from tests.functional.vision.sim_frames import LIGHTS, SimFrames  # noqa: E402

BANDS = ((0.8, 3.0), (3.0, 6.0), (6.0, 10.0), (10.0, 15.0))
#: the confidence at which the vision module reports a cone as found
FOUND_CONFIDENCE = 0.5
#: a detection is of the cone if it is this close to the truth
MATCH_BEARING = math.radians(2.5)
MATCH_DISTANCE = 0.35  # relative
SYNTHETIC_MOUNTS = (("low, level", SceneCamera(mount_height=0.2, pitch=0.0)),
                    ("high, 8 deg down", SceneCamera(mount_height=0.4, pitch=math.radians(8.0))))
SIM_RUNS = (("fine_approach", "bruce"), ("fine_approach", "pioneer3at"),
            ("distractors", "bruce"), ("distractors", "pioneer3at"))


@dataclass
class Tally:
    frames: int = 0
    hits: int = 0
    wrong: int = 0  # found, but not the cone
    bearing_errors: list[float] = field(default_factory=list)  # degrees
    distance_errors: list[float] = field(default_factory=list)  # signed, relative

    def add(self, other: "Tally") -> None:
        self.frames += other.frames
        self.hits += other.hits
        self.wrong += other.wrong
        self.bearing_errors += other.bearing_errors
        self.distance_errors += other.distance_errors


def score(detector: ConeDetector, frame: np.ndarray, fov: float, bearing: float, distance: float,
          tallies: Iterable[Tally]) -> None:
    best = detector.detect(frame, fov).best
    found = best is not None and best.confidence >= FOUND_CONFIDENCE
    hit = found and abs(best.bearing - bearing) <= MATCH_BEARING and \
        abs(best.distance - distance) / distance <= MATCH_DISTANCE
    for t in tallies:
        t.frames += 1
        if hit:
            t.hits += 1
            t.bearing_errors.append(math.degrees(abs(best.bearing - bearing)))
            t.distance_errors.append((best.distance - distance) / distance)
        elif found:
            t.wrong += 1


def false_cone(detector: ConeDetector, frame: np.ndarray, fov: float) -> bool:
    best = detector.detect(frame, fov).best
    return best is not None and best.confidence >= FOUND_CONFIDENCE


def band_of(distance: float) -> tuple[float, float] | None:
    return next((b for b in BANDS if b[0] <= distance < b[1]), None)


# Printing ------------------------------------------------------------------------

HEADER = (f"{'':>16} {'frames':>6} {'recall':>7} {'precision':>9} {'brg med':>8} {'brg p95':>7} "
          f"{'dist bias':>9} {'|dist| p95':>10}")
UNITS = f"{'':>16} {'':>6} {'':>7} {'':>9} {'(deg)':>8} {'(deg)':>7} {'(%)':>9} {'(%)':>10}"


def line(label: str, t: Tally) -> str:
    if t.frames == 0:
        return f"{label:>16} {0:6d}"
    found = t.hits + t.wrong
    precision = f"{t.hits / found:9.3f}" if found else f"{'-':>9}"
    if t.hits:
        be, de = np.array(t.bearing_errors), 100.0 * np.array(t.distance_errors)
        errors = (f"{np.median(be):8.2f} {np.percentile(be, 95):7.2f} {np.median(de):+9.1f} "
                  f"{np.percentile(np.abs(de), 95):10.1f}")
    else:
        errors = ""
    return f"{label:>16} {t.frames:6d} {t.hits / t.frames:7.3f} {precision} {errors}"


def table(title: str, rows: dict[str, Tally]) -> None:
    print(title)
    print(HEADER)
    print(UNITS)
    for label, t in rows.items():
        print(line(label, t))


def report(by_band: dict, by_light: dict, extra: dict[str, Tally], false_cones: dict[str, list[int]]) -> None:
    within = Tally()
    for band in BANDS:
        if band[1] <= 10.0:
            within.add(by_band[band])
    table("by distance band (all lights)", {**{f"{a:g}-{b:g} m": by_band[(a, b)] for a, b in BANDS},
                                            "within 10 m": within, **extra})
    table("by light (cones within 10 m)", dict(by_light))
    print("frames of orange distractors only")
    total = [0, 0]
    for name, (n, fp) in false_cones.items():
        total[0] += n
        total[1] += fp
        print(f"{name:>16} {n:6d} frames, {fp} with a false cone")
    print(f"{'all':>16} {total[0]:6d} frames, {total[1]} with a false cone")


# Sources -----------------------------------------------------------------------

def evaluate_simulator(frames_per_cell: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    by_band: dict = defaultdict(Tally)
    by_light: dict = defaultdict(Tally)
    overlapping, partial = Tally(), Tally()
    false_cones: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for course, robot in SIM_RUNS:
        frames = SimFrames(course, robot)
        cam = frames.camera
        detector = ConeDetector(CameraMount(height=cam.height, pitch=cam.pitch, forward=cam.mount.x))
        for light in LIGHTS:
            for low, high in BANDS:
                for view in frames.cone_views(frames_per_cell, rng, (low, high), light):
                    cone = view.cone
                    if cone is None or not cone.visible:
                        continue  # a wall hides it
                    if not view.cone_fully_visible:
                        tallies = [partial]
                    elif view.cone_overlaps_orange:
                        tallies = [overlapping]
                    else:
                        band = band_of(cone.distance)
                        if band is None:
                            continue
                        tallies = [by_band[band]] + ([by_light[light]] if band[1] <= 10.0 else [])
                    score(detector, view.frame, view.horizontal_fov, cone.bearing, cone.distance, tallies)
            if course == "distractors":
                for view in frames.distractor_views(frames_per_cell, rng, light):
                    counts = false_cones[light]
                    counts[0] += 1
                    counts[1] += false_cone(detector, view.frame, view.horizontal_fov)
    print(f"\nsimulator frames ({', '.join(f'{c}/{r}' for c, r in SIM_RUNS)}; {len(LIGHTS)} lights;"
          f" found = confidence >= {FOUND_CONFIDENCE})")
    report(by_band, by_light, {"on orange (<15m)": overlapping, "cut by the frame": partial}, false_cones)


def evaluate_synthetic(frames_per_cell: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    renderer = SceneRenderer(seed=seed)
    by_band: dict = defaultdict(Tally)
    by_light: dict = defaultdict(Tally)
    false_cones: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for _, cam in SYNTHETIC_MOUNTS:
        detector = ConeDetector(CameraMount(height=cam.mount_height, pitch=cam.pitch))
        for lighting in LIGHTINGS:
            for band in BANDS:
                for _ in range(frames_per_cell):
                    distance = float(rng.uniform(*band))
                    scene = random_scene(rng, camera=cam, lighting=lighting, distance=distance,
                                         n_distractors=int(rng.integers(0, 3)))
                    frame, truth = renderer.render(scene, rng)
                    tallies = [by_band[band]] + ([by_light[lighting.name]] if band[1] <= 10.0 else [])
                    score(detector, frame, cam.horizontal_fov, truth[0].bearing, truth[0].distance, tallies)
            for _ in range(frames_per_cell):
                scene = random_scene(rng, camera=cam, lighting=lighting, distance=None, n_distractors=3)
                frame, _ = renderer.render(scene, rng)
                counts = false_cones[lighting.name]
                counts[0] += 1
                counts[1] += false_cone(detector, frame, cam.horizontal_fov)
    print(f"\nsynthetic frames ({len(SYNTHETIC_MOUNTS)} camera mounts: "
          + ", ".join(name for name, _ in SYNTHETIC_MOUNTS) + f"; {len(LIGHTINGS)} lights, 0-2 distractors each)")
    report(by_band, by_light, {}, false_cones)


def frames_per_second(width: int, height: int, repeats: int, rng: np.random.Generator) -> float:
    cam = SceneCamera(width=width, height=height)
    renderer = SceneRenderer(seed=1)
    frames = []
    for k in range(8):
        scene = random_scene(rng, camera=cam, lighting=LIGHTINGS[k % len(LIGHTINGS)],
                             distance=float(rng.uniform(1.0, 12.0)), n_distractors=2)
        frames.append(renderer.render(scene, rng)[0])
    detector = ConeDetector(CameraMount(height=cam.mount_height, pitch=cam.pitch))
    for f in frames:
        detector.detect(f, cam.horizontal_fov)  # warm up the buffers
    start = time.perf_counter()
    for k in range(repeats):
        detector.detect(frames[k % len(frames)], cam.horizontal_fov)
    return repeats / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=15, help="frames per (source, light, band) cell")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=2000, help="timed detections at 320x240")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    rng = np.random.default_rng(args.seed)
    print(f"ConeDetector speed, one core (cv2.setNumThreads(1)), OpenCV {cv2.__version__}")
    small = frames_per_second(320, 240, args.repeats, rng)
    large = frames_per_second(640, 480, max(1, args.repeats // 4), rng)
    print(f"  320x240: {small:7.0f} frames/s ({1000.0 / small:.2f} ms/frame)  goal >= 200")
    print(f"  640x480: {large:7.0f} frames/s ({1000.0 / large:.2f} ms/frame)  ({small / large:.1f}x slower)")
    print(f"\nmatch: bearing within {math.degrees(MATCH_BEARING):g} deg and distance within "
          f"{100 * MATCH_DISTANCE:g} %; recall = matched / frames; precision = matched / found; "
          "dist bias = median signed error")
    evaluate_simulator(args.frames, args.seed)
    evaluate_synthetic(args.frames, args.seed)


if __name__ == "__main__":
    main()
