"""A tune on one shipped course, then its best parameters against the defaults on 20 seeds it never saw.

``python -m robomagellan tune robomagellan.fsm`` over the trajectory's and
the approach's speeds and lookahead (the space below) on one course, seeds
0..S-1, then ``sweep --params BEST --baseline-params none`` on seeds S..S+19:
the success and the median score of both, and the seed-by-seed count. A
search over a few seeds also finds their luck; only fresh seeds tell what
the parameters are worth.

    python benchmarks/tune.py [--course competition_field/default] [--seeds 4] [--trials 12] [--jobs 2]
                              [--scheduler tcp://HOST:8786]

Goal (issue 21): on the fresh seeds, success not lower than the defaults'
and the median score lower.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.cli import main as cli  # noqa: E402

BEHAVIOUR = str(ROOT / "behaviours" / "robomagellan.fsm")
SPACE = """\
trajectory:
  max_speed: [0.8, 1.6]
  max_accel: [0.5, 1.5]
  lookahead_time: [1.0, 2.5]
approach:
  max_speed: [0.6, 1.2]
"""
CHECK_SEEDS = 20


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--course", default="competition_field/default")
    parser.add_argument("--seeds", type=int, default=4, help="seeds per trial (default 4)")
    parser.add_argument("--trials", type=int, default=12, help="trials (default 12)")
    parser.add_argument("--jobs", type=int, default=None, help="runs at a time on this machine")
    parser.add_argument("--scheduler", default=None, help="a Dask scheduler instead of this machine")
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="robomagellan-bench-tune-"))
    os.environ["ROBOMAGELLAN_CACHE"] = str(folder / "cache")
    where = (["--scheduler", args.scheduler] if args.scheduler else []) + (["--jobs", str(args.jobs)]
                                                                         if args.jobs else [])
    try:
        (folder / "space.yaml").write_text(SPACE, encoding="utf-8")
        best = folder / "best.yaml"
        status = cli(["tune", BEHAVIOUR, "--space", str(folder / "space.yaml"), "--course", args.course,
                      "--seeds", str(args.seeds), "--trials", str(args.trials), "--check-seeds", "0",
                      "--write", str(best), *where])
        assert status == 0, f"tune ended with status {status}"
        print(best.read_text(encoding="utf-8"))
        report = folder / "check.json"
        cli(["sweep", BEHAVIOUR, "--params", str(best), "--baseline-params", "none", "--course", args.course,
             "--seeds", str(CHECK_SEEDS), "--first-seed", str(args.seeds), "--report", str(report), *where])
        data = json.loads(report.read_text())
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    tuned, default = (next(iter(data[key].values())) for key in ("courses", "baseline_courses"))
    seeds = f"{args.seeds}..{args.seeds + CHECK_SEEDS - 1}"
    print(f"\n{args.course}, {CHECK_SEEDS} fresh seeds ({seeds}), after {args.trials} trials x {args.seeds} seeds")
    print(f"{'parameters':<12}{'success':>9}{'median score':>14}{'collisions':>12}")
    for name, s in (("tuned", tuned), ("defaults", default)):
        score = "-" if s["median_score"] is None else f"{s['median_score']:.1f}"
        print(f"{name:<12}{s['success_rate']:>8.0%} {score:>14}{s['collisions']:>12}")
    c = next(iter(data["comparison"].values()))
    print(f"seed by seed: better {c['better']}, worse {c['worse']}, same {c['same']}")
    success_ok = tuned["success_rate"] >= default["success_rate"]
    score_ok = (tuned["median_score"] is not None and default["median_score"] is not None
                and tuned["median_score"] < default["median_score"])
    print(f"goals: success not lower {'met' if success_ok else 'NOT met'}, median score lower "
          f"{'met' if score_ok else 'NOT met'}")


if __name__ == "__main__":
    main()
