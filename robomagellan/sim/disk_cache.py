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
import logging
from pathlib import Path
from typing import Callable

import numpy as np

from ..cache_files import cache_dir, write_whole

log = logging.getLogger(__name__)


def load_or_build(kind: str, key: tuple, build: Callable[[], np.ndarray], directory: Path | None = None) -> np.ndarray:
    """The array stored for ``kind`` and ``key`` (its repr is digested), or ``build()`` (then stored)."""
    directory = cache_dir() if directory is None else directory
    if directory is None:
        return build()
    digest = hashlib.sha256(repr((kind, np.__version__) + tuple(key)).encode()).hexdigest()[:24]
    path = directory / f"{kind}-{digest}.npy"
    try:
        return np.load(path, allow_pickle=False)
    except FileNotFoundError:
        pass
    except Exception as exc:  # truncated, or not ours: build anew
        log.warning("simulator cache: %s unreadable (%s: %s); rebuilding it", path, type(exc).__name__, exc)
    array = build()
    _store(path, array)
    return array


def _store(path: Path, array: np.ndarray) -> None:
    """Write ``array`` whole or not at all (a temporary file renamed), so a reader never sees half of it."""
    try:
        write_whole(path, lambda f: np.save(f, array, allow_pickle=False))
    except OSError as exc:
        log.info("simulator cache: not kept (%s); the next run builds it again", exc)
