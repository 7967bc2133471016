"""Orange traffic-cone detection in one camera frame (pure: no I/O, no state but buffers).

The pipeline, in the order it runs:

1. **Colour** (:mod:`.colour`): the frame's light evened out (exposure, and
   white balance from its nearly grey pixels), then each pixel's probability of
   being cone orange, from a colour model fit on real photographs in CIELAB
   and looked up per pixel in a table.
2. **Proposals** (:mod:`.proposals`): candidate boxes from that map cut at
   a few levels - blobs, pieces stacked over white collars, and the cones
   found from each peak of a blob (cones in a row, a cone merged with orange
   behind it).
3. **Classifier** (:mod:`.features`, :mod:`.classifier`): a small network
   judges each box from its silhouette, its colours and what lies around it
   (a piece of a cone, a patch of an orange wall and a whole cone look
   different there), trained on labelled photos.
4. **Refinement** (:mod:`.refiner`): the boxes the judge is unsure of
   (``REFINE_BAND``: most are pieces of a cone, the tip or the dark base
   cut off) moved, twice, by a small learned network towards the cone their
   features point to; the moved boxes are judged by a judge of their own,
   trained on the same band's refinements. Boxes judged sure either way are
   left as they are, and so are the unsure pieces of a box judged sure: that
   keeps the cost, and the noise of moving a whole cone's box, off the
   frames that do not need it. A moved box that has left its proposal
   (``MIN_OVERLAP_WITH_PROPOSAL``) is dropped.
5. **Geometry** (:mod:`.geometry`), when the camera's mount is known: the
   box's distance from its base row and from its height, and whether they
   agree - a cone on a sign or a cone-shaped patch high on a wall is the
   wrong size for where it stands. Without a mount (frames from another
   camera) the geometry is *unknown*: no distance, no ground test.
6. **One box per cone**: boxes mostly inside a better one, or overlapping
   it, are dropped (a refined box over a piece replaces the piece).

The confidence is the classifier's probability times the ground test's
score. ``detect`` returns every cone above ``min_confidence``, best first,
and an optional trace that says what happened to each candidate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...robot.profile import CAMERA_MAX_SIDE, CAMERA_MIN_SIDE
from .camera import CameraMount, PinholeCamera
from .colour import ColourMap
from .features import SIZE, FrameMaps, box_features, mostly_orange, on_picture_edge
from .geometry import ConeModel, GroundTest, place
from .proposals import ProposalConfig, ProposalMaker
from .refiner import MAX_MOVE, BoxRefiner
from .weights import DetectorWeights, default_weights

#: rounds of refinement: a box refined once is refined again (a piece of a cone moves part of the way at a time)
REFINE_ROUNDS = 2
#: the proposals refined: those the judge is unsure of. Above the band a box is a cone already boxed whole - its
#: refiner's move is noise (a whole simulated cone's tip moved off it); below it, background - a box moved over
#: it is one more false cone to reject. Near misses (a piece of a cone) score in between. The refined boxes'
#: judge is trained on the refinements of this same band.
REFINE_BAND = (0.05, 0.8)
#: proposals with fewer rows than this are not refined: the features' 6 x 8 grid reads cells under a pixel
#: there, and the moves it gives are noise (tiny refined boxes were the refiner's false cones on cone-free photos)
MIN_REFINED_HEIGHT = 8
#: a refined box overlaps the proposal it came from by at least this much (intersection over union): what
#: one round's largest move (``MAX_MOVE`` on every edge) leaves. Two rounds can grow a box four times each
#: way, and a box that far from its proposal is a new one that the proposal's features never described - in
#: the simulator, a person's leg grown over the shirt above and the fence behind, judged a cone (0.19 of its
#: proposal); on the photos no refined box reported, right or wrong, was below 0.3
MIN_OVERLAP_WITH_PROPOSAL = (1.0 / (1.0 + 2.0 * MAX_MOVE)) ** 2
#: a box this much inside another (a share of its own area) is a piece of it
PIECE = 0.7


class FrameError(ValueError):
    """A frame the detector cannot read: wrong shape, type or field of view."""


@dataclass(frozen=True)
class ConeDetectorConfig:
    """Thresholds of the pipeline; the defaults suit an orange cone outdoors."""

    proposals: ProposalConfig = field(default_factory=ProposalConfig)
    #: candidates below this confidence are dropped
    min_confidence: float = 0.2
    #: one box per cone: a box overlapping a better one by this intersection over union, or lying inside
    #: it by this share of its own area, is the same cone
    overlap: float = 0.5
    containment: float = PIECE
    #: how much more sure of a refined box than of the boxes it overlaps the judge must be for it to be kept:
    #: on a whole simulated cone a refined box that scored a little higher read its distance worse (the
    #: distance error's 95th percentile 0.125 -> 0.205 at 0, 0.148 from 0.15)
    refined_margin: float = 0.15
    #: the proposals' scores that are refined (the weights' refined judge is trained on this band)
    refine_band: tuple[float, float] = REFINE_BAND
    #: a refined box is this much less sure than the lower of its two judges says: on photos from sources the
    #: judges had not learnt from, the refined boxes judged 0.5-0.6 were as often not a cone as a cone (21 of
    #: 46); a reported refined box is one judged 0.6 or more (held-out precision then main's, two seeds)
    refined_discount: float = 0.2
    #: geometry (with a mount): the target's size, the ground test's tolerances, the farthest believed (m)
    cone: ConeModel = field(default_factory=ConeModel)
    ground: GroundTest = field(default_factory=GroundTest)
    max_distance: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_confidence < 1.0:
            raise ValueError(f"min_confidence must be in [0, 1), got {self.min_confidence!r}")
        if not (0.0 < self.overlap <= 1.0 and 0.0 < self.containment <= 1.0):
            raise ValueError("overlap and containment are shares in (0, 1]")
        if not 0.0 <= self.refined_margin < 1.0:
            raise ValueError(f"refined_margin must be in [0, 1), got {self.refined_margin!r}")
        if not 0.0 <= self.refined_discount < 1.0:
            raise ValueError(f"refined_discount must be in [0, 1), got {self.refined_discount!r}")
        low, high = self.refine_band
        if not 0.0 <= low <= high <= 1.0:
            raise ValueError(f"refine_band must be two scores 0 <= low <= high <= 1, got {self.refine_band!r}")


@dataclass(frozen=True, slots=True)
class Detection:
    """One cone seen in a frame, in the body frame of the camera."""

    #: radians, positive to the left of the optical axis
    bearing: float
    #: metres along the ground from the camera to the cone's axis; None when the geometry is unknown
    distance: float | None
    #: 1-sigma of ``distance`` (m) from the edge and pitch errors; None when the geometry is unknown
    distance_sigma: float | None
    confidence: float
    #: the cone's box in pixels: x, y, width, height
    box: tuple[int, int, int, int]
    #: the box touches an edge of the picture (part of the cone is outside)
    truncated: bool


@dataclass(slots=True)
class CandidateTrace:
    """What happened to one candidate box (for viewing and tuning)."""

    box: tuple[int, int, int, int]
    kind: str
    #: the classifier's probability, the ground test's score (1 without geometry), their product
    score: float
    ground: float
    confidence: float
    verdict: str
    distance: float | None = None


@dataclass(slots=True)
class DetectionTrace:
    #: the cone-colour probability map (0..255, a copy)
    colour: np.ndarray
    candidates: list[CandidateTrace]


@dataclass(frozen=True, slots=True)
class DetectionResult:
    #: cones found, best first
    detections: tuple[Detection, ...]
    #: the frame's geometry: "robot" (a mount was given) or "unknown"
    geometry: str = "robot"
    #: boxes the classifier was sure of but rejected for where they stand: signs on poles - or, frame
    #: after frame, a camera whose height or pitch is not what it is said to be
    misplaced: int = 0
    trace: DetectionTrace | None = None

    @property
    def best(self) -> Detection | None:
        return self.detections[0] if self.detections else None


_MIN_FRAME, _MAX_FRAME = CAMERA_MIN_SIDE, CAMERA_MAX_SIDE  # one limit for the robot's camera and the detector
#: the classifier is "sure" of a box from here (for the misplaced count), and the ground test "fails" below
_SURE = 0.8
_FAILS = 0.2
#: a whole cone's box that makes a piece of it inside redundant must itself be this sure (the vision module
#: reports from 0.5)
_REPORTED = 0.5


class ConeDetector:
    """Finds orange cones in RGB frames. Not thread-safe: it reuses its buffers.

    ``mount`` says where the camera is (height, pitch): ``None`` for frames
    of unknown geometry (no distance, no ground test). The frame's size and
    field of view come with each call, so one detector serves any resolution.
    """

    def __init__(self, mount: CameraMount | None = CameraMount(), config: ConeDetectorConfig | None = None,
                 weights: DetectorWeights | None = None) -> None:
        self.mount = mount
        self.config = config or ConeDetectorConfig()
        self.weights = weights or default_weights()
        self._colour = ColourMap(self.weights.colour)
        self._proposals = ProposalMaker(self.config.proposals)
        self._maps = FrameMaps()
        self._camera: PinholeCamera | None = None

    @property
    def geometry(self) -> str:
        """"robot" when the camera's mount is known, else "unknown"."""
        return "unknown" if self.mount is None else "robot"

    def camera_for(self, width: int, height: int, horizontal_fov: float) -> PinholeCamera:
        """The pinhole model of a frame (a level camera at the mount's height when the geometry is unknown)."""
        cam = self._camera
        if cam is None or (cam.width, cam.height, cam.horizontal_fov) != (width, height, horizontal_fov):
            cam = self._camera = PinholeCamera(width, height, horizontal_fov, self.mount or CameraMount())
        return cam

    def detect(self, frame: np.ndarray, horizontal_fov: float, *, trace: bool = False,
               picture: tuple[int, int, int, int] | None = None) -> DetectionResult:
        """Cones in ``frame`` (H x W x 3 uint8 RGB), best first.

        ``picture`` is the part of the frame that holds the image, when the
        rest is padding (a letterboxed photo): boxes touching its edges are
        truncated cones. Raises ``FrameError`` for a frame it cannot read.
        """
        check_frame(frame, horizontal_fov)
        if not frame.flags.c_contiguous:
            frame = np.ascontiguousarray(frame)
        height, width = frame.shape[:2]
        camera = self.camera_for(width, height, float(horizontal_fov))
        c = self.config
        picture = picture or (0, 0, width, height)

        prob, lum, sat = self._colour.maps(frame, picture)
        proposals = self._proposals(prob, lum, sat)
        if len(proposals.boxes):
            # the maps over what the proposals' features read - and, with a refiner, what their first moves'
            # do (one remaking of the maps fewer on most frames; they are widened again if a box goes farther)
            reach = proposals.boxes if self.weights.refiner is None else _grown(proposals.boxes, MAX_MOVE)
            self._maps.load(prob, lum, sat, picture, reach)
            boxes, kinds, scores = judged_boxes(self._maps, proposals.boxes, proposals.kinds, self.weights,
                                                c.refine_band)
            refined_at = np.array([kind == "refined" for kind in kinds], bool)
            if c.refined_discount:
                scores[refined_at] = np.maximum(scores[refined_at] - c.refined_discount, 0.0)
        else:  # no cone colour anywhere (most frames on the way): no maps, no judge
            boxes, kinds, scores = proposals.boxes, [], np.zeros(0, np.float32)
            refined_at = np.zeros(0, bool)

        candidates: list[CandidateTrace] | None = [] if trace else None
        misplaced = 0
        judged = np.flatnonzero(scores >= c.min_confidence)
        upside_down = top_heavy(self._maps, boxes[judged]) if len(judged) else np.zeros(0, bool)
        if self.mount is None and candidates is None:
            # no geometry, no trace: every judged box standing upright is a cone as sure as its judge says
            kept_at = judged[~upside_down]
            kept_confidence = scores[kept_at].astype(np.float64)
            placed: list[Detection | None] = [None] * len(kept_at)
        else:
            at, confidence, placed = [], [], []
            for k, upside in zip(judged, upside_down):
                x0, y0, x1, y1 = (int(v) for v in boxes[k])
                score = float(scores[k])
                if upside:
                    detection, ground, verdict, distance = None, 1.0, _UPSIDE_DOWN, None
                elif self.mount is None:
                    detection, ground, verdict, distance = None, 1.0, "cone", None
                else:
                    detection, ground, verdict, distance = self._placed(camera, picture, prob, x0, y0, x1, y1,
                                                                        score)
                if ground < _FAILS and score >= _SURE:
                    misplaced += 1
                if verdict == "cone":
                    at.append(int(k))
                    confidence.append(score if detection is None else detection.confidence)
                    placed.append(detection)
                if candidates is not None:
                    candidates.append(CandidateTrace((x0, y0, x1 - x0, y1 - y0), kinds[k], score, ground,
                                                     score * ground, verdict, distance))
            kept_at, kept_confidence = np.array(at, np.intp), np.array(confidence, np.float64)
        # a refined box must be clearly better than a proposal judged sure (above the band: a whole cone's box)
        # to replace it; against an unsure one (a piece) it competes as it is
        refined = refined_at[kept_at]
        sure = ~refined & (scores[kept_at] >= c.refine_band[1])
        chosen = _one_per_cone(kept_confidence, boxes[kept_at], c.overlap, c.containment,
                               (refined, sure, c.refined_margin))
        # without geometry the confidence is the judge's: the axis (for the bearing) only of the boxes reported
        detections = tuple(placed[i] or self._unplaced(camera, picture, prob, boxes[kept_at[i]], kept_confidence[i])
                           for i in chosen)
        if candidates is not None:
            chosen_boxes = {d.box for d in detections}
            for t in candidates:
                if t.verdict == "cone" and t.box not in chosen_boxes:
                    t.verdict = "the same cone as a better box"
            if len(scores) > 0:
                below = np.flatnonzero(scores < c.min_confidence)
                for k in below:
                    x0, y0, x1, y1 = (int(v) for v in boxes[k])
                    candidates.append(CandidateTrace((x0, y0, x1 - x0, y1 - y0), kinds[k],
                                                     float(scores[k]), 1.0, float(scores[k]), "not a cone"))
        return DetectionResult(detections, self.geometry, misplaced,
                               DetectionTrace(prob.copy(), candidates) if candidates is not None else None)

    def _unplaced(self, camera: PinholeCamera, picture: tuple[int, int, int, int], prob: np.ndarray,
                  box: np.ndarray, score: float) -> Detection:
        """A cone of unknown geometry: its bearing, no distance."""
        x0, y0, x1, y1 = (int(v) for v in box)
        bearing = camera.azimuth(cone_axis(prob, x0, y0, x1, y1), 0.5 * (y0 + y1))
        return Detection(bearing, None, None, score, (x0, y0, x1 - x0, y1 - y0), _truncated(picture, x0, y0, x1, y1))

    def _placed(self, camera: PinholeCamera, picture: tuple[int, int, int, int], prob: np.ndarray, x0: int, y0: int,
                x1: int, y1: int, score: float) -> tuple[Detection | None, float, str, float | None]:
        """One candidate's detection where the camera's mount is known (or None), its ground score, the verdict
        and its distance."""
        c = self.config
        truncated_top, truncated_bottom = y0 <= picture[1], y1 >= picture[3]
        axis_x, axis_y = cone_axis(prob, x0, y0, x1, y1), 0.5 * (y0 + y1)
        bearing = camera.azimuth(axis_x, axis_y)
        box = (x0, y0, x1 - x0, y1 - y0)
        truncated = _truncated(picture, x0, y0, x1, y1)
        placement = place(camera, c.cone, c.ground, axis_x, float(y0), float(y1), truncated_top, truncated_bottom)
        if placement is None:
            return None, 0.0, "no distance: the box's base is not on the ground", None
        confidence = score * placement.ground_score
        if placement.distance > c.max_distance:
            return None, placement.ground_score, f"too far ({placement.distance:.1f} m)", placement.distance
        if confidence < c.min_confidence:
            verdict = "the wrong size for where it stands" if placement.ground_score < 0.5 else "low confidence"
            return None, placement.ground_score, verdict, placement.distance
        detection = Detection(bearing, placement.distance, placement.sigma, confidence, box, truncated)
        return detection, placement.ground_score, "cone", placement.distance


