"""``python -m robomagellan train-detector FOLDER``: learn the cone detector's weights from labelled photos.

Reads ``FOLDER/labels.json`` and its images (:mod:`.labelled_photos`),
fits each photo into the robot's camera resolution as ``detect`` does,
adds frames of the simulator's camera labelled by its truth
(:mod:`robomagellan.sim.labelled_frames`: the robot drives there too;
a pinned set - a fixed list of courses, each frame planned from the seed),
learns the colour model and the judges
(:mod:`robomagellan.functional.vision.training`) with a seeded generator -
the same photos, seed and code give the same file - and writes the weights
(``robomagellan/data/vision/cone_detector.npz`` by default: what the
robot loads). The photos stay where they are; only numbers derived from
them are written. The file records how it was made (seed, robot, the
photos' and the simulated frames' digests), and
``--check`` remakes it that way and compares, part by part:

    python -m robomagellan train-detector /work/shared/vision-real
    python -m robomagellan train-detector /work/shared/vision-real --check
    python -m robomagellan train-detector my-frames --out my-camera.npz --robot my-robot.yaml

How well the weights do on photos they were not trained on is measured by
``benchmarks/vision_real.py`` (it holds out each source in turn).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..fileio import ConfigError
from ..functional.vision.training import fit_weights
from ..functional.vision.weights import DEFAULT_WEIGHTS, DetectorWeights

EXIT_OK, EXIT_NOT_REPRODUCED, EXIT_BAD_INPUT = 0, 1, 2
#: simulator frames learnt from by default: the robot drives in the simulator too
SIMULATED = 800
#: numpy's BLAS threads while training: OpenBLAS splits a product over its threads, and the sums come out
#: otherwise - the shipped judge retrained on one thread differs from the file by up to 0.1 in a weight, which
#: moves detections. The shipped file was made on two (this machine's cores, OpenBLAS's default): pinned there,
#: a machine with other cores remakes it bit for bit (one with another BLAS or CPU kernel may still differ)
BLAS_THREADS = 2


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="FOLDER", help="a folder with labels.json and images/ (see the module's doc)")
    p.add_argument("--out", default=str(DEFAULT_WEIGHTS), metavar="FILE.npz",
                   help="where to write the weights (default: the shipped file, %(default)s)")
    p.add_argument("--robot", default="bruce", metavar="NAME|PATH",
                   help="the robot whose camera resolution the photos are fitted to (default bruce)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same photos and seed, same weights)")
    p.add_argument("--simulated", type=int, default=SIMULATED, metavar="N",
                   help="also learn from N frames of the simulator's camera on the training courses, labelled by "
                        "its truth (default %(default)s; 0: the photos alone)")
    p.add_argument("--check", nargs="?", const=str(DEFAULT_WEIGHTS), default=None, metavar="FILE.npz",
                   help="write nothing: retrain FILE (default the shipped file) as it says it was made - its seed, "
                        "robot and simulated frames - from FOLDER, and say whether the result is the same bit for "
                        "bit (exit 0) or not, and why (exit 1)")


@dataclass
class Recipe:
    """How a weights file is made: what its ``about`` records, and what ``--check`` remakes it from."""

    robot: str
    seed: int
    simulated: int

    @classmethod
    def of(cls, args: argparse.Namespace, checked: DetectorWeights | None) -> "Recipe":
        if checked is None:
            return cls(args.robot, args.seed, args.simulated)
        about = checked.about
        return cls(about.get("robot", "bruce"), int(about.get("seed", 0)), int(about.get("simulated", 0)))


def _differences(made: DetectorWeights, shipped: DetectorWeights) -> list[str]:
    """The parts of ``made`` that differ from ``shipped``, with how much (empty: the same bit for bit)."""
    def arrays(w: DetectorWeights) -> dict[str, list[np.ndarray]]:
        c = w.classifier
        return {"colour model": [np.round(w.colour.table * 255.0)],
                "judge": [c.mean, c.scale, c.hidden_weights, c.hidden_bias, c.output_weights,
                          np.array(c.output_bias)]}

    ours, theirs = arrays(made), arrays(shipped)
    out = []
    for name in sorted(set(ours) | set(theirs)):
        if name not in ours or name not in theirs:
            out.append(f"{name}: in {'the check' if name in ours else 'the file'} only")
            continue
        a, b = ours[name], theirs[name]
        if any(x.shape != y.shape for x, y in zip(a, b)):
            out.append(f"{name}: other shapes")
            continue
        worst = max(float(np.max(np.abs(x.astype(np.float64) - y.astype(np.float64)), initial=0.0))
                    for x, y in zip(a, b))
        if worst > 0.0:
            out.append(f"{name}: differs by up to {worst:.3g}")
    return out


def main(args: argparse.Namespace) -> int:
    # numpy's BLAS on BLAS_THREADS threads whatever the machine's cores: numpy is loaded by now, so its threads
    # are limited where they are (threadpoolctl), not through OPENBLAS_NUM_THREADS
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
        return _train(args)


def _train(args: argparse.Namespace) -> int:
    from ..functional.vision.weights import WeightsError, load_weights
    from ..robot.profile import load_robot
    from ..sim.labelled_frames import description, frames_digest, simulated_frames
    from .labelled_photos import read_labelled_photos

    cv2.setNumThreads(1)  # the same floats on every machine, whatever its cores
    checked = None
    if args.check is not None:
        try:
            checked = load_weights(args.check)
        except WeightsError as exc:
            print(exc, file=sys.stderr)
            return EXIT_BAD_INPUT
    recipe = Recipe.of(args, checked)
    try:
        camera = load_robot(recipe.robot).camera
        photos = read_labelled_photos(args.folder, (camera.width, camera.height_px))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out)
    if checked is None and (out.suffix != ".npz" or not out.parent.is_dir()):
        print(f"{out}: the weights file must end in .npz, in a folder that exists", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not any(p.labelled.cones for p in photos):
        print(f"{args.folder}: no labelled cones: nothing to learn from", file=sys.stderr)
        return EXIT_BAD_INPUT
    if recipe.simulated < 0:
        print(f"--simulated must be 0 or more, got {recipe.simulated}", file=sys.stderr)
        return EXIT_BAD_INPUT
    started = time.perf_counter()
    frames = [p.labelled for p in photos]
    about = {"data": Path(args.folder).name, "photos": len(photos), "photos_sha256": frames_digest(frames),
             "simulated": recipe.simulated, "seed": recipe.seed, "robot": recipe.robot,
             "frame": [camera.width, camera.height_px]}
    if checked is not None and checked.about.get("photos_sha256", about["photos_sha256"]) != about["photos_sha256"]:
        print(f"not reproduced: the photos of {args.folder} ({len(photos)}, fitted to "
              f"{camera.width}x{camera.height_px}) are not those {args.check} was made from "
              f"({checked.about.get('photos')})")
        return EXIT_NOT_REPRODUCED
    if recipe.simulated:
        print(f"  {recipe.simulated} simulator frames", file=sys.stderr)
        simulated = simulated_frames(recipe.simulated, recipe.seed)
        about["simulated_frames"] = description(simulated, recipe.seed)
        if checked is not None:
            reason = _simulated_changed(checked.about.get("simulated_frames"), about["simulated_frames"])
            if reason:
                print(f"not reproduced: {reason}: {args.check} cannot be remade from today's code; retrain it, "
                      "re-validate it (benchmarks/vision.py, benchmarks/vision_real.py) and ship the new file")
                return EXIT_NOT_REPRODUCED
        frames += simulated
    weights = fit_weights(frames, np.random.default_rng(recipe.seed), about=about,
                          progress=lambda text: print(f"  {text}", file=sys.stderr))
    if checked is not None:
        differences = _differences(weights, checked)
        if differences:
            print(f"not reproduced: the weights retrained from {args.folder} differ from {args.check}: "
                  + "; ".join(differences))
            return EXIT_NOT_REPRODUCED
        print(f"reproduced: {args.check} retrained from {args.folder} (seed {recipe.seed}, {recipe.simulated} "
              f"simulated frames) is the same bit for bit, in {time.perf_counter() - started:.0f} s")
        return EXIT_OK
    try:
        weights.save(out)
    except OSError as exc:
        print(f"{out}: cannot write the weights: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB): {weights.about['cones']} cone boxes among "
          f"{weights.about['boxes']} from {len(photos)} photos, in {time.perf_counter() - started:.0f} s")
    return EXIT_OK


def _simulated_changed(recorded: dict | None, now: dict) -> str:
    """Why the simulated frames made today are not those a file learnt from ('' when they are)."""
    if recorded is None:
        return "the file does not record which simulated frames it learnt from (made before they were pinned)"
    if recorded.get("version") != now["version"]:
        return f"it learnt from version {recorded.get('version')} of the simulated frames, today's are {now['version']}"
    if recorded.get("sha256") == now["sha256"]:
        return ""
    changed = sum(a != b for a, b in zip(recorded.get("sample", []), now["sample"]))
    return (f"the simulator's camera or a training course now draws other training frames than the file learnt "
            f"from ({changed} of {len(now['sample'])} sampled frames differ)")
