"""Freed memory goes back to the system, so a run's resident size follows what it holds.

A run builds and drops map-sized arrays (a C-space with each set of sonar
obstacles: ~30 MB on the competition field) in worker threads. glibc serves
big allocations with mmap, but after the first one is freed it raises its
mmap threshold to that size, so the next ones come from the thread's heap
arena and stay resident when freed: the process keeps 30-50 MB it no longer
uses (measured: peak 290 -> 240 MB over a three-cone run, the same run). A
fixed threshold keeps every array of a megabyte or more in its own mapping,
unmapped when freed - on the robot's 1 GB computer that matters more than
the microseconds an mmap costs, a few times a second at most.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter
THRESHOLD = 1 << 20  # bytes


def release_freed_memory() -> bool:
    """Fix glibc's mmap threshold at ``THRESHOLD`` (this process); False where there is no glibc."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others have no mallopt: nothing to tune
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, THRESHOLD))
