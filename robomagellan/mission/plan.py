"""``plan MAP_YAML``: plan routes on a map from the command line.

    python -m robomagellan plan maps/field/map.yaml --start 10,20 --goal 250,180
    python -m robomagellan plan maps/field/map.yaml --queries queries.json --json
    python -m robomagellan plan maps/field/map.yaml --start 10,20 --goal 250,180 --png plan.png

Points are map-frame metres (the frame of the map's ``origin``). ``--json``
prints one JSON list, an entry per query: ``{"ok", "time_s", "length_m",
"path"}`` plus ``"reason"`` (why there is no route) and ``"notes"`` (a start
or goal moved off an obstacle's margin). ``time_s`` is the planning time of
that query, measured in this process; loading the map, inflating it and
building the planner's roadmap (once for all queries) is not included.

A bad input - a map YAML with a missing or wrong-typed key, a missing image,
a start or goal off the map or inside an obstacle, a malformed query - is
reported on stderr naming the file and what is wrong (for a query, which
one), the other queries are still answered, and the exit status is 2. Exit
status 1 means every input was fine but some query has no route; 0, every
query got a route.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import ConfigError, check_image_output, printable, read_json
from ..functional.planner.cspace import ConfigurationSpace, CSpaceError, InflationSettings
from ..functional.planner.rrt import PlannerSettings, PlannerSettingsError, PlanResult, RoutePlanner
from ..geo.costmap import MapError, load_map

EXIT_OK = 0
EXIT_NO_ROUTE = 1
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class Query:
    """One route request; ``error`` says what is wrong with it, if anything."""

    number: int  # 1-based, as a person counts them
    start: tuple[float, float] | None
    goal: tuple[float, float] | None
    error: str = ""


def _point(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres (such as 12.5,-3), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected finite X,Y, got {text!r}")
    return x, y


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare ``plan``'s arguments on ``parser`` (its own, or a ``robomagellan`` subcommand's)."""
    from ..arguments import positive_number, seed

    parser.add_argument("map", metavar="MAP_YAML", type=Path, help="the map (ROS map_server YAML + image)")
    parser.add_argument("--start", type=_point, metavar="X,Y", help="start point, map-frame metres")
    parser.add_argument("--goal", type=_point, metavar="X,Y", help="goal point, map-frame metres")
    parser.add_argument("--queries", type=Path, metavar="QUERIES.json",
                        help='a JSON list of {"start": [x, y], "goal": [x, y]} (instead of --start/--goal)')
    parser.add_argument("--robot-radius", type=_non_negative, default=InflationSettings.robot_radius,
                        metavar="R", help="robot radius in metres: obstacles grow by it (default %(default)s)")
    parser.add_argument("--margin", type=_non_negative, default=InflationSettings.margin, metavar="M",
                        help="extra clearance in metres on top of the radius (default %(default)s)")
    parser.add_argument("--seed", type=seed, default=0, help="random seed: same seed, same routes (default 0)")
    parser.add_argument("--time-limit", type=positive_number, default=PlannerSettings.time_limit_s, metavar="S",
                        help="planning time limit per query in seconds (default %(default)s)")
    parser.add_argument("--json", action="store_true", help="print one JSON list, an entry per query")
    parser.add_argument("--png", type=Path, metavar="OUT.png",
                        help="draw the map, inflated obstacles, trees and routes into this picture")


def read_queries(path: Path) -> list[Query]:
    """Parse a queries file; a file-level problem raises ``ValueError``, a bad entry becomes ``Query.error``."""
    try:
        doc = read_json(path, "queries file")
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    data = doc.data
    if not isinstance(data, list):
        raise ValueError(f'{path}: must be a JSON list of {{"start": [x, y], "goal": [x, y]}}, '
                         f"got a {type(data).__name__}")
    queries = []
    for number, item in enumerate(data, 1):
        line = doc.line_of(f"[{number - 1}]")
        where = f"{path}:{line}: query {number}" if line else f"{path}: query {number}"
        if not isinstance(item, dict):
            queries.append(Query(number, None, None, printable(f'{where}: must be {{"start": [x, y], '
                                                                f'"goal": [x, y]}}, got {_shown(item)}')))
            continue
        points, problems = {}, []
        for key in ("start", "goal"):
            value = item.get(key)
            if value is None:
                problems.append(f"'{key}' is missing")
            elif (not isinstance(value, list) or len(value) != 2
                  or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                         for v in value)):
                problems.append(f"'{key}' must be [x, y] in metres, got {_shown(value)}")
            else:
                points[key] = (float(value[0]), float(value[1]))
        unknown = sorted(set(item) - {"start", "goal"})
        if unknown:
            problems.append(f"unknown key '{unknown[0]}' (expected start and goal)")
        queries.append(Query(number, points.get("start"), points.get("goal"),
                             printable(f"{where}: " + "; ".join(problems)) if problems else ""))
    return queries


def _shown(value: Any) -> str:
    """A JSON value as the file would have it, cut short."""
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:56] + " ..."


