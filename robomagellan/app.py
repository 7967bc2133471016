"""Assembling a run: library, behaviour, runtime, backend, functional modules, controller, report.

This is the composition root of ``python -m robomagellan run``: the one
place that knows every level. The backend (the executive level) is chosen
here once; everything above it is the same whatever it is.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from .executive import topics
from .executive.backend import Backend
from .executive.kinematic import KinematicBackend
from .fileio import ConfigError, check_output_file, write_json
from .functional import dance, velocity
from .functional.approach import actions as approach_actions
from .functional.approach.module import ApproachModule
from .functional.localization import LocalizationModule
from .functional.localization import actions as localization_actions
from .functional.planner import actions as planner_actions
from .functional.planner.module import MAP_PATH_SERVICE, PlannerModule
from .functional.trajectory import TrajectoryModule
from .functional.trajectory import actions as trajectory_actions
from .functional.vision import actions as vision_actions
from .functional.vision.module import VisionModule
from .hardware import actions as hardware_actions
from .mission import actions as mission_actions
from .functional.planner.routes import RouteCounter
from .mission.report import build_report, format_summary
from .organizational import builtins
from .organizational.checker import CheckResult, check_file
from .organizational.controller import Controller
from .organizational.diagnostics import format_report
from .organizational.library import Library
from .organizational.plugins import Plugin, PluginError, add_plugin, load_plugin
from .organizational.world import WorldModel
from .runtime import Runtime
from .runtime.messages import Diagnostic, Level, Twist
from .runtime.messages import Path as PathMsg
from .runtime.memory import collector_for_a_run, release_freed_memory
from .runtime.threads import opencv_on_one_thread
from .runtime.module import Module
from .runtime.param_file import merged, read_parameter_file
from .runtime.params import ParameterError
from .storage.planner_sites import PlannerSites

if TYPE_CHECKING:
    from .viz.rerun_viewer import RerunViewer
    from .viz.target import ViewerTarget

#: the library every behaviour can use, module by module
LIBRARY_SOURCES = (builtins, velocity, dance, localization_actions, planner_actions, trajectory_actions,
                   vision_actions, approach_actions, hardware_actions, mission_actions)
#: functional modules every run hosts
FUNCTIONAL_MODULES: tuple[type[Module], ...] = (velocity.VelocityArbiter, dance.Dance, LocalizationModule,
                                                 PlannerModule, TrajectoryModule, VisionModule, ApproachModule)


class SetupError(Exception):
    """Bad input found before the run starts; ``str()`` is what to print."""


def load_plugins(paths: Sequence[str]) -> list[Plugin]:
    return [load_plugin(p) for p in paths]


def build_library(plugins: Sequence[Plugin] = ()) -> Library:
    library = Library()
    for source in LIBRARY_SOURCES:
        library.add_from(source)
    for plugin in plugins:
        add_plugin(library, plugin)
    return library


def run_modules(plugins: Sequence[Plugin] = ()) -> tuple[type[Module], ...]:
    """The modules a run hosts besides the backend's: the functional ones, then the plugins'."""
    return FUNCTIONAL_MODULES + tuple(m for plugin in plugins for m in plugin.modules)


def module_parameters(path: str | None, plugins: Sequence[Plugin] = ()) -> dict[str, dict[str, Any]]:
    """The user's parameter file, checked against the run's modules (raises SetupError); {} without one."""
    if path is None:
        return {}
    try:
        return read_parameter_file(path, run_modules(plugins))
    except ConfigError as exc:
        raise SetupError(str(exc)) from None


def check_planner_map(given: str, site_map: str | Path | None, parameters: str | None) -> None:
    """The planner's ``map`` parameter, before the run (raises SetupError): a file that is not a map, or a
    map of another site than the backend's course - the planner would plan on ground the robot is not on
    (through the course's walls), and the run go on to its time limit saying nothing."""
    from .geo.costmap import load_map

    where = f"{parameters}: field 'planner.map'"
    try:
        costmap = load_map(given)
    except ConfigError as exc:
        raise SetupError(f"{where}: {exc}") from None
    if site_map is None or Path(given).resolve() == Path(site_map).resolve():
        return
    site = load_map(site_map)  # the course's own map: checked with the course
    step = max(costmap.resolution, site.resolution)
    (w, h), (sw, sh) = costmap.size_m, site.size_m
    apart = max(abs(w - sw), abs(h - sh), abs(costmap.origin[0] - site.origin[0]),
                abs(costmap.origin[1] - site.origin[1]))
    if apart > step:
        raise SetupError(f"{where}: {given} is a map of another site ({w:g} x {h:g} m from "
                         f"({costmap.origin[0]:g}, {costmap.origin[1]:g})) than the course's {site_map} ({sw:g} x "
                         f"{sh:g} m from ({site.origin[0]:g}, {site.origin[1]:g})): leave planner.map out to plan on "
                         "the course's map, or give a map of the same ground")


def prepare(path: str, plugin_paths: Sequence[str] = ()) -> tuple[Library, list[Plugin], CheckResult]:
    """Load plugins, build the library and check ``path`` (raises SetupError for plugins)."""
    try:
        plugins = load_plugins(plugin_paths)
        library = build_library(plugins)
    except PluginError as exc:
        raise SetupError(str(exc)) from None
    return library, plugins, check_file(path, library)


@dataclass
class RunConfig:
    behaviour: str
    seed: int = 0
    #: simulated seconds before the run is stopped
    time_limit: float = 600.0
    rate: float = 20.0
    realtime: bool = False
    watch: bool = False
    plugins: Sequence[str] = ()
    report: str | None = None
    #: seconds at rest in a state the machine cannot leave before the run is over
    settle: float = 1.0
    #: where to stream the run to rerun (``--rerun``); None or off: no viewer at all
    rerun: ViewerTarget | None = None
    #: also draw the planner's search trees in rerun (``--rerun-trees``)
    rerun_trees: bool = False
    #: show the run's progress on ``out`` (a line on a terminal, a log line every 10 s elsewhere)
    progress: bool = False
    #: a YAML file of module parameters (``--params``; ``runtime/param_file.py``)
    parameters: str | None = None
    #: record every topic into this ROS 2 bag (a folder, ``--record``; ``bag/recorder.py``); None: no bag
    record: str | None = None
    #: write the bag to the disk every this many seconds (0: as its chunks fill, and at the end)
    record_flush: float = 0.0


@dataclass
class RunOutcome:
    """How a run ended, and its report (``mission.report.build_report``)."""

    report: dict[str, Any]
    #: why the ``--report`` file could not be written (the run itself is whole: print its summary, then this)
    report_error: str | None = None

    @property
    def failed(self) -> bool:
        """The run ended in an error, or a module failed on the way: not a result to trust (exit status 1)."""
        return self.report["result"] == "error" or bool(self.report.get("failed_modules"))

    @property
    def result(self) -> str:
        """finished (touched the final cone), timeout, stopped or error."""
        return self.report["result"]

    @property
    def end_reason(self) -> str:
        """Why the run stopped: terminated, settled, time_limit, interrupted or error."""
        return self.report["end_reason"]

    @property
    def final_state(self) -> str:
        return self.report["final_state"]

    @property
    def transitions(self) -> list[dict[str, Any]]:
        return self.report["transitions"]

    @property
    def ground_truth(self) -> dict[str, Any]:
        return self.report["ground_truth"]

    @property
    def backend(self) -> str:
        return self.report["backend"]

    @property
    def sim_time_s(self) -> float:
        return self.report["sim_time_s"]

    @property
    def diagnostics(self) -> list[dict[str, Any]]:
        return self.report["diagnostics"]

    def as_dict(self) -> dict[str, Any]:
        return self.report


def check_report_path(path: str | None, inputs: Sequence[str | None] = ()) -> None:
    """Refuse a ``--report`` path that cannot take the report, or that is one of the run's ``inputs``."""
    if path is None:
        return
    try:
        check_output_file(path, "--report", tuple(inputs))
    except ConfigError as exc:
        raise SetupError(str(exc)) from None


class FileWatcher:
    """Reloads the behaviour when its file changes (``--watch``).

    Polls the file's size and mtime every ``period`` seconds of runtime time
    (a ``stat`` call: cheap). A valid new version takes over at the current
    state; an invalid one is reported and the running machine keeps going.
    """

    def __init__(self, runtime: Runtime, controller: Controller, library: Library, path: str,
                 out: TextIO, period: float = 0.25) -> None:
        self.runtime, self.controller, self.library, self.path = runtime, controller, library, path
        self.out = out
        self.period = period
        self._signature = self._stat()
        self.reloads = 0
        self.rejected = 0

    def _stat(self) -> tuple[int, int] | None:
        try:
            st = os.stat(self.path)
        except OSError:
            return None
        return st.st_mtime_ns, st.st_size

    def poll(self) -> None:
        signature = self._stat()
        if signature is None or signature == self._signature:
            return
        self._signature = signature
        result = check_file(self.path, self.library)
        if result.machine is None:
            self.rejected += 1
            self.out.write(format_report(self.path, result.problems, result.lines))
            self.out.write(f"{self.path}: not reloaded; still running the previous version\n")
            self.runtime.diagnose("watch", Level.ERROR, f"{self.path}: reload rejected "
                                  f"({sum(p.is_error for p in result.problems)} errors)")
            return
        self.reloads += 1
        self.controller.swap(result.machine)
        self.out.write(f"{self.path}: reloaded; now in state '{self.controller.current}'\n")
        self.runtime.diagnose("watch", Level.OK, f"{self.path}: reloaded")

    async def run(self) -> None:
        while True:
            await self.runtime.clock.sleep(self.period)
            self.poll()


async def _settle(runtime: Runtime, controller: Controller, settle: float) -> None:
    """Stop the run once the machine sits at rest in a state it cannot leave."""
    period = 0.25
    still = 0.0
    while True:
        await runtime.clock.sleep(period)
        latest = runtime.bus.latest(topics.CMD_VEL)
        cmd: Twist | None = None if latest is None else latest.message
        at_rest = cmd is None or (cmd.linear == 0.0 and cmd.angular == 0.0)
        still = still + period if controller.in_final_state and at_rest else 0.0
        if still >= settle:
            runtime.stop("settled")
            return


def diagnostic_printer(out: TextIO, runtime: Runtime) -> Callable[[Diagnostic], None]:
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


def robot_parameters(backend: Backend) -> dict[str, dict[str, Any]]:
    """Per-module parameters from the backend's robot profile: its size, its sonar and camera mounts.

    A backend that knows its robot (the simulator) offers its profile as
    ``backend.profile``; without one the modules' defaults, Bruce's, hold.
    """
    profile = getattr(backend, "profile", None)
    if profile is None:
        return {}
    out = {TrajectoryModule.name: TrajectoryModule.parameters_for(profile),
           PlannerModule.name: PlannerModule.parameters_for(profile)}
    # The approach drives at the robot's top speed at most (Bruce's is its default).
    default = next(p.default for p in ApproachModule.PARAMETERS if p.name == "max_speed")
    top = {"max_speed": min(default, getattr(profile, "max_wheel_speed", default))}
    out[ApproachModule.name] = top
    camera = getattr(profile, "camera", None)
    if camera is not None:
        forward = {"camera_forward": camera.mount.x}
        out[VisionModule.name] = {"camera_height": camera.height, "camera_pitch": math.degrees(camera.pitch),
                                  **forward}
        out[ApproachModule.name] = {**top, **forward}
    return out


def run_metadata(config: RunConfig, backend: Backend, parameters: dict[str, dict[str, Any]]) -> dict[str, str]:
    """What a recording says about its run: the behaviour, its parameters, the robot, the course (all text)."""
    from dataclasses import asdict, is_dataclass
    from datetime import datetime, timezone

    from . import __version__

    def text(path: str | os.PathLike[str] | None) -> str:
        try:
            return "" if path is None else open(path, encoding="utf-8").read()
        except OSError:
            return ""

    meta = {"robomagellan": __version__, "behaviour": config.behaviour, "behaviour_text": text(config.behaviour),
            "parameters_file": config.parameters or "", "parameters": json.dumps(parameters),
            "seed": str(config.seed), "backend": backend.name, "time_limit": str(config.time_limit),
            "start_time_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "course_variables": json.dumps(backend.course_variables(), default=str)}
    profile = getattr(backend, "profile", None)
    if profile is not None:
        meta["robot_name"] = profile.name
        meta["robot"] = json.dumps(asdict(profile) if is_dataclass(profile) else str(profile), default=str)
    course = getattr(backend, "course", None)
    if course is not None:
        meta["course"] = course.name
        meta["course_file"] = str(course.path)
        meta["course_text"] = text(course.path)
    map_path = backend.map_path()
    if map_path is not None:
        meta["map"] = str(map_path)
    return meta


def install_viewer(runtime: Runtime, backend: Backend, config: RunConfig) -> RerunViewer:
    """Open the recording ``config.rerun`` asks for and add the viewer module (raises SetupError)."""
    from .executive.backend import loaded_map
    from .geo.costmap import MapError, load_map
    from .viz.blueprint import blueprint
    from .viz.recording import Timeline, open_recording
    from .viz.rerun_viewer import RerunViewer
    from .viz.target import ViewerTargetError

    map_path = backend.map_path()
    try:
        costmap = None if map_path is None else (loaded_map(runtime, map_path) or load_map(map_path))
    except MapError as exc:
        raise SetupError(str(exc)) from None
    course = getattr(getattr(backend, "course", None), "name", None)
    name = f"{os.path.basename(config.behaviour)}{f' on {course}' if course else ''}, seed {config.seed}"
    try:
        layout = blueprint(Timeline.name_for(runtime.simulated), costmap,
                           camera=getattr(backend, "camera_enabled", True))
        recording = open_recording(config.rerun, name, layout)
    except ViewerTargetError as exc:
        raise SetupError(str(exc)) from None
    # Paced to the wall clock, someone is watching: send every sample at once rather than every 2 s.
    live = config.realtime or not runtime.simulated
    # The simulator and the boards know their robot (its body and sonar mounts are drawn); else the default one's.
    return runtime.add_module(RerunViewer, recording=recording, costmap=costmap, robot=getattr(backend, "profile", None),
                              trees=config.rerun_trees, batch=0.0 if live else 2.0)


#: why a run ended (the runtime's stop reason) -> the report's ``end_reason``
_RESULTS = {"terminated": "terminated", "settled": "settled", "time limit": "time_limit"}


def run(config: RunConfig, *, backend: Backend | None = None, out: TextIO | None = None,
        on_start: Callable[[Runtime, Controller], None] | None = None) -> RunOutcome:
    """Check and run a behaviour; raises SetupError (with the diagnostics) if it does not check.

    ``on_start(runtime, controller)`` is called once the loop runs (tests and
    tools use it to add tasks).
    """
    out = out or sys.stderr
    release_freed_memory()  # map-sized temporaries go back to the system when freed (runtime/memory.py)
    check_report_path(config.report, (config.behaviour, config.parameters, *config.plugins))
    if config.record is not None:
        from .bag.recorder import RecordError, check_record_path

        try:
            check_record_path(config.record)
        except RecordError as exc:
            raise SetupError(str(exc)) from None
    viewing = config.rerun is not None and config.rerun.enabled
    if viewing:
        from .viz.target import ViewerTargetError

        try:
            config.rerun.check()  # type: ignore[union-attr]
        except ViewerTargetError as exc:
            raise SetupError(str(exc)) from None
    if not (config.rate > 0 and math.isfinite(config.rate)):
        raise SetupError(f"--rate must be a positive number of Hz, got {config.rate}")
    if not config.time_limit > 0:
        raise SetupError(f"--time-limit must be > 0 s, got {config.time_limit}")
    library, plugins, result = prepare(config.behaviour, config.plugins)
    if result.machine is None:
        raise SetupError(format_report(result.path, result.problems, result.lines).rstrip("\n"))
    if any(p.severity == "warning" for p in result.problems):
        out.write(format_report(result.path, result.problems, result.lines))
    user_parameters = module_parameters(config.parameters, plugins)
    backend = backend or KinematicBackend()
    if user_parameters.get("planner", {}).get("map"):
        check_planner_map(user_parameters["planner"]["map"], backend.map_path(), config.parameters)
    # The boards keep real time; every other backend runs on simulated time.
    simulated = getattr(backend, "simulated", True)
    runtime = Runtime(seed=config.seed, simulated=simulated,
                      realtime_factor=1.0 if config.realtime and simulated else None)
    world = WorldModel(runtime, library, backend.course_variables())
    runtime.services[MAP_PATH_SERVICE] = backend.map_path()
    backend.install(runtime)
    parameters = merged(robot_parameters(backend), user_parameters)
    for module_type in FUNCTIONAL_MODULES:
        name, user = module_type.name, user_parameters.get(module_type.name)
        try:
            if not runtime.has_module(name):
                # the planner keeps its site's tables on disk between runs
                collaborators = {"sites": PlannerSites()} if module_type is PlannerModule else {}
                runtime.add_module(module_type, **parameters.get(name, {}), **collaborators)
            elif user:  # a backend brought its own stand-in: the user's values still apply
                runtime.module_named(name).configure(**user)
        except (ParameterError, ValueError) as exc:
            if user is None:
                raise  # the robot profile's values: a bug, not the user's mistake
            raise SetupError(f"{config.parameters}: module {name}: {exc}") from None
    for plugin in plugins:
        for module_type in plugin.modules:
            try:
                runtime.add_module(module_type, **parameters.get(module_type.name, {}))
            except Exception as exc:
                raise SetupError(f"{plugin.path}: cannot add module {module_type.__name__}: {exc}") from None
    controller = Controller(runtime, result.machine, world, rate=config.rate)
    viewer = install_viewer(runtime, backend, config) if viewing else None
    progress = None
    if config.progress:
        from .viz.progress import ProgressLine

        progress = ProgressLine(runtime, lambda: controller.current, out, terminal=out.isatty())
        progress.install()
        out = progress
    diagnostics: list[dict[str, Any]] = []
    printer = diagnostic_printer(out, runtime)

    def keep(d: Diagnostic) -> None:
        if d.name != "print":
            diagnostics.append({"t": round(d.stamp, 6), "level": d.level.name.lower(), "source": d.name,
                                "message": d.message})
        printer(d)

    runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic, keep)
    routes = RouteCounter()
    runtime.bus.listen(topics.ROUTE, PathMsg, routes)
    watcher = FileWatcher(runtime, controller, library, config.behaviour, out) if config.watch else None
    recorder = None
    if config.record is not None:
        from .bag.recorder import BagRecorder, RecordError

        try:
            recorder = BagRecorder(runtime, config.record, metadata=run_metadata(config, backend, user_parameters),
                                   flush_period=config.record_flush)
        except RecordError as exc:
            raise SetupError(str(exc)) from None
        recorder.start()

    ended = {"t": 0.0}

    async def main(rt: Runtime) -> str:
        rt.spawn(controller.run(), "controller", critical=True)
        if recorder is not None:
            rt.spawn(recorder.keep_flushing(), "recorder")
        if watcher is not None:
            rt.spawn(watcher.run(), "watch")
        else:
            rt.spawn(_settle(rt, controller, config.settle), "settle")
        if on_start is not None:
            on_start(rt, controller)
        try:
            return await rt.wait_stopped()
        finally:
            ended["t"] = rt.clock.now()

    started = time.perf_counter()
    try:
        with collector_for_a_run(), opencv_on_one_thread() if simulated else contextlib.nullcontext():
            reason = runtime.run(main, until=config.time_limit)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        if recorder is not None:
            recorder.close()
    wall = time.perf_counter() - started
    if progress is not None:
        progress.close()
    if runtime.fatal_error is not None:
        reason = "error"
    truth = backend.summary()
    outcome = RunOutcome(build_report(
        end_reason=_RESULTS.get(str(reason), str(reason)), final_state=controller.current,
        initial_state=result.machine.initial, sim_time_s=ended["t"], wall_time_s=wall,
        transitions=[t.as_dict() for t in controller.transitions], truth=truth,
        routes=routes.routes, goals=routes.goals, behaviour=config.behaviour, backend=backend.name,
        seed=config.seed, diagnostics=diagnostics, start_time=truth.get("start_time", 0.0),
        parameters=user_parameters, failed_modules=[n for n, m in runtime.modules.items() if m.failed],
    ))
    if recorder is not None:
        outcome.report["recording"] = recorder.summary()
    if viewer is not None:
        problem = viewer.finish(outcome.report, format_summary(outcome.report))
        if problem:
            out.write(problem + "\n")
    if config.report is not None:
        try:
            write_json(config.report, outcome.as_dict())
        except OSError as exc:  # a full disk, a folder gone: the run is not lost, its summary is still printed
            outcome.report_error = f"--report {config.report}: the report could not be written " \
                                   f"({exc.strerror or exc}); the run's summary is above"
    return outcome

