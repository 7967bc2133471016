"""The runtime tears a run down: modules' cleanups newest first after their on_stop, no task outlives the run."""

import asyncio
import logging

from robomagellan.runtime import Module, Runtime
from robomagellan.runtime.messages import Bool


def _recording_module(name: str, log: list[str]) -> type[Module]:
    class Recording(Module):
        enabled_at_start = True

        def __init__(self, runtime, **params) -> None:
            super().__init__(runtime, **params)
            self.on_cleanup(lambda: log.append(f"{self.name}: first"))
            self.on_cleanup(lambda: log.append(f"{self.name}: second"))

        def on_stop(self) -> None:
            log.append(f"{self.name}: stop")

    Recording.name = name
    return Recording


def test_cleanups_run_newest_first_right_after_each_modules_on_stop():
    log: list[str] = []
    rt = Runtime()
    rt.add_module(_recording_module("a", log))
    rt.add_module(_recording_module("b", log))
    rt.on_cleanup(lambda: log.append("runtime"))
    rt.run(until=1.0)
    assert log == ["b: stop", "b: second", "b: first", "a: stop", "a: second", "a: first", "runtime"]


def test_a_failing_cleanup_is_logged_and_the_others_still_run(caplog):
    ran: list[str] = []
    rt = Runtime()
    module = rt.add_module(_recording_module("a", ran))

    def broken() -> None:
        raise OSError("the port is gone")

    module.on_cleanup(broken)
    with caplog.at_level(logging.ERROR, logger="robomagellan.runtime"):
        rt.run(until=1.0)
    assert ran == ["a: stop", "a: second", "a: first"]
    assert "the port is gone" in caplog.text


def test_a_modules_listener_hears_the_run_and_nothing_after_it():
    heard: list[bool] = []

    class Listener(Module):
        name = "listener"

        def __init__(self, runtime, **params) -> None:
            super().__init__(runtime, **params)
            self.listen("/flag", Bool, lambda m: heard.append(m.data))

    rt = Runtime()
    rt.add_module(Listener)
    pub = rt.bus.advertise("/flag", Bool)

    async def main(runtime: Runtime) -> None:
        pub.publish(Bool(data=True))
        assert runtime.bus.has_subscribers("/flag")

    rt.run(main)
    assert heard == [True]
    assert not rt.bus.has_subscribers("/flag")  # unsubscribed by the runtime, not by the module


def test_a_task_nobody_owns_is_cancelled_and_awaited_when_the_run_ends(caplog):
    events: list[str] = []

    async def forgotten(clock) -> None:
        try:
            await clock.sleep(1e6)
        finally:
            events.append("cleaned up")

    class Careless(Module):
        name = "careless"
        enabled_at_start = True

        async def run(self) -> None:
            self.task = asyncio.ensure_future(forgotten(self.clock))  # never cancelled by its owner
            self.task.set_name("forgotten")

    rt = Runtime()
    careless = rt.add_module(Careless)
    with caplog.at_level(logging.WARNING, logger="robomagellan.runtime"):
        rt.run(until=2.0)
    assert careless.task.cancelled() and events == ["cleaned up"]
    assert "forgotten" in caplog.text


def test_a_clean_run_leaves_no_task_behind_and_says_nothing(caplog):
    with caplog.at_level(logging.WARNING, logger="robomagellan.runtime"):
        Runtime().run(lambda rt: rt.clock.sleep(1.0))
    assert "left running" not in caplog.text
