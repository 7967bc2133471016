"""Which boxes the detector refines, and what the refined boxes' judge learns from.

The refiner moves only the proposals its judge is unsure of (``REFINE_BAND``):
a box judged a whole cone, or plainly background, is left as it is. The
refined boxes' judge learns that a box over two neighbouring cones is not a
cone (a refined piece of one cone of a row grows over the next).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robomagellan.functional.vision.classifier import ConeClassifier
from robomagellan.functional.vision.colour import ColourMap
from robomagellan.functional.vision.detector import (
    MIN_OVERLAP_WITH_PROPOSAL,
    MIN_REFINED_HEIGHT,
    REFINE_BAND,
    ConeDetector,
    ConeDetectorConfig,
    _one_per_cone,
    judged_boxes,
)
from robomagellan.functional.vision.features import SIZE, FrameMaps
from robomagellan.functional.vision.refiner import BoxRefiner
from robomagellan.functional.vision.training import LabelledFrame, iou_matrix, neighbours, spanning_boxes
from robomagellan.functional.vision.weights import DetectorWeights, default_weights
from tests.functional.vision.cone_scenes import Cone, Lighting, Scene, SceneCamera, SceneRenderer

CAM = SceneCamera(width=320, height=240, horizontal_fov=math.radians(62.2), mount_height=0.2, pitch=0.0)


def constant_judge(score: float) -> ConeClassifier:
    """A judge that gives every box ``score`` (no hidden weight reaches the output; its bias is the logit)."""
    return ConeClassifier(np.zeros(SIZE, np.float32), np.ones(SIZE, np.float32), np.zeros((SIZE, 2), np.float32),
                          np.zeros(2, np.float32), np.zeros(2, np.float32), math.log(score / (1.0 - score)))


def growing_refiner() -> BoxRefiner:
    """A refiner that moves every box's edges out by a fifth of its size."""
    return BoxRefiner(np.zeros(SIZE, np.float32), np.ones(SIZE, np.float32), np.zeros((SIZE, 2), np.float32),
                      np.zeros(2, np.float32), np.zeros((2, 4), np.float32),
                      np.array([-0.2, -0.2, 0.2, 0.2], np.float32))


def orange_maps() -> FrameMaps:
    prob = np.zeros((120, 160), np.uint8)
    prob[20:100, 30:130] = 230
    lum = np.full_like(prob, 120)
    return FrameMaps.of(prob, lum, lum.copy())


@pytest.mark.parametrize(("score", "refined"), [(0.95, False), (0.5, True), (REFINE_BAND[0] / 2, False)])
def test_only_the_boxes_the_judge_is_unsure_of_are_refined(score, refined):
    """Judged a cone (above the band) or background (below it), a proposal stays as it is; in between it is
    refined, and the refined boxes are scored by their own judge (here 0.3, below the proposals' 0.5: the
    less sure of the two)."""
    shipped = default_weights()
    weights = DetectorWeights(shipped.colour, constant_judge(score), growing_refiner(), constant_judge(0.3))
    proposals = np.array([[60, 40, 80, 70], [90, 50, 110, 80]], np.int32)
    boxes, kinds, scores = judged_boxes(orange_maps(), proposals, ["blob", "blob"], weights)
    moved = [k for k, kind in enumerate(kinds) if kind == "refined"]
    assert bool(moved) == refined
    np.testing.assert_array_equal(boxes[:2], proposals)
    np.testing.assert_allclose(scores[:2], score, rtol=1e-5)
    if refined:
        np.testing.assert_allclose(scores[moved], 0.3, rtol=1e-5)
        assert (boxes[moved, 0] < 60).any() and (boxes[moved, 3] > 80).any()  # grown, twice
        assert len({tuple(b) for b in boxes}) == len(boxes)  # each box once


def test_a_refined_box_is_as_sure_as_the_less_sure_of_the_two_judges():
    shipped = default_weights()
    weights = DetectorWeights(shipped.colour, constant_judge(0.4), growing_refiner(), constant_judge(0.9))
    _, kinds, scores = judged_boxes(orange_maps(), np.array([[60, 40, 80, 70]], np.int32), ["blob"], weights)
    assert "refined" in kinds
    np.testing.assert_allclose(scores, 0.4, rtol=1e-5)  # the refined boxes' judge says 0.9, the other 0.4


