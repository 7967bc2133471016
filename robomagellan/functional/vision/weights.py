"""The detector's learned parts in one file: the colour model and the box classifier.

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

DEFAULT_WEIGHTS = Path(__file__).resolve().parents[2] / "data" / "vision" / "cone_detector.npz"
#: bumped when the features or the file's layout change: an old file is refused, not misread
FORMAT = 1


class WeightsError(ValueError):
    """A weights file that cannot be used: missing, unreadable, or made for other features."""


@dataclass(frozen=True)
class DetectorWeights:
    colour: ColourModel
    classifier: ConeClassifier
    #: how the file was made (data, seed, validation figures): shown by ``detect --help``-level tools
    about: dict = field(default_factory=dict)

    def save(self, path: str | Path) -> None:
        c = self.classifier
        np.savez_compressed(
            path, format=np.array(FORMAT), colour=np.round(self.colour.table * 255.0).astype(np.uint8),
            mean=c.mean, scale=c.scale, hidden_weights=c.hidden_weights.astype(np.float32),
            hidden_bias=c.hidden_bias, output_weights=c.output_weights, output_bias=np.array(c.output_bias),
            about=np.array(json.dumps(self.about, sort_keys=True)))


def load_weights(path: str | Path) -> DetectorWeights:
    """Read a weights file; ``WeightsError`` says what is wrong with it."""
    try:
        with np.load(path, allow_pickle=False) as f:
            if "format" not in f or int(f["format"]) != FORMAT:
                raise WeightsError(f"{path}: not a cone detector weights file of format {FORMAT} "
                                   "(retrain it with 'python -m robomagellan train-detector')")
            classifier = ConeClassifier(f["mean"], f["scale"], f["hidden_weights"], f["hidden_bias"],
                                        f["output_weights"], float(f["output_bias"]))
            colour = ColourModel(f["colour"].astype(np.float32) / 255.0)
            about = json.loads(str(f["about"]))
    except WeightsError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise WeightsError(f"{path}: cannot read the cone detector's weights ({exc})") from None
    for array in (colour.table, classifier.mean, classifier.scale, classifier.hidden_weights, classifier.hidden_bias,
                  classifier.output_weights):
        array.setflags(write=False)  # shared by every detector that loads the file
    if classifier.inputs != SIZE:
        raise WeightsError(f"{path}: made for {classifier.inputs} features, this detector computes {SIZE} "
                           "(retrain it with 'python -m robomagellan train-detector')")
    return DetectorWeights(colour, classifier, about)


@functools.lru_cache(maxsize=1)
def default_weights() -> DetectorWeights:
    """The shipped weights (read once: they are immutable)."""
    return load_weights(DEFAULT_WEIGHTS)
