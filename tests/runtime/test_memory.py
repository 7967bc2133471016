"""Freed map-sized arrays go back to the system (runtime/memory.py), checked in a fresh process."""

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# A worker thread frees one big array (glibc then raises its mmap threshold), then builds and drops map-sized
# temporaries under a small array that stays: what it freed should not stay resident.
PROGRAM = textwrap.dedent("""
    import os, sys, threading
    import numpy as np
    from robomagellan.runtime.memory import release_freed_memory
    tuned = release_freed_memory() if sys.argv[1] == "tuned" else None
    def rss():
        return int(open(f"/proc/{os.getpid()}/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    keep = []
    def work():
        big = np.ones(9_000_000, np.uint8)
        del big
        for _ in range(6):
            arrays = [np.ones(2_250_000 + 1000 * i, np.uint8) for i in range(8)]
            keep.append(np.ones(1000, np.uint8))
            del arrays
    base = rss()
    t = threading.Thread(target=work)
    t.start()
    t.join()
    print(tuned, rss() - base)
""")


def resident_growth(mode: str) -> tuple[str, float]:
    done = subprocess.run([sys.executable, "-c", PROGRAM, mode], capture_output=True, text=True, cwd=ROOT,
                          check=True)
    tuned, growth = done.stdout.split()
    return tuned, float(growth)


def test_map_sized_temporaries_freed_in_a_thread_do_not_stay_resident():
    tuned, growth = resident_growth("tuned")
    assert tuned == "True"
    assert growth < 2.0, f"{growth:.1f} MB still resident after freeing ~130 MB of temporaries"


def test_during_a_run_the_objects_built_before_are_frozen_and_collections_are_rarer_then_all_is_restored():
    import gc

    from robomagellan.runtime.memory import RUN_COLLECTION_THRESHOLD, collector_for_a_run

    before, frozen_before = gc.get_threshold(), gc.get_freeze_count()
    built = [[k] for k in range(1000)]  # containers: what the collector tracks
    with collector_for_a_run():
        assert gc.get_threshold()[0] == RUN_COLLECTION_THRESHOLD > before[0]
        assert gc.get_freeze_count() >= frozen_before + len(built)
        cycle = [None]
        cycle[0] = cycle  # cyclic garbage made during the run is still collected
        del cycle
        assert gc.collect() >= 1
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0
