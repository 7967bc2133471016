"""Arrays the simulator computes identically in every run, kept on disk between runs.

The camera's sensor-noise patterns are a fixed function of the frame's size
and the noise level: ~4 million normal draws, the same bytes every time, and
most of the camera's start-up in a 10-second run; its background (sky and
textured grass) is a function of the camera and the light. They are kept in the
directory the planner keeps its sites in (``$ROBOMAGELLAN_CACHE``, default
``~/.cache/robomagellan``; empty turns it off), under a digest of everything
they depend on - numpy's version included, whose generator draws them. What
is loaded is what would have been built, so a run is the same run with or
without it; anything wrong with the cache (no home, a read-only disk, a
truncated file) costs only the time to build.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Callable

import numpy as np

from . import files
from .files import cache_dir, write_whole


def load_or_build(kind: str, key: tuple, build: Callable[[], np.ndarray], directory: Path | None = None) -> np.ndarray:
    """The array stored for ``kind`` and ``key`` (its repr is digested), or ``build()`` (then stored)."""
    directory = cache_dir() if directory is None else directory
    digest = hashlib.sha256(repr((kind, np.__version__) + tuple(key)).encode()).hexdigest()[:24]
    path = None if directory is None else directory / f"{kind}-{digest}.npy"
    return files.load_or_build(path, lambda p: np.load(p, allow_pickle=False), build,
                                     lambda p, a: write_whole(p, lambda f: np.save(f, a, allow_pickle=False)),
                                     "simulator cache")