def check_query(query: Query, cspace: ConfigurationSpace, label: str) -> str:
    """Why a query cannot be planned on this map ('' when it can)."""
    if query.error:
        return query.error
    w, h = cspace.costmap.size_m
    ox, oy, _ = cspace.costmap.origin
    for name, point in (("start", query.start), ("goal", query.goal)):
        assert point is not None
        x, y = point
        cell = cspace.cell_of(x, y)
        if cell is None:
            return (f"{label}: {name} ({x:g}, {y:g}) is outside the map, which covers "
                    f"x {ox:g}..{ox + w:g} and y {oy:g}..{oy + h:g} m")
        if cspace.obstacle[cell[1], cell[0]]:
            return f"{label}: {name} ({x:g}, {y:g}) is {cspace.why_blocked(x, y)} (cell column {cell[0]}, row {cell[1]})"
    return ""


def _entry(result: PlanResult | None, error: str = "") -> dict[str, Any]:
    if result is None:
        return {"ok": False, "time_s": 0.0, "length_m": None, "path": [], "reason": error}
    entry: dict[str, Any] = {
        "ok": result.ok,
        "time_s": result.time_s,
        "length_m": result.length_m if result.ok else None,
        "path": result.path.tolist(),
    }
    if not result.ok:
        entry["reason"] = result.reason
    if result.notes:
        entry["notes"] = list(result.notes)
    return entry


def main(args: argparse.Namespace) -> int:
    """Run ``plan`` with parsed arguments; returns the exit status."""
    err = sys.stderr
    if args.queries is not None and (args.start is not None or args.goal is not None):
        print("plan: give either --queries or --start and --goal, not both", file=err)
        return EXIT_BAD_INPUT
    if args.queries is None:
        if args.start is None or args.goal is None:
            print("plan: give --start X,Y and --goal X,Y (or --queries QUERIES.json)", file=err)
            return EXIT_BAD_INPUT
        queries = [Query(1, args.start, args.goal)]
        label = "query"
    else:
        try:
            queries = read_queries(args.queries)
        except ValueError as exc:
            print(f"plan: {exc}", file=err)
            return EXIT_BAD_INPUT
        label = f"{args.queries}: query"

    if args.png is not None:
        try:
            check_image_output(args.png, "--png")
        except ConfigError as exc:
            print(f"plan: {exc}", file=err)
            return EXIT_BAD_INPUT

    def fail_all(message: str) -> int:
        print(f"plan: {message}", file=err)
        if args.json:
            print(json.dumps([_entry(None, message) for _ in queries]))
        return EXIT_BAD_INPUT

    try:
        costmap = load_map(args.map)
    except MapError as exc:
        return fail_all(str(exc))
    try:
        inflation = InflationSettings(robot_radius=args.robot_radius, margin=args.margin)
        settings = PlannerSettings(time_limit_s=args.time_limit)
    except (CSpaceError, PlannerSettingsError) as exc:
        return fail_all(str(exc))
    setup_began = time.perf_counter()
    cspace = ConfigurationSpace(costmap, inflation)
    planner = RoutePlanner(cspace, settings)  # its tables and roadmap once, for every query
    setup_s = time.perf_counter() - setup_began

    status = EXIT_OK
    results: list[PlanResult] = []
    entries = []
    for query in queries:
        problem = check_query(query, cspace, f"{label} {query.number}" if args.queries else "query")
        if problem:
            print(f"plan: {problem}", file=err)
            entries.append(_entry(None, problem))
            status = EXIT_BAD_INPUT
            continue
        rng = np.random.default_rng(args.seed)
        result = planner.plan(query.start, query.goal, rng, keep_trees=args.png is not None)
        results.append(result)
        entries.append(_entry(result))
        if not result.ok and status == EXIT_OK:
            status = EXIT_NO_ROUTE
        if not args.json:
            _summarise(query.number, result)
    if args.json:
        print(json.dumps(entries))
    else:
        print(f"map {args.map}: {cspace.width} x {cspace.height} cells at {cspace.resolution:g} m, "
              f"obstacles inflated by {inflation.inflation_radius:g} m "
              f"(setup with the roadmap {setup_s * 1000:.0f} ms, "
              "not counted in the planning times)")
    if args.png is not None:
        status = max(status, _write_png(args.png, cspace, results))
    return status


def _summarise(number: int, result: PlanResult) -> None:
    if result.ok:
        print(f"query {number}: route of {result.length_m:.1f} m, {len(result.path)} points, "
              f"{result.time_s * 1000:.1f} ms ({result.iterations} iterations, {result.candidates} candidate routes)")
    else:
        print(f"query {number}: no route: {result.reason} ({result.time_s * 1000:.1f} ms)")
    for note in result.notes:
        print(f"  note: {note}")


def _write_png(path: Path, cspace: ConfigurationSpace, results: list[PlanResult]) -> int:
    from ..fileio import write_image
    from ..viz.planner_image import draw_plans

    try:
        write_image(path, draw_plans(cspace, results))
    except ConfigError as exc:
        print(f"plan: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robomagellan plan", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return parser


if __name__ == "__main__":
    sys.exit(main(build_parser().parse_args()))
