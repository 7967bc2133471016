"""``python -m robomagellan course [COURSE]``: check a course and show what it holds.

Step 4 of bringing a new site (docs/sites.md): the course is loaded and its
world built exactly as for a run - every key, position and start pose
checked - and then the route a robot would have to drive is looked for on
the map, inflated as the planner inflates it: from the start through the
bonus cones in course order to the final cone. A leg with no route (a cone
behind a wall painted without a gap, in a closed yard) is what a team wants
to know before the first run, not after it. The overview gives the map's
size and resolution, the start and every cone in both GPS and map
coordinates, each leg's length, the fastest possible run (the route at the
robot's top speed - the reference of ``benchmarks/mission.py``), what the
world holds besides the map, and the variables a behaviour is given.

Without a course it lists the shipped ones.

Exit status: 0, the course is fine; 1, it loads but some cone cannot be
reached; 2, bad input (the course or robot file, with the file, line and
field of the mistake).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..functional.planner.cspace import ConfigurationSpace
    from ..sim.course import Course, RfEvent, SensorFault
    from ..robot import RobotProfile

EXIT_OK, EXIT_UNREACHABLE, EXIT_BAD_INPUT = 0, 1, 2


@dataclass(frozen=True)
class Leg:
    """One stretch of the course's route: from the start or a cone to the next cone."""

    start: str
    goal: str
    #: the shortest collision-free route on the inflated map (m); the straight line when ``note`` says why
    length_m: float
    straight_m: float
    reachable: bool
    note: str = ""
    #: the route's vertices in map metres (the straight line when ``note`` says why)
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)


def course_cspace(course: Course, robot: RobotProfile) -> ConfigurationSpace:
    """The course's map inflated as the planner inflates it for ``robot`` (its radius and the planner's margin)."""
    from ..functional.planner.cspace import ConfigurationSpace, InflationSettings
    from ..functional.planner.module import PlannerModule
    from ..geo.costmap import load_map

    margin = next(p.default for p in PlannerModule.PARAMETERS if p.name == "margin")
    radius = PlannerModule.parameters_for(robot)["robot_radius"]
    return ConfigurationSpace(load_map(course.site.map_path), InflationSettings(robot_radius=radius, margin=margin))


def course_route(course: Course, robot: RobotProfile, cspace: ConfigurationSpace | None = None) -> list[Leg]:
    """The legs from the start through the bonus cones (course order) to the final cone.

    On the map inflated as the planner inflates it for ``robot``
    (:func:`course_cspace`). A cone within that margin of an obstacle (a
    cone by a wall, as courses often place the final one) is reached as the
    crow flies over its last metres; a cone in a free region of its own
    cannot be reached at all.
    """
    from ..functional.planner.reference import ReferenceGraph

    graph = ReferenceGraph(cspace if cspace is not None else course_cspace(course, robot))
    order = [c for c in course.cones if not c.final] + [course.final_cone]
    stops = [("start", (course.start.place.x, course.start.place.y))] + [(c.name, (c.place.x, c.place.y))
                                                                        for c in order]
    legs = []
    for (a_name, a), (b_name, b) in zip(stops, stops[1:]):
        straight, line = math.dist(a, b), np.array([a, b])
        route = graph.route(a, b)
        if route.ok:
            legs.append(Leg(a_name, b_name, route.length_m, straight, True, path=route.path))
        elif "separate free regions" in route.reason:
            legs.append(Leg(a_name, b_name, straight, straight, False,
                            "no route: the two are in separate free regions of the map", line))
        else:  # an end within the obstacles' margin: the robot goes in to touch the cone
            legs.append(Leg(a_name, b_name, straight, straight, True,
                            "within the planner's margin of an obstacle: as the crow flies", line))
    return legs


def fastest_possible(course: Course, robot: RobotProfile) -> tuple[float, float]:
    """(length m, seconds) of the course's route at the robot's top speed: the fastest possible run."""
    length = sum(leg.length_m for leg in course_route(course, robot))
    return length, length / robot.max_wheel_speed