def test_a_refined_box_is_reported_less_sure_than_its_judges_say():
    """Refined boxes the judges called 0.5-0.6 on photos from other sources were as often not a cone as a cone,
    and in the simulator's and synthetic frames those judged 0.6-0.7 were the refined false cones (a sign
    grown over the bin below it): the detector discounts a refined box's score by ``refined_discount`` (its
    proposals as judged)."""
    shipped = default_weights()
    weights = DetectorWeights(shipped.colour, constant_judge(0.5), growing_refiner(), constant_judge(0.7))
    frame, _ = SceneRenderer(seed=2).render(Scene(CAM, Lighting(), "grass", (Cone(0.0, 3.0),), ()),
                                            np.random.default_rng(2))

    def scores(config: ConeDetectorConfig) -> dict[str, set[float]]:
        result = ConeDetector(None, config, weights).detect(frame, CAM.horizontal_fov, trace=True)
        out: dict[str, set[float]] = {}
        for t in result.trace.candidates:
            out.setdefault("refined" if t.kind == "refined" else "proposed", set()).add(round(t.score, 4))
        return out

    assert ConeDetectorConfig().refined_discount == pytest.approx(0.2)
    assert scores(ConeDetectorConfig()) == {"proposed": {0.5}, "refined": {0.3}}
    assert scores(ConeDetectorConfig(refined_discount=0.0)) == {"proposed": {0.5}, "refined": {0.5}}


def growing_by(share: float) -> BoxRefiner:
    """A refiner that moves every box's edges out by ``share`` of its size."""
    return BoxRefiner(np.zeros(SIZE, np.float32), np.ones(SIZE, np.float32), np.zeros((SIZE, 2), np.float32),
                      np.zeros(2, np.float32), np.zeros((2, 4), np.float32),
                      np.array([-share, -share, share, share], np.float32))


def taller_is_surer() -> ConeClassifier:
    """A judge whose logit is 2 (log2(rows) - 5): a box 80 rows tall is judged 0.93, one of 30 rows 0.46."""
    hidden = np.zeros((SIZE, 2), np.float32)
    hidden[SIZE - 7, 0] = 1.0  # the features' log2 of the box's rows
    return ConeClassifier(np.zeros(SIZE, np.float32), np.ones(SIZE, np.float32), hidden, np.zeros(2, np.float32),
                          np.array([2.0, 0.0], np.float32), -10.0)


def test_a_refined_box_stays_on_its_proposal():
    """A box moved so far that it overlaps its proposal by less than ``MIN_OVERLAP_WITH_PROPOSAL`` is dropped:
    in the simulator a person's leg, grown twice over the shirt above and the fence behind, was judged a cone.
    Grown by 0.4 of its size each round, a box overlaps its proposal by 0.31 after one round, 0.10 after two."""
    shipped = default_weights()
    weights = DetectorWeights(shipped.colour, constant_judge(0.5), growing_by(0.4), constant_judge(0.5))
    proposal = np.array([[70, 50, 90, 70]], np.int32)
    boxes, kinds, _ = judged_boxes(orange_maps(), proposal, ["blob"], weights)
    moved = boxes[[k for k, kind in enumerate(kinds) if kind == "refined"]]
    assert moved.tolist() == [[62, 42, 98, 78]]  # the first round's box; the second's, 64 pixels wide, is not
    assert iou_matrix(moved, proposal)[0, 0] >= MIN_OVERLAP_WITH_PROPOSAL


def test_an_unsure_piece_of_a_box_judged_sure_is_not_refined():
    """Refined, a piece inside a box judged a whole cone could only find that cone again: only the unsure box
    apart from it is refined (on the photos the pieces were more than half the refining's work)."""
    shipped = default_weights()
    weights = DetectorWeights(shipped.colour, taller_is_surer(), growing_refiner(), constant_judge(0.5))
    whole, piece, apart = [40, 20, 80, 100], [50, 60, 70, 90], [100, 50, 120, 80]
    boxes, kinds, scores = judged_boxes(orange_maps(), np.array([whole, piece, apart], np.int32), ["blob"] * 3,
                                        weights)
    assert scores[0] >= REFINE_BAND[1] and REFINE_BAND[0] <= scores[1] < REFINE_BAND[1]
    assert REFINE_BAND[0] <= scores[2] < REFINE_BAND[1]
    moved = boxes[[k for k, kind in enumerate(kinds) if kind == "refined"]]
    assert len(moved) and (moved[:, 0] >= 90).all()  # grown from the box apart, none from the piece


def test_a_refined_box_a_little_bigger_than_a_proposal_judged_surer_does_not_make_it_a_piece():
    """The piece rule drops a box mostly inside a bigger one nearly as good (a cone's tip inside the whole
    cone). A refined box a few pixels bigger than a proposal is the same box moved a little, not the whole of
    it: the two compete by confidence. In the simulator a cone's tip box judged 0.76, 1.91 m away for 1.83,
    lost to its refinement, one pixel wider, judged 0.51 (and on orange others lost to refined boxes that
    read the distance wrong)."""
    proposal, refined = [47, 74, 94, 145], [46, 73, 95, 146]
    config = ConeDetectorConfig()
    chosen = _one_per_cone(np.array([0.76, 0.51]), np.array([proposal, refined]), config.overlap,
                           config.containment, (np.array([False, True]), np.array([False, False]), 0.15))
    assert chosen == [0]
    # a piece of the cone, well inside the refined box, is still a piece of it
    piece = [55, 74, 85, 110]
    chosen = _one_per_cone(np.array([0.76, 0.6]), np.array([piece, refined]), config.overlap, config.containment,
                           (np.array([False, True]), np.array([False, False]), 0.15))
    assert chosen == [1]


