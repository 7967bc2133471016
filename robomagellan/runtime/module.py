"""The module: one focused job running concurrently with the others.

The thesis's minimum interface is ``enable()`` / ``disable()``; on top of it a
module declares parameters (``configure(**params)``), has a status (disabled,
enabled, failed) and reports results. Its long-running work is ``run()``, a
coroutine the runtime starts and supervises: if it raises, the module is
marked failed, the traceback is logged and published on ``/diagnostics``, and
every other module keeps running.

Teardown is the runtime's: a module registers what undoes its set-up
(``on_cleanup``; ``listen`` does it for a bus listener) and the runtime runs
those, newest first, right after the module's ``on_stop`` - no module keeps
its own list of unsubscribe callables.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from .messages import ModuleReport
from .params import Param, ParameterError, ParamSet

if TYPE_CHECKING:
    from .runtime import Runtime

T = TypeVar("T")


class ModuleStatus(enum.Enum):
    DISABLED = "disabled"
    ENABLED = "enabled"
    FAILED = "failed"


class ModuleFailed(RuntimeError):
    """A command was sent to a module that has failed."""


class Module:
    """Base class for functional and executive modules.

    Subclasses set ``name`` (how behaviours and diagnostics refer to it) and
    ``PARAMETERS``; override ``run()`` for periodic or reactive work and the
    ``on_enable`` / ``on_disable`` / ``on_configure`` hooks for commands.
    ``enabled_at_start`` decides the status when the runtime starts it.
    """

    name: ClassVar[str] = "module"
    description: ClassVar[str] = ""
    PARAMETERS: ClassVar[tuple[Param, ...]] = ()
    #: ``(low, high)`` parameter names that must keep ``low <= high`` (``ParamSet.ordered``)
    PARAMETER_ORDER: ClassVar[tuple[tuple[str, str], ...]] = ()
    enabled_at_start: ClassVar[bool] = False

    def __init__(self, runtime: "Runtime", **params: Any) -> None:
        self.runtime = runtime
        self.bus = runtime.bus
        self.clock = runtime.clock
        self.rng = runtime.rng(self.name)
        self._paramset = ParamSet(tuple(self.PARAMETERS), tuple(self.PARAMETER_ORDER))
        self.params: dict[str, Any] = self._paramset.bind(params, f"module {self.name}")
        self.status = ModuleStatus.ENABLED if self.enabled_at_start else ModuleStatus.DISABLED
        self.failure: str | None = None
        self.last_report: dict[str, Any] = {}
        self._report_pub = runtime.bus.advertise(f"/modules/{self.name}/report", ModuleReport)
        #: what undoes the module's set-up, in the order registered (the runtime runs them in reverse)
        self._cleanups: list[Callable[[], object]] = []

    # The thesis's interface ---------------------------------------------------

    @property
    def enabled(self) -> bool:
        return self.status is ModuleStatus.ENABLED

    @property
    def failed(self) -> bool:
        return self.status is ModuleStatus.FAILED

    def enable(self) -> None:
        """Start doing the module's job (idempotent)."""
        self._check_alive()
        if self.status is not ModuleStatus.ENABLED:
            self.status = ModuleStatus.ENABLED
            self.on_enable()

    def disable(self) -> None:
        """Stop doing the module's job, leaving it ready to be enabled again."""
        if self.status is ModuleStatus.ENABLED:
            self.status = ModuleStatus.DISABLED
            self.on_disable()

    def configure(self, **params: Any) -> None:
        """Change parameters; unknown names and wrong types raise ``ParameterError``."""
        self._check_alive()
        changed = self._paramset.bind(params, f"module {self.name}", partial=True)
        self._paramset.check_order({**self.params, **changed}, f"module {self.name}")
        self.params.update(changed)
        self.on_configure(changed)

    def report(self, **values: Any) -> None:
        """Publish results or progress on ``/modules/<name>/report``."""
        self.last_report.update(values)
        self._report_pub.publish(
            ModuleReport(module=self.name, values=tuple(values.items()), stamp=self.clock.now())
        )

    # Teardown ----------------------------------------------------------------

    def on_cleanup(self, cleanup: Callable[[], object]) -> Callable[[], object]:
        """Have the runtime call ``cleanup()`` when the module is torn down (after ``on_stop``, newest first).

        Returns ``cleanup``. A cleanup that raises is logged; the others still run.
        """
        self._cleanups.append(cleanup)
        return cleanup

    def listen(self, topic: str, type_: type[T], callback: Callable[[T], None], *, passive: bool = False) -> None:
        """``Bus.listen`` for as long as the module runs: the runtime unsubscribes it at teardown."""
        self.on_cleanup(self.bus.listen(topic, type_, callback, passive=passive))

    # Hooks -------------------------------------------------------------------

    async def run(self) -> None:
        """The module's long-running work; the default has none."""

    def on_enable(self) -> None:
        """Called when the module goes from disabled to enabled."""

    def on_disable(self) -> None:
        """Called when the module goes from enabled to disabled."""

    def on_configure(self, changed: Mapping[str, Any]) -> None:
        """Called after ``configure`` with the parameters that were given."""

    def on_stop(self) -> None:
        """Called once at shutdown, before the module's cleanups (leave actuators safe here)."""

    # Supervision -------------------------------------------------------------

    def _check_alive(self) -> None:
        if self.status is ModuleStatus.FAILED:
            raise ModuleFailed(f"module {self.name} has failed ({self.failure}); it takes no commands")

    def _mark_failed(self, reason: str) -> None:
        self.status = ModuleStatus.FAILED
        self.failure = reason


__all__ = ["Module", "ModuleStatus", "ModuleFailed", "Param", "ParameterError"]
