"""Virtual time: fast, exact, deterministic; offloaded work lands at a fixed time."""

import asyncio
import subprocess
import sys
import time
import types

import pytest

from robomagellan.runtime import Runtime, SimulationStalled
from robomagellan.runtime.clock import whole_nanoseconds


def test_an_hour_of_simulated_sleep_ends_at_the_hour_without_waiting_for_it():
    """Virtual time jumps to the next timer: the hour passes in one step of the loop, not 3600 s of wall
    time (how fast it is, benchmarks/runtime_bench.py says)."""
    async def main(rt):
        await rt.clock.sleep(3600.0)
        return rt.clock.now(), rt.clock.simulated

    assert Runtime().run(main) == (3600.0, True)


def test_rate_ticks_on_absolute_deadlines_without_drift():
    async def main(rt):
        ticks = []
        async for t in rt.clock.rate(30):
            ticks.append(t)
            if len(ticks) == 3001:
                break
        return ticks

    ticks = Runtime().run(main)
    assert ticks[-1] == pytest.approx(100.0, abs=1e-9)
    assert all(b > a for a, b in zip(ticks, ticks[1:]))


def test_rate_skips_missed_deadlines_instead_of_bursting():
    async def main(rt):
        rate = rt.clock.rate(10)
        times = [await rate.sleep()]
        await rt.clock.sleep(0.35)  # overrun three periods
        times.append(await rate.sleep())
        return times, rate.missed

    (t0, t1), missed = Runtime().run(main)
    assert t1 == pytest.approx(0.4)
    assert missed == 3


def test_offloaded_work_returns_at_the_modelled_latency_whatever_it_costs():
    def slow_work(x):
        time.sleep(0.2)  # real time: the result must still arrive at virtual 0.5 s
        return x * 2

    async def main(rt):
        ticks = []

        async def ticker():
            async for t in rt.clock.rate(20):
                ticks.append(t)

        rt.spawn(ticker(), "ticker")
        t0 = rt.clock.now()
        result = await rt.clock.offload(slow_work, 21, latency=0.5)
        return result, rt.clock.now() - t0, len(ticks)

    result, elapsed, ticks = Runtime().run(main)
    assert result == 42
    assert elapsed == pytest.approx(0.5)
    assert ticks == 11  # the controller kept ticking meanwhile: t = 0, 0.05, ..., 0.5


def test_offloaded_jobs_that_overlap_all_come_back_each_at_its_own_latency():
    # One job handed back while another is still in flight: the second must not be lost.
    def work(x):
        time.sleep(0.05)
        return x

    async def main(rt):
        async def job(x, latency):
            t0 = rt.clock.now()
            return await rt.clock.offload(work, x, latency=latency), rt.clock.now() - t0

        first = asyncio.ensure_future(job("a", 0.0))
        second = asyncio.ensure_future(job("b", 0.05))
        third = asyncio.ensure_future(job("c", 0.2))
        return await asyncio.gather(first, second, third)

    outcome = Runtime().run(main, until=5.0)  # a lost job would leave main waiting: "time limit"
    assert outcome != "time limit"
    (a, ta), (b, tb), (c, tc) = outcome
    assert (a, b, c) == ("a", "b", "c")
    assert (ta, tb, tc) == (pytest.approx(0.0), pytest.approx(0.05), pytest.approx(0.2))


def test_an_exception_in_offloaded_work_reaches_the_caller():
    def broken():
        raise ValueError("no route")

    async def main(rt):
        with pytest.raises(ValueError, match="no route"):
            await rt.clock.offload(broken, latency=0.1)
        return rt.clock.now()

    assert Runtime().run(main) == pytest.approx(0.1)


def test_a_stalled_simulation_says_so_instead_of_hanging():
    async def main(rt):
        await rt.bus.subscribe("/never", __import__("robomagellan.runtime.messages", fromlist=["Bool"]).Bool).get()

    with pytest.raises(SimulationStalled):
        Runtime().run(main)


def test_realtime_pacing_follows_the_wall_clock():
    async def main(rt):
        await rt.clock.sleep(0.3)
        return rt.clock.now()

    start = time.perf_counter()
    assert Runtime(realtime_factor=1.0).run(main) == pytest.approx(0.3)
    # paced: the wall clock ran at least the 0.3 s (a loaded machine may take longer; how much is no rule)
    assert time.perf_counter() - start >= 0.3 - 0.01