def boxes_to_judge(maps: FrameMaps, boxes: np.ndarray, kinds: tuple[str, ...] | list[str]
                   ) -> tuple[np.ndarray, list[str], np.ndarray]:
    """The proposals worth judging (those with enough orange in them), their kinds and features."""
    keep = mostly_orange(maps, boxes)
    boxes, kinds = boxes[keep], [kinds[k] for k in keep]
    return boxes, kinds, box_features(maps, boxes)


def to_refine(boxes: np.ndarray, scores: np.ndarray, band: tuple[float, float] = REFINE_BAND) -> np.ndarray:
    """Indices of the boxes refined: judged in ``band``, and at least ``MIN_REFINED_HEIGHT`` rows tall."""
    tall = (boxes[:, 3] - boxes[:, 1]) >= MIN_REFINED_HEIGHT
    return np.flatnonzero((scores >= band[0]) & (scores < band[1]) & tall)


def pieces_of(boxes: np.ndarray, wholes: np.ndarray, share: float = PIECE) -> np.ndarray:
    """Which ``boxes`` lie ``share`` of their area or more inside one of ``wholes``. The unsure boxes inside
    a box judged sure are pieces of a cone already boxed whole: refined, they could only find that cone again
    (a refined box replaces a sure one only when clearly better), and on the photos they were more than half
    the boxes refined (22 a frame -> 9.5, the detector 0.80x main's speed -> 0.90x; held out, seeds 0 / 1,
    medium recall 0.450 / 0.457 -> 0.444 / 0.454, large unchanged)."""
    if not len(boxes) or not len(wholes):
        return np.zeros(len(boxes), bool)
    a, b = boxes.astype(np.int64), wholes.astype(np.int64)
    ix = np.maximum(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0)
    iy = np.maximum(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0)
    area = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    return ((ix * iy) / area[:, None] > share).any(axis=1)


