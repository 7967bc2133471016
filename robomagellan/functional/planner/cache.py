"""A site's planner, built once per map and kept on disk.

Building the C-space, the passage tables and the roadmap of a 300 x 300 m
map takes 1.5 s and a transient ~150 MB; loading them back takes 0.05 s and
no transient. A robot drives the same site many times (and a simulation
runs it over many seeds), so the first run on a map keeps what it built
under ``$ROBOMAGELLAN_CACHE`` (default ``~/.cache/robomagellan``), keyed by
everything the tables depend on: the map's cells, resolution and origin,
the inflation and planner settings, and the planner's own source code (an
edited algorithm never meets tables built by the old one). What is loaded is
what would have been built, so a run is the same run with or without it.

Anything wrong with the cache - no home, a read-only disk, a truncated or
foreign file - costs only the time to build; it never stops a run.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
import tempfile
from pathlib import Path
from typing import Callable, TypeVar

import numpy as np

from robomagellan.geo.costmap import CostMap

log = logging.getLogger(__name__)

T = TypeVar("T")

#: bump when what is stored changes shape in a way the source digest would not show
FORMAT = 1
_MAGIC = b"robomagellan-planner-site\n"
_SOURCES = ("cspace.py", "rrt.py", "roadmap.py", "smoothing.py", "cache.py")
#: sites kept on disk, the most recently written
KEEP = 6


def cache_dir() -> Path | None:
    """Where sites are kept: ``$ROBOMAGELLAN_CACHE`` (empty: no cache), else ``~/.cache/robomagellan``."""
    given = os.environ.get("ROBOMAGELLAN_CACHE")
    if given is not None:
        return Path(given) if given else None
    try:
        return Path.home() / ".cache" / "robomagellan"
    except RuntimeError:  # no home directory
        return None


def _code_digest() -> bytes:
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    return h.digest()


def site_key(costmap: CostMap, *settings: object) -> str:
    """A digest of everything a site's tables depend on."""
    h = hashlib.sha256()
    h.update(f"{FORMAT}".encode())
    h.update(_code_digest())
    cost = np.ascontiguousarray(costmap.cost)
    h.update(f"{cost.shape} {cost.dtype} {costmap.resolution!r} {tuple(costmap.origin)!r}".encode())
    h.update(cost.tobytes())
    for s in settings:
        h.update(repr(s).encode())
    return h.hexdigest()[:32]


def load_or_build(key: str, build: Callable[[], T], directory: Path | None = None) -> T:
    """The site stored under ``key``, or ``build()`` (then stored for next time)."""
    directory = cache_dir() if directory is None else directory
    if directory is None:
        return build()
    path = directory / f"site-{key}.pickle"
    try:
        with open(path, "rb") as f:
            if f.read(len(_MAGIC)) == _MAGIC:
                return pickle.load(f)
            log.warning("planner cache: %s is not a planner site; rebuilding it", path)
    except FileNotFoundError:
        pass
    except Exception as exc:  # truncated, or written by an incompatible version: build anew
        log.warning("planner cache: %s unreadable (%s: %s); rebuilding it", path, type(exc).__name__, exc)
    site = build()
    _store(path, site)
    return site


def _store(path: Path, site: object) -> None:
    """Write ``site`` whole or not at all (a temporary file renamed), so a reader never sees half of it."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(_MAGIC)
                pickle.dump(site, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        _prune(path.parent)
    except OSError as exc:
        log.info("planner cache: not kept (%s); the next run builds the site again", exc)


def _prune(directory: Path) -> None:
    """Keep the ``KEEP`` most recently written sites: every edit of the planner's code or settings keys a
    new one, and the old ones would pile up (tens of MB each)."""
    sites = sorted(directory.glob("site-*.pickle"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    for old in sites[KEEP:]:
        old.unlink(missing_ok=True)
