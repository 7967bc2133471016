"""Executing an assembled run: the controller ticks until ``terminate``, the time limit or a settled machine.

What a run is measured by comes back as an :class:`Execution`: why it
ended, at what runtime time, and how long it took on the wall clock.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

from ..executive import topics
from ..organizational.checker import check_file
from ..organizational.controller import Controller
from ..organizational.diagnostics import format_report
from ..organizational.library import Library
from ..runtime import Runtime
from ..runtime.memory import collector_for_a_run
from ..runtime.messages import Level, Twist
from ..runtime.threads import opencv_on_one_thread
from .assembly import RunContext

#: why a run ended (the runtime's stop reason) -> the report's ``end_reason``
_END_REASONS = {"terminated": "terminated", "settled": "settled", "time limit": "time_limit"}


@dataclass(frozen=True)
class Execution:
    """How an executed run ended."""

    #: terminated, settled, time_limit, interrupted, error (or the stop reason given)
    end_reason: str
    #: runtime-clock seconds when it ended
    ended_at: float
    #: wall-clock seconds the run took
    wall_time: float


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


async def settle(runtime: Runtime, controller: Controller, seconds: float) -> None:
    """Stop the run once the machine sits at rest, for ``seconds``, in a state it cannot leave."""
    period = 0.25
    still = 0.0
    while True:
        await runtime.clock.sleep(period)
        latest = runtime.bus.latest(topics.CMD_VEL)
        cmd: Twist | None = None if latest is None else latest.message
        at_rest = cmd is None or (cmd.linear == 0.0 and cmd.angular == 0.0)
        still = still + period if controller.in_final_state and at_rest else 0.0
        if still >= seconds:
            runtime.stop("settled")
            return


def execute(run: RunContext, on_start: Callable[[Runtime, Controller], None] | None = None) -> Execution:
    """Run the assembled run to its end. ``on_start(runtime, controller)`` is called once the loop runs."""
    config, controller = run.config, run.controller
    watcher = FileWatcher(run.runtime, controller, run.library, config.behaviour, run.out) if config.watch else None
    ended = {"t": 0.0}

    async def main(rt: Runtime) -> str:
        rt.spawn(controller.run(), "controller", critical=True)
        if run.recorder is not None:
            rt.spawn(run.recorder.keep_flushing(), "recorder")
        if watcher is not None:
            rt.spawn(watcher.run(), "watch")
        else:
            rt.spawn(settle(rt, controller, config.settle), "settle")
        if on_start is not None:
            on_start(rt, controller)
        try:
            return await rt.wait_stopped()
        finally:
            ended["t"] = rt.clock.now()

    runtime = run.runtime
    started = time.perf_counter()
    try:
        with collector_for_a_run(), opencv_on_one_thread() if runtime.simulated else contextlib.nullcontext():
            reason = runtime.run(main, until=config.time_limit)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        if run.recorder is not None:
            run.recorder.close()
    wall = time.perf_counter() - started
    if run.progress is not None:
        run.progress.close()
    if runtime.fatal_error is not None:
        reason = "error"
    return Execution(_END_REASONS.get(str(reason), str(reason)), ended["t"], wall)
