"""Per-call cost of the trajectory controller's parts, on the calls of a real run.

One run of ``robomagellan_multi.fsm`` on a course records every call the
trajectory module makes to its route tracker, obstacle memory, avoider and
collision monitor, and every route projection (the localization's
``distance_from_route`` included), with copies of their arguments. The calls
are then replayed on fresh objects, in order (the avoider and the memory keep
state), a few times; each figure is the best replay's mean CPU time per call.

A whole run's profile is spread thin and the machine may be shared: these
figures move with the code, not with the neighbours.

    python benchmarks/trajectory_calls.py [--course default] [--repeats 3]

Figures only; nothing here is a test.
"""

from __future__ import annotations

import argparse
import copy
import io
import logging
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robomagellan.app import RunConfig, run  # noqa: E402
from robomagellan.functional import polyline  # noqa: E402
from robomagellan.functional.trajectory import avoidance, people, pursuit  # noqa: E402
from robomagellan.sim import SimBackend  # noqa: E402

#: (class, its methods to record); __init__ is recorded too, so a replay builds the same objects
RECORDED = (
    (pursuit.RouteTracker, ("__init__", "command", "reset")),
    (avoidance.ObstacleMemory, ("__init__", "remember", "body_points", "clear")),
    (avoidance.ReactiveAvoider, ("__init__", "adjust", "reset")),
    (avoidance.CollisionMonitor, ("__init__", "check")),
    (people.PersonTracker, ("__init__", "add", "people", "reset")),
    (polyline.Polyline, ("__init__", "project")),
)

Call = tuple[type, int, str, tuple, dict]


def record(course: str) -> list[Call]:
    """The calls of one run on ``course``, in order: (class, object id, method, args, kwargs)."""
    calls: list[Call] = []
    originals = []

    def recorder(cls: type, name: str, original: Callable) -> Callable:
        def wrapper(self, *args, **kwargs):
            calls.append((cls, id(self), name, copy.deepcopy(args), copy.deepcopy(kwargs)))
            return original(self, *args, **kwargs)
        return wrapper

    for cls, names in RECORDED:
        for name in names:
            original = cls.__dict__[name]
            originals.append((cls, name, original))
            setattr(cls, name, recorder(cls, name, original))
    try:
        backend = SimBackend(course, "bruce")
        report = run(RunConfig(behaviour="behaviours/robomagellan_multi.fsm", seed=1,
                               time_limit=backend.course.time_limit), backend=backend, out=io.StringIO()).as_dict()
    finally:
        for cls, name, original in originals:
            setattr(cls, name, original)
    print(f"{course}: {report['result']} after {report['sim_time_s']} s simulated, {len(calls):,} calls recorded")
    return calls


def replay(calls: list[Call]) -> tuple[Counter, Counter]:
    """CPU seconds and call counts per ``Class.method``, replaying ``calls`` on fresh objects."""
    objects: dict[int, object] = {}
    seconds: Counter = Counter()
    counts: Counter = Counter()
    for cls, key, name, args, kwargs in calls:
        if name == "__init__":
            objects[key] = obj = cls.__new__(cls)
        else:
            obj = objects.get(key)
            if obj is None:  # made before recording started (a dataclass default): a fresh one
                objects[key] = obj = cls()
        t0 = time.process_time()
        getattr(obj, name)(*args, **kwargs)
        seconds[f"{cls.__name__}.{name}"] += time.process_time() - t0
        counts[f"{cls.__name__}.{name}"] += 1
    return seconds, counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--course", default="default")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)
    calls = record(args.course)
    best: dict[str, float] = {}
    counts: Counter = Counter()
    for _ in range(args.repeats):
        seconds, counts = replay(calls)
        for name, s in seconds.items():
            best[name] = min(best.get(name, s), s)
    for name in sorted(best):
        if name.endswith(("__init__", "reset", "clear")):
            continue
        print(f"{name:28s} {counts[name]:7,d} calls  {1e6 * best[name] / counts[name]:7.1f} us per call  "
              f"{best[name]:6.3f} s in all")


if __name__ == "__main__":
    main()