def refined_boxes(maps: FrameMaps, boxes: np.ndarray, features: np.ndarray, refiner: BoxRefiner,
                  rounds: int = REFINE_ROUNDS) -> tuple[np.ndarray, np.ndarray]:
    """``boxes`` moved by ``refiner`` onto the cone their features point to, ``rounds`` times, and their
    features: each new box once (not one of ``boxes`` nor of an earlier round), with enough orange in it, and
    still on its proposal (``MIN_OVERLAP_WITH_PROPOSAL``). The maps are widened as far as the moved boxes
    read."""
    height, width = maps.shape
    seen = np.sort(_box_keys(boxes))
    found_boxes, found_features = [], []
    last, last_features, proposal = boxes, features, boxes
    for _ in range(rounds):
        if not len(last):
            break
        moved = _cut_edges_kept(last, refiner(last, last_features, width, height), maps.picture)
        w, h = moved[:, 2] - moved[:, 0], moved[:, 3] - moved[:, 1]
        keep = (w >= 2) & (h >= 4) & (_iou(moved, proposal) >= MIN_OVERLAP_WITH_PROPOSAL)
        moved, proposal = moved[keep], proposal[keep]
        if not len(moved):
            break
        key = _box_keys(moved)
        _, first = np.unique(key, return_index=True)
        first = np.sort(first)
        first = first[~_among(key[first], seen)]  # new boxes only, each once
        moved, proposal = moved[first], proposal[first]
        if not len(moved):
            break
        maps.cover(moved)
        keep = mostly_orange(maps, moved)
        moved, proposal = moved[keep], proposal[keep]
        if not len(moved):
            break
        seen = np.sort(np.concatenate([seen, _box_keys(moved)]))
        last, last_features = moved, box_features(maps, moved)
        found_boxes.append(last)
        found_features.append(last_features)
    if not found_boxes:
        return np.zeros((0, 4), np.int32), np.zeros((0, SIZE), np.float32)
    return np.concatenate(found_boxes), np.concatenate(found_features)


