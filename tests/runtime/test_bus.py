"""Bus semantics: latest value with age, bounded queues, typed topics, isolation."""

import pytest

from robomagellan.runtime import BusError, Runtime, TopicTypeError
from robomagellan.runtime.messages import Bool, Range, Twist


def run(main, **kw):
    return Runtime(**kw).run(main)


def sonar(distance: float, stamp: float) -> Range:
    return Range(range=distance, min_range=0.02, max_range=4.0, field_of_view=0.35, stamp=stamp)


def test_latest_value_and_age_follow_the_runtime_clock():
    async def main(rt):
        assert rt.bus.latest("/sonar/front") is None
        pub = rt.bus.advertise("/sonar/front", Range)
        assert rt.bus.latest("/sonar/front") is None  # declared, nothing published yet
        await rt.clock.sleep(1.0)
        pub.publish(sonar(1.5, rt.clock.now()))
        await rt.clock.sleep(0.25)
        latest = rt.bus.latest("/sonar/front")
        return latest.message.range, latest.received, latest.stamp, latest.age

    value, received, stamp, age = run(main)
    assert value == 1.5
    assert received == pytest.approx(1.0) and stamp == pytest.approx(1.0)
    assert age == pytest.approx(0.25)


def test_the_age_counts_from_when_the_reading_was_taken_not_from_its_publication():
    # A detection published after the work on its frame is as old as the frame.
    async def main(rt):
        pub = rt.bus.advertise("/sonar/front", Range)
        await rt.clock.sleep(1.0)
        pub.publish(sonar(2.0, 0.7))
        latest = rt.bus.latest("/sonar/front")
        return latest.received, latest.stamp, latest.age, latest.fresh(0.25), latest.fresh(0.35)

    received, stamp, age, too_old, fresh = run(main)
    assert received == pytest.approx(1.0) and stamp == 0.7
    assert age == pytest.approx(0.3)
    assert too_old is None and fresh.range == 2.0


def test_latest_is_the_last_message_until_the_next_publish_and_listeners_see_the_new_one():
    async def main(rt):
        pub = rt.bus.advertise("/bumper", Bool)
        seen = []
        rt.bus.listen("/bumper", Bool, lambda m: seen.append(rt.bus.latest("/bumper").message is m))
        pub.publish(Bool(data=True, stamp=0.0))
        first = rt.bus.latest("/bumper")
        again = rt.bus.latest("/bumper")
        await rt.clock.sleep(0.5)
        pub.publish(Bool(data=False, stamp=0.5))
        second = rt.bus.latest("/bumper")
        return seen, first, again, second

    seen, first, again, second = run(main)
    assert seen == [True, True]
    assert first.message is again.message
    assert (first.message.data, first.received) == (True, 0.0)
    assert (second.message.data, second.received) == (False, 0.5)


def test_a_listener_that_unsubscribes_while_called_does_not_disturb_the_others():
    async def main(rt):
        pub = rt.bus.advertise("/rf", Bool)
        calls = []
        stops = {}

        def once(m):
            calls.append("once")
            stops["once"]()

        stops["once"] = rt.bus.listen("/rf", Bool, once)
        rt.bus.listen("/rf", Bool, lambda m: calls.append("always"))
        for _ in range(3):
            pub.publish(Bool(data=True))
        return calls

    assert run(main) == ["once", "always", "always", "always"]


def test_slow_subscriber_keeps_only_the_newest_and_counts_drops():
    async def main(rt):
        pub = rt.bus.advertise("/cmd_vel", Twist)
        slow = rt.bus.subscribe("/cmd_vel", Twist, maxlen=5)
        fast = rt.bus.subscribe("/cmd_vel", Twist, maxlen=1000)
        for k in range(100):  # publishing never waits for the slow reader
            pub.publish(Twist(linear=float(k)))
        got = [m.linear async for m in _take(slow, 5)]
        return got, slow.dropped, len(fast), fast.dropped

    got, dropped, fast_len, fast_dropped = run(main)
    assert got == [95.0, 96.0, 97.0, 98.0, 99.0]
    assert dropped == 95
    assert fast_len == 100 and fast_dropped == 0


