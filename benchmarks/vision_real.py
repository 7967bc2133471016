"""Cone vision on real photographs: recall by size, precision, false cones, speed; the HSV baseline beside it.

Reads the labelled photos of ``/work/shared/vision-real`` (never copied into
the project), fits each into the robot's camera resolution as ``detect``
does (320x240 for Bruce, letterboxed) and scores the detections in the
frame's pixels against the labels:

- a detection *matches* a labelled cone when their intersection over union
  is at least 0.5 (each cone matched once, best detections first); the
  lenient rule (the detection's centre inside the cone's box) is printed
  beside it;
- cones smaller than 8 px tall at 320x240 and ``ignore`` boxes count
  neither way (a detection on one is not a false cone); yellow cones
  (``nontarget``) are not targets: a detection on one is a false cone;
- recall by the cone's height in the frame: small < 20 px, medium 20-60,
  large >= 60; precision over all detections; false cones per cone-free
  photo; the same for the robot-camera frames near the ground (``low_view``).

Rows:

- ``detector`` - the shipped weights (trained on these very photos: an
  in-sample figure, an upper bound);
- ``held-out sources`` (``--folds``, the default) - for each group of
  photos from one source (the biggest split in three), weights trained
  without it, scored on it: what to expect on photos from elsewhere;
- ``HSV baseline`` - a plain HSV threshold and the largest contour
  (``hsv_baseline`` below, ~20 lines), as the issue measured it.

All frames are of unknown geometry (``--geometry unknown``: these photos
come from many cameras, none with a known mount). Speed: frames per second
of the whole detector at 320x240 on one core (``cv2.setNumThreads(1)``),
over the photos themselves, the baseline beside it (the machine is shared:
compare the two, not the absolute figures).

    python benchmarks/vision_real.py [--data /work/shared/vision-real] [--no-folds] [--repeats N]

Goals (issue 17): recall >= 0.80 on medium and large cones, precision >=
0.95, false cones per cone-free photo <= 0.05; low_view recall >= 0.90 on
medium and large; >= 200 frames/s at 320x240 on one core.
"""

from __future__ import annotations

import os

# one core, honestly: numpy's BLAS would otherwise spread its products over every core (set before numpy loads)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.functional.vision.detector import ConeDetector  # noqa: E402
from robomagellan.functional.vision.training import LabelledFrame, cross_validate  # noqa: E402
from robomagellan.functional.vision.weights import DetectorWeights  # noqa: E402
from robomagellan.mission.labelled_photos import LabelledPhoto, read_labelled_photos  # noqa: E402
from robomagellan.robot.profile import load_robot  # noqa: E402

DATA = Path("/work/shared/vision-real")
MIN_SCORED = 8.0  # px tall at 320x240: smaller cones count neither way
SIZES = (("small", 0.0, 20.0), ("medium", 20.0, 60.0), ("large", 60.0, math.inf))
FOUND = 0.5  # the confidence from which a detection is reported (the vision module's found_confidence)
GOALS = {"recall medium": 0.80, "recall large": 0.80, "precision": 0.95, "false per empty": 0.05,
         "low_view medium": 0.90, "low_view large": 0.90, "fps": 200.0}

Box = tuple[float, float, float, float]


def hsv_baseline(frame: np.ndarray) -> list[tuple[Box, float]]:
    """The plain approach: an HSV threshold around orange, an opening, the largest contour's box."""
    hsv = cv2.cvtColor(frame, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, (0, 120, 100), (20, 255, 255)) | cv2.inRange(hsv, (170, 120, 100), (180, 255, 255))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return []
    largest = max(contours, key=cv2.contourArea)
    if cv2.contourArea(largest) < 20:
        return []
    x, y, w, h = cv2.boundingRect(largest)
    return [((x, y, x + w, y + h), 1.0)]


def detector_boxes(detector: ConeDetector, fov: float) -> Callable[[LabelledFrame], list[tuple[Box, float]]]:
    def run(f: LabelledFrame) -> list[tuple[Box, float]]:
        result = detector.detect(f.frame, fov, picture=f.picture)
        return [((d.box[0], d.box[1], d.box[0] + d.box[2], d.box[1] + d.box[3]), d.confidence)
                for d in result.detections if d.confidence >= FOUND]
    return run


# Scoring -----------------------------------------------------------------------------------------------

def iou(a: Box, b: Box) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def centre_inside(a: Box, b: Box) -> float:
    cx, cy = 0.5 * (a[0] + a[2]), 0.5 * (a[1] + a[3])
    return 1.0 if b[0] <= cx <= b[2] and b[1] <= cy <= b[3] else 0.0


MATCH_RULES = {"IoU>=0.5": (iou, 0.5), "centre in box": (centre_inside, 0.5)}


