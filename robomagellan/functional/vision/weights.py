"""The detector's learned parts in one file: the colour model, the box classifier, the box refiner and its judge.

``robomagellan/data/vision/cone_detector.npz`` is what the robot loads; it
is made by ``python -m robomagellan train-detector`` from labelled photos
(the project's from ``/work/shared/vision-real``: the weights come from the
photos, the photos themselves are not in the project). A team can train its
own from its own camera's frames and load it with ``--model``.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .classifier import ConeClassifier
from .colour import ColourModel
from .features import SIZE
from .refiner import BoxRefiner

DEFAULT_WEIGHTS = Path(__file__).resolve().parents[2] / "data" / "vision" / "cone_detector.npz"
#: bumped when the features or the file's layout change: an old file is refused, not misread
FORMAT = 1
#: the box refiner's arrays in the file (a file without them has no refiner: its proposals are judged as made)
REFINER_KEYS = ("refiner_mean", "refiner_scale", "refiner_hidden_weights", "refiner_hidden_bias",
                "refiner_output_weights", "refiner_output_bias")
#: the judge of refined boxes (a file with a refiner but without it judges them with the proposals' judge)
REFINED_JUDGE_KEYS = ("refined_mean", "refined_scale", "refined_hidden_weights", "refined_hidden_bias",
                      "refined_output_weights", "refined_output_bias")


class WeightsError(ValueError):
    """A weights file that cannot be used: missing, unreadable, or made for other features."""


@dataclass(frozen=True)
class DetectorWeights:
    colour: ColourModel
    classifier: ConeClassifier
    #: moves candidates' edges onto the cone's (None: candidates are judged as proposed; a file without one)
    refiner: BoxRefiner | None = None
    #: judges the refined boxes (None: ``classifier`` does). A judge of its own, because the boxes it sees are
    #: not the proposals: near misses moved onto cones, and boxes grown over two cones side by side
    refined_judge: ConeClassifier | None = None
    #: how the file was made (data, seed, validation figures): shown by ``detect --help``-level tools
    about: dict = field(default_factory=dict)

    @property
    def judge_of_refined(self) -> ConeClassifier:
        return self.refined_judge or self.classifier

    def save(self, path: str | Path) -> None:
        c, r, j = self.classifier, self.refiner, self.refined_judge
        refiner = {} if r is None else dict(zip(REFINER_KEYS, r.arrays()))
        judge = {} if j is None else dict(zip(REFINED_JUDGE_KEYS, _classifier_arrays(j)))
        np.savez_compressed(
            path, format=np.array(FORMAT), colour=np.round(self.colour.table * 255.0).astype(np.uint8),
            **dict(zip(("mean", "scale", "hidden_weights", "hidden_bias", "output_weights", "output_bias"),
                       _classifier_arrays(c))),
            about=np.array(json.dumps(self.about, sort_keys=True)), **refiner, **judge)


def _classifier_arrays(c: ConeClassifier) -> tuple[np.ndarray, ...]:
    return (c.mean, c.scale, c.hidden_weights.astype(np.float32), c.hidden_bias, c.output_weights,
            np.array(c.output_bias))


def _classifier(f, keys: tuple[str, ...]) -> ConeClassifier:
    mean, scale, hidden_weights, hidden_bias, output_weights, output_bias = (f[k] for k in keys)
    return ConeClassifier(mean, scale, hidden_weights, hidden_bias, output_weights, float(output_bias))


def load_weights(path: str | Path) -> DetectorWeights:
    """Read a weights file; ``WeightsError`` says what is wrong with it."""
    try:
        with np.load(path, allow_pickle=False) as f:
            if "format" not in f or int(f["format"]) != FORMAT:
                raise WeightsError(f"{path}: not a cone detector weights file of format {FORMAT} "
                                   "(retrain it with 'python -m robomagellan train-detector')")
            classifier = _classifier(f, ("mean", "scale", "hidden_weights", "hidden_bias", "output_weights",
                                         "output_bias"))
            judge = _classifier(f, REFINED_JUDGE_KEYS) if REFINED_JUDGE_KEYS[0] in f else None
            colour = ColourModel(f["colour"].astype(np.float32) / 255.0)
            refiner = BoxRefiner(*(f[k] for k in REFINER_KEYS)) if REFINER_KEYS[0] in f else None
            about = json.loads(str(f["about"]))
    except WeightsError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise WeightsError(f"{path}: cannot read the cone detector's weights ({exc})") from None
    for array in (colour.table, classifier.mean, classifier.scale, classifier.hidden_weights, classifier.hidden_bias,
                  classifier.output_weights, *(() if refiner is None else refiner.arrays()),
                  *(() if judge is None else (judge.mean, judge.scale, judge.hidden_weights, judge.hidden_bias,
                                              judge.output_weights))):
        array.setflags(write=False)  # shared by every detector that loads the file
    for part in (classifier, refiner, judge):
        if part is not None and part.inputs != SIZE:
            raise WeightsError(f"{path}: made for {part.inputs} features, this detector computes {SIZE} "
                               "(retrain it with 'python -m robomagellan train-detector')")
    return DetectorWeights(colour, classifier, refiner, judge, about)


@functools.lru_cache(maxsize=1)
def default_weights() -> DetectorWeights:
    """The shipped weights (read once: they are immutable)."""
    return load_weights(DEFAULT_WEIGHTS)
