"""Learning the detector's weights from labelled frames (pure: frames in, weights out, a seeded generator).

Four things are learned, in order:

1. **The colour model** (:func:`.colour.fit_colour_model`): cone pixels are
   the saturated, red-to-yellow pixels inside a trapezoid drawn in each
   labelled box (a cone's silhouette, away from the box's corners, which
   are background); background pixels are a sample of everything outside
   the boxes.
2. **The box classifier** (:func:`.classifier.fit_classifier`), the judge
   of the proposals: the detector's proposals on every frame, labelled by
   their overlap with the labelled cones (1 from ``POSITIVE`` intersection
   over union, 0 below ``NEGATIVE``, unused between), plus each labelled
   box and jittered copies of it, near and far (so it learns that a piece
   of a cone is not a cone), all also mirrored left-right.
3. **The box refiner** (:func:`.refiner.fit_box_refiner`): how far each
   edge of a box must move to reach the labelled cone it overlaps (by at
   least ``REFINE_FROM``), learned from the same boxes, mirrored too.
4. **The judge of refined boxes** (another classifier): the boxes of 2.
   and the refinements the detector makes on every frame - of the
   proposals its judge scores in the detector's ``REFINE_BAND`` - and
   boxes spanning two neighbouring cones (a refined piece of one cone of a
   row grows over the next: the judge must know that box is not a cone),
   labelled by overlap, graded: 1 from ``POSITIVE``, 0 below
   ``GRADED_FROM``, a share of the way between (of two boxes on one cone
   the better placed scores higher), and 0 for a box that holds most of
   two cones.

:func:`cross_validate` holds out one group of frames at a time (the
project groups its photos by where they came from) and says how the
weights learned without them do on them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .classifier import ConeClassifier, averaged, fit_classifier
from .colour import ColourMap, even_out, fit_colour_model
from .detector import REFINE_BAND, boxes_to_judge, refined_boxes, to_refine
from .features import SIZE, FrameMaps, box_features, mirrored, mostly_orange
from .proposals import ProposalConfig, ProposalMaker
from .refiner import BoxRefiner, fit_box_refiner, mirrored_moves, moves_to
from .weights import DetectorWeights

Box = tuple[float, float, float, float]
#: intersection over union with a labelled cone that makes a box a cone, and below which it is not one (a box in
#: between is not learnt from by the proposals' judge)
POSITIVE = 0.65
NEGATIVE = 0.5
#: the refined boxes' judge learns from boxes between GRADED_FROM and POSITIVE too, labelled a share of the way
GRADED_FROM = 0.45
#: jittered copies of each box spanning two neighbouring cones (negatives for the refined boxes' judge)
SPAN_JITTERS = 3
#: a box holding this share of each of two cones is not a cone (for the refined boxes' judge)
HELD = 0.7
#: boxes overlapping a labelled cone by at least this much teach the box refiner to move onto it
REFINE_FROM = 0.3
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
    """One frame's boxes, their features, and how the labels read them."""

    boxes: np.ndarray
    features: np.ndarray
    #: for the proposals' judge: 1 cone, 0 not, -1 not used
    labels: np.ndarray
    #: for the refined boxes' judge: 1 cone, 0 not, a share between for a box partly on one, -1 not used
    graded: np.ndarray
    #: the labelled cone each box overlaps most, by at least ``REFINE_FROM`` (N x 4; NaN where none does)
    targets: np.ndarray


