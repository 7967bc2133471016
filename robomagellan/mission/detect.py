"""``python -m robomagellan detect IMAGE|DIR|VIDEO|DEVICE``: what the robot's vision sees in your frames.

What a team runs on its own camera's pictures before trusting the robot's
fine approach to them: every cone the detector finds, with its bearing,
its distance (when the geometry is known) and its confidence, printed and
drawn into pictures.

- ``IMAGE``: one picture (any format OpenCV reads); ``DIR``: every picture
  in the folder (sorted by name; other files are left alone); ``VIDEO``: a
  video file, frame by frame; ``DEVICE``: a camera (``/dev/video0`` or its
  index ``0``), until ``--frames`` frames or Ctrl-C.
- Each picture is fitted into the robot's camera resolution as the robot
  would see it (scaled, letterboxed when its proportions differ); boxes are
  given back in the picture's own pixels.
- **Geometry.** By default the pictures are taken to be the robot's own
  camera's (``--robot``: its mount's height and pitch and its field of
  view): distances come from where a cone stands, and boxes the wrong size
  for where they stand are rejected. Pictures from any other camera need
  ``--geometry unknown``: no distance, no ground test, bearings from the
  profile's field of view (an assumption, said so).
- ``--json`` prints one JSON list, an object per picture:
  ``{"file", "width", "height", "geometry": "robot"|"unknown",
  "detections": [{"box": [x0, y0, x1, y1], "confidence", "bearing_deg",
  "distance_m"|null}]}``; ``--png OUT`` draws the detections (a file for one
  picture, a folder for several).

A path that does not exist, a picture or video that cannot be read, a
camera that does not open, a bad robot profile or weights file: one line
that says which and what to do, exit status 2. In a folder, a file that
does not decode is skipped with a warning.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..fileio import ConfigError
from ..fileio.images import read_image as read_image_checked
from ..functional.vision.camera import CameraMount
from ..functional.vision.detector import ConeDetector, Detection
from ..functional.vision.letterbox import Letterbox
from ..functional.vision.weights import WeightsError, load_weights

EXIT_OK, EXIT_BAD_INPUT = 0, 2
IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm", ".jp2"}
VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".webm", ".mpg", ".mpeg", ".m4v", ".wmv", ".flv"}


class InputError(Exception):
    """A path or device that cannot be read: the message is the one line the user sees."""


@dataclass(frozen=True)
class Picture:
    name: str
    #: H x W x 3 uint8 RGB, the picture's own size
    rgb: np.ndarray


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", metavar="IMAGE|DIR|VIDEO|DEVICE",
                   help="a picture, a folder of pictures, a video file, or a camera (/dev/video0 or its index 0)")
    p.add_argument("--robot", default="bruce", metavar="NAME|PATH",
                   help="the robot profile whose camera took the pictures: resolution, field of view, mount "
                        "(default bruce)")
    p.add_argument("--geometry", choices=("robot", "unknown"), default="robot",
                   help="'robot' (default): the pictures are the robot's camera's - distances and the ground "
                        "test; 'unknown': pictures from any other camera")
    p.add_argument("--png", metavar="OUT",
                   help="draw the detections: a PNG file for one picture, a folder for several")
    p.add_argument("--json", action="store_true", help="print one JSON list (an object per picture) instead of text")
    p.add_argument("--min-confidence", type=_share, default=0.5, metavar="C",
                   help="report detections from this confidence (default 0.5, what the robot counts as found)")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="a video or camera: stop after N frames (default: the whole video; a camera until Ctrl-C)")
    p.add_argument("--model", metavar="FILE.npz", help="the detector's weights (default: the shipped ones)")


def _share(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1), got {text!r}") from None
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1), got {text!r}")
    return value


# Reading -------------------------------------------------------------------------------------------------

def is_device(source: str) -> bool:
    return source.isdigit() or source.startswith("/dev/video")


#: the largest picture decoded: its header is read first, so a small file declaring a huge image is refused
#: before it takes gigabytes (a 48-megapixel camera's photo is within)
MAX_SIDE = 16384
MAX_PIXELS = 64_000_000


def read_image(path: Path) -> np.ndarray:
    """The picture as RGB; ``ConfigError`` says what is wrong with a file that is not one, or too big."""
    bgr = read_image_checked(path, "picture", colour=True, max_side=MAX_SIDE, max_pixels=MAX_PIXELS,
                             why="scale it down first (detect fits every picture to the camera's resolution)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def pictures(source: str, frames: int | None, warn) -> Iterator[Picture]:
    """The pictures of ``source``, one by one. Raises ``InputError`` (before the first) for a bad source."""
    if is_device(source):
        yield from _capture(source, frames, live=True)
        return
    path = Path(source)
    if not path.exists():
        raise InputError(f"{source}: no such file, folder or camera")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise InputError(f"{source}: no pictures in this folder ({', '.join(sorted(IMAGE_SUFFIXES))})")
        for file in files:
            try:
                rgb = read_image(file)
            except ConfigError as exc:
                warn(f"{exc}; skipped")
                continue
            yield Picture(str(file), rgb)
        return
    if path.suffix.lower() in VIDEO_SUFFIXES:
        yield from _capture(source, frames, live=False)
        return
    try:
        rgb = read_image(path)
    except ConfigError as exc:
        hint = (f" (a video needs one of {', '.join(sorted(VIDEO_SUFFIXES))})"
                if exc.detail.startswith("picture cannot be read as an image") else "")
        raise InputError(f"{exc}{hint}") from None
    yield Picture(str(path), rgb)


def _capture(source: str, frames: int | None, live: bool) -> Iterator[Picture]:
    from ..hardware.camera import open_capture

    capture = open_capture(source)
    if not capture.isOpened():
        what = "camera" if live else "video"
        raise InputError(f"{source}: cannot open the {what}" + (" (is it plugged in? ls /dev/video*)" if live else ""))
    try:
        index = 0
        while frames is None or index < frames:
            ok, image = capture.read()
            if not ok or image is None:
                if index == 0:
                    raise InputError(f"{source}: opened, but gives no frames")
                break
            if image.ndim == 2:
                image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
            yield Picture(f"{source}#{index}", cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2RGB))
            index += 1
    finally:
        capture.release()


# Output --------------------------------------------------------------------------------------------------

def detection_json(d: Detection, fit: Letterbox) -> dict:
    x, y, w, h = d.box
    x0, y0, x1, y1 = fit.to_source((x, y, x + w, y + h))
    return {"box": [round(x0, 1), round(y0, 1), round(x1, 1), round(y1, 1)],
            "confidence": round(d.confidence, 4), "bearing_deg": round(math.degrees(d.bearing), 2),
            "distance_m": None if d.distance is None else round(d.distance, 3)}


def describe(entry: dict) -> str:
    lines = [f"{entry['file']} ({entry['width']}x{entry['height']}, geometry {entry['geometry']}): "
             f"{len(entry['detections'])} cone{'s' if len(entry['detections']) != 1 else ''}"]
    for d in entry["detections"]:
        distance = "distance unknown" if d["distance_m"] is None else f"{d['distance_m']:.2f} m"
        lines.append(f"  box {d['box']}  confidence {d['confidence']:.2f}  bearing {d['bearing_deg']:+.1f} deg  "
                     f"{distance}")
    return "\n".join(lines)


def draw(rgb: np.ndarray, entry: dict) -> np.ndarray:
    """The picture (BGR, for writing) with each detection's box and its confidence, bearing and distance."""
    image = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    scale = max(1.0, max(image.shape[:2]) / 640.0)
    thickness = max(1, int(round(2 * scale)))
    for d in entry["detections"]:
        x0, y0, x1, y1 = (int(round(v)) for v in d["box"])
        cv2.rectangle(image, (x0, y0), (x1, y1), (0, 255, 0), thickness)
        text = f"{d['confidence']:.2f} {d['bearing_deg']:+.0f}deg" + (
            "" if d["distance_m"] is None else f" {d['distance_m']:.1f}m")
        size = 0.45 * scale
        (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, size, thickness)
        ty = y0 - 4 if y0 - th - 4 >= 0 else min(image.shape[0] - 2, y1 + th + 4)
        cv2.rectangle(image, (x0, ty - th - 2), (x0 + tw + 2, ty + base - 1), (0, 0, 0), cv2.FILLED)
        cv2.putText(image, text, (x0 + 1, ty), cv2.FONT_HERSHEY_SIMPLEX, size, (0, 255, 0), thickness, cv2.LINE_AA)
    label = f"geometry {entry['geometry']}: {len(entry['detections'])} cone(s)"
    cv2.putText(image, label, (6, image.shape[0] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45 * scale, (255, 255, 255),
                thickness, cv2.LINE_AA)
    return image


def png_path(out: Path, name: str, single: bool) -> Path:
    if single:
        return out
    stem = Path(name.replace("#", "-")).name
    return out / f"{Path(stem).stem if Path(stem).suffix.lower() in IMAGE_SUFFIXES else stem}.png"


# The command ---------------------------------------------------------------------------------------------

def main(args: argparse.Namespace) -> int:
    from ..robot.profile import load_robot

    def warn(text: str) -> None:
        print(f"warning: {text}", file=sys.stderr)

    try:
        camera = load_robot(args.robot).camera
        weights = load_weights(args.model) if args.model else None
    except (ConfigError, WeightsError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.frames is not None and args.frames < 1:
        print(f"--frames must be at least 1, got {args.frames}", file=sys.stderr)
        return EXIT_BAD_INPUT
    mount = None if args.geometry == "unknown" else CameraMount(camera.height, camera.pitch, camera.mount.x)
    detector = ConeDetector(mount, weights=weights)
    size = (camera.width, camera.height_px)
    single = not (Path(args.source).is_dir() or is_device(args.source)
                  or Path(args.source).suffix.lower() in VIDEO_SUFFIXES)
    out = Path(args.png) if args.png else None
    if out is not None and not single:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"{out}: cannot make the folder for the pictures: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    if mount is None and not args.json:
        print(f"geometry unknown: no distances and no ground test; bearings assume {args.robot}'s "
              f"{math.degrees(camera.hfov):.1f} degree field of view", file=sys.stderr)
    entries = []
    try:
        for picture in pictures(args.source, args.frames, warn):
            height, width = picture.rgb.shape[:2]
            fit = Letterbox.fit((width, height), size)
            if mount is not None and abs(width / height - size[0] / size[1]) > 0.02 and not entries:
                warn(f"{picture.name} is {width}x{height}, not in the proportions of {args.robot}'s "
                     f"{size[0]}x{size[1]} camera: the geometry assumes it is that camera's picture, letterboxed "
                     "(for another camera's pictures use --geometry unknown)")
            result = detector.detect(fit.apply(picture.rgb), camera.hfov, picture=fit.picture)
            entry = {"file": picture.name, "width": width, "height": height, "geometry": result.geometry,
                     "detections": [detection_json(d, fit) for d in result.detections
                                    if d.confidence >= args.min_confidence]}
            entries.append(entry)
            if not args.json:
                print(describe(entry), flush=True)
            if out is not None:
                target = png_path(out, picture.name, single)
                if not cv2.imwrite(str(target), draw(picture.rgb, entry)):
                    print(f"{target}: cannot write the picture", file=sys.stderr)
                    return EXIT_BAD_INPUT
    except InputError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        pass  # a camera runs until Ctrl-C: what was seen is still printed
    if args.json:
        json.dump(entries, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return EXIT_OK
