"""The detector's learned weights: the shipped file, a file it cannot use, and ``train-detector`` making one.

Training runs here on a dozen frames of the synthetic renderer written as a
labelled folder (the format of ``/work/shared/vision-real``), without the
simulator's frames: small, but a real run of the same code.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from robomagellan.cli import main
from robomagellan.functional.vision.camera import CameraMount
from robomagellan.functional.vision.detector import ConeDetector
from robomagellan.functional.vision.colour import ColourMap
from robomagellan.functional.vision.features import FrameMaps, box_features
from robomagellan.functional.vision.training import iou_matrix
from robomagellan.functional.vision.weights import (
    DEFAULT_WEIGHTS,
    DetectorWeights,
    WeightsError,
    default_weights,
    load_weights,
)
from tests.functional.vision.cone_scenes import Cone, Distractor, Lighting, Scene, SceneCamera, SceneRenderer

CAM = SceneCamera(width=320, height=240, horizontal_fov=math.radians(62.2), mount_height=0.2, pitch=math.radians(5.0))


def test_the_shipped_weights_are_small_and_shared_read_only():
    assert DEFAULT_WEIGHTS.stat().st_size < 1024 * 1024  # the bound: under 1 MB
    weights = default_weights()
    assert weights.about["photos"] > 0 and weights.about["cones"] > 0
    with pytest.raises(ValueError):
        weights.classifier.hidden_weights[0, 0] = 1.0  # one copy for every detector: nobody may change it


def test_a_file_that_is_not_weights_says_what_to_do(tmp_path):
    junk = tmp_path / "w.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(WeightsError, match="cannot read"):
        load_weights(junk)
    np.savez(tmp_path / "other.npz", format=np.array(99))
    with pytest.raises(WeightsError, match="retrain it"):
        load_weights(tmp_path / "other.npz")


def labelled_folder(path, frames: int, seed: int) -> None:
    """Synthetic frames with one or two cones and a distractor, and their labels.json."""
    rng = np.random.default_rng(seed)
    renderer = SceneRenderer(seed=seed)
    (path / "images").mkdir(parents=True)
    entries = []
    for k in range(frames):
        cones = [Cone(float(rng.uniform(-0.4, 0.4)), float(rng.uniform(1.5, 7.0)))
                 for _ in range(int(rng.integers(1, 3)))]
        distractors = (Distractor(("box", "ball", "pole")[k % 3], float(rng.uniform(-0.4, 0.4)), 5.0, size=0.4),)
        frame, truth = renderer.render(Scene(CAM, Lighting(), ("grass", "asphalt")[k % 2], tuple(cones),
                                             distractors), rng)
        name = f"{k}.png"
        cv2.imwrite(str(path / "images" / name), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        entries.append({"file": name, "source": f"synthetic:{k % 2}", "tags": ["synthetic"],
                        "boxes": [list(t.box) for t in truth if t.fully_visible]})
    (path / "labels.json").write_text(json.dumps(entries))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("labelled")
    labelled_folder(folder, 12, seed=1)
    out = folder / "weights.npz"
    assert main(["train-detector", str(folder), "--out", str(out), "--simulated", "0", "--seed", "3"]) == 0
    return folder, out


def test_train_detector_writes_weights_the_detector_loads_and_finds_cones_with(trained, capsys):
    _, out = trained
    weights = load_weights(out)
    assert weights.about["photos"] == 12 and weights.about["simulated"] == 0
    frame, truth = SceneRenderer(seed=9).render(Scene(CAM, Lighting(), "grass", (Cone(0.1, 4.0),), ()),
                                                np.random.default_rng(9))
    best = ConeDetector(CameraMount(height=0.2, pitch=math.radians(5.0)), weights=weights).detect(
        frame, CAM.horizontal_fov).best
    assert best is not None and best.confidence >= 0.5
    assert best.bearing == pytest.approx(0.1, abs=math.radians(1.0))


def test_the_same_photos_and_seed_give_the_same_weights(trained, tmp_path):
    folder, first = trained
    again = tmp_path / "again.npz"
    assert main(["train-detector", str(folder), "--out", str(again), "--simulated", "0", "--seed", "3"]) == 0
    a, b = load_weights(first), load_weights(again)
    np.testing.assert_array_equal(a.colour.table, b.colour.table)
    np.testing.assert_array_equal(a.classifier.hidden_weights, b.classifier.hidden_weights)
    np.testing.assert_array_equal(a.classifier.output_weights, b.classifier.output_weights)
    np.testing.assert_array_equal(a.refiner.hidden_weights, b.refiner.hidden_weights)
    np.testing.assert_array_equal(a.refiner.output_weights, b.refiner.output_weights)
    np.testing.assert_array_equal(a.refined_judge.hidden_weights, b.refined_judge.hidden_weights)
    np.testing.assert_array_equal(a.refined_judge.output_weights, b.refined_judge.output_weights)


def test_the_refiner_trained_puts_a_piece_of_a_cone_back_on_the_cone(trained):
    """Boxes cut short of a cone (its tip or its base left out, a side in the shade) are moved towards the
    cone's box by the refiner learned from the labelled frames - on frames it was not trained on."""
    _, out = trained
    weights = load_weights(out)
    renderer, rng = SceneRenderer(seed=21), np.random.default_rng(21)
    before, after = [], []
    for k in range(6):
        frame, truth = renderer.render(Scene(CAM, Lighting(), ("grass", "asphalt")[k % 2],
                                             (Cone(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(2.0, 5.0))),),
                                             ()), rng)
        cone = np.array(truth[0].box, np.float64)
        w, h = cone[2] - cone[0], cone[3] - cone[1]
        pieces = np.round(cone + np.array([[0, 0.3 * h, 0, 0], [0, 0, 0, -0.3 * h], [0.25 * w, 0, 0, 0],
                                           [0, 0.2 * h, -0.2 * w, 0]])).astype(np.int32)
        prob, lum, sat = ColourMap(weights.colour).maps(frame, (0, 0, CAM.width, CAM.height))
        maps = FrameMaps.of(prob, lum, sat)
        moved = weights.refiner(pieces, box_features(maps, pieces), CAM.width, CAM.height)
        before += list(iou_matrix(pieces, cone[None])[:, 0])
        after += list(iou_matrix(moved, cone[None])[:, 0])
    assert np.mean(after) > np.mean(before) + 0.1, (np.mean(before), np.mean(after))


