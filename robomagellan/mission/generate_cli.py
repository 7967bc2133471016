"""``python -m robomagellan course generate SITE --seed N``: write a random but valid course on any site.

SITE is a site under ``maps/`` (``fenced_campus``), a site's folder, or the
path of any ``map.yaml`` with a ``geo:`` block. The course is drawn by
:mod:`robomagellan.mission.generator` (the same site, seed, cone count and
difficulty give the same course), written as a ``world.yaml`` whose ``map:``
points back at the site, then loaded and checked exactly as ``course``
checks one, and its overview printed. Without ``--out`` the file goes to
stdout (its ``map:`` an absolute path) and nothing else is printed.

Exit status: 0, written; 2, bad input (a site that is not there, a map
without a ``geo:`` block, a map with no room for a course, an unwritable
``--out``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .course_check import EXIT_BAD_INPUT, EXIT_OK

VERB = "generate"


def resolve_site(spec: str, maps_root: Path | None = None) -> Path:
    """The ``map.yaml`` of a site given by name (under ``maps/``), folder or file (raises ConfigError)."""
    from ..fileio import ConfigError
    from ..sim.course import MAPS_ROOT

    root = MAPS_ROOT if maps_root is None else maps_root
    path = Path(spec)
    for candidate in (path, path / "map.yaml", root / spec / "map.yaml"):
        if candidate.is_file():
            return candidate
    known = sorted(p.parent.name for p in root.glob("*/map.yaml"))
    raise ConfigError(f"site '{spec}'", f"is neither a site under {root} ({', '.join(known)}) nor a folder with a "
                                        "map.yaml nor a map.yaml")


def output_path(out: str) -> Path:
    """``--out``: a world.yaml path, or a folder (made if needed) to put ``world.yaml`` in."""
    path = Path(out)
    if path.is_dir() or out.endswith(("/", os.sep)) or not path.suffix:
        return path / "world.yaml"
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .generator import DIFFICULTIES

    parser.description = __doc__.split("\n\n")[0].split(": ", 1)[1]
    parser.add_argument("verb", choices=[VERB], help=argparse.SUPPRESS)
    parser.add_argument("site", metavar="SITE", help="a site under maps/, a site's folder, or a map.yaml")
    parser.add_argument("--seed", type=int, default=0, help="which course (default 0)")
    parser.add_argument("--cones", type=int, default=None, choices=range(1, 10), metavar="K",
                        help="cones, the final one included (default: 1-3, drawn by the seed)")
    parser.add_argument("--difficulty", choices=tuple(DIFFICULTIES), default="normal",
                        help="what the world adds besides the map and how bad the sensors are (default normal)")
    parser.add_argument("--robot", default="bruce", metavar="NAME|PATH",
                        help="the robot the routes are inflated for, and whose top speed sets the time limit "
                             "(default bruce)")
    parser.add_argument("--out", metavar="PATH",
                        help="the world.yaml to write, or a folder for it (default: print it on stdout)")
    parser.add_argument("--png", metavar="OUT.png", help="also draw the course (as 'course --png' does)")


def main(args: argparse.Namespace) -> int:
    from ..fileio import ConfigError, write_image
    from ..sim import SimBackend
    from ..robot import load_robot
    from ..sim.site import load_site
    from .course_check import course_route, describe, draw_course, robot_cspace
    from .generator import GenerationError, generate_course, world_yaml

    try:
        map_path = resolve_site(args.site)
        site = load_site(map_path)
        robot = load_robot(args.robot)
        cspace = robot_cspace(map_path, robot)
        course = generate_course(site, cspace, args.seed, cones=args.cones, difficulty=args.difficulty,
                                 top_speed=robot.max_wheel_speed)
        if args.out is None:
            if args.png:
                raise ConfigError(args.png, "--png draws the course written with --out: give --out too")
            sys.stdout.write(world_yaml(course, site, str(map_path.resolve())))
            return EXIT_OK
        out = output_path(args.out)
        reference = os.path.relpath(map_path.resolve(), out.parent.resolve() if out.parent.exists() else
                                    Path(os.path.abspath(out.parent)))
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(world_yaml(course, site, reference), encoding="utf-8")
        except OSError as exc:
            raise ConfigError(out, f"cannot be written ({exc.strerror})") from None
        backend = SimBackend(out, args.robot, camera=False)  # every check of a run's world
        legs = course_route(backend.course, backend.robot, cspace)
        if args.png:
            write_image(args.png, draw_course(backend.course, cspace, legs))
    except (ConfigError, GenerationError) as exc:
        print(exc if isinstance(exc, ConfigError) else f"{args.site}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    sys.stdout.write(describe(backend.course, backend.robot, legs, backend.course_variables()))
    return EXIT_OK
