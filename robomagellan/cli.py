"""``python -m robomagellan``: check, graph, run behaviours; list the library.

Every subcommand has ``--help``. Bad input (a missing file, a behaviour that
does not check, a bad plugin, an unwritable report path) gives one clear
message - or the diagnostics - and exit status 2 before anything starts.

Other parts of the project add subcommands through :data:`SUBCOMMANDS`: a
module path whose module offers ``add_arguments(parser)`` and
``main(args) -> int`` (the route planner's ``plan``, for instance, lives in
``robomagellan.mission.plan``). A listed module that is not
installed is simply not offered.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import __version__
from .arguments import MAX_RATE, count, duration_s, rate_hz, seed, serial_port_argument
from .organizational.diagnostics import format_report

if TYPE_CHECKING:
    from .robot import RobotProfile
    from .sim.site import Site

#: (name, one-line help, module providing add_arguments(parser) and main(args) -> int)
SUBCOMMANDS: list[tuple[str, str, str]] = [
    ("plan", "plan a route on a map (the route planner)", "robomagellan.mission.plan"),
    ("inspect", "print the summary of a run recorded with --rerun save:FILE.rrd", "robomagellan.mission.inspect"),
    ("sweep", "run a behaviour over many seeds (and courses) and summarise: success, score, collisions",
     "robomagellan.mission.sweep"),
    ("tune", "search the modules' parameters (Optuna) over courses and seeds; write the best as a --params file",
     "robomagellan.mission.tune"),
    ("course", "check a course and show what it holds (without one: list the shipped courses)",
     "robomagellan.mission.course_check"),
    ("gps", "check a GPS receiver (or a log of its NMEA): every fix as the robot would publish it, then a summary",
     "robomagellan.hardware.gps_check"),
    ("replay", "replay a recorded bag (this robot's or a ROS 1/ROS 2 bag) through the modules and the behaviour",
     "robomagellan.bag.cli"),
    ("detect", "find cones in photos, a video or a camera: what the robot's vision sees, as pictures or JSON",
     "robomagellan.mission.detect"),
    ("train-detector", "learn the cone detector's weights from a folder of labelled photos",
     "robomagellan.mission.train_detector"),
]

EXIT_OK = 0
#: the run itself went wrong (a module error, its report not written): its summary is printed all the same
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


def add_plugin_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plugin", action="append", default=[], metavar="FILE.py",
                   help="a Python file of extra actions, conditions, variables and modules (repeatable)")


def add_params_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE.yaml",
                   help="module parameters ('module: {parameter: value}', e.g. 'trajectory: {max_speed: 1.2}'); "
                        "'library' lists them")


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """Where the runs happen: a Dask local cluster of this machine's cores (``--jobs``) or a lab's Dask cluster
    (``--scheduler``)."""
    from .mission.sweep import RUN_MEMORY_MB, default_jobs

    p.add_argument("--jobs", type=count, default=None, metavar="J",
                   help=f"runs at a time on this machine (a Dask local cluster; this machine's processes without the "
                        f"'cluster' extra), each in its own process (default: one per core, as many "
                        f"as the free memory holds at {RUN_MEMORY_MB} MB a run; here {default_jobs()})")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="send the runs to this Dask scheduler's workers ('dask scheduler' on one machine, "
                        "'dask worker tcp://HOST:8786' on each; the runs' files travel with them) instead of "
                        "this machine's local cluster")


def _checked(args: argparse.Namespace):
    """The check result of ``args.file`` with ``args.plugin``, or None (a plugin error, printed)."""
    from .app import SetupError, prepare

    try:
        return prepare(args.file, args.plugin)[2]
    except SetupError as exc:
        print(exc, file=sys.stderr)
        return None


def _cmd_check(args: argparse.Namespace) -> int:
    result = _checked(args)
    if result is None:
        return EXIT_BAD_INPUT
    sys.stdout.write(format_report(result.path, result.problems, result.lines))
    return EXIT_OK if result.ok else EXIT_BAD_INPUT


def _cmd_graph(args: argparse.Namespace) -> int:
    from .organizational.graph import to_dot, to_mermaid

    result = _checked(args)
    if result is None:
        return EXIT_BAD_INPUT
    if result.machine is None:
        sys.stderr.write(format_report(result.path, result.problems, result.lines))
        return EXIT_BAD_INPUT
    sys.stdout.write(to_dot(result.machine) if args.format == "dot" else to_mermaid(result.machine))
    return EXIT_OK


def _cmd_library(args: argparse.Namespace) -> int:
    from .app import SetupError, build_library, load_plugins, run_modules
    from .organizational.listing import to_markdown, to_text
    from .organizational.plugins import PluginError

    try:
        plugins = load_plugins(args.plugin)
        library = build_library(plugins)
    except (PluginError, SetupError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    modules = run_modules(plugins)
    sys.stdout.write(to_markdown(library, modules) if args.format == "markdown" else to_text(library, modules))
    return EXIT_OK


def _backend(args: argparse.Namespace):
    """The executive level chosen on the command line (raises ConfigError on a bad course/robot)."""
    if args.hardware:
        from .hardware import HardwareBackend

        check_serial_port(args.hardware)
        from .sim.course import load_course
        from .robot import load_robot

        # On the robot the course is still needed: its cones' coordinates and its map.
        course, robot = load_course(args.course), load_robot(args.robot)
        # A GPS or IMU port that is missing is not checked here: the device may be plugged in later (a diagnostic).
        gps = None if args.gps is None else _port_params(*args.gps)
        imu = None if args.imu is None else _imu_params(args.imu, robot, course.site)
        # Likewise the camera: opened by the module, again and again until it answers.
        camera = None
        if args.camera is not None:
            spec = robot.camera
            camera = {"device": args.camera, "width": spec.width, "height": spec.height_px, "rate": spec.rate,
                      "hfov": math.degrees(spec.hfov)}
        return HardwareBackend(args.hardware, course=course.announced_variables(), course_name=course.name,
                               course_file=course.path, map_path=course.site.map_path, gps=gps, imu=imu,
                               camera=camera, robot=robot,
                               wheel_radius=robot.wheel_radius,
                               track_width=robot.track_width, max_wheel_speed=robot.max_wheel_speed)
    if args.backend == "kinematic":
        from .executive.kinematic import KinematicBackend

        return KinematicBackend()
    from .sim import SimBackend

    return SimBackend(args.course, args.robot, camera=not args.no_camera)


def _cmd_run(args: argparse.Namespace) -> int:
    from .app import RunConfig, SetupError, run
    from .fileio import ConfigError
    from .viz.target import ViewerTarget, ViewerTargetError

    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)  # diagnostics are printed by the run
    try:
        viewer = ViewerTarget.parse(args.rerun)
    except ViewerTargetError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.gps is not None and not args.hardware:
        print("--gps reads the robot's GPS receiver: give --hardware PORT too (the simulator has its own GPS)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.imu is not None and not args.hardware:
        print("--imu reads the robot's BNO055 IMU: give --hardware PORT too (the simulator has its own IMU)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.camera is not None and not args.hardware:
        print("--camera reads the robot's camera: give --hardware PORT too (the simulator renders its own)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.rerun_trees and not viewer.enabled:
        print("--rerun-trees draws the planner's trees in rerun: give --rerun too (e.g. --rerun spawn)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        backend = _backend(args)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    record = args.record
    if args.hardware and record is None and not args.no_record:
        record = str(default_record_path())  # a field day is never lost
    if record is not None and args.no_record:
        print("--record and --no-record: give one of them", file=sys.stderr)
        return EXIT_BAD_INPUT
    time_limit = args.time_limit
    if time_limit is None:
        time_limit = backend.course_variables().get("time_limit", 600.0)
    config = RunConfig(behaviour=args.file, seed=args.seed, time_limit=time_limit, rate=args.rate,
                       realtime=args.realtime, watch=args.watch, plugins=args.plugin, report=args.report,
                       rerun=viewer, rerun_trees=args.rerun_trees, progress=not args.quiet,
                       parameters=args.params, record=record, record_flush=RECORD_FLUSH if args.hardware else 0.0)
    try:
        outcome = run(config, backend=backend)
    except SetupError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    from .mission.report import format_summary

    sys.stdout.write(format_summary(outcome.as_dict()))
    if outcome.report_error is not None:
        print(outcome.report_error, file=sys.stderr)
    return EXIT_RUN_FAILED if outcome.failed or outcome.report_error is not None else EXIT_OK


def check_serial_port(port: str) -> None:
    """Refuse, before the run, a board's port that cannot be opened (raises ConfigError); a pyserial URL
    (``socket://host:port``) is the link's to try. The port is not opened here: opening a serial port
    resets an Arduino, and the run opens it a moment later."""
    import stat

    from .fileio import ConfigError

    if "://" in port:
        return
    try:
        mode = os.stat(port).st_mode
    except FileNotFoundError:
        raise ConfigError(port, "serial port does not exist (is the board plugged in? look for it with: "
                                "ls /dev/ttyACM* /dev/ttyUSB*)") from None
    except OSError as exc:
        raise ConfigError(port, f"serial port cannot be opened: {exc.strerror or exc}") from None
    if not stat.S_ISCHR(mode):
        raise ConfigError(port, "is not a serial port (not a character device): give the board's device, "
                                "e.g. /dev/ttyACM0")
    if not os.access(port, os.R_OK | os.W_OK):
        raise ConfigError(port, "serial port cannot be opened: permission denied (add yourself to the "
                                "dialout group: sudo usermod -aG dialout $USER, then log in again)")


#: on the robot, the bag is written to the disk every this many seconds: a power cut loses at most that
RECORD_FLUSH = 1.0


def default_record_path() -> Path:
    """Where a hardware run records without ``--record``: ``bags/run-YYYYmmdd-HHMMSS`` (the folder made)."""
    from datetime import datetime

    folder = Path("bags")
    folder.mkdir(exist_ok=True)
    stamp = datetime.now().strftime("run-%Y%m%d-%H%M%S")
    path, k = folder / stamp, 1
    while path.exists():
        k += 1
        path = folder / f"{stamp}-{k}"
    return path


def _gps_port(text: str) -> tuple[str, int | None]:
    return serial_port_argument(text, "/dev/ttyUSB0:4800")


def _imu_port(text: str) -> tuple[str, int | None]:
    return serial_port_argument(text, "/dev/serial0:115200")


def _port_params(port: str, baud: int | None) -> dict[str, object]:
    """A serial device module's ``port`` and, when given, ``baudrate``."""
    return {"port": port} if baud is None else {"port": port, "baudrate": baud}


def _imu_params(port: tuple[str, int | None], robot: RobotProfile, site: Site) -> dict[str, object]:
    """The BNO055 module's parameters: the port, the chip's mounting (robot profile), the site's declination."""
    spec = robot.imu
    params = {**_port_params(*port), "rate": spec.rate, "yaw_offset": spec.yaw_offset,
              "upside_down": spec.upside_down, "yaw_noise": math.degrees(spec.yaw_noise),
              "yaw_rate_noise": spec.yaw_rate_noise}
    geo = site.costmap.geo
    declination = None if geo is None else geo.magnetic_declination
    if declination is None:
        print(f"warning: {site.map_path} gives no geo.magnetic_declination: the IMU's compass heading is taken "
              "as true north, off by the site's declination (NOAA's calculator gives it for a place and year)",
              file=sys.stderr)
    else:
        params["declination"] = declination
    return params


def _default_course() -> str:
    from .sim.course import DEFAULT_COURSE

    return DEFAULT_COURSE


def _command_in(argv: Sequence[str] | None) -> str | None:
    """The subcommand ``argv`` names: its first word that is not an option (the top level takes no values)."""
    words = sys.argv[1:] if argv is None else argv
    return next((w for w in words if not w.startswith("-")), None)


class _Parser(argparse.ArgumentParser):
    """argparse, with a mistake on the command line said in one line (and where to read more)."""

    def error(self, message: str):  # type: ignore[override]
        from .fileio import printable

        self.exit(EXIT_BAD_INPUT, printable(f"{self.prog}: {message} (--help lists the options)") + "\n")


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser for ``argv`` (default ``sys.argv``): only its subcommand's module is imported."""
    parser = _Parser(
        prog="python -m robomagellan",
        description="Check, draw and run robomagellan behaviour files (@Actions/@Conditions/@States/@FSM).")
    parser.add_argument("--version", action="version", version=f"robomagellan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("check", help="check a behaviour file; print diagnostics (exit 0 ok, 2 errors)",
                       description="Check a behaviour file and print every problem, compiler-style.")
    p.add_argument("file", metavar="FILE.fsm")
    add_plugin_option(p)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("graph", help="print the state machine as a Graphviz or Mermaid graph",
                       description="Print the state machine as a graph; transitions are labelled with "
                                   "their conditions and file line, the initial state is marked.")
    p.add_argument("file", metavar="FILE.fsm")
    p.add_argument("--format", choices=("dot", "mermaid"), default="dot", help="output format (default dot)")
    add_plugin_option(p)
    p.set_defaults(func=_cmd_graph)

    p = sub.add_parser("library", help="list every action, condition, world-model variable and module parameter",
                       description="List the library (parameters, types, defaults and docs) and the parameters "
                                   "of the modules, which --params FILE.yaml sets.")
    p.add_argument("--format", choices=("text", "markdown"), default="text", help="output format (default text)")
    add_plugin_option(p)
    p.set_defaults(func=_cmd_library)

    p = sub.add_parser("run", help="run a behaviour (headless, on simulated time)",
                       description="Run a behaviour on the simulated robot (pymunk world) of a course. "
                                   "The run ends on 'terminate', at the time limit, or once the robot "
                                   "rests in a state it cannot leave. Prints the run's summary table on "
                                   "stdout (--report writes it as JSON); diagnostics and print() output "
                                   "go to stderr.")
    p.add_argument("file", metavar="FILE.fsm")
    p.add_argument("--course", default=_default_course(), metavar="NAME|PATH",
                   help="a shipped course ('site/course', or a course name found in one site only) or "
                        "the path of any world.yaml (default %(default)s)")
    p.add_argument("--robot", default="bruce", metavar="NAME|PATH",
                   help="robot profile: bruce or pioneer3at, or the path of a profile file (default bruce)")
    p.add_argument("--backend", choices=("sim", "kinematic"), default="sim",
                   help="the executive level: the pymunk simulator, or a bare kinematic stand-in "
                        "(no sensors but odometry) for quick behaviour tests (default sim)")
    p.add_argument("--hardware", metavar="PORT",
                   help="drive the real boards on this serial port (e.g. /dev/ttyACM0) on the wall clock, "
                        "instead of the simulator; --course still gives the cones and the map")
    p.add_argument("--gps", type=_gps_port, metavar="PORT[:BAUD]",
                   help="with --hardware: read the GPS receiver's NMEA on this serial port (default 9600 baud, "
                        "e.g. /dev/ttyUSB0:4800) and publish /gps/fix")
    p.add_argument("--imu", type=_imu_port, metavar="PORT[:BAUD]",
                   help="with --hardware: read the BNO055 IMU on this serial port in UART mode (e.g. /dev/serial0, "
                        "the Pi's UART; default 115200 baud) and publish /imu")
    p.add_argument("--camera", metavar="DEVICE",
                   help="with --hardware: read the camera on this V4L2 device (e.g. /dev/video0, or its index 0), "
                        "or play a recording (video file, frames/%%04d.png), and publish /camera/image")
    p.add_argument("--no-camera", action="store_true", help="do not render camera images (faster)")
    p.add_argument("--seed", type=seed, default=0, help="random seed (same seed, same run; default 0)")
    p.add_argument("--time-limit", type=duration_s, default=None, metavar="S",
                   help="seconds (simulated, or wall-clock with --hardware) before the run is stopped "
                        "(default: the course's time limit, 600 s without a course)")
    p.add_argument("--rate", type=rate_hz, default=20.0, metavar="HZ",
                   help=f"controller tick rate (default 20, at most {MAX_RATE:g})")
    p.add_argument("--report", metavar="FILE.json", help="write the run's summary as JSON")
    add_params_option(p)
    p.add_argument("--watch", action="store_true",
                   help="reload the behaviour when the file changes (an invalid version is reported "
                        "and the running one kept)")
    p.add_argument("--realtime", action="store_true", help="pace simulated time to the wall clock")
    p.add_argument("--rerun", default="off", metavar="TARGET",
                   help="stream the run to rerun: off (default), spawn (open a viewer), save:FILE.rrd (a "
                        "recording; read it back with 'inspect'), connect[:URL] (a running viewer, default "
                        "rerun+http://127.0.0.1:9876/proxy)")
    p.add_argument("--rerun-trees", action="store_true", help="also draw the planner's search trees in rerun")
    p.add_argument("--record", metavar="FOLDER",
                   help="record every topic (sensors, commands, the modules' outputs) into a ROS 2 bag in MCAP "
                        "storage: the folder FOLDER, as 'ros2 bag record -o FOLDER' makes it; replay it with "
                        "'replay FOLDER'. With --hardware a run records by default, to bags/run-DATE-TIME, "
                        "written to the disk every second")
    p.add_argument("--no-record", action="store_true", help="with --hardware: do not record the run")
    p.add_argument("--quiet", action="store_true",
                   help="no progress line (by default: a self-updating line on a terminal, a line every 10 "
                        "simulated seconds elsewhere, on stderr)")
    add_plugin_option(p)
    p.set_defaults(func=_cmd_run)

    chosen = _command_in(argv)
    for name, help_text, module_name in SUBCOMMANDS:
        if name != chosen:  # listed by --help; its module (scipy, rerun) is imported only to run it
            sub.add_parser(name, help=help_text, description=help_text)
            continue
        try:
            provider = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name and module_name.startswith(exc.name):
                continue  # that part of the project is not installed (yet)
            raise
        p = sub.add_parser(name, help=help_text, description=help_text)
        provider.add_arguments(p)
        p.set_defaults(func=provider.main)
    return parser


#: a list of numbers whose first is negative ("-13.97,-23.93"): a value, though argparse takes it for an option
_NEGATIVE_LIST = re.compile(r"-\d[\d.eE+-]*(,\s*[+-]?[\d.eE+-]+)+")


def attach_negative_values(words: Sequence[str]) -> list[str]:
    """``--start -13.97,-23.93`` as ``--start=-13.97,-23.93``: argparse refuses a value that begins with '-'
    unless it is a single number, and every ROS map with a negative origin needs such points."""
    out: list[str] = []
    for word in words:
        if out and _NEGATIVE_LIST.fullmatch(word) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={word}"
        else:
            out.append(word)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = attach_negative_values(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    if not argv:  # no command at all: what there is to do, not an error
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
