"""A folder of labelled cone photos (``labels.json`` + images), read for training and measuring the detector.

The format is the one of ``/work/shared/vision-real``: ``labels.json`` is a
list of ``{"file", "source", "boxes": [[x0, y0, x1, y1], ...], "tags": [...]}``
(optional ``ignore`` boxes count as neither hit nor miss, ``nontarget``
boxes are cones that are not targets), files under ``images/``. A team can
label its own camera's frames the same way and train on them.

Every photo is fitted into the camera's resolution (:class:`Letterbox`),
as ``detect`` does, and its boxes with it. Photos are grouped by where they
came from (their ``source``'s repository; a big one split in three by file
name), so that validation holds out whole sources.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..fileio import ConfigError
from ..functional.vision.letterbox import Letterbox
from ..functional.vision.training import LabelledFrame

#: sources with at least this many photos are split into SPLIT groups by file name
LARGE_SOURCE = 60
SPLIT = 3
#: sources with fewer photos than this share one group
SMALL_SOURCE = 5


@dataclass(frozen=True)
class LabelledPhoto:
    """One photo's labels (in its own pixels) and how it sits in the detector's frame."""

    file: str
    source: str
    tags: frozenset[str]
    boxes: tuple[tuple[float, float, float, float], ...]
    ignore: tuple[tuple[float, float, float, float], ...]
    nontarget: tuple[tuple[float, float, float, float], ...]
    letterbox: Letterbox
    labelled: LabelledFrame


def _boxes(path: Path, index: int, entry: dict, key: str) -> tuple[tuple[float, float, float, float], ...]:
    raw = entry.get(key, [])
    if not isinstance(raw, list):
        raise ConfigError(path, f"entry {index} ({entry.get('file')!r}): '{key}' must be a list of boxes")
    out = []
    for box in raw:
        if not (isinstance(box, list) and len(box) == 4 and all(isinstance(v, (int, float)) for v in box)
                and box[2] > box[0] and box[3] > box[1]):
            raise ConfigError(path, f"entry {index} ({entry.get('file')!r}): '{key}' box {box!r} is not "
                                    "[x0, y0, x1, y1] with x1 > x0 and y1 > y0")
        out.append(tuple(float(v) for v in box))
    return tuple(out)


def source_groups(entries: list[dict]) -> dict[str, str]:
    """The validation group of each file: its source repository, a big one split by file name."""
    repos = {e["file"]: str(e.get("source", "")).split(":")[0] or "unknown" for e in entries}
    counts: dict[str, int] = {}
    for repo in repos.values():
        counts[repo] = counts.get(repo, 0) + 1
    groups = {}
    for file, repo in repos.items():
        if counts[repo] >= LARGE_SOURCE:
            groups[file] = f"{repo}#{zlib.crc32(file.encode()) % SPLIT}"
        elif counts[repo] < SMALL_SOURCE:
            groups[file] = "small sources"
        else:
            groups[file] = repo
    return groups


def read_labelled_photos(folder: str | Path, frame_size: tuple[int, int]) -> list[LabelledPhoto]:
    """Every labelled photo of ``folder``, fitted into ``frame_size`` (width, height).

    ``ConfigError`` names the file and the entry for a missing or malformed label or image.
    """
    folder = Path(folder)
    path = folder / "labels.json"
    try:
        entries = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(path, "no labels.json in this folder (a list of {file, source, boxes, tags})") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(path, f"cannot read it: {exc}") from None
    if not isinstance(entries, list) or not all(isinstance(e, dict) and isinstance(e.get("file"), str)
                                                for e in entries):
        raise ConfigError(path, "must be a list of objects, each with a 'file'")
    groups = source_groups(entries)
    photos = []
    for index, entry in enumerate(entries):
        boxes = _boxes(path, index, entry, "boxes")
        ignore = _boxes(path, index, entry, "ignore")
        nontarget = _boxes(path, index, entry, "nontarget")
        image_path = folder / "images" / entry["file"]
        image = cv2.imread(str(image_path), cv2.IMREAD_COLOR)
        if image is None:
            raise ConfigError(image_path, f"cannot read the image of entry {index} of {path}")
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        fit = Letterbox.fit((image.shape[1], image.shape[0]), frame_size)
        labelled = LabelledFrame(fit.apply(image), tuple(fit.to_frame(b) for b in boxes),
                                 tuple(fit.to_frame(b) for b in ignore), tuple(fit.to_frame(b) for b in nontarget),
                                 fit.picture, groups[entry["file"]])
        photos.append(LabelledPhoto(entry["file"], str(entry.get("source", "")), frozenset(entry.get("tags", [])),
                                    boxes, ignore, nontarget, fit, labelled))
    return photos


def frame_array(photos: list[LabelledPhoto]) -> np.ndarray:
    """All the photos' frames as one array (N x H x W x 3), for timing."""
    return np.stack([p.labelled.frame for p in photos])