async def _take(sub, n):
    for _ in range(n):
        yield await sub.get()


def test_delivery_is_in_publish_order_to_every_subscriber():
    async def main(rt):
        subs = [rt.bus.subscribe("/x", Bool, maxlen=50) for _ in range(3)]
        seen = [[] for _ in subs]

        async def reader(k, sub):
            async for m in sub:
                seen[k].append(m.stamp)

        for k, s in enumerate(subs):
            rt.spawn(reader(k, s), f"reader{k}")
        for t in range(20):
            rt.bus.publish("/x", Bool(data=True, stamp=float(t)))
            if t % 3 == 0:
                await rt.clock.sleep(0.01)
        await rt.clock.sleep(0.1)
        return seen

    seen = run(main)
    assert all(s == [float(t) for t in range(20)] for s in seen)


def test_publishing_the_wrong_type_fails_at_the_publisher():
    async def main(rt):
        rt.bus.advertise("/bumper", Bool)
        with pytest.raises(TopicTypeError, match="/bumper carries Bool"):
            rt.bus.publish("/bumper", Twist())
        with pytest.raises(TopicTypeError):
            rt.bus.subscribe("/bumper", Twist)
        with pytest.raises(BusError, match="bad topic name"):
            rt.bus.advertise("odom", Bool)
        return True

    assert run(main)


def test_a_failing_listener_is_isolated_and_reported():
    async def main(rt):
        diags = rt.bus.subscribe("/diagnostics", __import__("robomagellan.runtime.messages", fromlist=["Diagnostic"]).Diagnostic)
        good = []

        def bad(msg):
            raise RuntimeError("boom")

        rt.bus.listen("/bumper", Bool, bad)
        rt.bus.listen("/bumper", Bool, lambda m: good.append(m.data))
        rt.bus.publish("/bumper", Bool(data=True))  # must not raise
        d = diags.drain()
        return good, [x.message for x in d]

    good, messages = run(main)
    assert good == [True]
    assert any("boom" in m for m in messages)


def test_closing_a_subscription_ends_its_iteration():
    async def main(rt):
        sub = rt.bus.subscribe("/x", Bool)
        got = []

        async def reader():
            async for m in sub:
                got.append(m.data)
            got.append("end")

        task = rt.spawn(reader(), "reader")
        rt.bus.publish("/x", Bool(data=False))
        await rt.clock.sleep(0.1)
        sub.close()
        await task
        return got, rt.bus.topics()["/x"]["subscribers"]

    got, subscribers = run(main)
    assert got == [False, "end"]
    assert subscribers == 0


def test_has_subscribers_while_a_subscription_or_an_active_listener_is_open():
    rt = Runtime(seed=0)
    bus = rt.bus
    assert not bus.has_subscribers("/camera/image")  # not even declared
    bus.advertise("/camera/image", Bool)
    assert not bus.has_subscribers("/camera/image")
    sub = bus.subscribe("/camera/image", Bool, maxlen=1)
    assert bus.has_subscribers("/camera/image")
    sub.close()
    assert not bus.has_subscribers("/camera/image")
    unlisten = bus.listen("/camera/image", Bool, lambda m: None)
    assert bus.has_subscribers("/camera/image")
    unlisten()
    assert not bus.has_subscribers("/camera/image")
    watch = bus.listen("/camera/image", Bool, lambda m: None, passive=True)  # a viewer: takes, does not ask
    assert not bus.has_subscribers("/camera/image")
    unlisten = bus.listen("/camera/image", Bool, lambda m: None)
    assert bus.has_subscribers("/camera/image")
    unlisten()
    assert not bus.has_subscribers("/camera/image")
    watch()
    watch()  # twice: harmless
    assert not bus.has_subscribers("/camera/image")
