"""Learning the detector's weights from labelled frames (pure: frames in, weights out, a seeded generator).

Two things are learned, in order:

1. **The colour model** (:func:`.colour.fit_colour_model`): cone pixels are
   the saturated, red-to-yellow pixels inside a trapezoid drawn in each
   labelled box (a cone's silhouette, away from the box's corners, which
   are background); background pixels are a sample of everything outside
   the boxes.
2. **The box classifier** (:func:`.classifier.fit_classifier`): the
   detector's own proposals on every frame, labelled by their overlap with
   the labelled cones (at least ``POSITIVE`` intersection over union: a
   cone; below ``NEGATIVE``: not one; between: not used), plus each labelled
   box and jittered copies of it, near and far (so it learns that a piece of
   a cone is not a cone), all also mirrored left-right.

:func:`cross_validate` holds out one group of frames at a time (the
project groups its photos by where they came from) and says how the
weights learned without them do on them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .classifier import averaged, fit_classifier
from .colour import ColourMap, even_out, fit_colour_model
from .features import FrameMaps, box_features, mirrored, mostly_orange
from .proposals import ProposalConfig, ProposalMaker
from .weights import DetectorWeights

Box = tuple[float, float, float, float]
#: intersection over union with a labelled cone that makes a proposal a cone, and below which it is not one
POSITIVE = 0.65
NEGATIVE = 0.5
#: background pixels kept per frame (a sample: most of a frame is not cone)
BACKGROUND_SHARE = 0.35
#: jittered copies of each labelled box: half close to it, half far
JITTERS = 6
#: not-cone boxes learnt from, at most, per cone box
NEGATIVES_PER_CONE = 4
#: judges trained from different starts on the same boxes, their logits averaged into one network: one judge's
#: figures on frames unlike its training frames (the tests' renderer, another camera) moved by a few per cent
#: from seed to seed (synthetic recall within 10 m 0.954-0.989, blurred 0.900-0.978); the mean is steadier
JUDGES = 3


@dataclass(frozen=True)
class LabelledFrame:
    """A frame at the detector's working size with its labelled cones (half-open pixel boxes)."""

    frame: np.ndarray
    cones: tuple[Box, ...]
    #: boxes that count as neither cone nor not-cone
    ignore: tuple[Box, ...] = ()
    #: cones that are not targets (yellow ones): what the detector must not report
    others: tuple[Box, ...] = ()
    #: the part of the frame holding the picture (x0, y0, x1, y1); None: the whole frame
    picture: tuple[int, int, int, int] | None = None
    #: where the frame came from (frames of one group are held out together)
    group: str = ""


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of every box of ``a`` (N x 4) with every box of ``b`` (M x 4)."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    ix = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = ix * iy
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)


def _picture(f: LabelledFrame) -> tuple[int, int, int, int]:
    h, w = f.frame.shape[:2]
    return f.picture or (0, 0, w, h)


def _silhouette(shape: tuple[int, int], box: Box) -> np.ndarray:
    """A trapezoid inside a cone's box: pixels that are the cone, not the background at its corners."""
    x0, y0, x1, y1 = box
    cx, w, h = 0.5 * (x0 + x1), x1 - x0, y1 - y0
    corners = [(cx - 0.1 * w, y0 + 0.1 * h), (cx + 0.1 * w, y0 + 0.1 * h), (cx + 0.4 * w, y1 - 0.08 * h),
               (cx - 0.4 * w, y1 - 0.08 * h)]
    mask = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(mask, np.round(np.array(corners)).astype(np.int32), 1)
    return mask.astype(bool)


def colour_samples(f: LabelledFrame, rng: np.random.Generator, min_height: float = 8.0):
    """(cone pixels, background pixels) of one frame, OpenCV 8-bit Lab, N x 3 each."""
    shape = f.frame.shape[:2]
    lab = cv2.cvtColor(even_out(f.frame, _picture(f)), cv2.COLOR_RGB2LAB).reshape(-1, 3)
    cone = np.zeros(shape, bool)
    for box in f.cones:
        if box[3] - box[1] >= min_height:
            cone |= _silhouette(shape, box)
    outside = np.zeros(shape, bool)
    x0, y0, x1, y1 = _picture(f)
    outside[y0:y1, x0:x1] = True
    for bx0, by0, bx1, by1 in f.cones + f.ignore + f.others:
        outside[max(0, int(by0) - 2):int(by1) + 3, max(0, int(bx0) - 2):int(bx1) + 3] = False
    pixels = lab[cone.ravel()]
    a = pixels[:, 1].astype(np.int16) - 128
    b = pixels[:, 2].astype(np.int16) - 128
    hue = np.degrees(np.arctan2(b, a))
    chromatic = (np.hypot(a, b) > 20) & (hue > -20) & (hue < 85)  # orange and red, not the white collars
    background = lab[outside.ravel()]
    return pixels[chromatic], background[rng.random(len(background)) < BACKGROUND_SHARE]


def fit_colour(frames: Sequence[LabelledFrame], rng: np.random.Generator):
    samples = [colour_samples(f, rng) for f in frames]
    return fit_colour_model(np.concatenate([s[0] for s in samples]), np.concatenate([s[1] for s in samples]))