def test_the_wall_clock_runtime_uses_the_same_api():
    async def main(rt):
        await rt.clock.sleep(0.05)
        return rt.clock.now(), rt.clock.simulated

    now, simulated = Runtime(simulated=False).run(main)
    assert now >= 0.045 and not simulated


SCRIPT = r"""
import sys
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Twist

async def main(rt):
    log = []
    noise = {n: rt.rng(n) for n in ("gps", "imu", "sonar/1", "sonar/2")}
    async def sensor(name, hz):
        async for t in rt.clock.rate(hz):
            rt.bus.publish("/" + name.replace("sonar/", "s"), Twist(linear=float(noise[name].normal()), stamp=t))
    async def reader(topic):
        async for m in rt.bus.subscribe(topic, Twist, maxlen=3):
            log.append((topic, repr(rt.clock.now()), repr(m.linear)))
    for topic in ("/gps", "/imu", "/s1", "/s2"):
        rt.spawn(reader(topic), "r" + topic)
    for name, hz in (("gps", 5), ("imu", 50), ("sonar/1", 10), ("sonar/2", 10)):
        rt.spawn(sensor(name, hz), name)
    await rt.clock.sleep(20.0)
    return log

log = Runtime(seed=int(sys.argv[1])).run(main)
print(len(log), hash(tuple(log)) if False else "\n".join(",".join(x) for x in log))
"""


def _run_script(seed, hashseed):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(seed)], capture_output=True, text=True, check=True,
                         env={"PYTHONHASHSEED": str(hashseed), "PATH": "/usr/bin:/bin"})
    return out.stdout


def test_same_seed_same_run_bit_for_bit_across_processes():
    a = _run_script(7, 1)
    b = _run_script(7, 12345)  # different string hashing must not matter
    c = _run_script(8, 1)
    assert a == b
    assert a != c
    assert a.count("\n") > 1000


# The virtual loop's fast paths, checked against asyncio's general ones ---------------------------


def _handle_fields(handle):
    slots = [name for cls in type(handle).__mro__ for name in getattr(cls, "__slots__", ())
             if name not in ("__weakref__", "_seq")]
    return {name: getattr(handle, name) for name in slots}


def test_the_virtual_loops_handles_hold_what_asyncios_own_constructors_set():
    from robomagellan.runtime.clock import VirtualTimeLoop

    loop = VirtualTimeLoop()
    try:
        ctx = __import__("contextvars").copy_context()
        ours = loop.call_at(2.5, print, "a", context=ctx)
        theirs = asyncio.TimerHandle(2.5, print, ("a",), loop, context=ctx)
        theirs._scheduled = True
        assert _handle_fields(ours) == _handle_fields(theirs)
        ready = loop.call_soon(print, "b", context=ctx)
        assert isinstance(ready, asyncio.Handle)
        assert _handle_fields(ready) == _handle_fields(asyncio.Handle(print, ("b",), loop, context=ctx))
        assert loop._ready[-1] is ready
        # In debug mode asyncio's own constructors run (they record where the call was made).
        loop.set_debug(True)
        assert loop.call_at(3.0, print)._source_traceback
        assert loop.call_soon(print)._source_traceback
    finally:
        loop.close()


def test_timers_due_at_the_same_instant_fire_in_the_order_they_were_set():
    async def main(rt):
        loop = asyncio.get_running_loop()
        fired = []
        for k in range(50):
            loop.call_at(1.0 + (k % 3) * 0.5, fired.append, k)
        await rt.clock.sleep(3.0)
        return fired

    fired = Runtime().run(main)
    assert fired == [k for k in range(50) if k % 3 == 0] + [k for k in range(50) if k % 3 == 1] + \
        [k for k in range(50) if k % 3 == 2]


def test_rate_on_the_virtual_loop_wakes_exactly_when_sleep_until_does():
    # Rate takes a short path on the runtime's virtual loop; sleep_until is the general one.
    # Same deadlines, same wake-up times to the bit, and a late tick yields once instead of waiting.
    async def main(rt):
        fast, general = [], []

        async def by_rate():
            rate = rt.clock.rate(30)
            for k in range(200):
                t = await rate.sleep()
                fast.append((t, rt.clock.now()))
                if k == 100:
                    await rt.clock.sleep(0.1)  # overrun: missed deadlines are skipped

        async def by_sleep_until():
            rate = rt.clock.rate(30)
            for k in range(200):
                now = rt.clock.now()
                if rate._start is None:
                    rate._start, t = now, now
                else:
                    rate._k += 1
                    t = rate._start + rate._k * rate.period
                    if t < now - 1e-12:
                        behind = int((now - t) / rate.period)
                        rate._k += behind
                        t = rate._start + rate._k * rate.period
                        if t < now - 1e-12:
                            rate._k += 1
                            t = rate._start + rate._k * rate.period
                    await rt.clock.sleep_until(t)
                general.append((whole_nanoseconds(t), rt.clock.now()))  # a tick is told on the nanosecond grid
                if k == 100:
                    await rt.clock.sleep(0.1)

        await rt.clock.sleep(0.0123)  # start off the origin, where rounding can differ
        await asyncio.gather(by_rate(), by_sleep_until())
        return fast, general

    fast, general = Runtime().run(main)
    assert fast == general
    assert len(fast) == 200


