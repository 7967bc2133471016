"""Test doubles for controller tests: a recording library and a manual ticker."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robomagellan.executive.topics import DIAGNOSTICS
from robomagellan.organizational import builtins
from robomagellan.organizational.checker import check_source
from robomagellan.organizational.controller import Controller
from robomagellan.declarations import action, condition, variable
from robomagellan.organizational.library import Library
from robomagellan.organizational.source import decode_source
from robomagellan.organizational.world import WorldModel
from robomagellan.functional import velocity
from robomagellan.functional.planner import actions as planner_actions
from robomagellan.runtime import Param, ParamType, Runtime
from robomagellan.runtime.messages import Diagnostic

PERIOD = 0.05


@dataclass
class Trace:
    """What the recording actions and conditions saw, as (tick, event) pairs."""

    events: list[tuple[int, str]] = field(default_factory=list)

    def by_tick(self) -> dict[int, list[str]]:
        out: dict[int, list[str]] = {}
        for tick, event in self.events:
            out.setdefault(tick, []).append(event)
        return out


def recording_library(trace: Trace) -> Library:
    """The built-ins plus ``mark(tag)``, ``flag(name)``, ``never(tag)``, ``above(tag, value, low)`` (and
    ``above_kw``, its keyword-only twin), ``boom()`` and ``test.value``."""

    @action("mark", params=[Param("tag", ParamType.TEXT)], doc="record tag")
    def mark(ctx, tag):
        trace.events.append((ctx.tick, tag))

    @action("raise_flag", params=[Param("name", ParamType.NAME)], doc="set a stored flag")
    def raise_flag(ctx, name):
        ctx.world.set(name, True)

    @condition("flag", params=[Param("name", ParamType.NAME)], doc="stored flag, recorded")
    def flag(ctx, name):
        value = bool(ctx.world.values.get(name, False))
        trace.events.append((ctx.tick, f"flag {name}={value}"))
        return value

    @condition("never", params=[Param("tag", ParamType.TEXT)], doc="false, recorded")
    def never(ctx, tag):
        trace.events.append((ctx.tick, f"never {tag}"))
        return False

    @condition("above", params=[Param("tag", ParamType.TEXT), Param("value", ParamType.NUMBER),
                                Param("low", ParamType.NUMBER, 0.0)], doc="value > low, recorded")
    def above(ctx, low, value, tag):  # (the order differs from the declaration's on purpose)
        trace.events.append((ctx.tick, f"{tag} {value:g}>{low:g}"))
        return value > low

    @condition("above_kw", params=[Param("tag", ParamType.TEXT), Param("value", ParamType.NUMBER),
                                   Param("low", ParamType.NUMBER, 0.0)], doc="above, keyword-only parameters")
    def above_kw(ctx, *, tag, value, low):
        return above(ctx, low, value, tag)

    @action("boom", doc="a buggy plugin action")
    def boom(ctx):
        raise ZeroDivisionError("plugin maths")

    answers = {"array": lambda: np.array([1, 2]), "list": lambda: [0], "none": lambda: None,
               "numpy_true": lambda: np.bool_(True), "yes": lambda: True}

    @condition("answer", params=[Param("kind", ParamType.CHOICE, choices=tuple(answers))],
               doc="answers with a value of that kind, right or wrong")
    def answer(ctx, kind):
        return answers[kind]()

    @variable("test.value", ParamType.NUMBER, "whatever world.values['raw'] holds")
    def test_value(ctx):
        return ctx.world.values.get("raw")

    library = Library()
    for source in (builtins, velocity, planner_actions):
        library.add_from(source)
    library.add_from([mark, raise_flag, flag, never, above, above_kw, boom, answer, test_value])
    return library


@dataclass
class Ticked:
    controller: Controller
    diagnostics: list[Diagnostic]
    trace: Trace
    runtime: Runtime

    def errors(self) -> list[str]:
        return [d.message for d in self.diagnostics if d.name == "fsm"]


def tick_machine(text: str, ticks: int, *, modules=(), trace: Trace | None = None, between=None) -> Ticked:
    """Check ``text`` and tick its controller ``ticks`` times, PERIOD apart, on virtual time."""
    trace = trace or Trace()
    library = recording_library(trace)
    result = check_source(decode_source(text.encode("utf-8"), "t.fsm"), library)
    assert result.machine is not None, [p.message for p in result.problems]
    runtime = Runtime()
    world = WorldModel(runtime, library)
    for module in modules:
        runtime.add_module(module)
    controller = Controller(runtime, result.machine, world)
    diagnostics: list[Diagnostic] = []
    runtime.bus.listen(DIAGNOSTICS, Diagnostic, diagnostics.append)

    async def main(rt):
        rate = rt.clock.rate(1.0 / PERIOD)  # absolute deadlines, as the controller's own loop
        await rate.sleep()
        for _ in range(ticks):
            controller.tick()
            if controller.terminated:
                return
            if between is not None:
                between(controller)
            await rate.sleep()

    runtime.run(main)
    return Ticked(controller, diagnostics, trace, runtime)


HEADER = """@Actions
+ go : change_state
+ mark : mark
+ raise_flag : raise_flag
+ boom : boom
+ timer : add_timer
+ count : increment_counter
+ plan : request_route_calculation
@Conditions
+ flag : flag
+ never : never
+ above : above
+ above_kw : above_kw
+ answer : answer
+ after : check_timer
+ more : check_counter_bigger
+ failed : module_failed
+ ok : module_ok
+ bigger : is_bigger
"""
