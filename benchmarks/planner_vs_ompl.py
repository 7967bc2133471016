"""Our bidirectional RRT against OMPL's RRTConnect + simplifySolution(), and a reference shortest route.

    python benchmarks/planner_vs_ompl.py                 # generated sites + maps/*/map.yaml
    python benchmarks/planner_vs_ompl.py --queries 10 --sites forest
    python benchmarks/planner_vs_ompl.py --sites shipped --maps ../sim/maps/*/map.yaml

Both planners see the same inflated grid (robot radius 0.35 m, no margin):
ours through its C-space, OMPL through a state validity checker that looks
the state up in the same boolean grid, with the motion checked every
``--ompl-resolution`` cells - by default twice: every cell (OMPL's usual
setting, fastest, but its paths then clip blocked cells between checks) and
every quarter cell (the verification's own step: its paths are valid, which
is what ours guarantee). The reference is grid Dijkstra (16-connected) on
that grid, string-pulled until no vertex can be dropped.

Every returned path is verified here, independently of the planner that
made it: it must start and end at the query's points, every point at
quarter-cell steps along it must be in a free cell, and its length is
recomputed. Per map it prints the success rate within 1 s, the median and
p90 planning time (query only: map loading, inflation and each planner's
setup excluded) and the median and p90 length ratio to the reference.
Planning times are wall-clock on a shared machine: compare the two planners
within one run, not across runs.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from planner_sites import SITES  # noqa: E402

from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings  # noqa: E402
from robomagellan.functional.planner.reference import ReferenceGraph  # noqa: E402
from robomagellan.functional.planner.rrt import PlannerSettings, RoutePlanner  # noqa: E402
from robomagellan.geo.costmap import CostMap, load_map  # noqa: E402

ROBOT_RADIUS = 0.35
LIMIT_S = 1.0


@dataclass
class Outcome:
    ok: bool = False
    valid: bool = False
    time_s: float = math.inf
    length_m: float = math.inf
    problem: str = ""


@dataclass
class Tally:
    outcomes: list[Outcome] = field(default_factory=list)
    ratios: list[float] = field(default_factory=list)

    def add(self, outcome: Outcome, reference_m: float) -> None:
        self.outcomes.append(outcome)
        if outcome.ok and outcome.valid:
            self.ratios.append(outcome.length_m / reference_m)

    def row(self, name: str) -> str:
        n = len(self.outcomes)
        good = sum(o.ok and o.valid and o.time_s <= LIMIT_S for o in self.outcomes)
        invalid = sum(o.ok and not o.valid for o in self.outcomes)
        times = np.array([o.time_s for o in self.outcomes]) * 1000
        ratios = np.array(self.ratios) if self.ratios else np.array([math.nan])
        return (f"  {name:<8} {good:>3}/{n:<3} {100 * good / n:5.0f} %  {invalid:>7}  "
                f"{np.median(times):8.1f} {np.percentile(times, 90):8.1f}  "
                f"{np.median(ratios):6.3f} {np.percentile(ratios, 90):6.3f} {np.max(ratios):6.3f}")

    def median_time(self) -> float:
        return float(np.median([o.time_s for o in self.outcomes]))


def verify(cs: ConfigurationSpace, path: np.ndarray, start, goal, reported_m: float) -> str:
    """Why a returned path is not acceptable ('' when it is)."""
    if len(path) < 2:
        return "fewer than 2 points"
    if math.dist(path[0], start) > 1e-6 or math.dist(path[-1], goal) > 1e-6:
        return f"ends {tuple(path[0])} -> {tuple(path[-1])} are not the query's"
    step = cs.resolution / 4
    for (x0, y0), (x1, y1) in zip(path, path[1:]):
        n = max(int(math.ceil(math.hypot(x1 - x0, y1 - y0) / step)), 1)
        t = np.linspace(0.0, 1.0, n + 1)
        gx, gy = cs.to_grid(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        i, j = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
        inside = (i >= 0) & (i < cs.width) & (j >= 0) & (j < cs.height)
        if not inside.all():
            return "leaves the map"
        if not cs.free[j, i].all():
            k = int(np.argmin(cs.free[j, i]))
            return f"crosses a blocked cell at ({x0 + t[k] * (x1 - x0):.2f}, {y0 + t[k] * (y1 - y0):.2f})"
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    if abs(length - reported_m) > 1e-6 * max(1.0, length):
        return f"reported length {reported_m:.3f} m but the path is {length:.3f} m"
    return ""


def make_queries(cs: ConfigurationSpace, rng: np.random.Generator, count: int, min_distance: float):
    """Random connected start/goal pairs in free cells, at least ``min_distance`` m apart."""
    jj, ii = np.nonzero(cs.free)
    out = []
    while len(out) < count:
        a, b = rng.integers(ii.size, size=2)
        p = tuple(float(v) for v in cs.to_map(ii[a] + rng.random(), jj[a] + rng.random()))
        q = tuple(float(v) for v in cs.to_map(ii[b] + rng.random(), jj[b] + rng.random()))
        if math.dist(p, q) >= min_distance and cs.region_of(*p) == cs.region_of(*q):
            out.append((p, q))
    return out


class Ompl:
    """RRTConnect + simplifySolution() on the same inflated grid."""

    def __init__(self, cs: ConfigurationSpace, resolution_cells: float) -> None:
        import ompl.base as ob
        import ompl.geometric as og
        import ompl.util as ou

        ou.setLogLevel(ou.LogLevel.LOG_NONE)
        self.cs = cs
        ox, oy, yaw = cs.costmap.origin
        if yaw != 0.0:
            raise SystemExit("the OMPL side of this benchmark assumes maps with origin yaw 0")
        w, h = cs.costmap.size_m
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, ox)
        bounds.setHigh(0, ox + w - 1e-6)
        bounds.setLow(1, oy)
        bounds.setHigh(1, oy + h - 1e-6)
        space.setBounds(bounds)
        free = cs.free
        inv = 1.0 / cs.resolution

        def valid(state) -> bool:
            return bool(free[int((state[1] - oy) * inv), int((state[0] - ox) * inv)])

        self.space = space
        self.setup = og.SimpleSetup(space)
        self.setup.setStateValidityChecker(valid)
        si = self.setup.getSpaceInformation()
        si.setStateValidityCheckingResolution(resolution_cells * cs.resolution / space.getMaximumExtent())
        self.setup.setPlanner(og.RRTConnect(si))
        self.setup.setup()

    def plan(self, start, goal) -> tuple[bool, float, np.ndarray, float]:
        s = self.space.allocState()
        s[0], s[1] = start
        g = self.space.allocState()
        g[0], g[1] = goal
        self.setup.clear()
        self.setup.setStartAndGoalStates(s, g)
        began = time.perf_counter()
        solved = self.setup.solve(LIMIT_S)
        exact = self.setup.haveExactSolutionPath()
        if exact:
            self.setup.simplifySolution()
        elapsed = time.perf_counter() - began
        if not (solved and exact):
            return False, elapsed, np.zeros((0, 2)), math.inf
        path = self.setup.getSolutionPath()
        points = np.array([(st[0], st[1]) for st in path.getStates()])
        return True, elapsed, points, float(path.length())


def sites(names: list[str], seed: int, extra: list[str]) -> list[tuple[str, CostMap]]:
    out = []
    for name in names:
        if name == "shipped":
            for yaml_path in sorted((ROOT / "maps").glob("*/map.yaml")):
                out.append((yaml_path.parent.name, load_map(yaml_path)))
        else:
            out.append((name, SITES[name](np.random.default_rng(seed))))
    for yaml_path in extra:
        out.append((Path(yaml_path).parent.name, load_map(yaml_path)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sites", default="forest,maze,campus,shipped",
                        help="comma-separated: forest, maze, campus, shipped (maps/*/map.yaml)")
    parser.add_argument("--queries", type=int, default=25, help="queries per map (default 25)")
    parser.add_argument("--min-distance", type=float, default=50.0, help="least start-goal distance, m")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--ompl-resolution", default="1,0.25",
                        help="OMPL motion-check steps in cells, comma-separated (default 1,0.25; 0.25 is the "
                             "verification's step)")
    parser.add_argument("--maps", nargs="*", default=[], help="more map.yaml files to benchmark")
    args = parser.parse_args()

    resolutions = [float(r) for r in args.ompl_resolution.split(",")]
    print(f"robot radius {ROBOT_RADIUS} m, no margin; time limit {LIMIT_S} s; {args.queries} queries per map, "
          f"start and goal >= {args.min_distance:g} m apart; OMPL checks motions every "
          f"{' and every '.join(f'{r:g}' for r in resolutions)} cell(s); paths verified at quarter-cell steps")
    header = ("  planner    success (<=1 s)  invalid  time ms: median    p90  "
              "length / reference: median    p90    max")
    ompl_names = [f"ompl {r:g}" for r in resolutions]
    verdict = []
    for name, costmap in sites(args.sites.split(","), args.seed, args.maps):
        began = time.perf_counter()
        cs = ConfigurationSpace(costmap, InflationSettings(robot_radius=ROBOT_RADIUS, margin=0.0, cost_weight=0.0))
        ours = RoutePlanner(cs, PlannerSettings(time_limit_s=LIMIT_S))
        setup_s = time.perf_counter() - began
        ompls = [Ompl(cs, r) for r in resolutions]
        reference = ReferenceGraph(cs)
        queries = make_queries(cs, np.random.default_rng(args.seed + 100), args.queries, args.min_distance)
        tallies = {who: Tally() for who in ["ours", *ompl_names]}
        problems = []
        reference_s = 0.0
        for k, (p, q) in enumerate(queries):
            t0 = time.perf_counter()
            ref = reference.route(p, q)
            reference_s += time.perf_counter() - t0
            if not ref.ok:
                problems.append(f"query {k + 1}: reference found no route: {ref.reason}")
                continue
            result = ours.plan(p, q, np.random.default_rng(args.seed * 1000 + k))
            mine = Outcome(result.ok, False, result.time_s, result.length_m)
            if result.ok:
                mine.problem = verify(cs, result.path, p, q, result.length_m)
                mine.valid = not mine.problem
            else:
                mine.problem = result.reason
            outcomes = {"ours": mine}
            for who, ompl in zip(ompl_names, ompls):
                ok, elapsed, path, length = ompl.plan(p, q)
                theirs = Outcome(ok, False, elapsed, length)
                if ok:
                    theirs.problem = verify(cs, path, p, q, length)
                    theirs.valid = not theirs.problem
                else:
                    theirs.problem = "no exact solution"
                outcomes[who] = theirs
            for who, o in outcomes.items():
                tallies[who].add(o, ref.length_m)
                if o.problem:
                    problems.append(f"query {k + 1} {who}: {o.problem}")
        print(f"\n{name}: {cs.width} x {cs.height} cells at {cs.resolution:g} m; our setup {setup_s:.2f} s; "
              f"reference {reference_s / max(len(queries), 1):.2f} s per query")
        print(header)
        for who, tally in tallies.items():
            print(tally.row(who))
        for line in problems:
            print(f"    {line}")
        mt = tallies["ours"].median_time()
        ratios = np.array(tallies["ours"].ratios) if tallies["ours"].ratios else np.array([math.inf])
        n = len(tallies["ours"].outcomes)
        good = sum(o.ok and o.valid and o.time_s <= LIMIT_S for o in tallies["ours"].outcomes)
        invalid = sum(o.ok and not o.valid for o in tallies["ours"].outcomes)
        time_ratios = [mt / tallies[who].median_time() for who in ompl_names]
        verdict.append((name, time_ratios, float(np.median(ratios)), float(np.percentile(ratios, 90)), good == n,
                        invalid == 0))
    print("\nbars: our median time <= 0.5 x OMPL's, median length <= 1.05 x reference, p90 <= 1.2 x, "
          "100 % success within 1 s, no invalid path")
    for name, time_ratios, median, p90, all_ok, none_invalid in verdict:
        marks = [(f"time vs {who}", ratio <= 0.5, f"{ratio:.2f} x") for who, ratio in zip(ompl_names, time_ratios)]
        marks += [("median", median <= 1.05, f"{median:.3f}"), ("p90", p90 <= 1.2, f"{p90:.3f}"),
                  ("success", all_ok, "100 %" if all_ok else "< 100 %"),
                  ("valid", none_invalid, "all" if none_invalid else "some invalid")]
        print(f"  {name:<8} " + "  ".join(f"{label} {value} {'ok' if good else 'MISSED'}"
                                          for label, good, value in marks))
    sys.stdout.flush()
    os._exit(0)  # skip interpreter teardown: OMPL's bindings print reference-leak noise at exit


if __name__ == "__main__":
    main()
