"""Where computed tables are kept between runs, and how a file there is written.

The planner's sites (:mod:`.planner_sites`) and the simulator's camera
tables (:mod:`.arrays`) are both things a run computes the same
way every time; both keep them under ``$ROBOMAGELLAN_CACHE`` (default
``~/.cache/robomagellan``; empty turns the keeping off). A file there is
written whole or not at all - several runs (a benchmark's, in parallel) may
read while one writes - and a cache that cannot be written costs only the
time to build next time, never a run.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import BinaryIO, Callable, TypeVar

from .. import fileio

log = logging.getLogger(__name__)

T = TypeVar("T")


def cache_dir() -> Path | None:
    """``$ROBOMAGELLAN_CACHE`` (empty: no cache), else ``~/.cache/robomagellan``; None without a home."""
    given = os.environ.get("ROBOMAGELLAN_CACHE")
    if given is not None:
        return Path(given) if given else None
    try:
        return Path.home() / ".cache" / "robomagellan"
    except RuntimeError:  # no home directory
        return None


def write_whole(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """``write(f)`` into ``path`` whole or not at all (:func:`robomagellan.fileio.write_whole`), its folder
    made first.

    Raises OSError when the directory cannot be made or written.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fileio.write_whole(path, write)


def load_or_build(path: Path | None, load: Callable[[Path], T], build: Callable[[], T],
                  store: Callable[[Path, T], None], what: str) -> T:
    """``load(path)``, or else ``build()`` - then ``store``d there for next time (``path`` None: no cache).

    A file that cannot be loaded (truncated, foreign, an older format) is
    rebuilt and replaced, with a warning; one that cannot be stored only
    costs the next run the build.
    """
    if path is None:
        return build()
    try:
        return load(path)
    except FileNotFoundError:
        pass
    except Exception as exc:  # truncated, or not ours: build anew
        log.warning("%s: %s unreadable (%s: %s); rebuilding it", what, path, type(exc).__name__, exc)
    value = build()
    try:
        store(path, value)
    except OSError as exc:
        log.info("%s: not kept (%s); the next run builds it again", what, exc)
    return value
