"""The detector's fast paths give what the plain computations give.

Per frame the detector reads each pixel's colour probability from a table
indexed by packed RGB bits, each box's features from integral images, and
each cone's width from runs computed for all its rows at once. Written
plainly - a pixel converted to CIELAB, a box cropped and averaged, a row
walked pixel by pixel - they must give the same numbers.
"""

import math

import cv2
import numpy as np
import pytest

from robomagellan.functional.vision.colour import LUT_BITS, ColourMap, ColourModel, even_out, light_gains
from robomagellan.functional.vision.features import (
    CONTEXT,
    GRID_COLUMNS,
    GRID_ROWS,
    SIZE,
    FrameMaps,
    box_features,
    mirrored,
)
from robomagellan.functional.vision.detector import REFINE_ROUNDS
from robomagellan.functional.vision.proposals import _runs
from robomagellan.functional.vision.refiner import MAX_MOVE, apply_moves, fit_box_refiner


def random_model(seed: int) -> ColourModel:
    rng = np.random.default_rng(seed)
    return ColourModel(rng.random((8, 64, 64)).astype(np.float32))


@pytest.mark.parametrize("seed", range(3))
def test_the_colour_map_is_the_model_at_each_pixels_bin_centre(seed):
    rng = np.random.default_rng(seed)
    model = random_model(seed)
    frame = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    prob = ColourMap(model)(frame)
    # by hand: the centre of the pixel's 5-bit bin, converted to Lab, looked up in the model
    step = 256 >> LUT_BITS
    centres = (frame // step) * step + step // 2
    lab = cv2.cvtColor(centres.astype(np.uint8), cv2.COLOR_RGB2LAB).reshape(-1, 3)
    expected = np.round(model.of_lab(lab) * 255.0).astype(np.uint8).reshape(30, 40)
    np.testing.assert_array_equal(prob, expected)


def features_by_hand(prob, lum, sat, box, picture):
    """The grid, context and scalar features of one box, by cropping and averaging (no integral image)."""
    p = prob.astype(np.float64) / 255.0
    weighted = np.floor(prob.astype(np.float64) * lum / 255.0 + 0.5)  # kept as 8-bit
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    inside = p[y0:y1, x0:x1]
    orange_lum = weighted[y0:y1, x0:x1].sum() / inside.sum() if inside.sum() > 0.5 else lum[y0:y1, x0:x1].mean()
    orange_lum = max(orange_lum, 8.0)

    def means(a, b, c, d):
        a, b, c, d = max(a, 0), max(b, 0), min(c, prob.shape[1]), min(d, prob.shape[0])
        if c <= a or d <= b:
            return [0.0, 0.0, 0.0]
        m_lum = lum[b:d, a:c].mean()
        return [p[b:d, a:c].mean(), m_lum / orange_lum, sat[b:d, a:c].mean() / (m_lum + 8.0)]

    xs = [int(round(x0 + w * k / GRID_COLUMNS)) for k in range(GRID_COLUMNS + 1)]
    ys = [int(round(y0 + h * k / GRID_ROWS)) for k in range(GRID_ROWS + 1)]
    cells = [[means(xs[i], ys[j], max(xs[i + 1], xs[i] + 1), max(ys[j + 1], ys[j] + 1))
              for i in range(GRID_COLUMNS)] for j in range(GRID_ROWS)]
    grid = np.array(cells).transpose(2, 0, 1).ravel()
    context = []
    for side, depth in CONTEXT:
        d = max(1, int(round(depth * (h if side in ("top", "bottom") else w))))
        region = {"top": (x0, y0 - d, x1, y0), "bottom": (x0, y1, x1, y1 + d), "left": (x0 - d, y0, x0, y1),
                  "right": (x1, y0, x1 + d, y1)}[side]
        context += means(*region)
    px0, py0, px1, py1 = picture
    scalars = [math.log2(h), math.log2(h / w), inside.mean(), x0 <= px0, x1 >= px1, y0 <= py0, y1 >= py1]
    return grid, np.array(context), np.array(scalars, np.float64)


@pytest.mark.parametrize("seed", range(4))
def test_box_features_from_integral_images_equal_the_crops_averaged(seed):
    rng = np.random.default_rng(seed)
    h, w = 90, 120
    prob = rng.integers(0, 256, (h, w), dtype=np.uint8)
    lum = rng.integers(0, 256, (h, w), dtype=np.uint8)
    sat = rng.integers(0, 256, (h, w), dtype=np.uint8)
    picture = (0, 10, w, h - 5)
    boxes = []
    for _ in range(40):
        bw, bh = int(rng.integers(2, 60)), int(rng.integers(4, 80))
        x0, y0 = int(rng.integers(0, w - bw + 1)), int(rng.integers(0, h - bh + 1))
        boxes.append((x0, y0, x0 + bw, y0 + bh))
    features = box_features(FrameMaps.of(prob, lum, sat, picture), np.array(boxes, np.int32))
    assert features.shape == (40, SIZE)
    grid_size = 3 * GRID_COLUMNS * GRID_ROWS
    for row, box in zip(features, boxes):
        grid, context, scalars = features_by_hand(prob, lum, sat, box, picture)
        np.testing.assert_allclose(row[:grid_size], grid, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(row[-7 - len(context):-7], context, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(row[-7:], scalars, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_mirrored_features_are_the_features_of_the_mirrored_frame(seed):
    """Training on mirrored features is training on mirrored frames: the edge directions swap too."""
    rng = np.random.default_rng(seed)
    h, w = 60, 80
    prob = cv2.GaussianBlur(rng.integers(0, 256, (h, w), dtype=np.uint8), (5, 5), 0)
    lum = cv2.GaussianBlur(rng.integers(0, 256, (h, w), dtype=np.uint8), (3, 3), 0)
    sat = rng.integers(0, 256, (h, w), dtype=np.uint8)
    boxes = np.array([(5, 5, 30, 50), (40, 0, 79, 60), (0, 20, 12, 38), (60, 30, 80, 44)], np.int32)
    flipped = boxes.copy()
    flipped[:, 0], flipped[:, 2] = w - boxes[:, 2], w - boxes[:, 0]
    original = box_features(FrameMaps.of(prob, lum, sat, (0, 0, w, h)), boxes)
    of_mirror = box_features(FrameMaps.of(prob[:, ::-1].copy(), lum[:, ::-1].copy(), sat[:, ::-1].copy(), (0, 0, w, h)),
                             flipped)
    np.testing.assert_allclose(mirrored(original), of_mirror, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("seed", range(4))
def test_maps_made_only_where_the_boxes_read_give_the_whole_frames_features(seed):
    """Maps cut to the part of the frame a frame's boxes read: their features are the ones the whole
    frame's maps give, for boxes anywhere - tiny ones, at the frame's edges and corners, wide and tall."""
    rng = np.random.default_rng(seed)
    h, w = 60, 80
    prob, lum, sat = (rng.integers(0, 256, (h, w), dtype=np.uint8) for _ in range(3))
    picture = (0, 5, w, h - 5)
    x0 = rng.integers(0, w - 2, 12)
    y0 = rng.integers(0, h - 4, 12)
    boxes = np.stack([x0, y0, np.minimum(w, x0 + rng.integers(2, 30, 12)),
                      np.minimum(h, y0 + rng.integers(4, 40, 12))], axis=1).astype(np.int32)
    edge_boxes = np.array([[0, 0, 2, 4], [w - 2, h - 4, w, h], [0, h - 10, 6, h], [30, 0, 33, 7]], np.int32)
    whole = FrameMaps.of(prob, lum, sat, picture)
    for chosen in (boxes[:1], boxes[:3], edge_boxes[:1], edge_boxes, np.concatenate([boxes, edge_boxes])):
        cut = FrameMaps()
        cut.load(prob, lum, sat, picture, chosen)
        np.testing.assert_array_equal(box_features(cut, chosen), box_features(whole, chosen))
    one = FrameMaps()
    one.load(prob, lum, sat, picture, edge_boxes[3:])
    assert one.window[0] < w and one.window[1] < h  # a small box near the top: a small part of the frame


@pytest.mark.parametrize("seed", range(3))
def test_maps_made_for_the_proposals_are_widened_to_read_every_box_refined_out_of_them(seed):
    """The detector makes its maps over the proposals, then ``cover``s the boxes refined from them: those
    boxes, moved as far as the refiner may move an edge, every round, read the whole frame's features - and
    the maps the proposals alone read were smaller (else the test would not show the widening)."""
    rng = np.random.default_rng(seed)
    h, w = 120, 160
    prob, lum, sat = (rng.integers(0, 256, (h, w), dtype=np.uint8) for _ in range(3))
    x0, y0 = rng.integers(50, 90, 6), rng.integers(40, 70, 6)
    proposals = np.stack([x0, y0, x0 + rng.integers(2, 12, 6), y0 + rng.integers(4, 16, 6)], axis=1).astype(np.int32)
    cut = FrameMaps()
    cut.load(prob, lum, sat, None, proposals)
    first_window = cut.window
    whole = FrameMaps.of(prob, lum, sat)
    boxes = proposals
    for _ in range(REFINE_ROUNDS):  # every edge out as far as it may go, every round
        boxes = apply_moves(boxes, np.array([[-MAX_MOVE, -MAX_MOVE, MAX_MOVE, MAX_MOVE]] * len(boxes)), w, h)
        cut.cover(boxes)
        np.testing.assert_array_equal(box_features(cut, boxes), box_features(whole, boxes))
        np.testing.assert_array_equal(box_features(cut, proposals), box_features(whole, proposals))
    assert cut.window[0] > first_window[0] and cut.window[0] < w  # widened, and still a part of the frame


def test_covering_boxes_the_maps_already_reach_leaves_them_as_they_are():
    rng = np.random.default_rng(5)
    prob, lum, sat = (rng.integers(0, 256, (60, 80), dtype=np.uint8) for _ in range(3))
    maps = FrameMaps()
    maps.load(prob, lum, sat, None, np.array([[20, 20, 40, 40]], np.int32))
    before = (maps.origin, maps.window)
    maps.cover(np.array([[25, 25, 35, 35]], np.int32))
    assert (maps.origin, maps.window) == before


def test_the_refiner_learns_to_move_an_edge_only_when_what_is_beyond_it_says_so():
    """The top edge moves up by a third only for boxes whose 'beyond the top' feature is far from its mean
    either way (the tip cut off), and stays for the others: a gate no linear map of the features can learn
    (it would move every box by the average), the refiner's job."""
    rng = np.random.default_rng(0)
    features = rng.normal(0.0, 1.0, (6000, SIZE)).astype(np.float32)
    moves = np.zeros((6000, 4), np.float32)
    moves[np.abs(features[:, 7]) > 0.67, 1] = -0.3  # half the boxes
    refiner = fit_box_refiner(features[:5000], moves[:5000], np.random.default_rng(1))
    held = refiner.moves(features[5000:])
    linear = np.abs(moves[5000:, 1] - moves[:5000, 1].mean()).mean()  # the best a linear map does: ~0.15
    assert np.abs(held[:, 1] - moves[5000:, 1]).mean() < 0.7 * linear  # among 271 features of noise
    assert np.abs(held[:, [0, 2, 3]]).mean() < 0.05
    boxes = np.array([[10, 20, 30, 60]], np.int32)
    np.testing.assert_array_equal(refiner(boxes, features[:1], 100, 100),
                                  apply_moves(boxes, refiner.moves(features[:1]), 100, 100))


@pytest.mark.parametrize("seed", range(5))
def test_the_runs_beside_a_column_are_the_pixels_counted_one_by_one(seed):
    rng = np.random.default_rng(seed)
    rows = rng.random((50, 70)) < rng.uniform(0.3, 0.95)
    at = rng.integers(0, 70, 50)
    left, right = _runs(rows, at)
    for r, c, a, b in zip(rows, at, left, right):
        if not r[c]:
            continue
        k = 0
        while c - k - 1 >= 0 and r[c - k - 1]:
            k += 1
        assert a == k
        k = 0
        while c + k + 1 < len(r) and r[c + k + 1]:
            k += 1
        assert b == k


def test_evening_out_brings_a_dark_cast_frame_to_mid_grey_and_most_of_the_way_to_neutral():
    rng = np.random.default_rng(0)
    grey = rng.integers(90, 140, (120, 160, 1)).astype(np.float64)
    cast = np.clip(grey * np.array([0.45, 0.35, 0.28]), 0, 255).astype(np.uint8)  # dim and warm
    picture = (0, 0, 160, 120)
    r, g, b = light_gains(cast, picture)
    assert r < g < b  # the blue channel is lifted most
    before = cast.reshape(-1, 3).astype(np.float64).mean(axis=0)
    after = even_out(cast, picture).reshape(-1, 3).astype(np.float64).mean(axis=0)
    assert abs(after.mean() - 110.0) < 12.0
    assert after[0] / after[2] < 0.5 * (1.0 + before[0] / before[2])  # the cast at least halved


def test_a_frame_full_of_cone_keeps_its_orange():
    frame = np.full((100, 100, 3), (230, 80, 20), np.uint8)
    h, s, v = cv2.cvtColor(even_out(frame, (0, 0, 100, 100)), cv2.COLOR_RGB2HSV)[50, 50]
    assert 5 <= 2 * int(h) <= 40 and s > 0.6 * 255  # still a saturated orange, not "corrected" to grey
