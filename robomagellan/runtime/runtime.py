"""The runtime: one event loop, one clock, one bus, the modules and their tasks.

The runtime owns every task it starts and tears them down in reverse order:
at the end of a run each module (newest first) is stopped and its registered
cleanups run (``Module.on_cleanup``, newest first), every task the runtime
spawned is cancelled and awaited, then the runtime's own cleanups run and the
bus closes; a task left on the loop by anyone else is cancelled and awaited
too (and named in the log), so nothing outlives the run.
It supervises modules: a module whose ``run()`` raises is marked failed, its
traceback is logged and published on ``/diagnostics``, and the rest of the
system keeps running. Randomness comes from one seed, split per name
(``runtime.rng("sim/gps")``) so adding a sensor never changes another
sensor's noise.
"""

from __future__ import annotations

import asyncio
import logging
import traceback
import zlib
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any, TypeVar

import numpy as np

from .bus import Bus
from .clock import Clock, VirtualTimeLoop
from .failures import describe, message
from .messages import Diagnostic, Level
from .module import Module

T = TypeVar("T")
M = TypeVar("M", bound=Module)
log = logging.getLogger("robomagellan.runtime")


class ModuleNotRunning(LookupError):
    """An action or module asked for a module that this runtime does not host."""


class Runtime:
    """Hosts the modules of one run. Create, add modules, then ``run(main)``.

    ``simulated=True`` runs on virtual time (as fast as possible, or paced by
    ``realtime_factor``); ``simulated=False`` runs on the wall clock.
    """

    def __init__(self, *, seed: int = 0, simulated: bool = True, realtime_factor: float | None = None) -> None:
        self.seed = int(seed)
        self.simulated = simulated
        self.realtime_factor = realtime_factor
        self.clock = Clock()
        self.bus = Bus(self.clock)
        self.bus.on_listener_error = self._listener_failed
        self._diagnostics = self.bus.advertise("/diagnostics", Diagnostic)
        self._modules: dict[str, Module] = {}
        self._tasks: list[asyncio.Task] = []
        self._cleanups: list[Callable[[], object]] = []
        self._started = False
        self._stop: asyncio.Future | None = None
        self.stop_reason: str | None = None
        self.fatal_error: BaseException | None = None

    # Randomness --------------------------------------------------------------

    def rng(self, name: str) -> np.random.Generator:
        """An independent generator for ``name``, fixed by the run's seed."""
        key = zlib.crc32(name.encode("utf-8"))
        return np.random.default_rng(np.random.SeedSequence(entropy=self.seed, spawn_key=(key,)))

    # Modules -----------------------------------------------------------------

    def add_module(self, module_type: type[M], **params: Any) -> M:
        """Create a module of ``module_type`` with ``params``; started with the runtime."""
        if module_type.name in self._modules:
            raise ValueError(f"a module named {module_type.name!r} is already running")
        module = module_type(self, **params)
        self._modules[module.name] = module
        if self._started:
            self._start_module(module)
        return module

    def module(self, kind: type[M]) -> M:
        """The running module of class ``kind`` (a stand-in of its name must be one of its subclasses), typed.

        Raises ``ModuleNotRunning`` saying what is running.
        """
        module = self.module_named(kind.name)
        if not isinstance(module, kind):
            raise ModuleNotRunning(f"module {kind.name} is a {type(module).__name__}, not a {kind.__name__}")
        return module

    def module_named(self, name: str) -> Module:
        """The module called ``name`` (a behaviour's own words: ``module_ok(name: planner)``)."""
        try:
            return self._modules[name]
        except KeyError:
            running = ", ".join(self._modules) or "none"
            raise ModuleNotRunning(f"module {name} is not running (running: {running})") from None

    def has_module(self, kind: type[Module] | str) -> bool:
        """Whether a module of class ``kind`` (or called ``kind``) is hosted."""
        if isinstance(kind, str):
            return kind in self._modules
        return isinstance(self._modules.get(kind.name), kind)

    @property
    def modules(self) -> dict[str, Module]:
        return dict(self._modules)

    def on_cleanup(self, cleanup: Callable[[], object]) -> Callable[[], object]:
        """Call ``cleanup()`` at shutdown, after the modules' teardown and the tasks (newest first); returns it.

        For what is set up outside a module (a backend's bus listener, say).
        """
        self._cleanups.append(cleanup)
        return cleanup

    # Tasks -------------------------------------------------------------------

    def spawn(self, coro: Coroutine[Any, Any, Any], name: str, *, critical: bool = False) -> asyncio.Task:
        """Run ``coro`` as a task owned by the runtime.

        An exception is logged and published as a diagnostic; if ``critical``,
        it also stops the run (the simulator's physics, for instance).
        """
        task = asyncio.get_running_loop().create_task(self._guard(coro, name, critical), name=name)
        self._tasks.append(task)
        return task

    async def _guard(self, coro: Awaitable[Any], name: str, critical: bool) -> None:
        try:
            await coro
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            text = traceback.format_exc()
            log.error("task %s failed:\n%s", name, text)
            self.diagnose(name, Level.ERROR, f"{name} failed: {describe(exc)}", text)
            if critical:
                self.fatal_error = exc
                self.stop(f"{name} failed: {message(exc)}")

    def _start_module(self, module: Module) -> None:
        self.spawn(self._supervise(module), f"module:{module.name}")

    async def _supervise(self, module: Module) -> None:
        try:
            await module.run()
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            text = traceback.format_exc()
            module._mark_failed(describe(exc))
            log.error("module %s failed:\n%s", module.name, text)
            self.diagnose(module.name, Level.ERROR, f"module {module.name} failed: {describe(exc)}", text)

    # Diagnostics -------------------------------------------------------------

    def diagnose(self, name: str, level: Level, message: str, detail: str = "") -> None:
        """Publish a diagnostic on ``/diagnostics`` (and log it)."""
        log.log(
            {Level.OK: logging.INFO, Level.WARN: logging.WARNING}.get(level, logging.ERROR),
            "%s: %s", name, message,
        )
        try:
            stamp = self.clock.now()
        except RuntimeError:  # no loop running (during construction)
            stamp = 0.0
        self._diagnostics.publish(Diagnostic(name=name, level=level, message=message, detail=detail, stamp=stamp))

    def _listener_failed(self, topic: str, callback: Callable, exc: BaseException, text: str) -> None:
        owner = getattr(callback, "__qualname__", repr(callback))
        if topic == "/diagnostics":
            return  # never recurse through a failing diagnostics listener
        self.diagnose(f"bus{topic}", Level.ERROR,
                      f"listener {owner} on {topic} raised {describe(exc)}", text)

    # Running -----------------------------------------------------------------

    def stop(self, reason: str = "stopped") -> None:
        """Ask the run to end; ``wait_stopped()`` returns ``reason``."""
        if self._stop is not None and not self._stop.done():
            self.stop_reason = reason
            self._stop.set_result(reason)

    async def wait_stopped(self) -> str:
        """Wait until ``stop()`` is called; returns its reason."""
        assert self._stop is not None, "the runtime is not running"
        return await asyncio.shield(self._stop)

    @property
    def stopping(self) -> bool:
        return self._stop is not None and self._stop.done()

    def new_loop(self) -> asyncio.AbstractEventLoop:
        if self.simulated:
            return VirtualTimeLoop(self.realtime_factor)
        return asyncio.new_event_loop()

    def run(self, main: Callable[["Runtime"], Awaitable[T]] | None = None, *, until: float | None = None) -> T | str:
        """Start the modules, run ``main(runtime)`` (or until stopped), shut down.

        ``until`` stops the run after that many seconds of runtime time.
        Returns what ``main`` returned, or the stop reason without ``main``.
        """
        loop = self.new_loop()
        main_task = loop.create_task(self._main(main, until), name="runtime")
        try:
            return loop.run_until_complete(main_task)
        except BaseException:
            # A stalled simulation or Ctrl-C: still shut the modules down cleanly.
            if not main_task.done():
                main_task.cancel()
                try:
                    loop.run_until_complete(main_task)
                except BaseException:
                    pass
            raise
        finally:
            try:
                _cancel_leftover_tasks(loop)
                loop.run_until_complete(loop.shutdown_asyncgens())
            finally:
                self.clock.close()
                asyncio.set_event_loop(None)
                loop.close()

    async def _main(self, main, until):
        self.clock.start()
        self._stop = asyncio.get_running_loop().create_future()
        self._started = True
        for module in self._modules.values():
            self._start_module(module)
        timer = None
        if until is not None:
            timer = asyncio.get_running_loop().call_later(until, self.stop, "time limit")
        try:
            if main is None:
                return await self.wait_stopped()
            main_task = asyncio.ensure_future(main(self))
            stop_task = asyncio.ensure_future(self.wait_stopped())
            self._tasks.append(stop_task)
            try:
                done, _ = await asyncio.wait({main_task, stop_task}, return_when=asyncio.FIRST_COMPLETED)
            except asyncio.CancelledError:
                main_task.cancel()
                raise
            finally:
                stop_task.cancel()  # awaited with the runtime's tasks in shutdown()
            if main_task in done:
                return main_task.result()
            main_task.cancel()
            try:
                await main_task
            except asyncio.CancelledError:
                pass
            return self.stop_reason
        finally:
            if timer is not None:
                timer.cancel()
            await self.shutdown()

    async def shutdown(self) -> None:
        """Tear the modules down (newest first: ``on_stop``, then their cleanups), cancel every task (newest
        first), run the runtime's own cleanups, close the bus."""
        for module in reversed(list(self._modules.values())):
            try:
                module.on_stop()
            except Exception:
                log.error("module %s failed while stopping:\n%s", module.name, traceback.format_exc())
            _drain(module._cleanups, f"module {module.name}")
        for task in reversed(self._tasks):
            task.cancel()
        for task in reversed(self._tasks):
            try:
                await task
            except asyncio.CancelledError:
                pass
            except Exception:
                log.error("task %s failed during shutdown:\n%s", task.get_name(), traceback.format_exc())
        self._tasks.clear()
        _drain(self._cleanups, "runtime")
        self.bus.close()
        self._started = False


def _drain(cleanups: list[Callable[[], object]], owner: str) -> None:
    """Run ``cleanups`` newest first, emptying the list; one that raises is logged and the rest still run."""
    while cleanups:
        cleanup = cleanups.pop()
        try:
            cleanup()
        except Exception:
            log.error("%s: cleanup %s failed:\n%s", owner, getattr(cleanup, "__qualname__", repr(cleanup)),
                      traceback.format_exc())


def _cancel_leftover_tasks(loop: asyncio.AbstractEventLoop) -> None:
    """Cancel and await what is still pending on ``loop`` once the run is over (tasks nobody owned)."""
    leftover = [task for task in asyncio.all_tasks(loop) if not task.done()]
    if not leftover:
        return
    log.warning("tasks left running at the end of the run, cancelled: %s",
                ", ".join(sorted(task.get_name() for task in leftover)))
    for task in leftover:
        task.cancel()
    try:
        loop.run_until_complete(asyncio.gather(*leftover, return_exceptions=True))
    except Exception:  # one that will not end (a stalled simulation): the run is over all the same
        log.error("tasks left running did not end when cancelled:\n%s", traceback.format_exc())
