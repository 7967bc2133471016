"""A run, from the command line to the summary: the composition root of ``python -m robomagellan run``.

The one place that knows every level. The backend (the executive level) is
chosen by the caller, once; everything above it is the same whatever it is.
A run goes in three steps, each its own module:

1. :func:`assemble` (:mod:`.assembly`): check the configuration and the
   behaviour (bad input is a :class:`SetupError` here, before anything
   runs), create the runtime, install the backend, add the functional
   modules with the robot's and the user's parameters, the plugins'
   modules, the controller, the viewer and the progress line - one typed
   :class:`RunContext`;
2. :func:`execute` (:mod:`.execution`): run until ``terminate``, the time
   limit, or the machine at rest in a state it cannot leave;
3. :func:`write_outputs` (:mod:`.outputs`): the typed :class:`RunReport`,
   stored in the recording and written as ``--report`` JSON.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from ..executive.backend import Backend
from ..executive.kinematic import KinematicBackend
from ..mission.report import RunReport
from ..organizational.controller import Controller
from ..runtime import Runtime
from ..runtime.memory import release_freed_memory
from .assembly import RunContext, assemble, robot_parameters
from .execution import Execution, FileWatcher, execute
from .outputs import write_outputs
from .setup import (
    FUNCTIONAL_MODULES,
    LIBRARY_SOURCES,
    RunConfig,
    SetupError,
    build_library,
    check_report_path,
    load_plugins,
    module_parameters,
    prepare,
    run_modules,
)

__all__ = ["FUNCTIONAL_MODULES", "LIBRARY_SOURCES", "Execution", "FileWatcher", "RunConfig", "RunContext",
           "RunReport", "SetupError", "assemble", "build_library", "check_report_path", "execute", "load_plugins",
           "module_parameters", "prepare", "robot_parameters", "run", "run_modules", "write_outputs"]


def run(config: RunConfig, *, backend: Backend | None = None, out: TextIO | None = None,
        on_start: Callable[[Runtime, Controller], None] | None = None) -> RunReport:
    """Check and run a behaviour on ``backend`` (default the kinematic stand-in); its report.

    Raises SetupError (with the diagnostics) for bad input, before anything
    runs. ``on_start(runtime, controller)`` is called once the loop runs
    (tests and tools use it to add tasks).
    """
    release_freed_memory()  # map-sized temporaries go back to the system when freed (runtime/memory.py)
    assembled = assemble(config, backend or KinematicBackend(), out or sys.stderr)
    return write_outputs(assembled, execute(assembled, on_start))