def test_a_task_cancelled_while_its_rate_sleeps_leaves_no_live_timer():
    async def main(rt):
        async def ticker():
            async for _ in rt.clock.rate(10):
                pass

        task = asyncio.ensure_future(ticker())
        await rt.clock.sleep(0.25)
        task.cancel()
        await asyncio.sleep(0)
        loop = asyncio.get_running_loop()
        return task.cancelled(), [h for h in loop._scheduled if not h._cancelled and h._when > rt.clock.now()]

    cancelled, live = Runtime().run(main)
    assert cancelled
    assert live == []


def test_now_reads_the_started_loop_and_fails_outside_a_running_loop():
    rt = Runtime()

    async def main(rt):
        await rt.clock.sleep(1.5)
        return rt.clock.now(), asyncio.get_running_loop().time()

    now, loop_time = rt.run(main)
    assert now == loop_time == 1.5
    with pytest.raises(RuntimeError):
        rt.clock.now()  # the run is over: no loop to read


def test_a_real_file_descriptor_beside_a_simulation_is_served_at_once_and_the_self_pipe_is_still_drained():
    import socket

    from robomagellan.runtime.clock import VirtualTimeLoop, _VirtualSelector

    loop = VirtualTimeLoop()
    a, b = socket.socketpair()
    a.setblocking(False)
    heard = []
    try:
        loop.add_reader(a.fileno(), lambda: heard.append((loop.time(), a.recv(16))))

        async def main():
            b.send(b"x")  # as a serial port would: data arrives while virtual time runs
            await asyncio.sleep(5.0)

        loop.run_until_complete(main())
        assert heard == [(0.0, b"x")]  # read before virtual time moved on, not 5 s later
        loop.remove_reader(a.fileno())
        # Only the loop's self-pipe left: it is not polled every turn, but drained now and then.
        selector = loop._selector
        assert isinstance(selector, _VirtualSelector) and selector._registered == 1
        for _ in range(3 * _VirtualSelector.SELF_PIPE_POLL):
            loop.call_soon_threadsafe(lambda: None)  # writes a byte to the self-pipe each
            loop.run_until_complete(asyncio.sleep(0.01))
        pending = loop._ssock.recv(4096) if _readable(loop._ssock) else b""
        assert len(pending) < _VirtualSelector.SELF_PIPE_POLL
    finally:
        loop.close()
        a.close()
        b.close()


def _readable(sock) -> bool:
    import select

    return bool(select.select([sock], [], [], 0)[0])


@pytest.mark.parametrize("pace", [None, 1000.0])
def test_offloaded_work_runs_on_the_loop_when_unpaced_in_a_worker_when_paced_and_lands_the_same(pace):
    import threading

    loop_thread = threading.get_ident()

    def where(x):
        return x, threading.get_ident() == loop_thread

    async def main(rt):
        t0 = rt.clock.now()
        (value, on_loop) = await rt.clock.offload(where, 7, latency=0.25)
        return value, on_loop, rt.clock.now() - t0

    value, on_loop, elapsed = Runtime(realtime_factor=pace).run(main)
    assert value == 7 and elapsed == pytest.approx(0.25)
    assert on_loop is (pace is None)