def _best_overlap(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    return iou_matrix(boxes, np.array(f.cones)).max(axis=1) if f.cones and len(boxes) else np.zeros(len(boxes))


def _ignored(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    if not f.ignore or not len(boxes):
        return np.zeros(len(boxes), bool)
    return iou_matrix(boxes, np.array(f.ignore)).max(axis=1) >= NEGATIVE


def _labels(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    best = _best_overlap(f, boxes)
    labels = np.zeros(len(boxes), np.int8)
    labels[best >= NEGATIVE] = -1
    labels[best >= POSITIVE] = 1
    labels[_ignored(f, boxes) & (labels == 0)] = -1
    return labels


def holds_two_cones(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    """Boxes holding most of two labelled cones or more: not one cone, whatever their overlap with either (a
    box over two touching cones of one size overlaps each by about a half)."""
    if len(f.cones) < 2 or not len(boxes):
        return np.zeros(len(boxes), bool)
    b, c = np.asarray(boxes, np.float64), np.array(f.cones, np.float64)
    ix = np.clip(np.minimum(b[:, None, 2], c[None, :, 2]) - np.maximum(b[:, None, 0], c[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(b[:, None, 3], c[None, :, 3]) - np.maximum(b[:, None, 1], c[None, :, 1]), 0, None)
    held = ix * iy / ((c[:, 2] - c[:, 0]) * (c[:, 3] - c[:, 1]))[None, :]
    return (held >= HELD).sum(axis=1) >= 2


def _graded(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    graded = np.clip((_best_overlap(f, boxes) - GRADED_FROM) / (POSITIVE - GRADED_FROM), 0.0, 1.0)
    graded = graded.astype(np.float32)
    graded[holds_two_cones(f, boxes)] = 0.0
    graded[_ignored(f, boxes) & (graded == 0)] = -1
    return graded


def _targets(f: LabelledFrame, boxes: np.ndarray) -> np.ndarray:
    targets = np.full((len(boxes), 4), np.nan)
    if len(boxes) and f.cones:
        cones = np.array(f.cones, np.float64)
        overlap = iou_matrix(boxes, cones)
        near = overlap.max(axis=1) >= REFINE_FROM
        targets[near] = cones[overlap.argmax(axis=1)[near]]
    return targets


def _frame_boxes(f: LabelledFrame, boxes: np.ndarray, features: np.ndarray) -> FrameBoxes:
    return FrameBoxes(boxes, features, _labels(f, boxes), _graded(f, boxes), _targets(f, boxes))


def _maps(f: LabelledFrame, colour: ColourMap) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], FrameMaps]:
    """The maps the detector reads."""
    prob, lum, sat = colour.maps(f.frame, _picture(f))
    return (prob, lum, sat), FrameMaps.of(prob, lum, sat, _picture(f))


def proposal_boxes(f: LabelledFrame, colour: ColourMap, proposals: ProposalMaker) -> FrameBoxes:
    """The detector's proposals on a frame (those it judges), with features and labels."""
    (prob, lum, sat), maps = _maps(f, colour)
    made = proposals(prob, lum, sat)
    boxes, _, features = boxes_to_judge(maps, made.boxes, made.kinds)
    return _frame_boxes(f, boxes, features)


def refined_set(f: LabelledFrame, colour: ColourMap, proposals: FrameBoxes, judge: ConeClassifier,
                refiner: BoxRefiner, band: tuple[float, float] = REFINE_BAND) -> FrameBoxes:
    """The boxes the detector refines a frame's proposals into (those ``judge`` scores in ``band``, tall
    enough: :func:`.detector.to_refine`), with features and labels."""
    _, maps = _maps(f, colour)
    unsure = to_refine(proposals.boxes, judge(proposals.features), band) if len(proposals.boxes) else \
        np.zeros(0, np.intp)
    boxes, features = refined_boxes(maps, proposals.boxes[unsure], proposals.features[unsure], refiner)
    return _frame_boxes(f, boxes, features)


def _clipped_boxes(boxes: list, maps: FrameMaps, width: int, height: int) -> np.ndarray:
    array = np.array(boxes, np.int64).reshape(-1, 4)
    array[:, [0, 2]] = np.clip(array[:, [0, 2]], 0, width)
    array[:, [1, 3]] = np.clip(array[:, [1, 3]], 0, height)
    array = array[(array[:, 2] - array[:, 0] >= 2) & (array[:, 3] - array[:, 1] >= 4)].astype(np.int32)
    return array[mostly_orange(maps, array)]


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
    array = _clipped_boxes(boxes, maps, width, height)
    return _frame_boxes(f, array, box_features(maps, array))


def neighbours(cones: Sequence[Box]) -> list[tuple[int, int]]:
    """Pairs of labelled cones side by side: their rows overlap, and the gap between them is less than the
    wider one's width (cones in a row, a cone beside another: what one box may grow over)."""
    pairs = []
    for i, a in enumerate(cones):
        for j in range(i + 1, len(cones)):
            b = cones[j]
            rows = min(a[3], b[3]) - max(a[1], b[1])
            gap = max(a[0], b[0]) - min(a[2], b[2])
            if rows > 0.5 * min(a[3] - a[1], b[3] - b[1]) and gap < max(a[2] - a[0], b[2] - b[0]):
                pairs.append((i, j))
    return pairs


def spanning_boxes(f: LabelledFrame, colour: ColourMap, rng: np.random.Generator) -> FrameBoxes:
    """Boxes over two neighbouring labelled cones (and jittered copies): not a cone, whatever their colour
    says - the box a refined piece of one cone of a row grows into."""
    pairs = neighbours(f.cones)
    if not pairs:
        empty = np.zeros((0, 4), np.int32)
        return _frame_boxes(f, empty, np.zeros((0, SIZE), np.float32))
    _, maps = _maps(f, colour)
    height, width = f.frame.shape[:2]
    boxes = []
    for i, j in pairs:
        a, b = np.array(f.cones[i]), np.array(f.cones[j])
        span = np.concatenate([np.minimum(a[:2], b[:2]), np.maximum(a[2:], b[2:])])
        w, h = span[2] - span[0], span[3] - span[1]
        boxes.append(np.round(span))
        for _ in range(SPAN_JITTERS):
            boxes.append(np.round(span + rng.normal(0.0, 0.08, 4) * np.array([w, h, w, h])))
    array = _clipped_boxes(boxes, maps, width, height)
    return _frame_boxes(f, array, box_features(maps, array))


def fit_refiner(sets: Sequence[FrameBoxes], rng: np.random.Generator) -> BoxRefiner:
    """The box refiner learned from every box near a labelled cone (and the same boxes mirrored)."""
    features = np.concatenate([s.features for s in sets])
    boxes = np.concatenate([s.boxes for s in sets]).astype(np.float64)
    targets = np.concatenate([s.targets for s in sets])
    near = ~np.isnan(targets[:, 0])
    moves = moves_to(boxes[near], targets[near])
    return fit_box_refiner(np.concatenate([features[near], mirrored(features[near])]),
                           np.concatenate([moves, mirrored_moves(moves)]), rng)


def fit_judge(features: np.ndarray, labels: np.ndarray, rng: np.random.Generator) -> tuple[ConeClassifier, int, int]:
    """A judge learned from boxes labelled 1 (cone), 0 (not), between (partly) or -1 (not used): most boxes are
    plainly not cones, so a sample of them, up to ``NEGATIVES_PER_CONE`` per cone, teaches as much; mirrored
    too. Returns the judge, the boxes learnt from and the cones among them."""
    used = labels >= 0
    negatives = np.flatnonzero(labels == 0)
    limit = NEGATIVES_PER_CONE * int(np.count_nonzero(labels >= 1 if labels.dtype == np.int8 else labels > 0))
    if len(negatives) > limit:
        used[rng.choice(negatives, len(negatives) - limit, replace=False)] = False
    features, labels = features[used], labels[used].astype(np.float32)
    features = np.concatenate([features, mirrored(features)])
    labels = np.concatenate([labels, labels])
    return averaged([fit_classifier(features, labels, rng) for _ in range(JUDGES)]), len(labels), int(labels.sum())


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
    made = [proposal_boxes(f, colour, maker) for f in frames]
    jittered = [jittered_boxes(f, colour, rng) for f in frames]
    sets = made + jittered
    judge, boxes, cones = fit_judge(np.concatenate([s.features for s in sets]),
                                    np.concatenate([s.labels for s in sets]), rng)
    say(f"classifier on {boxes} boxes ({cones} cones), {JUDGES} judges averaged")
    refiner = fit_refiner(sets, rng)
    say("box refiner; refined proposals")
    refined = [refined_set(f, colour, m, judge, refiner) for f, m in zip(frames, made)]
    spans = [spanning_boxes(f, colour, rng) for f in frames]
    # the proposals too: a judge that has seen only boxes near cones calls a refined box on background a cone
    sets = made + jittered + refined + spans
    refined_judge, refined_boxes_used, refined_cones = fit_judge(
        np.concatenate([s.features for s in sets]), np.concatenate([s.graded for s in sets]), rng)
    say(f"refined boxes' judge on {refined_boxes_used} boxes ({sum(len(s.boxes) for s in refined)} refined, "
        f"{sum(len(s.boxes) for s in spans)} spanning two cones)")
    return DetectorWeights(colour_model, judge, refiner, refined_judge,
                           dict(about or {}, frames=len(frames), boxes=boxes, cones=cones,
                                refined_boxes=refined_boxes_used, refined_band=list(REFINE_BAND)))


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