def test_the_refined_boxes_judge_is_saved_and_a_file_without_one_judges_them_with_the_proposals_judge(
        trained, tmp_path):
    """The refined boxes' judge round-trips through the file; a file made before it existed (a refiner, no
    judge of its own) loads and scores refined boxes with the proposals' judge."""
    _, out = trained
    weights = load_weights(out)
    assert weights.refined_judge is not None and weights.judge_of_refined is weights.refined_judge
    assert not np.array_equal(weights.refined_judge.hidden_weights, weights.classifier.hidden_weights)
    older = tmp_path / "older.npz"
    DetectorWeights(weights.colour, weights.classifier, weights.refiner, None, weights.about).save(older)
    loaded = load_weights(older)
    assert loaded.refiner is not None and loaded.refined_judge is None
    assert loaded.judge_of_refined is loaded.classifier


def test_training_on_a_base_keeps_its_colour_model_and_judge_and_learns_the_refiner(trained, tmp_path):
    """``--base``: the proposals are judged exactly as by the base file (its colour model and judge, bit for
    bit); the refiner and the refined boxes' judge are learned anew, and the file says what it was based on."""
    folder, first = trained
    base = tmp_path / "base.npz"
    weights = load_weights(first)
    DetectorWeights(weights.colour, weights.classifier, None, None, weights.about).save(base)
    out = tmp_path / "on_base.npz"
    assert main(["train-detector", str(folder), "--out", str(out), "--simulated", "0", "--seed", "4",
                 "--base", str(base)]) == 0
    made = load_weights(out)
    np.testing.assert_array_equal(made.colour.table, weights.colour.table)
    np.testing.assert_array_equal(made.classifier.hidden_weights, weights.classifier.hidden_weights)
    assert made.refiner is not None and made.refined_judge is not None
    assert made.about["base"]["file"] == "base.npz"
    assert main(["train-detector", str(folder), "--out", str(out), "--base", str(tmp_path / "none.npz")]) == 2


def test_weights_without_a_refiner_load_and_judge_the_proposals_alone(tmp_path):
    """A weights file of the format without a box refiner (a team's older file) still loads and detects."""
    shipped = default_weights()
    old = tmp_path / "old.npz"
    DetectorWeights(shipped.colour, shipped.classifier, None, None, shipped.about).save(old)
    weights = load_weights(old)
    assert weights.refiner is None
    frame, _ = SceneRenderer(seed=4).render(Scene(CAM, Lighting(), "grass", (Cone(0.0, 3.0),), ()),
                                            np.random.default_rng(4))
    result = ConeDetector(None, weights=weights).detect(frame, CAM.horizontal_fov, trace=True)
    assert result.best is not None
    assert all(c.kind != "refined" for c in result.trace.candidates)


@pytest.mark.parametrize(("setup", "message"), [
    (lambda p: None, "no labels.json"),
    (lambda p: (p / "labels.json").write_text("{not json"), "cannot read it"),
    (lambda p: (p / "labels.json").write_text('[{"file": "a.png", "boxes": [[5, 5, 1, 1]]}]'), "is not [x0, y0, x1, y1]"),
    (lambda p: (p / "labels.json").write_text('[{"file": "a.png", "boxes": []}]'), "cannot read the image"),
])
def test_a_bad_labelled_folder_is_one_line_and_exit_2(tmp_path, capsys, setup, message):
    setup(tmp_path)
    assert main(["train-detector", str(tmp_path), "--out", str(tmp_path / "w.npz"), "--simulated", "0"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
