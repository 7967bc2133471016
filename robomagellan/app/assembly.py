"""Assembling a run: the runtime, the backend, the world model, the modules, the controller, what watches.

The run's shared state is one typed :class:`RunContext` (it replaces the
string-keyed service bag of the first version): the backend's robot, site
and ground truth reach the parts that need them as typed constructor
arguments, never by a name looked up at run time.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from typing import TYPE_CHECKING, Any, TextIO

from ..executive import topics
from ..executive.backend import Backend, GroundTruth, SiteMap
from ..functional.approach.module import ApproachModule
from ..functional.planner.module import PlannerModule
from ..functional.planner.routes import RouteCounter
from ..functional.trajectory import TrajectoryModule
from ..functional.vision.module import VisionModule
from ..organizational.checker import Machine
from ..organizational.controller import Controller
from ..organizational.diagnostics import format_report
from ..organizational.library import Library
from ..organizational.plugins import Plugin
from ..organizational.world import WorldModel
from ..robot import RobotProfile, default_robot
from ..runtime import Runtime
from ..runtime.messages import Diagnostic, Level
from ..runtime.messages import Path as PathMsg
from ..runtime.param_file import merged
from ..runtime.params import ParameterError
from ..storage.planner_sites import PlannerSites
from .setup import FUNCTIONAL_MODULES, RunConfig, SetupError, check_planner_map, module_parameters, prepare

if TYPE_CHECKING:
    from ..bag.recorder import BagRecorder
    from ..viz.progress import ProgressLine
    from ..viz.rerun_viewer import RerunViewer

#: the modules whose parameters a robot profile sets (its size, its sensor mounts, its top speed)
ROBOT_CONFIGURED = (TrajectoryModule, PlannerModule, ApproachModule, VisionModule)


@dataclass
class RunContext:
    """One run, assembled: what its parts share, typed."""

    config: RunConfig
    runtime: Runtime
    backend: Backend
    #: the robot the behaviour drives (the backend's, or the default robot's for a bare stand-in)
    robot: RobotProfile
    #: the site's map, as the backend offers it
    site: SiteMap
    #: what only a simulator knows, for the report, the viewer and the progress line (None on the robot)
    truth: GroundTruth | None
    library: Library
    plugins: list[Plugin]
    machine: Machine
    world: WorldModel
    controller: Controller
    #: the module parameters the user's file gave (the report says which)
    parameters: dict[str, dict[str, Any]]
    #: where the run's log goes (the progress line, when there is one, writes through)
    out: TextIO
    viewer: RerunViewer | None = None
    progress: ProgressLine | None = None
    #: the bag every topic is recorded into (``--record``)
    recorder: BagRecorder | None = None
    #: the run's diagnostics, for the report (``print`` output aside)
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    routes: RouteCounter = field(default_factory=RouteCounter)


def robot_parameters(robot: RobotProfile | None) -> dict[str, dict[str, Any]]:
    """Per-module parameters from a robot profile: its size, its sonar and camera mounts, its top speed.

    A bare stand-in that describes no robot (None) leaves the modules' defaults, Bruce's.
    """
    if robot is None:
        return {}
    return {module.name: module.parameters_for(robot) for module in ROBOT_CONFIGURED}


def diagnostic_printer(out: TextIO):
    """Writes ``/diagnostics`` as ``[t] message`` lines (prints as-is, failures with their trace)."""

    def write(d: Diagnostic) -> None:
        if d.name == "print":
            out.write(f"[{d.stamp:8.2f} s] {d.message}\n")
        elif d.name != "watch":
            out.write(f"[{d.stamp:8.2f} s] {d.name}: {d.message}\n")
            if d.detail and d.level >= Level.ERROR:
                out.write(d.detail if d.detail.endswith("\n") else d.detail + "\n")
        out.flush()

    return write


def assemble(config: RunConfig, backend: Backend, out: TextIO) -> RunContext:
    """Check everything, then build the run (raises SetupError for any bad input, before anything runs)."""
    config.check()
    library, plugins, result = prepare(config.behaviour, config.plugins)
    if result.machine is None:
        raise SetupError(format_report(result.path, result.problems, result.lines).rstrip("\n"))
    if any(p.severity == "warning" for p in result.problems):
        out.write(format_report(result.path, result.problems, result.lines))
    user_parameters = module_parameters(config.parameters, plugins)
    if user_parameters.get("planner", {}).get("map"):
        check_planner_map(user_parameters["planner"]["map"], backend.site().path, config.parameters)
    simulated = backend.simulated
    runtime = Runtime(seed=config.seed, simulated=simulated,
                      realtime_factor=1.0 if config.realtime and simulated else None)
    robot = default_robot() if backend.robot is None else backend.robot
    world = WorldModel(runtime, library, backend.course_variables(), robot)
    backend.install(runtime)
    site = backend.site()
    _add_modules(runtime, config, backend.robot, site, user_parameters, plugins)
    controller = Controller(runtime, result.machine, world, rate=config.rate)
    run = RunContext(config=config, runtime=runtime, backend=backend, robot=robot, site=site,
                     truth=backend.ground_truth(), library=library, plugins=plugins, machine=result.machine,
                     world=world, controller=controller, parameters=user_parameters, out=out)
    if config.viewing:
        run.viewer = _install_viewer(run)
    _watch(run)
    if config.record is not None:
        run.recorder = _start_recorder(run)
    return run


def run_metadata(run: RunContext) -> dict[str, str]:
    """What a recording says about its run: the behaviour, its parameters, the robot, the course (all text)."""
    from .. import __version__

    def text(path: str | os.PathLike[str] | None) -> str:
        try:
            return "" if path is None else open(path, encoding="utf-8").read()
        except OSError:
            return ""

    config, backend = run.config, run.backend
    meta = {"robomagellan": __version__, "behaviour": config.behaviour, "behaviour_text": text(config.behaviour),
            "parameters_file": config.parameters or "", "parameters": json.dumps(run.parameters),
            "seed": str(config.seed), "backend": backend.name, "time_limit": str(config.time_limit),
            "start_time_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "course_variables": json.dumps(backend.course_variables(), default=str)}
    if backend.robot is not None:
        meta["robot_name"] = backend.robot.name
        meta["robot"] = json.dumps(asdict(backend.robot), default=str)
    if backend.course_name is not None:
        meta["course"] = backend.course_name
    if backend.course_file is not None:
        meta["course_file"] = str(backend.course_file)
        meta["course_text"] = text(backend.course_file)
    if run.site.path is not None:
        meta["map"] = str(run.site.path)
    return meta


def _start_recorder(run: RunContext) -> BagRecorder:
    """Record every topic into the bag ``--record`` names (raises SetupError)."""
    from ..bag.recorder import BagRecorder, RecordError

    try:
        recorder = BagRecorder(run.runtime, run.config.record, metadata=run_metadata(run),
                               flush_period=run.config.record_flush)
    except RecordError as exc:
        raise SetupError(str(exc)) from None
    recorder.start()
    return recorder


def _add_modules(runtime: Runtime, config: RunConfig, robot: RobotProfile | None, site: SiteMap,
                 user: dict[str, dict[str, Any]], plugins: list[Plugin]) -> None:
    """The functional modules with the robot's and the user's parameters (the user's win), then the plugins'."""
    parameters = merged(robot_parameters(robot), user)
    for module_type in FUNCTIONAL_MODULES:
        name, given = module_type.name, user.get(module_type.name)
        # the planner plans on the backend's map and keeps its site's tables on disk between runs
        collaborators = {"site": site, "sites": PlannerSites()} if module_type is PlannerModule else {}
        try:
            if not runtime.has_module(name):
                runtime.add_module(module_type, **parameters.get(name, {}), **collaborators)
            elif given:  # a backend brought its own stand-in: the user's values still apply
                runtime.module_named(name).configure(**given)
        except (ParameterError, ValueError) as exc:
            if given is None:
                raise  # the robot profile's values: a bug, not the user's mistake
            raise SetupError(f"{config.parameters}: module {name}: {exc}") from None
    for plugin in plugins:
        for module_type in plugin.modules:
            try:
                runtime.add_module(module_type, **parameters.get(module_type.name, {}))
            except Exception as exc:
                raise SetupError(f"{plugin.path}: cannot add module {module_type.__name__}: {exc}") from None


def _install_viewer(run: RunContext) -> RerunViewer:
    """Open the recording the configuration asks for and add the viewer module (raises SetupError)."""
    from ..geo.costmap import MapError, load_map
    from ..viz.blueprint import blueprint
    from ..viz.recording import Timeline, open_recording
    from ..viz.rerun_viewer import RerunViewer
    from ..viz.target import ViewerTargetError

    config, site, backend = run.config, run.site, run.backend
    try:
        costmap = site.costmap if site.costmap is not None or site.path is None else load_map(site.path)
    except MapError as exc:
        raise SetupError(str(exc)) from None
    course = backend.course_name
    name = f"{os.path.basename(config.behaviour)}{f' on {course}' if course else ''}, seed {config.seed}"
    try:
        layout = blueprint(Timeline.name_for(run.runtime.simulated), costmap, camera=backend.camera)
        recording = open_recording(config.rerun, name, layout)
    except ViewerTargetError as exc:
        raise SetupError(str(exc)) from None
    # Paced to the wall clock, someone is watching: send every sample at once rather than every 2 s.
    live = config.realtime or not run.runtime.simulated
    return run.runtime.add_module(RerunViewer, recording=recording, costmap=costmap, robot=run.robot,
                                  truth=run.truth, trees=config.rerun_trees, batch=0.0 if live else 2.0)


def _watch(run: RunContext) -> None:
    """The progress line, the diagnostics printed and kept for the report, the routes counted."""
    if run.config.progress:
        from ..viz.progress import ProgressLine

        controller = run.controller
        run.progress = ProgressLine(run.runtime, lambda: controller.current, run.out, terminal=run.out.isatty(),
                                    truth=run.truth)
        run.progress.install()
        run.out = run.progress
    printer = diagnostic_printer(run.out)
    kept = run.diagnostics

    def keep(d: Diagnostic) -> None:
        if d.name != "print":
            kept.append({"t": round(d.stamp, 6), "level": d.level.name.lower(), "source": d.name,
                         "message": d.message})
        printer(d)

    bus = run.runtime.bus
    bus.listen(topics.DIAGNOSTICS, Diagnostic, keep)
    bus.listen(topics.ROUTE, PathMsg, run.routes)