def test_a_box_too_short_for_its_features_grid_is_not_refined():
    """A proposal of fewer than ``MIN_REFINED_HEIGHT`` rows is judged but not refined, even judged unsure."""
    shipped = default_weights()
    weights = DetectorWeights(shipped.colour, constant_judge(0.5), growing_refiner(), constant_judge(0.3))
    short = np.array([[60, 40, 70, 40 + MIN_REFINED_HEIGHT - 1]], np.int32)
    _, kinds, _ = judged_boxes(orange_maps(), short, ["blob"], weights)
    assert kinds == ["blob"]
    _, kinds, _ = judged_boxes(orange_maps(), short + np.array([0, 0, 0, 1], np.int32), ["blob"], weights)
    assert "refined" in kinds


def test_neighbouring_cones_are_the_ones_side_by_side():
    row = [(10, 50, 30, 90), (31, 52, 50, 90), (51, 50, 70, 90)]  # touching, in a row
    assert neighbours(row) == [(0, 1), (1, 2)]
    assert neighbours([(10, 50, 30, 90), (45, 50, 65, 90)]) == [(0, 1)]  # a gap under a cone's width
    assert neighbours([(10, 50, 30, 90), (80, 50, 100, 90)]) == []  # far apart
    assert neighbours([(10, 10, 30, 40), (10, 60, 30, 90)]) == []  # one above the other: not a row


def test_boxes_over_two_cones_in_a_row_are_taught_as_not_cones():
    renderer = SceneRenderer(seed=3)
    rng = np.random.default_rng(3)
    frame, truth = renderer.render(Scene(CAM, Lighting(), "asphalt", (Cone(-0.09, 3.0), Cone(0.0, 3.1)), ()), rng)
    cones = tuple(tuple(float(v) for v in t.box) for t in truth)  # side by side, touching
    spans = spanning_boxes(LabelledFrame(frame, cones), ColourMap(default_weights().colour), rng)
    assert len(spans.boxes) >= 2
    assert (spans.graded == 0).all()  # though each overlaps a cone by about a half
    assert (iou_matrix(spans.boxes, np.array(cones)).max(axis=1) > 0.45).any()
    # each box holds most of both cones
    boxes = np.array(cones)
    x0, x1, width = boxes[:, 0].min(), boxes[:, 2].max(), (boxes[:, 2] - boxes[:, 0]).min()
    assert (spans.boxes[:, 0] <= x0 + 0.3 * width).all() and (spans.boxes[:, 2] >= x1 - 0.3 * width).all()


def test_a_refined_box_keeps_its_proposals_edges_on_the_pictures_edge():
    """A proposal's edge on the edge of the picture is where the picture ends, not the cone: the refiner may
    move the box's other edges, not that one (moved inside, the box says the cone ends there and its distance
    is read from its height). The picture's edge, not the frame's, on a letterboxed photo."""
    prob = np.zeros((120, 160), np.uint8)
    prob[10:110, 30:130] = 230
    lum = np.full_like(prob, 120)
    maps = FrameMaps.of(prob, lum, lum.copy(), picture=(0, 10, 160, 110))
    shipped = default_weights()
    lowering = BoxRefiner(np.zeros(SIZE, np.float32), np.ones(SIZE, np.float32), np.zeros((SIZE, 2), np.float32),
                          np.zeros(2, np.float32), np.zeros((2, 4), np.float32),
                          np.array([-0.1, 0.1, 0.1, -0.1], np.float32))  # wider, the top and bottom moved in
    weights = DetectorWeights(shipped.colour, constant_judge(0.5), lowering, constant_judge(0.5))
    cut, whole = [60, 10, 80, 50], [90, 40, 110, 80]  # cut off at the picture's top; inside it
    boxes, kinds, _ = judged_boxes(maps, np.array([cut, whole], np.int32), ["blob", "blob"], weights)
    moved = boxes[[k for k, kind in enumerate(kinds) if kind == "refined"]]
    from_cut, from_whole = moved[moved[:, 0] < 85], moved[moved[:, 0] >= 85]
    assert len(from_cut) and (from_cut[:, 1] == 10).all() and (from_cut[:, 3] < 50).all()
    assert len(from_whole) and (from_whole[:, 1] > 40).all()  # an edge inside the picture is moved