@dataclass
class FrameBoxes:
    """One frame's proposals, their features, and how the labels read them."""

    boxes: np.ndarray
    features: np.ndarray
    #: 1 cone, 0 not, -1 not used
    labels: np.ndarray


def _labels(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    labels = np.zeros(len(boxes), np.int8)
    if len(boxes) == 0:
        return labels
    if f.cones:
        best = iou_matrix(boxes, np.array(f.cones)).max(axis=1)
        labels[best >= NEGATIVE] = -1
        labels[best >= POSITIVE] = 1
    if f.ignore:
        labels[(iou_matrix(boxes, np.array(f.ignore)).max(axis=1) >= NEGATIVE) & (labels == 0)] = -1
    return labels


def _maps(f: LabelledFrame, colour: ColourMap) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], FrameMaps]:
    """The maps the detector reads."""
    prob, lum, sat = colour.maps(f.frame, _picture(f))
    return (prob, lum, sat), FrameMaps.of(prob, lum, sat, _picture(f))


def proposal_boxes(f: LabelledFrame, colour: ColourMap, proposals: ProposalMaker) -> FrameBoxes:
    """The detector's proposals on a frame, with features and labels."""
    (prob, lum, sat), maps = _maps(f, colour)
    boxes = proposals(prob, lum, sat).boxes
    boxes = boxes[mostly_orange(maps, boxes)]
    return FrameBoxes(boxes, box_features(maps, boxes), _labels(f, boxes))


def jittered_boxes(f: LabelledFrame, colour: ColourMap, rng: np.random.Generator) -> FrameBoxes:
    """Each labelled cone's box and jittered copies of it, with features and labels."""
    _, maps = _maps(f, colour)
    height, width = f.frame.shape[:2]
    boxes = []
    for box in f.cones:
        w, h = box[2] - box[0], box[3] - box[1]
        if h < 6:
            continue
        boxes.append(np.round(box))
        for k in range(JITTERS):
            spread = 0.12 if k < JITTERS // 2 else 0.35
            boxes.append(np.round(np.array(box) + rng.normal(0.0, spread, 4) * np.array([w, h, w, h])))
    array = np.array(boxes, np.int64).reshape(-1, 4)
    array[:, [0, 2]] = np.clip(array[:, [0, 2]], 0, width)
    array[:, [1, 3]] = np.clip(array[:, [1, 3]], 0, height)
    array = array[(array[:, 2] - array[:, 0] >= 2) & (array[:, 3] - array[:, 1] >= 4)].astype(np.int32)
    array = array[mostly_orange(maps, array)]
    return FrameBoxes(array, box_features(maps, array), _labels(f, array))


def fit_weights(frames: Sequence[LabelledFrame], rng: np.random.Generator,
                proposals: ProposalConfig | None = None, about: dict | None = None,
                progress: Callable[[str], None] | None = None) -> DetectorWeights:
    """The detector's weights learned from ``frames``."""
    say = progress or (lambda _: None)
    say(f"colour model from {len(frames)} frames")
    colour_model = fit_colour(frames, rng)
    colour = ColourMap(colour_model)
    maker = ProposalMaker(proposals)
    say("proposals and their features")
    sets = [proposal_boxes(f, colour, maker) for f in frames] + [jittered_boxes(f, colour, rng) for f in frames]
    features = np.concatenate([s.features for s in sets])
    labels = np.concatenate([s.labels for s in sets])
    used = labels >= 0
    # most proposals are plainly not cones: a sample of them, up to NEGATIVES_PER_CONE per cone, teaches as much
    negatives = np.flatnonzero(labels == 0)
    limit = NEGATIVES_PER_CONE * int(np.count_nonzero(labels == 1))
    if len(negatives) > limit:
        used[rng.choice(negatives, len(negatives) - limit, replace=False)] = False
    features, labels = features[used], labels[used].astype(np.float32)
    features = np.concatenate([features, mirrored(features)])
    labels = np.concatenate([labels, labels])
    say(f"classifier on {len(labels)} boxes ({int(labels.sum())} cones), {JUDGES} judges averaged")
    classifier = averaged([fit_classifier(features, labels, rng) for _ in range(JUDGES)])
    return DetectorWeights(colour_model, classifier, dict(about or {}, frames=len(frames),
                                                          boxes=int(len(labels)), cones=int(labels.sum())))


def cross_validate(frames: Sequence[LabelledFrame], rng_for: Callable[[str], np.random.Generator],
                   evaluate: Callable[[DetectorWeights, list[LabelledFrame]], None],
                   progress: Callable[[str], None] | None = None) -> None:
    """For each group of frames: fit on the others (``rng_for(group)``), then ``evaluate`` on it."""
    groups = sorted({f.group for f in frames})
    for group in groups:
        held = [f for f in frames if f.group == group]
        if progress:
            progress(f"holding out {group} ({len(held)} frames)")
        weights = fit_weights([f for f in frames if f.group != group], rng_for(group))
        evaluate(weights, held)