def _cut_edges_kept(boxes: np.ndarray, moved: np.ndarray, picture: tuple[int, int, int, int]) -> np.ndarray:
    """``moved`` (the refiner's moves of ``boxes``) with every edge of a box that lies on the picture's edge
    left where it was. Such an edge is where the picture ends, not the cone: nothing in the box's features says
    where the cone does, and moved inside the picture the box says the cone ends there - a cone's tip "seen" a
    few rows under the top of the frame reads its distance from its height, not from the frame's bottom (at
    0.5 m from a cone that fills the frame, 0.76 m: the camera approach sped up to 0.47 m/s into it)."""
    cut = on_picture_edge(boxes, picture)
    return np.where(cut, boxes, moved).astype(moved.dtype)


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The intersection over union of each box of ``a`` with the same row's of ``b`` (N x 4 each)."""
    a, b = a.astype(np.int64), b.astype(np.int64)
    ix = np.maximum(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0)
    iy = np.maximum(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0)
    inter = ix * iy
    union = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]) + (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]) - inter
    return inter / np.maximum(union, 1)


def judged_boxes(maps: FrameMaps, boxes: np.ndarray, kinds: tuple[str, ...] | list[str], weights: DetectorWeights,
                 band: tuple[float, float] = REFINE_BAND) -> tuple[np.ndarray, list[str], np.ndarray]:
    """Every box the detector judges, its kind and its score: the proposals with enough orange, judged; then
    (with a refiner) those judged in ``band`` (and tall enough) refined - but not the pieces of a box judged
    above it (:func:`pieces_of`) - and the refined boxes judged by both judges."""
    boxes, kinds, features = boxes_to_judge(maps, boxes, kinds)
    scores = weights.classifier(features)
    if weights.refiner is None or not len(boxes):
        return boxes, kinds, scores
    unsure = to_refine(boxes, scores, band)
    unsure = unsure[~pieces_of(boxes[unsure], boxes[scores >= band[1]])]
    moved, moved_features = refined_boxes(maps, boxes[unsure], features[unsure], weights.refiner)
    if not len(moved):
        return boxes, kinds, scores
    # a refined box is as sure as the less sure of the two judges: the refined boxes' own knows what a
    # refinement gets wrong (a box grown over two cones), the proposals' has seen far more background (a
    # refinement on a pole or a patch that only the first called a cone, by a little, was a false cone)
    moved_scores = np.minimum(weights.judge_of_refined(moved_features), weights.classifier(moved_features))
    return np.concatenate([boxes, moved]), kinds + ["refined"] * len(moved), np.concatenate([scores, moved_scores])