def _lat_lon(lat: float, lon: float) -> str:
    return f"{lat:.7f}, {lon:.7f}"


def _shown(path: str | Path) -> str:
    """A path as the user would type it: relative to the working directory when under it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _fault(f: SensorFault) -> str:
    when = (f" from {f.start:g} s" if f.start else "") + (f" until {f.until:g} s" if math.isfinite(f.until) else "")
    return f.sensor + ("" if f.mode == "ok" else f" {f.mode}") + (f" dropout {f.dropout:g}" if f.dropout else "") + when


def _rf(e: RfEvent) -> str:
    switches = [f"{name} {'on' if value else 'off'}" for name, value in (("trigger", e.trigger), ("manual", e.manual))
                if value is not None]
    return f"RF {' '.join(switches)} at {e.at:g} s"


def describe(course: Course, robot: RobotProfile, legs: list[Leg], variables: dict[str, Any]) -> str:
    """The overview ``course`` prints."""
    site, cm = course.site, course.site.costmap
    rows, cols = site.lethal.shape
    geo = cm.geo
    declination = None if geo is None else geo.magnetic_declination
    lines = [f"{course.name}  ({_shown(course.path)})"]

    def row(label: str, text: str) -> None:
        lines.append(f"  {label:<12} {text}")

    if course.description:
        row("description", course.description)
    row("map", f"{_shown(site.map_path)}: {cols} x {rows} cells of {cm.resolution:.2f} m "
               f"({cols * cm.resolution:.0f} x {rows * cm.resolution:.0f} m)"
               + ("" if declination is None else f", magnetic declination {declination:+.1f} deg"))
    s = course.start
    row("start", f"{_lat_lon(s.place.latitude, s.place.longitude)}, heading {s.heading:g} "
                 f"(map {s.place.x:.1f}, {s.place.y:.1f})")
    width = max(len(c.name) for c in course.cones)
    for k, c in enumerate(course.cones, start=1):
        kind = "final" if c.final else f"bonus x{c.bonus:g}"
        extra = (f", {c.shape} cone" if c.shape != "traffic" else "") + (", white collar" if c.collar else "")
        row("cones" if k == 1 else "", f"{k} {c.name:<{width}}  {_lat_lon(c.place.latitude, c.place.longitude)}  "
                                       f"(map {c.place.x:.1f}, {c.place.y:.1f})  {kind}{extra}")
    for k, leg in enumerate(legs):
        text = f"{leg.start} -> {leg.goal}: {leg.length_m:.1f} m (straight {leg.straight_m:.1f} m)"
        row("route" if k == 0 else "", text + (f"  {leg.note}" if leg.note else ""))
    if all(leg.reachable for leg in legs):
        length = sum(leg.length_m for leg in legs)
        row("", f"fastest possible run: {length / robot.max_wheel_speed:.1f} s "
                f"({length:.1f} m at {robot.name}'s top speed, {robot.max_wheel_speed:g} m/s)")
    people = [f"{m.name} ({m.speed:g} m/s)" for m in course.movers]
    row("world", f"{len(course.obstacles)} obstacle(s) not on the map, {len(course.movers)} person(s) walking, "
                 f"{len(course.banners)} banner(s)" + (f": {', '.join(people)}" if people else ""))
    li = course.lighting
    row("light", f"brightness {li.brightness:g}, {li.color_temperature:g} K, sun at azimuth {li.sun_azimuth:g} "
                 f"elevation {li.sun_elevation:g} deg" + (", shadows" if li.shadows else "")
        + (f", exposure {li.exposure * 1000:g} ms (motion blur)" if li.exposure > 0 else "")
        + (", glare" if li.glare else "")
        + (f"; changes at {', '.join(f'{t:g} s' for t, _ in course.lighting_changes)}"
           if course.lighting_changes else ""))
    gps = course.gps
    cep = gps.cep if gps.cep is not None else robot.gps.cep
    outages = ", ".join(f"{a:g}-{b:g} s" for a, b in gps.outages)
    row("gps", f"CEP {cep:g} m" + ("" if gps.cep is not None else f" ({robot.name}'s receiver)")
        + (f", outages {outages}" if outages else ""))
    row("faults", ", ".join(_fault(f) for f in course.faults) or "none")
    script = [f"{b.button} button at {b.at:g} s" for b in course.buttons] + [_rf(e) for e in course.rf_events]
    row("script", ", ".join(script) or "none (press the buttons yourself)")
    row("time limit", f"{course.time_limit:g} s")
    lines.append("  variables a behaviour is given:")
    name_width = max(len(k) for k in variables)
    lines += [f"    {k:<{name_width}} = {v!r}" for k, v in variables.items()]
    unreachable = [leg for leg in legs if not leg.reachable]
    for leg in unreachable:
        lines.append(f"{_shown(course.path)}: warning: {leg.goal} cannot be reached from {leg.start} on the map "
                     f"(inflated by {robot.name}'s radius and the planner's margin): open a gap in what "
                     "separates them, or move the cone")
    return "\n".join(lines) + "\n"


# BGR colours of the picture
_CONE, _START, _ROUTE, _NO_ROUTE = (0, 120, 255), (60, 170, 60), (0, 0, 220), (120, 0, 120)
_OBSTACLE, _PERSON, _BANNER, _TEXT = (40, 70, 120), (200, 120, 0), (0, 160, 240), (0, 0, 0)


def draw_course(course: Course, cspace: ConfigurationSpace, legs: list[Leg], *, margin_m: float = 15.0,
                min_size: int = 800) -> np.ndarray:
    """The course over its inflated map (BGR, north up): the route leg by leg, the start and its heading,
    the cones by name, and what the world adds - obstacles, the people's paths, banners.

    The picture is the part of the map the course uses, ``margin_m`` round it, scaled up by a whole factor
    to at least ``min_size`` pixels (a 6 m course is readable, a site-wide one stays a pixel a cell).
    """
    import cv2

    from ..viz.planner_image import draw_map
    from ..sim.camera import obstacle_outline

    s = course.start
    shapes = [np.array([[s.place.x, s.place.y]]), np.array([[c.place.x, c.place.y] for c in course.cones])]
    shapes += [obstacle_outline(o) for o in course.obstacles] + [np.array(m.path) for m in course.movers]
    shapes += [np.array([b.a, b.b]) for b in course.banners] + [leg.path for leg in legs if len(leg.path)]
    height = cspace.height

    def cells(points: np.ndarray) -> np.ndarray:
        """Map metres -> (column, row) of the north-up map picture, in cells (fractional)."""
        gx, gy = cspace.to_grid(points[:, 0], points[:, 1])
        return np.stack([np.asarray(gx, float), height - np.asarray(gy, float)], axis=1)

    every = cells(np.vstack(shapes))
    pad = margin_m / cspace.resolution
    (c0, r0), (c1, r1) = np.floor(every.min(axis=0) - pad), np.ceil(every.max(axis=0) + pad)
    c0, r0, c1, r1 = max(0, int(c0)), max(0, int(r0)), min(cspace.width, int(c1)), min(height, int(r1))
    k = max(1, math.ceil(min_size / max(c1 - c0, r1 - r0, 1)))
    image = np.ascontiguousarray(np.repeat(np.repeat(draw_map(cspace)[::-1][r0:r1, c0:c1], k, axis=0), k, axis=1))
    thick = max(1, round(max(image.shape[:2]) / 600))

    def px(points: np.ndarray) -> np.ndarray:
        return np.round((cells(np.asarray(points, float).reshape(-1, 2)) - (c0, r0)) * k).astype(np.int32)

    for o in course.obstacles:
        cv2.fillPoly(image, [px(obstacle_outline(o))], _OBSTACLE, cv2.LINE_AA)
    lines = [(np.array(m.path), _PERSON, thick) for m in course.movers]
    lines += [(np.array([b.a, b.b]), _BANNER, 2 * thick) for b in course.banners]
    lines += [(leg.path, _ROUTE if leg.reachable else _NO_ROUTE, 2 * thick) for leg in legs]
    for points, colour, width in lines:
        cv2.polylines(image, [px(points)], False, colour, width, cv2.LINE_AA)
    here = px([[s.place.x, s.place.y]])[0]
    arrow = 30 * thick / k * cspace.resolution  # metres that are 30 line widths on the picture
    ahead = px([[s.place.x + arrow * math.cos(s.theta), s.place.y + arrow * math.sin(s.theta)]])[0]
    cv2.arrowedLine(image, tuple(map(int, here)), tuple(map(int, ahead)), _START, thick, cv2.LINE_AA, tipLength=0.35)
    cv2.circle(image, tuple(map(int, here)), 4 * thick, _START, -1, cv2.LINE_AA)
    labels = [("start", here)]
    for c in course.cones:
        at = tuple(map(int, px([[c.place.x, c.place.y]])[0]))
        cv2.circle(image, at, 4 * thick, _CONE, -1, cv2.LINE_AA)
        if c.final:
            cv2.circle(image, at, 7 * thick, _TEXT, thick, cv2.LINE_AA)
        labels.append((c.name, at))
    font, size = cv2.FONT_HERSHEY_SIMPLEX, 0.45 * thick
    for name, (x, y) in labels:
        (w, h), _ = cv2.getTextSize(name, font, size, thick)
        left = int(x) + 8 * thick if int(x) + 8 * thick + w < image.shape[1] else int(x) - 8 * thick - w
        cv2.putText(image, name, (left, max(h, int(y) - 8 * thick)), font, size, _TEXT, thick, cv2.LINE_AA)
    return image


def list_shipped() -> str:
    """One line per shipped course: its name, cones and description."""
    from ..sim.course import list_courses, load_course

    names = list_courses()
    width = max(len(n) for n in names)
    lines = []
    for name in names:
        course = load_course(name)
        text = course.description.strip().splitlines()[0] if course.description.strip() else ""
        lines.append(f"{name:<{width}}  {len(course.cones)} cone(s)  {text}")
    return "\n".join(lines) + "\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = ("Check a course as a run would, look for the route through its cones on the map, and "
                          "show what it holds. Without COURSE, list the shipped courses. Exit 0 fine, 1 a cone "
                          "cannot be reached, 2 a mistake in the course or robot file.")
    parser.add_argument("course", nargs="?", metavar="COURSE",
                        help="a shipped course ('site/course', or a course name found in one site only) "
                             "or the path of any world.yaml")
    parser.add_argument("--robot", default="bruce", metavar="NAME|PATH",
                        help="the robot profile the route is inflated for (default bruce)")
    parser.add_argument("--png", metavar="OUT.png",
                        help="also draw the course: its inflated map, the route, the start, the cones by name, "
                             "the obstacles, people's paths and banners the map does not show")


def main(args: argparse.Namespace) -> int:
    from ..fileio import ConfigError, check_image_output, write_image

    try:
        if args.course is None:
            if args.png:
                raise ConfigError(args.png, "--png draws one course: give the course too")
            sys.stdout.write(list_shipped())
            return EXIT_OK
        if args.png:
            check_image_output(args.png, "--png")
        from ..sim import SimBackend

        backend = SimBackend(args.course, args.robot, camera=False)  # every check of a run's world
        course, robot = backend.course, backend.robot
        cspace = course_cspace(course, robot)
        legs = course_route(course, robot, cspace)
        if args.png:
            write_image(args.png, draw_course(course, cspace, legs))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    sys.stdout.write(describe(course, robot, legs, backend.course_variables()))
    return EXIT_OK if all(leg.reachable for leg in legs) else EXIT_UNREACHABLE


__all__ = ["Leg", "course_cspace", "course_route", "describe", "draw_course", "fastest_possible", "list_shipped"]
