"""The velocity arbiter: priorities, staleness, the stop request, and the checks given for a source."""

import pytest

from robomagellan.executive import topics
from robomagellan.functional.velocity import SOURCES, VelocityArbiter
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Twist


def record(script):
    """Run the arbiter with ``script(rt, arbiter)``; return /cmd_vel as (t, linear, angular)."""
    rt = Runtime()
    arbiter = rt.add_module(VelocityArbiter)
    out = []
    rt.bus.listen(topics.CMD_VEL, Twist, lambda t: out.append((round(rt.clock.now(), 6), t.linear, t.angular)))

    async def main(rt):
        await script(rt, arbiter)

    rt.run(main)
    return out

def test_priorities_are_stop_manual_approach_path_dance():
    assert SOURCES == ("stop", "manual", "approach", "path", "dance")

    async def script(rt, arbiter):
        for _ in range(4):  # keep every request fresh for 0.2 s
            arbiter.request("dance", 0.0, 1.0)
            arbiter.request("path", 0.5, 0.0)
            arbiter.request("approach", 0.3, 0.1)
            arbiter.request("manual", 1.0, 0.0)
            await rt.clock.sleep(0.05)

    out = record(script)
    # requests published together give one command per instant: manual's
    last_per_instant = dict(((t, (v, w)) for t, v, w in out))
    assert {vw for t, vw in last_per_instant.items() if t < 0.2} == {(1.0, 0.0)}

def test_a_stale_request_lapses_and_the_next_fresh_one_takes_over():
    async def script(rt, arbiter):
        arbiter.request("manual", 1.0, 0.0)  # once, at t = 0
        for _ in range(20):                  # path keeps asking for 1 s
            arbiter.request("path", 0.5, 0.0)
            await rt.clock.sleep(0.05)
        await rt.clock.sleep(0.6)            # then nobody asks

    out = record(script)
    by_time = dict((t, (v, w)) for t, v, w in out)
    assert by_time[0.0] == (1.0, 0.0)
    assert by_time[0.25] == (1.0, 0.0)  # fresh for 0.25 s (inclusive)
    assert by_time[0.3] == (0.5, 0.0)   # manual has lapsed: the path request drives
    assert all((v, w) == (0.0, 0.0) for t, v, w in out if t > 1.25)  # nothing fresh: zero

def test_a_stop_request_beats_everything_and_is_zero():
    async def script(rt, arbiter):
        for _ in range(5):
            arbiter.request("manual", 1.0, 0.5)
            arbiter.request("stop", 0.0, 0.0)
            await rt.clock.sleep(0.05)

    out = record(script)
    assert out and all((v, w) == (0.0, 0.0) for _, v, w in out)

def test_non_finite_requests_are_never_forwarded():
    async def script(rt, arbiter):
        rt.bus.publish(topics.cmd_vel_source("manual"), Twist(linear=float("nan")))
        await rt.clock.sleep(0.1)

    assert all(v == 0.0 for _, v, _ in record(script))


def test_a_guarded_source_goes_out_through_its_check_and_the_others_do_not():
    checked = []

    def halve(linear, angular):
        checked.append((linear, angular))
        return linear / 2, 0.0

    async def script(rt, arbiter):
        arbiter.guard("manual", halve)
        for _ in range(3):
            arbiter.request("manual", 0.8, 0.4)
            await rt.clock.sleep(0.05)
        await rt.clock.sleep(0.3)  # manual lapses
        for _ in range(3):
            arbiter.request("path", 0.8, 0.4)
            await rt.clock.sleep(0.05)

    out = record(script)
    by_time = dict((t, (v, w)) for t, v, w in out)
    assert by_time[0.0] == (0.4, 0.0)  # manual's request, as its check returned it
    assert checked and set(checked) == {(0.8, 0.4)}
    assert by_time[0.5] == (0.8, 0.4)  # path's: no check of its own given, out as asked


def test_a_guard_for_a_source_that_does_not_exist_is_refused():
    rt = Runtime()
    arbiter = rt.add_module(VelocityArbiter)
    with pytest.raises(ValueError, match="no velocity source 'manuel'"):
        arbiter.guard("manuel", lambda v, w: (v, w))
