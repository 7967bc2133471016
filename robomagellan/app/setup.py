"""What a run is made of, checked before anything starts: its configuration, library, plugins and files.

Bad input - a behaviour that does not check, a plugin that does not load, a
parameter file with a mistake, a report path that cannot be written, a
viewer target that cannot be reached - is a :class:`SetupError` here, one
clear message, before any module is created.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..fileio import ConfigError, check_output_file
from ..functional import dance, velocity
from ..functional.approach import actions as approach_actions
from ..functional.approach.module import ApproachModule
from ..functional.localization import LocalizationModule
from ..functional.localization import actions as localization_actions
from ..functional.planner import actions as planner_actions
from ..functional.planner.module import PlannerModule
from ..functional.trajectory import TrajectoryModule
from ..functional.trajectory import actions as trajectory_actions
from ..functional.vision import actions as vision_actions
from ..functional.vision.module import VisionModule
from ..hardware import actions as hardware_actions
from ..mission import actions as mission_actions
from ..organizational import builtins
from ..organizational.checker import CheckResult, check_file
from ..organizational.library import Library
from ..organizational.plugins import Plugin, PluginError, add_plugin, load_plugin
from ..runtime.module import Module
from ..runtime.param_file import read_parameter_file

if TYPE_CHECKING:
    from ..viz.target import ViewerTarget

#: the library every behaviour can use, module by module
LIBRARY_SOURCES = (builtins, velocity, dance, localization_actions, planner_actions, trajectory_actions,
                   vision_actions, approach_actions, hardware_actions, mission_actions)
#: functional modules every run hosts
FUNCTIONAL_MODULES: tuple[type[Module], ...] = (velocity.VelocityArbiter, dance.Dance, LocalizationModule,
                                                 PlannerModule, TrajectoryModule, VisionModule, ApproachModule)


class SetupError(Exception):
    """Bad input found before the run starts; ``str()`` is what to print."""


@dataclass
class RunConfig:
    """What the command line (or a test, a sweep) asks of one run."""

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

    @property
    def viewing(self) -> bool:
        """Whether the run streams to rerun."""
        return self.rerun is not None and self.rerun.enabled

    def check(self) -> None:
        """Refuse, before anything starts, what the run could not honour (raises SetupError)."""
        check_report_path(self.report, (self.behaviour, self.parameters, *self.plugins))
        if self.record is not None:
            from ..bag.recorder import RecordError, check_record_path

            try:
                check_record_path(self.record)
            except RecordError as exc:
                raise SetupError(str(exc)) from None
        if self.viewing:
            from ..viz.target import ViewerTargetError

            try:
                self.rerun.check()  # type: ignore[union-attr]
            except ViewerTargetError as exc:
                raise SetupError(str(exc)) from None
        if not (self.rate > 0 and math.isfinite(self.rate)):
            raise SetupError(f"--rate must be a positive number of Hz, got {self.rate}")
        if not self.time_limit > 0:
            raise SetupError(f"--time-limit must be > 0 s, got {self.time_limit}")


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
    from ..geo.costmap import load_map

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


def check_report_path(path: str | None, inputs: Sequence[str | None] = ()) -> None:
    """Refuse a ``--report`` path that cannot take the report, or that is one of the run's ``inputs``."""
    if path is None:
        return
    try:
        check_output_file(path, "--report", tuple(inputs))
    except ConfigError as exc:
        raise SetupError(str(exc)) from None
