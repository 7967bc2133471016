"""Modules: the thesis's interface, parameters, and failure isolation."""

import pytest

from robomagellan.runtime import Module, ModuleFailed, ModuleNotRunning, ModuleStatus, Param, ParameterError, ParamType, Runtime
from robomagellan.runtime.messages import Diagnostic


class Counter(Module):
    name = "counter"
    PARAMETERS = (Param("rate", ParamType.NUMBER, 10.0, "ticks per second", minimum=0.1),
                  Param("label", ParamType.TEXT, "c"))
    enabled_at_start = True

    def __init__(self, runtime, **params):
        super().__init__(runtime, **params)
        self.ticks = 0
        self.events = []

    async def run(self):
        async for _ in self.clock.rate(self.params["rate"]):
            if self.enabled:
                self.ticks += 1

    def on_enable(self):
        self.events.append("enable")

    def on_disable(self):
        self.events.append("disable")


class Exploding(Module):
    name = "exploding"

    async def run(self):
        await self.clock.sleep(1.0)
        raise ZeroDivisionError("bad sensor maths")


def test_enable_disable_configure_and_report():
    rt = Runtime()
    counter = rt.add_module(Counter, rate=20.0)

    async def main(rt):
        await rt.clock.sleep(1.0)
        counter.disable()
        counter.disable()  # idempotent
        before = counter.ticks
        await rt.clock.sleep(1.0)
        assert counter.ticks == before
        counter.enable()
        counter.configure(label="x")
        counter.report(ticks=counter.ticks)
        with pytest.raises(ParameterError, match="unknown parameter 'rat'; did you mean 'rate'"):
            counter.configure(rat=3)
        with pytest.raises(ParameterError, match="expects a number"):
            counter.configure(rate="fast")
        with pytest.raises(ParameterError, match=">= 0.1"):
            counter.configure(rate=0.0)
        return before, counter.events, counter.params, counter.last_report

    before, events, params, report = rt.run(main)
    # t = 0, 0.05, ..., 0.95: the tick due at 1.0 was set after main's sleep, so it fires after
    assert before == 20
    assert events == ["disable", "enable"]
    assert params == {"rate": 20.0, "label": "x"}
    assert report == {"ticks": 20}


def test_a_failing_module_is_marked_failed_reported_and_the_rest_keeps_running():
    rt = Runtime()
    counter = rt.add_module(Counter)
    exploding = rt.add_module(Exploding)

    async def main(rt):
        diags = rt.bus.subscribe("/diagnostics", Diagnostic, maxlen=100)
        await rt.clock.sleep(5.0)
        return diags.drain()

    diags = rt.run(main)
    assert exploding.status is ModuleStatus.FAILED
    assert "ZeroDivisionError" in exploding.failure
    assert counter.status is ModuleStatus.ENABLED and counter.ticks >= 50
    errors = [d for d in diags if d.name == "exploding"]
    assert len(errors) == 1 and "bad sensor maths" in errors[0].message
    assert "Traceback" in errors[0].detail and errors[0].stamp == pytest.approx(1.0)
    with pytest.raises(ModuleFailed, match="has failed"):
        exploding.enable()


def test_unknown_module_lookup_says_what_is_running():
    rt = Runtime()
    rt.add_module(Counter)
    with pytest.raises(ModuleNotRunning, match=r"module planner is not running \(running: counter\)"):
        rt.module_named("planner")
    with pytest.raises(ValueError, match="already running"):
        rt.add_module(Counter)


def test_bad_parameters_at_construction_are_rejected():
    with pytest.raises(ParameterError, match="module counter: parameter 'rate' expects a number"):
        Runtime().add_module(Counter, rate="x")


def test_rng_streams_are_per_name_and_seeded():
    a, b = Runtime(seed=1), Runtime(seed=1)
    assert a.rng("gps").normal() == b.rng("gps").normal()
    assert a.rng("gps").normal() != a.rng("imu").normal()
    assert Runtime(seed=2).rng("gps").normal() != Runtime(seed=1).rng("gps").normal()


def test_a_critical_task_failure_stops_the_run_with_its_reason():
    async def physics():
        raise RuntimeError("pymunk exploded")

    async def main(rt):
        rt.spawn(physics(), "physics", critical=True)
        await rt.clock.sleep(100.0)
        return "not reached"

    rt = Runtime()
    assert rt.run(main) == "physics failed: pymunk exploded"
    assert isinstance(rt.fatal_error, RuntimeError)