def _grown(boxes: np.ndarray, share: float) -> np.ndarray:
    """The boxes grown by ``share`` of their width and height on every side (not clipped to the frame)."""
    b = boxes.astype(np.int64)
    dx = np.ceil(share * (b[:, 2] - b[:, 0])).astype(np.int64)
    dy = np.ceil(share * (b[:, 3] - b[:, 1])).astype(np.int64)
    return np.stack([b[:, 0] - dx, b[:, 1] - dy, b[:, 2] + dx, b[:, 3] + dy], axis=1)


def _among(keys: np.ndarray, ordered: np.ndarray) -> np.ndarray:
    """Which ``keys`` are in ``ordered`` (sorted, not empty): ``np.isin`` without its sorting of both."""
    at = np.minimum(np.searchsorted(ordered, keys), len(ordered) - 1)
    return ordered[at] == keys


def _box_keys(boxes: np.ndarray) -> np.ndarray:
    """One 64-bit key per box (13 bits a side: a frame is at most 4096 pixels wide)."""
    b = boxes.astype(np.int64)
    return (b[:, 0] << 39) | (b[:, 1] << 26) | (b[:, 2] << 13) | b[:, 3]


#: a cone's top quarter holds less orange than its bottom quarter; more than this much more is upside down
_TOP_HEAVY = 1.3
_UPSIDE_DOWN = "wider at the top than at the bottom: not a cone standing"


