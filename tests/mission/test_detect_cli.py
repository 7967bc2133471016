"""``python -m robomagellan detect``: pictures, folders and videos in; the detections as text, JSON and pictures.

The pictures are the synthetic renderer's (the project's own), written to a
temporary folder at sizes other than the camera's, so the boxes must come
back in each picture's own pixels.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from robomagellan.cli import main
from tests.functional.vision.cone_scenes import Cone, Distractor, Lighting, Scene, SceneCamera, SceneRenderer

#: Bruce's camera: 0.2 m high, 5 degrees down, 62.2 degrees across, 320 x 240
BRUCE = SceneCamera(width=320, height=240, horizontal_fov=math.radians(62.2), mount_height=0.2,
                    pitch=math.radians(5.0))


def render(cam: SceneCamera, cones=(), distractors=(), seed: int = 0):
    frame, truth = SceneRenderer(seed=seed).render(Scene(cam, Lighting(), "grass", tuple(cones), tuple(distractors)),
                                                   np.random.default_rng(seed))
    return frame, truth


def write(path, rgb) -> str:
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return str(path)


def run_json(capsys, *args) -> list[dict]:
    assert main(["detect", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def test_json_has_exactly_the_documented_shape_and_boxes_in_the_pictures_own_pixels(tmp_path, capsys):
    # Bruce's camera at twice its resolution: the command fits it to 320 x 240, and gives boxes back at 640 x 480
    cam = SceneCamera(width=640, height=480, horizontal_fov=BRUCE.horizontal_fov, mount_height=0.2,
                      pitch=math.radians(5.0))
    frame, truth = render(cam, [Cone(math.radians(8.0), 4.0)])
    out = run_json(capsys, write(tmp_path / "cone.png", frame))
    assert len(out) == 1
    entry = out[0]
    assert set(entry) == {"file", "width", "height", "geometry", "detections"}
    assert (entry["width"], entry["height"], entry["geometry"]) == (640, 480, "robot")
    assert entry["file"].endswith("cone.png")
    assert len(entry["detections"]) == 1
    d = entry["detections"][0]
    assert set(d) == {"box", "confidence", "bearing_deg", "distance_m"}
    assert iou(d["box"], truth[0].box) > 0.6  # the 640 x 480 box, not the 320 x 240 one
    assert d["bearing_deg"] == pytest.approx(8.0, abs=1.0)
    assert d["distance_m"] == pytest.approx(4.0, rel=0.15)
    assert 0.5 <= d["confidence"] <= 1.0


def test_unknown_geometry_gives_no_distance_and_says_so(tmp_path, capsys):
    frame, _ = render(BRUCE, [Cone(0.0, 3.0)])
    entry = run_json(capsys, write(tmp_path / "a.png", frame), "--geometry", "unknown")[0]
    assert entry["geometry"] == "unknown"
    assert entry["detections"] and all(d["distance_m"] is None for d in entry["detections"])


def test_a_picture_of_other_proportions_is_letterboxed_and_its_boxes_stay_its_own(tmp_path, capsys):
    # a square picture from another camera (the Trekking robot's frames are 640 x 640)
    cam = SceneCamera(width=480, height=480, horizontal_fov=math.radians(60.0), mount_height=0.3)
    frame, truth = render(cam, [Cone(-0.1, 3.0)])
    entry = run_json(capsys, write(tmp_path / "square.jpg", frame), "--geometry", "unknown")[0]
    assert (entry["width"], entry["height"]) == (480, 480)
    assert len(entry["detections"]) == 1
    assert iou(entry["detections"][0]["box"], truth[0].box) > 0.6


def test_a_folder_gives_one_entry_per_picture_skips_what_does_not_decode_and_draws_them(tmp_path, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    with_cone, _ = render(BRUCE, [Cone(0.1, 5.0)])
    empty, _ = render(BRUCE, [], [Distractor("ball", 0.0, 4.0, size=0.4)])
    write(folder / "1.png", with_cone)
    write(folder / "2.jpg", empty)
    (folder / "3.png").write_bytes(b"not a picture")
    (folder / "notes.txt").write_text("left alone")
    drawn = tmp_path / "drawn"
    assert main(["detect", str(folder), "--json", "--png", str(drawn)]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert [e["file"].rsplit("/", 1)[-1] for e in out] == ["1.png", "2.jpg"]
    assert len(out[0]["detections"]) == 1 and out[1]["detections"] == []
    assert "3.png" in captured.err and "skipped" in captured.err
    pictures = sorted(p.name for p in drawn.iterdir())
    assert pictures == ["1.png", "2.png"]
    picture = cv2.imread(str(drawn / "1.png"))
    assert picture.shape == (240, 320, 3)
    assert (picture != cv2.cvtColor(with_cone, cv2.COLOR_RGB2BGR)).any()  # the box is drawn in


def test_a_video_gives_one_entry_per_frame(tmp_path, capsys):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 240))
    assert writer.isOpened()
    for distance in (6.0, 5.0, 4.0):
        frame, _ = render(BRUCE, [Cone(0.0, distance)])
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    out = run_json(capsys, str(path))
    assert [e["file"].rsplit("#", 1)[-1] for e in out] == ["0", "1", "2"]
    distances = [e["detections"][0]["distance_m"] for e in out]
    assert distances[0] > distances[1] > distances[2]  # the cone comes closer
    assert run_json(capsys, str(path), "--frames", "2")[-1]["file"].endswith("#1")


def test_text_output_names_each_cone(tmp_path, capsys):
    frame, _ = render(BRUCE, [Cone(0.0, 4.0)])
    assert main(["detect", write(tmp_path / "c.png", frame)]) == 0
    text = capsys.readouterr().out
    assert "1 cone" in text and "bearing" in text and " m" in text


def junk(path) -> str:
    path.write_bytes(b"junk")
    return str(path)


def huge_png(path) -> str:
    """A few bytes whose header declares a 100000 x 100000 picture (40 GB decoded)."""
    import struct
    import zlib
    ihdr = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk)
    return str(path)


def empty_folder(path) -> str:
    path.mkdir()
    return str(path)


@pytest.mark.parametrize(("make", "message"), [
    (lambda tmp: str(tmp / "missing.png"), "no such file, folder or camera"),
    (lambda tmp: junk(tmp / "bad.png"), "cannot be read as an image"),
    (lambda tmp: huge_png(tmp / "huge.png"), "100000 x 100000 pixels"),
    (lambda tmp: empty_folder(tmp / "empty"), "no pictures in this folder"),
    (lambda tmp: junk(tmp / "clip.mp4"), "cannot open the video"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, make, message):
    assert main(["detect", make(tmp_path)]) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert len(captured.err.strip().splitlines()) == 1 and "Traceback" not in captured.err


def test_a_bad_robot_profile_or_weights_file_is_one_line_and_exit_2(tmp_path, capsys):
    frame, _ = render(BRUCE, [Cone(0.0, 4.0)])
    picture = write(tmp_path / "c.png", frame)
    assert main(["detect", picture, "--robot", "no_such_robot"]) == 2
    assert "no_such_robot" in capsys.readouterr().err
    (tmp_path / "w.npz").write_bytes(b"junk")
    assert main(["detect", picture, "--model", str(tmp_path / "w.npz")]) == 2
    err = capsys.readouterr().err
    assert "w.npz" in err and "Traceback" not in err
