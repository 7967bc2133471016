"""The detector's learned weights: the shipped file, a file it cannot use, and ``train-detector`` making one.

Training runs here on a dozen frames of the synthetic renderer written as a
labelled folder (the format of ``/work/shared/vision-real``), without the
simulator's frames: small, but a real run of the same code.
"""

from __future__ import annotations

import dataclasses
import json
import math

import cv2
import numpy as np
import pytest

from robomagellan.cli import main
from robomagellan.functional.vision.camera import CameraMount
from robomagellan.functional.vision.classifier import averaged, fit_classifier
from robomagellan.functional.vision.detector import ConeDetector
from robomagellan.functional.vision.training import JUDGES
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


def _with(weights: DetectorWeights, path, **changes) -> None:
    """``weights`` saved to ``path`` with some of its parts or its ``about`` changed."""
    parts = dict(colour=weights.colour, classifier=weights.classifier, about=weights.about)
    DetectorWeights(**dict(parts, **changes)).save(path)


def test_check_retrains_a_file_as_it_says_it_was_made_and_finds_it_the_same(trained, capsys):
    folder, out = trained
    capsys.readouterr()
    assert main(["train-detector", str(folder), "--check", str(out)]) == 0
    assert "reproduced" in capsys.readouterr().out


def test_check_names_the_part_that_is_not_reproduced(trained, tmp_path, capsys):
    folder, out = trained
    weights = load_weights(out)
    changed = weights.classifier.hidden_weights.copy()
    changed[3, 2] += 0.01
    tampered = tmp_path / "tampered.npz"
    _with(weights, tampered, classifier=dataclasses.replace(weights.classifier, hidden_weights=changed))
    capsys.readouterr()
    assert main(["train-detector", str(folder), "--check", str(tampered)]) == 1
    said = capsys.readouterr().out
    assert "not reproduced" in said and "judge: differs by up to 0.01" in said
    assert "colour model" not in said


def test_check_says_when_the_photos_are_not_those_the_file_was_made_from(trained, tmp_path, capsys):
    folder, out = trained
    other = tmp_path / "other"
    labelled_folder(other, 12, seed=2)
    capsys.readouterr()
    assert main(["train-detector", str(other), "--check", str(out)]) == 1
    assert "are not those" in capsys.readouterr().out


def test_a_file_records_the_simulated_frames_and_check_sees_them_change(trained, tmp_path, capsys):
    """The simulated frames a file learnt from are recorded (version, digest, a sample); a file whose frames
    today's simulator no longer draws is not reproduced, and ``--check`` says that is why."""
    folder, _ = trained
    out = tmp_path / "with_sim.npz"
    assert main(["train-detector", str(folder), "--out", str(out), "--simulated", "6", "--seed", "3"]) == 0
    weights = load_weights(out)
    recorded = weights.about["simulated_frames"]
    assert recorded["count"] == 6 and len(recorded["sample"]) == 1 and len(recorded["sha256"]) == 64
    capsys.readouterr()
    assert main(["train-detector", str(folder), "--check", str(out)]) == 0
    other = dict(recorded, sha256="0" * 64, sample=["0" * 16])
    stale = tmp_path / "stale.npz"
    _with(weights, stale, about=dict(weights.about, simulated_frames=other))
    capsys.readouterr()
    assert main(["train-detector", str(folder), "--check", str(stale)]) == 1
    said = capsys.readouterr().out
    assert "other training frames" in said and "1 of 1 sampled frames differ" in said
    unpinned = tmp_path / "unpinned.npz"
    _with(weights, unpinned, about={k: v for k, v in weights.about.items() if k != "simulated_frames"})
    assert main(["train-detector", str(folder), "--check", str(unpinned)]) == 1
    assert "made before they were pinned" in capsys.readouterr().out


def test_averaged_judges_are_one_network_whose_logit_is_the_mean_of_theirs():
    """Judges with their own standardisations (trained on other boxes) folded into one network: its logit is
    their mean logit on any features, and it is what the trained file holds (``JUDGES`` of them side by side)."""
    rng = np.random.default_rng(5)
    features = rng.normal(size=(400, 12)).astype(np.float32)
    labels = (features[:, 0] + 0.5 * features[:, 3] > 0).astype(np.float32)
    judges = [fit_classifier(features[k::2] * (1.0 + k), labels[k::2], rng, hidden=4, epochs=3) for k in (0, 1)]
    mean = averaged(judges)
    probe = rng.normal(size=(50, 12)).astype(np.float32) * 1.5

    def logit(p):
        p = p.astype(np.float64)
        return np.log(p / (1.0 - p))

    np.testing.assert_allclose(logit(mean(probe)), np.mean([logit(j(probe)) for j in judges], axis=0), atol=1e-4)
    assert mean.hidden_weights.shape == (12, 8)


def test_the_trained_file_holds_the_averaged_judges(trained):
    _, out = trained
    assert load_weights(out).classifier.hidden_weights.shape[1] == JUDGES * 16


def test_train_detector_runs_numpys_blas_on_the_threads_the_shipped_file_was_made_on(trained, tmp_path,
                                                                                    monkeypatch):
    """OpenBLAS splits a product over its threads and the sums come out otherwise: train-detector runs the BLAS
    on ``BLAS_THREADS`` threads whatever the machine's default (here a machine of one, as a 1-core one would
    have), so the file is the same bit for bit wherever ``--check`` remakes it."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from robomagellan.mission import train_detector

    folder, _ = trained
    seen = []
    real = train_detector.fit_weights

    def recording(*args, **kwargs):
        seen.extend(pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas")
        return real(*args, **kwargs)

    monkeypatch.setattr(train_detector, "fit_weights", recording)
    with threadpool_limits(limits=1, user_api="blas"):
        assert main(["train-detector", str(folder), "--out", str(tmp_path / "w.npz"), "--simulated", "0"]) == 0
        assert {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"} == {1}
    assert seen and set(seen) == {train_detector.BLAS_THREADS} and train_detector.BLAS_THREADS == 2