def _mixed_run(alone_allowed: bool):
    """Periodic tasks, a subscriber woken by some ticks, sleeps and stray timers: the log of who ran when."""
    from robomagellan.runtime.clock import VirtualTimeLoop
    from robomagellan.runtime.messages import Bool

    log, shortcuts = [], []
    original = VirtualTimeLoop._alone_until

    def alone_until(loop, when):
        answer = alone_allowed and original(loop, when)
        shortcuts.append(answer)
        return answer

    async def main(rt):
        loop = asyncio.get_running_loop()
        loop._alone_until = types.MethodType(alone_until, loop)
        pub = rt.bus.advertise("/tick", Bool)
        sub = rt.bus.subscribe("/tick", Bool, maxlen=100)

        async def physics():
            async for t in rt.clock.rate(100):
                log.append(("physics", t, rt.clock.now(), loop.time()))
                if round(t * 100) % 7 == 3:
                    pub.publish(Bool(data=True, stamp=t))  # wakes the reader at this instant

        async def reader():
            async for msg in sub:
                log.append(("reader", msg.stamp, rt.clock.now(), loop.time()))

        async def module():
            async for t in rt.clock.rate(20):
                log.append(("module", t, rt.clock.now(), loop.time()))
                if round(t * 20) % 9 == 4:
                    # a stray timer half a nanosecond after the physics' next deadline, one far from any
                    loop.call_at(loop.time() + 0.01 + 5e-10, lambda: log.append(("stray", loop.time())))
                    loop.call_at(loop.time() + 0.0237, lambda: log.append(("far", loop.time())))

        async def sleeper():
            for k in range(40):
                await rt.clock.sleep(0.0731)
                log.append(("sleeper", k, rt.clock.now(), loop.time()))

        for coro, name in ((physics(), "physics"), (reader(), "reader"), (module(), "module"), (sleeper(), "s")):
            rt.spawn(coro, name)
        await rt.clock.sleep(3.0)

    Runtime().run(main)
    return log, shortcuts


def test_a_task_alone_until_its_deadline_jumps_there_and_the_run_is_the_same():
    fast, shortcuts = _mixed_run(alone_allowed=True)
    general, _ = _mixed_run(alone_allowed=False)
    assert fast == general
    assert len([e for e in fast if e[0] == "physics"]) == 301 and any(e[0] == "stray" for e in fast)
    assert 0.3 * len(shortcuts) < sum(shortcuts) < len(shortcuts)  # the shortcut taken often, not always


def test_an_instant_is_a_nanosecond_and_who_set_their_timer_first_wakes_first():
    # Two tasks ask for the same instant computed two ways (12 ticks of 0.05 s is 0.6000000000000001):
    # the one that set its timer first wakes first, at 0.6 on the nanosecond grid, and so do the ticks.
    async def main(rt):
        woke = []

        async def by_product():
            await rt.clock.sleep_until(12 * 0.05)
            woke.append(("product", rt.clock.now()))

        async def by_literal():
            await rt.clock.sleep(0.001)  # sets its timer after the other one
            await rt.clock.sleep_until(0.6)
            woke.append(("literal", rt.clock.now()))

        ticks = []

        async def ticking():
            async for t in rt.clock.rate(20):
                ticks.append(t)
                if len(ticks) == 13:
                    return

        await asyncio.gather(by_literal(), by_product(), ticking())
        return woke, ticks

    woke, ticks = Runtime().run(main)
    assert woke == [("product", 0.6), ("literal", 0.6)]
    assert ticks[12] == 0.6 and all(t == round(t * 1e9) / 1e9 for t in ticks)


def test_handles_are_built_by_hand_only_on_the_pythons_whose_asyncio_is_known(monkeypatch):
    import sys

    from robomagellan.runtime import clock

    assert clock._FAST_HANDLES == (sys.version_info[:2] in clock.KNOWN_ASYNCIO)
    monkeypatch.setattr(clock, "KNOWN_ASYNCIO", ())
    assert not clock._handles_as_known()  # a Python not in the list: asyncio's own constructors


def test_with_asyncios_own_handles_the_virtual_loop_runs_the_same_run(monkeypatch):
    from robomagellan.runtime import clock

    async def main(rt):
        loop = asyncio.get_running_loop()
        fired = []
        for k in range(30):
            loop.call_at(0.5 + (k % 4) * 0.25, fired.append, k)
            loop.call_soon(fired.append, -k)
        ticks = [now async for now in _first(rt.clock.rate(20.0), 7)]
        await rt.clock.sleep(2.0)
        return fired, ticks

    fast = Runtime().run(main)
    monkeypatch.setattr(clock, "_FAST_HANDLES", False)
    loop = clock.VirtualTimeLoop()
    try:
        assert type(loop.call_soon(print)) is asyncio.Handle  # the fallback really runs
    finally:
        loop.close()
    assert Runtime().run(main) == fast


async def _first(ticks, n):
    async for now in ticks:
        yield now
        n -= 1
        if n == 0:
            return
