"""OpenCV's thread pool during a simulated run: one thread, the loop's own.

A simulation does all its work on the event loop's thread by design: on an
unpaced virtual clock an offloaded job runs inline, so that virtual time
cannot move while it runs (``clock.py``). OpenCV would still spread each call
of the simulated camera and of the cone detector (320 x 240 frames, tens of
microseconds a call) over a pool of one thread per core, and its workers
spin while they wait. Measured on the 2-core machine, ``fine_approach``: the
same wall time for a run alone, 18 % more CPU time; two runs side by side
(``benchmarks/mission.py``, a team's sweep over seeds) take that CPU from
each other. On the robot the pool stays as OpenCV sets it: there detection
runs in a worker thread, next to the loop.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def opencv_on_one_thread() -> Iterator[None]:
    """Within: OpenCV calls run on the calling thread; its pool is restored after."""
    import cv2

    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)
