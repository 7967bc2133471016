"""``python -m robomagellan train-detector FOLDER``: learn the cone detector's weights from labelled photos.

Reads ``FOLDER/labels.json`` and its images (:mod:`.labelled_photos`),
fits each photo into the robot's camera resolution as ``detect`` does,
adds frames of the simulator's camera labelled by its truth
(:mod:`robomagellan.sim.labelled_frames`: the robot drives there too),
learns the colour model and the box classifier
(:mod:`robomagellan.functional.vision.training`) with a seeded generator -
the same photos and seed give the same file - and writes the weights
(``robomagellan/data/vision/cone_detector.npz`` by default: what the
robot loads). The photos stay where they are; only numbers derived from
them are written.

    python -m robomagellan train-detector /work/shared/vision-real
    python -m robomagellan train-detector my-frames --out my-camera.npz --robot my-robot.yaml

How well the weights do on photos they were not trained on is measured by
``benchmarks/vision_real.py`` (it holds out each source in turn).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from ..fileio import ConfigError
from ..functional.vision.training import fit_weights
from ..functional.vision.weights import DEFAULT_WEIGHTS

EXIT_OK, EXIT_BAD_INPUT = 0, 2
#: simulator frames learnt from by default: the robot drives in the simulator too
SIMULATED = 800


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="FOLDER", help="a folder with labels.json and images/ (see the module's doc)")
    p.add_argument("--out", default=str(DEFAULT_WEIGHTS), metavar="FILE.npz",
                   help="where to write the weights (default: the shipped file, %(default)s)")
    p.add_argument("--robot", default="bruce", metavar="NAME|PATH",
                   help="the robot whose camera resolution the photos are fitted to (default bruce)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same photos and seed, same weights)")
    p.add_argument("--base", metavar="FILE.npz", default=None,
                   help="keep this weights file's colour model and judge of the proposals, learn only the box "
                        "refiner and its judge (the shipped file is made so: see docs/vision-and-approach.md)")
    p.add_argument("--simulated", type=int, default=SIMULATED, metavar="N",
                   help="also learn from N frames of the simulator's camera on the shipped courses, labelled by "
                        "its truth (default %(default)s; 0: the photos alone)")


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(args: argparse.Namespace) -> int:
    from ..robot.profile import load_robot
    from .labelled_photos import read_labelled_photos

    cv2.setNumThreads(1)  # the same floats on every machine, whatever its cores
    try:
        camera = load_robot(args.robot).camera
        photos = read_labelled_photos(args.folder, (camera.width, camera.height_px))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out)
    if out.suffix != ".npz" or not out.parent.is_dir():
        print(f"{out}: the weights file must end in .npz, in a folder that exists", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not any(p.labelled.cones for p in photos):
        print(f"{args.folder}: no labelled cones: nothing to learn from", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.simulated < 0:
        print(f"--simulated must be 0 or more, got {args.simulated}", file=sys.stderr)
        return EXIT_BAD_INPUT
    base = None
    if args.base is not None:
        from ..functional.vision.weights import WeightsError, load_weights

        try:
            base = load_weights(args.base)
        except WeightsError as exc:
            print(exc, file=sys.stderr)
            return EXIT_BAD_INPUT
    started = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    frames = [p.labelled for p in photos]
    if args.simulated:
        from ..sim.labelled_frames import simulated_frames

        print(f"  {args.simulated} simulator frames", file=sys.stderr)
        frames += list(simulated_frames(args.simulated, rng))
    about = {"data": Path(args.folder).name, "photos": len(photos), "simulated": args.simulated,
             "seed": args.seed, "frame": [camera.width, camera.height_px]}
    if base is not None:
        about["base"] = {"file": Path(args.base).name, "sha256": _sha256(Path(args.base)), "about": base.about}
    weights = fit_weights(frames, rng, about=about, progress=lambda text: print(f"  {text}", file=sys.stderr),
                          base=base)
    try:
        weights.save(out)
    except OSError as exc:
        print(f"{out}: cannot write the weights: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB): {weights.about['cones']} cone boxes among "
          f"{weights.about['boxes']} from {len(photos)} photos, in {time.perf_counter() - started:.0f} s")
    return EXIT_OK