@dataclass
class Tally:
    found: Counter = field(default_factory=Counter)  # matched cones by size
    cones: Counter = field(default_factory=Counter)  # scored cones by size
    low_found: Counter = field(default_factory=Counter)
    low_cones: Counter = field(default_factory=Counter)
    detections: int = 0
    false: int = 0
    empty_photos: int = 0
    false_on_empty: int = 0

    def add(self, photo: LabelledPhoto, detections: Sequence[tuple[Box, float]], rule: str) -> None:
        match, threshold = MATCH_RULES[rule]
        f = photo.labelled
        scored = [b for b in f.cones if b[3] - b[1] >= MIN_SCORED]
        neutral = list(f.ignore) + [b for b in f.cones if b[3] - b[1] < MIN_SCORED]
        used: set[int] = set()
        for box, _ in sorted(detections, key=lambda d: -d[1]):
            self.detections += 1
            free = [(match(box, g), i) for i, g in enumerate(scored) if i not in used]
            best = max(free, default=(0.0, -1))
            if best[0] >= threshold:
                used.add(best[1])
            elif not any(match(box, g) >= threshold for g in neutral):
                self.false += 1
                if not f.cones:
                    self.false_on_empty += 1
        low = "low_view" in photo.tags
        for i, g in enumerate(scored):
            size = next(name for name, lo, hi in SIZES if lo <= g[3] - g[1] < hi)
            self.cones[size] += 1
            self.found[size] += i in used
            if low:
                self.low_cones[size] += 1
                self.low_found[size] += i in used
        if not f.cones:
            self.empty_photos += 1

    def recall(self, size: str, low: bool = False) -> float:
        cones, found = (self.low_cones, self.low_found) if low else (self.cones, self.found)
        return found[size] / cones[size] if cones[size] else math.nan

    def figures(self) -> dict[str, float]:
        matched = sum(self.found.values())
        return {
            "recall small": self.recall("small"), "recall medium": self.recall("medium"),
            "recall large": self.recall("large"), "recall all": matched / max(1, sum(self.cones.values())),
            "precision": (self.detections - self.false) / self.detections if self.detections else math.nan,
            "false per empty": self.false_on_empty / max(1, self.empty_photos),
            "low_view medium": self.recall("medium", True), "low_view large": self.recall("large", True),
        }


def tallies(photos: Sequence[LabelledPhoto], run: Callable[[LabelledFrame], list[tuple[Box, float]]],
            into: dict[str, Tally] | None = None) -> dict[str, Tally]:
    out = into if into is not None else {rule: Tally() for rule in MATCH_RULES}
    for photo in photos:
        detections = run(photo.labelled)
        for rule, tally in out.items():
            tally.add(photo, detections, rule)
    return out


# Printing ----------------------------------------------------------------------------------------------

COLUMNS = ("recall small", "recall medium", "recall large", "recall all", "precision", "false per empty",
           "low_view medium", "low_view large")
HEADS = ("small", "medium", "large", "all", "precision", "false/empty", "lv medium", "lv large")


def header() -> str:
    return f"{'':<34}" + "".join(f"{h:>12}" for h in HEADS)


def row(label: str, figures: dict[str, float]) -> str:
    return f"{label:<34}" + "".join(f"{figures[c]:>12.3f}" for c in COLUMNS)


def verdict(figures: dict[str, float], fps: float) -> str:
    met = []
    for name, goal in GOALS.items():
        value = fps if name == "fps" else figures[name]
        ok = value <= goal if name == "false per empty" else value >= goal
        met.append(f"{name} {'met' if ok else 'NOT met'} ({value:.3g} vs {goal:g})")
    return "; ".join(met)


def frames_per_second(run: Callable[[np.ndarray], object], frames: Sequence[np.ndarray], repeats: int) -> float:
    for f in frames[:8]:
        run(f)  # warm up
    start = time.perf_counter()
    for k in range(repeats):
        run(frames[k % len(frames)])
    return repeats / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(DATA), help="a folder with labels.json and images/ (default %(default)s)")
    parser.add_argument("--robot", default="bruce", help="whose camera resolution the photos are fitted to")
    parser.add_argument("--no-folds", action="store_true", help="skip the held-out-source rows (they retrain)")
    parser.add_argument("--repeats", type=int, default=1500, help="timed frames for the speed figures")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    camera = load_robot(args.robot).camera
    photos = read_labelled_photos(args.data, (camera.width, camera.height_px))
    fov = camera.hfov
    print(f"{len(photos)} photos of {args.data}, fitted into {camera.width}x{camera.height_px}; geometry unknown; "
          f"found = confidence >= {FOUND}")
    detector = ConeDetector(None)
    rows: dict[str, dict[str, Tally]] = {"detector (shipped weights, in-sample)": tallies(photos, detector_boxes(detector, fov))}
    if not args.no_folds:
        held = {rule: Tally() for rule in MATCH_RULES}
        by_frame = {id(p.labelled): p for p in photos}

        def evaluate(weights: DetectorWeights, frames: list[LabelledFrame]) -> None:
            tallies([by_frame[id(f)] for f in frames], detector_boxes(ConeDetector(None, weights=weights), fov), held)

        cross_validate([p.labelled for p in photos], lambda group: np.random.default_rng(0), evaluate,
                       progress=lambda text: print(f"  ... {text}", file=sys.stderr))
        rows["detector, held-out sources"] = held
    rows["HSV baseline"] = tallies(photos, lambda f: hsv_baseline(f.frame))
    for rule in MATCH_RULES:
        print(f"\nmatch: {rule}; recall by cone height at {camera.width}x{camera.height_px} (small < 20 px, "
              "medium 20-60, large >= 60)")
        print(header())
        for label, by_rule in rows.items():
            print(row(label, by_rule[rule].figures()))
    frames = [p.labelled.frame for p in photos]
    fps = frames_per_second(lambda f: detector.detect(f, fov), frames, args.repeats)
    base = frames_per_second(hsv_baseline, frames, args.repeats)
    print(f"\nspeed at {camera.width}x{camera.height_px}, one core (cv2.setNumThreads(1)), OpenCV {cv2.__version__}: "
          f"detector {fps:.0f} frames/s ({1000 / fps:.2f} ms), HSV baseline {base:.0f} frames/s ({base / fps:.1f}x "
          "faster)")
    key = "detector, held-out sources" if "detector, held-out sources" in rows else next(iter(rows))
    print(f"\ngoals ({key}, IoU>=0.5): {verdict(rows[key]['IoU>=0.5'].figures(), fps)}")


if __name__ == "__main__":
    main()