def top_heavy(maps: FrameMaps, boxes: np.ndarray) -> np.ndarray:
    """Which boxes hold more orange in their top quarter than in their bottom one: an upside-down cone, a
    sign, the underside of something - a cone, even cut off by the frame's top, narrows upward. ``maps``
    reach the boxes (they are the boxes judged)."""
    x0, y0, x1, y1 = (boxes[:, k].astype(np.int64) for k in range(4))
    quarter = np.maximum(1, (y1 - y0) // 4)
    orange = maps.orange(np.concatenate([x0, x0]), np.concatenate([y0, y1 - quarter]), np.concatenate([x1, x1]),
                         np.concatenate([y0 + quarter, y1]))
    top, bottom = orange[:len(boxes)], orange[len(boxes):]
    return top > _TOP_HEAVY * bottom + 255.0


def _truncated(picture: tuple[int, int, int, int], x0: int, y0: int, x1: int, y1: int) -> bool:
    """The box touches an edge of the picture: part of the cone is outside."""
    px0, py0, px1, py1 = picture
    return y0 <= py0 or y1 >= py1 or x0 <= px0 or x1 >= px1


def cone_axis(prob: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> float:
    """The column of a cone's axis: the median middle of its orange's rows in the lower half of its box (the
    body, wide and solid there; the box's own middle moves with a pixel of shadow or a cut-off corner, a
    centroid with the shading)."""
    rows = prob[(y0 + y1) // 2:y1, x0:x1] >= 48
    rows = rows[rows.any(axis=1)]
    if not len(rows):
        return 0.5 * (x0 + x1)
    # twice each row's middle, sorted: the median by hand (np.median's overhead was a tenth of a frame's time)
    doubled = np.sort(rows.argmax(axis=1) + (rows.shape[1] - rows[:, ::-1].argmax(axis=1)))
    n = len(doubled)
    return x0 + 0.25 * float(doubled[(n - 1) // 2] + doubled[n // 2])


def _one_per_cone(conf: np.ndarray, boxes: np.ndarray, overlap: float, containment: float,
                  refined: tuple[np.ndarray, np.ndarray, float] | None = None) -> list[int]:
    """Indices of the boxes kept (``boxes`` N x 4, their confidences ``conf``), best first: each box that
    overlaps a kept one by ``overlap`` (intersection over union) or lies inside it by ``containment`` of its
    own area is the same cone, and is dropped. A box mostly inside a *bigger* box that is nearly as good and
    sure enough to be reported (a piece of a cone inside the whole cone) is dropped even when it scored higher.
    ``refined`` = (which boxes are refined, which are sure proposals, a margin): a refined box makes no sure
    proposal a piece, and one that is the same cone as a sure proposal ranks the margin below its confidence -
    a box the judge calls a whole cone is replaced only by a clearly better one (the proposals' order among
    themselves is as without refinement)."""
    if not len(conf):
        return []
    conf = np.asarray(conf, np.float64)
    boxes = np.asarray(boxes, np.float64)
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    ix = np.clip(np.minimum(boxes[:, None, 2], boxes[None, :, 2]) - np.maximum(boxes[:, None, 0], boxes[None, :, 0]),
                 0, None)
    iy = np.clip(np.minimum(boxes[:, None, 3], boxes[None, :, 3]) - np.maximum(boxes[:, None, 1], boxes[None, :, 1]),
                 0, None)
    inter = ix * iy
    inside = inter / area[:, None]  # [i, j]: the share of box i inside box j
    iou = inter / (area[:, None] + area[None, :] - inter)
    piece = (inside > containment) & (area[None, :] > area[:, None]) \
        & (conf[None, :] >= np.maximum(0.6 * conf[:, None], _REPORTED))
    rank = conf
    if refined is not None:
        moved, sure, margin = (np.asarray(refined[0], bool), np.asarray(refined[1], bool), refined[2])
        # a refined box makes no sure proposal a piece, nor one it overlaps as the same box moved a little
        # (they compete by confidence: a proposal a few pixels smaller than a refined box is no piece of it)
        piece &= ~((sure[:, None] | (iou > overlap)) & moved[None, :])
        same = (iou > overlap) | (inside > containment) | (inside.T > containment)
        rank = conf - margin * (moved & (same & sure[None, :]).any(axis=1))
    blocked = piece.any(axis=1)
    same_cone = (iou > overlap) | (inside > containment)  # [i, j]: box i is the cone of box j, if j is kept
    kept: list[int] = []
    for i in np.argsort(-rank, kind="stable"):
        if not blocked[i]:
            kept.append(int(i))
            blocked |= same_cone[:, i]
    return kept


def check_frame(frame: object, horizontal_fov: float) -> None:
    """Raise ``FrameError`` unless ``frame`` is an H x W x 3 uint8 array with a sane field of view."""
    if not isinstance(frame, np.ndarray):
        raise FrameError(f"camera frame is a {type(frame).__name__}, expected a numpy array")
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise FrameError(f"camera frame has shape {frame.shape}, expected height x width x 3 (RGB)")
    if frame.dtype != np.uint8:
        raise FrameError(f"camera frame has dtype {frame.dtype}, expected uint8 RGB")
    h, w = frame.shape[:2]
    if not (_MIN_FRAME <= h <= _MAX_FRAME and _MIN_FRAME <= w <= _MAX_FRAME):
        raise FrameError(f"camera frame is {w}x{h} pixels, expected {_MIN_FRAME}..{_MAX_FRAME} each way")
    if not (isinstance(horizontal_fov, (int, float)) and math.isfinite(horizontal_fov)
            and 0.0 < horizontal_fov < math.radians(170.0)):
        raise FrameError(f"camera horizontal field of view is {horizontal_fov!r} rad, expected 0..170 degrees")
