"""A site's planner, built once per map and kept on disk.

Building the C-space, the passage tables and the roadmap of a 300 x 300 m
map takes 1.5 s and a transient ~150 MB; loading them back costs next to
nothing: the arrays are mapped from the file (copy-on-write), so a run reads
only the pages its routes touch, and its memory holds only those. A robot
drives the same site many times (and a simulation runs it over many seeds),
so the first run on a map keeps what it built
under ``$ROBOMAGELLAN_CACHE`` (default ``~/.cache/robomagellan``), keyed by
everything the tables depend on: the map's cells, resolution and origin,
the inflation and planner settings, and the planner's own source code (an
edited algorithm never meets tables built by the old one). What is loaded is
what would have been built, so a run is the same run with or without it.

Anything wrong with the cache - no home, a read-only disk, a truncated or
foreign file - costs only the time to build; it never stops a run.
"""

from __future__ import annotations

import array
import hashlib
import io
import mmap
import os
import pickle
import struct
from pathlib import Path
from typing import Callable, TypeVar

import numpy as np

from ..functional import planner
from ..functional.planner.cspace import InflationSettings
from ..functional.planner.rrt import PlannerSettings
from ..geo.costmap import CostMap
from . import files
from .files import cache_dir, write_whole

T = TypeVar("T")

#: bump when what is stored changes shape in a way the source digest would not show
FORMAT = 3
_MAGIC = b"robomagellan-planner-site 3\n"
#: after the magic: the pickle's length and the number of arrays' buffers, then each buffer's (offset, length)
_HEADER = struct.Struct("<QQ")
_ALIGN = 64
#: the planner's sources the tables are built by (an edited algorithm never meets tables built by the old one)
_PLANNER = Path(planner.__file__).resolve().parent
_SOURCES = ("cspace.py", "rrt.py", "roadmap.py", "smoothing.py")
#: sites kept on disk, the most recently written
KEEP = 6


def _code_digest() -> bytes:
    h = hashlib.sha256()
    for path in (*(_PLANNER / name for name in _SOURCES), Path(__file__).resolve()):
        h.update(path.read_bytes())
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


class PlannerSites:
    """The planner's ``SiteStore`` on disk: a site's tables loaded back, or built and kept for next time."""

    def __init__(self, directory: Path | None = None) -> None:
        """``directory``: where the sites are kept (default ``$ROBOMAGELLAN_CACHE``; None there: not kept)."""
        self.directory = cache_dir() if directory is None else directory

    def load_or_build(self, costmap: CostMap, inflation: InflationSettings, settings: PlannerSettings,
                      build: Callable[[], T]) -> T:
        """The site stored for these inputs, or ``build()`` (then stored for next time)."""
        key = site_key(costmap, inflation, settings)
        path = None if self.directory is None else self.directory / f"site-{key}.pickle"
        return files.load_or_build(path, _load, build, _store, "planner cache")


def _typed_array(typecode: str, values: np.ndarray) -> array.array:
    """A typed array again, from the view it was stored as (copied once out of the mapped file)."""
    out = array.array(typecode)
    out.frombytes(memoryview(np.ascontiguousarray(values)).cast("B"))
    return out


class _SitePickler(pickle.Pickler):
    """Pickles the planner's typed arrays (``array.array``: its scalar indexing from Python is several times
    faster than numpy's) as numpy views of their bytes, so that they go out of band and are mapped from the
    file (:func:`_load`) rather than copied inline, twice over on loading. The planner's classes know nothing
    of it."""

    def reducer_override(self, obj):
        if isinstance(obj, array.array):
            return _typed_array, (obj.typecode, np.frombuffer(obj, obj.typecode))
        return NotImplemented


def _load(path: Path) -> object:
    """The site in ``path``, its arrays mapped from the file, not read.

    The mapping is copy-on-write: the planner may write into an array it
    loaded (as into one it built) without touching the file or another run.
    """
    with open(path, "rb") as f:
        if f.read(len(_MAGIC)) != _MAGIC:
            raise ValueError("not a planner site of this version")
        size = os.fstat(f.fileno()).st_size
        mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_COPY)
    view = memoryview(mapped)
    start = len(_MAGIC)
    length, count = _HEADER.unpack_from(view, start)
    table = struct.unpack_from(f"<{2 * count}Q", view, start + _HEADER.size)
    body = start + _HEADER.size + 16 * count
    spans = [(body, length)] + list(zip(table[::2], table[1::2]))
    if any(offset + n > size for offset, n in spans):
        raise ValueError(f"truncated: {size} bytes where the header promises {max(o + n for o, n in spans)}")
    return pickle.loads(view[body:body + length], buffers=[view[o:o + n] for o, n in spans[1:]])


def _store(path: Path, site: object) -> None:
    """Write ``site`` whole or not at all (:func:`write_whole`), then prune the old sites.

    Its arrays are written out of band (pickle protocol 5), each aligned, so
    that :func:`_load` can map them instead of reading and copying them.
    """
    buffers: list[pickle.PickleBuffer] = []
    out = io.BytesIO()
    _SitePickler(out, protocol=5, buffer_callback=buffers.append).dump(site)
    data = out.getvalue()
    raws = [b.raw() for b in buffers]
    offset = len(_MAGIC) + _HEADER.size + 16 * len(raws) + len(data)
    table = []
    for raw in raws:
        offset += -offset % _ALIGN
        table += [offset, raw.nbytes]
        offset += raw.nbytes

    def write(f) -> None:
        f.write(_MAGIC)
        f.write(_HEADER.pack(len(data), len(raws)))
        f.write(struct.pack(f"<{len(table)}Q", *table))
        f.write(data)
        for raw, at in zip(raws, table[::2]):
            f.write(bytes(at - f.tell()))
            f.write(raw)

    write_whole(path, write)
    _prune(path.parent)


def _prune(directory: Path) -> None:
    """Keep the ``KEEP`` most recently written sites: every edit of the planner's code or settings keys a
    new one, and the old ones would pile up (tens of MB each)."""
    sites = sorted(directory.glob("site-*.pickle"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    for old in sites[KEEP:]:
        old.unlink(missing_ok=True)
