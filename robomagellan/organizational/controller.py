"""The navigation controller: runs a checked behaviour, tick by tick.

Each tick (20 Hz by default, on the runtime clock) runs the current state's
lines in file order. An action line runs its actions; a condition line
evaluates *all* its conditions - no short-circuit, so a stateful condition
such as ``check_touch_sensor`` counts every tick - and runs its actions when
all of them hold. The first ``change_state`` that fires in a tick wins: the
rest of its line still runs, the state's later lines are skipped, and the
next tick runs the new state. ``last_state`` returns to the state before the
current one (one level of history); ``terminate`` ends the run.

Nothing here blocks and nothing stops the run but ``terminate``: an action
or condition that raises, or a variable of the wrong type, gives a
diagnostic at its file:line:col (once, until the message changes), the call
is skipped and a condition counts as false.

Lines are compiled once, when a behaviour is loaded, into closures over
their typed parameters, so the per-tick path does no lookups by name; a
function whose parameters can all be passed by position gets them so (no
keyword dictionary built per call).
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from ..executive import topics
from ..runtime import Module
from ..runtime.failures import describe, message
from ..runtime.messages import Level, Transition
from ..runtime.params import ParamType
from .checker import LAST_STATE, TERMINATE, CheckedCall, CheckedLine, Literal, Machine
from .world import VariableError, WorldModel, coerce

M = TypeVar("M", bound=Module)


@dataclass(frozen=True)
class TransitionRecord:
    """One state change, for the run report."""

    t: float
    source: str
    target: str
    line: int

    def as_dict(self) -> dict[str, Any]:
        return {"t": round(self.t, 6), "from": self.source, "to": self.target, "line": self.line}


class CallSite:
    """What an action or condition sees (the library's ``CallContext``), one per call site."""

    __slots__ = ("controller", "runtime", "world", "memory", "where", "line", "label", "_reported")

    def __init__(self, controller: "Controller", checked: CheckedCall) -> None:
        self.controller = controller
        self.runtime = controller.runtime
        self.world = controller.world
        self.memory: dict[str, Any] = {}
        pos = checked.call.pos
        self.where = f"{controller.machine.path}:{pos.line}:{pos.column}"
        self.line = pos.line
        self.label = checked.label
        self._reported: str | None = None

    @property
    def tick(self) -> int:
        return self.controller.tick_count

    def module(self, kind: type[M]) -> M:
        return self.runtime.module(kind)

    def change_state(self, target: str) -> None:
        self.controller.request_transition(target, self)

    def warn(self, message: str) -> None:
        self.report(Level.WARN, message)

    def print(self, text: str) -> None:
        self.runtime.diagnose("print", Level.OK, f"{self.controller.machine.path}:{self.line}: {text}")

    def report(self, level: Level, message: str) -> None:
        """Publish ``message`` unless it is what this site reported last."""
        if message == self._reported:
            return
        self._reported = message
        severity = "warning" if level is Level.WARN else "error"
        self.runtime.diagnose("fsm", level, f"{self.where}: {severity}: {message}")


Step = Callable[[], Any]


def _kind_of(value: Any) -> str:
    """What a value is, for a message: its type, and its shape if it has one."""
    shape = getattr(value, "shape", None) if isinstance(value, np.ndarray) else None
    return f"a value of type {type(value).__name__}" + (f" (shape {shape})" if shape is not None else "")


_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _plugin_file(fn: Callable[..., Any]) -> str | None:
    """``file:line`` of a plugin's function (None for the package's own): where to fix it."""
    code = getattr(inspect.unwrap(fn), "__code__", None)
    if code is None or os.path.abspath(code.co_filename).startswith(_PACKAGE + os.sep):
        return None
    return f"{code.co_filename}:{code.co_firstlineno}"


def _positional_order(fn: Callable[..., Any], names: Iterable[str]) -> tuple[str, ...] | None:
    """``names`` in the order ``fn`` takes them after its context, when they are exactly its other
    parameters and all can be passed by position; otherwise None (the call goes by keyword)."""
    try:
        parameters = list(inspect.signature(fn).parameters.values())[1:]
    except (TypeError, ValueError):  # a builtin or an odd callable: no signature to read
        return None
    order = tuple(p.name for p in parameters)
    by_position = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    if any(p.kind not in by_position for p in parameters) or sorted(order) != sorted(names):
        return None
    return order


class Controller:
    """Runs a :class:`Machine` against a runtime and a world model."""

    def __init__(self, runtime: Any, machine: Machine, world: WorldModel, *, rate: float = 20.0) -> None:
        if not rate > 0:
            raise ValueError(f"controller rate must be > 0 Hz, got {rate!r}")
        self.runtime = runtime
        self.world = world
        self.rate = rate
        self.tick_count = 0
        self.transitions: list[TransitionRecord] = []
        self.terminated = False
        self.previous: str | None = None
        self._pending: tuple[str, CallSite] | None = None
        self._state_pub = runtime.bus.advertise(topics.FSM_STATE, Transition)
        self._transition_pub = runtime.bus.advertise(topics.FSM_TRANSITION, Transition)
        self.machine = machine
        self.current = machine.initial
        self._compiled = self._compile(machine)
        self._lines = self._compiled[self.current]

    # Loading -------------------------------------------------------------------

    def _compile(self, machine: Machine) -> dict[str, tuple[Step, ...]]:
        self.machine = machine
        return {name: tuple(self._compile_line(line) for line in state.lines)
                for name, state in machine.states.items()}

    def _compile_line(self, line: CheckedLine) -> Step:
        conditions = tuple(self._compile_call(c, condition=True) for c in line.conditions)
        actions = tuple(self._compile_call(c, condition=False) for c in line.actions)
        if not conditions:
            def run_actions() -> None:
                for act in actions:
                    act()

            return run_actions

        def run_conditional() -> None:
            holds = True
            for cond in conditions:  # every condition runs: no short-circuit
                if not cond():
                    holds = False
            if holds:
                for act in actions:
                    act()

        return run_conditional

    def _compile_call(self, checked: CheckedCall, *, condition: bool) -> Step:
        site = CallSite(self, checked)
        fn = checked.spec.func
        static = {name: b.value for name, b in checked.args.items() if isinstance(b, Literal)}
        dynamic = tuple((name, self.world.resolver(b.name), b.type, b.name)
                        for name, b in checked.args.items() if not isinstance(b, Literal))
        kind = "condition" if condition else "action"
        plugin = _plugin_file(fn)
        whose = f" from {plugin}" if plugin else ""

        def failed(exc: Exception) -> bool:
            site.report(Level.ERROR, f"{kind} {site.label}{whose} failed: {describe(exc)}"
                        + ("; counted as false" if condition else ""))
            return False

        def answer(result: Any) -> bool:
            """A condition's answer as the line's truth: True or False only (an action's result is ignored).

            ``bool()`` of a numpy array raises and of a list or a string is its length: a condition
            that returns either has a bug, said at its line, not a guess at what it meant.
            """
            if not condition or result is True or result is False:
                return result if condition else True
            if isinstance(result, np.bool_):
                return bool(result)
            site.report(Level.ERROR, f"condition {site.label}{whose} returned {_kind_of(result)}, not true or false; "
                        "counted as false")
            return False

        def unreadable(name: str, variable: str, exc: Exception) -> bool:
            if isinstance(exc, VariableError):
                text = message(exc)
                if not text.startswith(("variable", "unknown")):
                    text = f"variable '{variable}' {text}"
                site.report(Level.ERROR, f"parameter '{name}' of {site.label}: {text}; "
                            + ("counted as false" if condition else "call skipped"))
            else:
                site.report(Level.ERROR, f"parameter '{name}' of {site.label}: reading '{variable}' "
                            f"failed: {describe(exc)}; "
                            + ("counted as false" if condition else "call skipped"))
            return False

        order = _positional_order(fn, checked.args)
        if order is not None:
            # Arguments by position, in the function's order: no keyword dictionary per call.
            template = [site, *(static.get(name) for name in order)]
            slots = tuple((order.index(name) + 1, read, type_, variable, name)
                          for name, read, type_, variable in dynamic)
            if not slots:
                args = tuple(template)

                def invoke() -> bool:
                    try:
                        result = fn(*args)
                    except Exception as exc:  # a library or plugin bug stays at its line
                        return failed(exc)
                    return answer(result)

                return invoke

            def invoke_with_variables_by_position() -> bool:
                values = template.copy()
                for slot, read, type_, variable, name in slots:
                    try:
                        values[slot] = coerce(read(), type_) if type_ is not ParamType.TEXT else read()
                    except Exception as exc:
                        return unreadable(name, variable, exc)
                try:
                    result = fn(*values)
                except Exception as exc:
                    return failed(exc)
                return answer(result)

            return invoke_with_variables_by_position

        if not dynamic:
            def invoke_by_keyword() -> bool:
                try:
                    result = fn(site, **static)
                except Exception as exc:  # a library or plugin bug stays at its line
                    return failed(exc)
                return answer(result)

            return invoke_by_keyword

        def invoke_with_variables() -> bool:
            kwargs = dict(static)
            for name, read, type_, variable in dynamic:
                try:
                    kwargs[name] = coerce(read(), type_) if type_ is not ParamType.TEXT else read()
                except Exception as exc:
                    return unreadable(name, variable, exc)
            try:
                result = fn(site, **kwargs)
            except Exception as exc:
                return failed(exc)
            return answer(result)

        return invoke_with_variables

    def swap(self, machine: Machine) -> None:
        """Take over a new behaviour at the current state (the initial one if it is gone)."""
        compiled = self._compile(machine)
        self._compiled = compiled
        if self.previous is not None and self.previous not in machine.states:
            self.previous = None
        if self.current in machine.states:
            self._lines = compiled[self.current]
        else:
            self._record(self.current, machine.initial, 0)
            self.previous = None  # the state before a vanished one means nothing now
            self.current = machine.initial
            self._lines = compiled[self.current]

    # Running -------------------------------------------------------------------

    @property
    def in_final_state(self) -> bool:
        """True when no line of the current state can change state."""
        return not self.machine.can_leave(self.current)

    def request_transition(self, target: str, site: CallSite) -> None:
        if self._pending is None:  # the first change_state in a tick wins
            self._pending = (target, site)

    def tick(self) -> None:
        """Run the current state's lines once (see the module docstring)."""
        self.tick_count += 1
        if self.tick_count == 1:
            now = self.runtime.clock.now()
            self._state_pub.publish(Transition(source="", target=self.current, line=0, stamp=now))
        self._pending = None
        for run in self._lines:
            run()
            if self._pending is not None:
                break
        if self._pending is not None:
            target, site = self._pending
            self._pending = None
            self._resolve(target, site)

    def _resolve(self, target: str, site: CallSite) -> None:
        if target == TERMINATE:
            self._record(self.current, TERMINATE, site.line)
            self.terminated = True
            self.runtime.stop("terminated")
            return
        if target == LAST_STATE:
            if self.previous is None:
                site.report(Level.ERROR, f"{site.label}: last_state, but the machine has not changed state "
                            f"yet; staying in '{self.current}'")
                return
            target = self.previous
        if target == self.current:
            return
        self._enter(target, site.line)

    def _enter(self, target: str, line: int) -> None:
        self.previous = self.current
        self._record(self.current, target, line)
        self.current = target
        self._lines = self._compiled[target]

    def _record(self, source: str, target: str, line: int) -> None:
        now = self.runtime.clock.now()
        self.transitions.append(TransitionRecord(now, source, target, line))
        msg = Transition(source=source, target=target, line=line, stamp=now)
        self._transition_pub.publish(msg)
        self._state_pub.publish(msg)

    async def run(self) -> None:
        """Tick at ``rate`` until ``terminate``."""
        async for _ in self.runtime.clock.rate(self.rate):
            self.tick()
            if self.terminated:
                return
