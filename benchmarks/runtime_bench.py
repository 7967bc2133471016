"""Runtime and behaviour-language figures: bus throughput, controller tick cost, check time.

    python benchmarks/runtime_bench.py

Prints:
- bus messages/s delivered to 10 subscribers (async keep-last-N queues, and
  synchronous listeners), on virtual time;
- controller tick cost (microseconds, median and p99) for a 30-line state
  whose lines call real library conditions and actions;
- ``check`` time for a 2,000-line behaviour file;
- the wall time an hour of simulated sleep takes (virtual time does not wait: the
  goal is well under a second; it was a test once, but a speed is a figure).
The machine is shared and noisy: figures are indicative, compare runs side by side.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robomagellan.app import build_library  # noqa: E402
from robomagellan.executive import topics  # noqa: E402
from robomagellan.organizational.checker import check_source  # noqa: E402
from robomagellan.organizational.controller import Controller  # noqa: E402
from robomagellan.organizational.source import decode_source  # noqa: E402
from robomagellan.organizational.world import WorldModel  # noqa: E402
from robomagellan.robot import default_robot  # noqa: E402
from robomagellan.runtime import Runtime  # noqa: E402
from robomagellan.runtime.messages import Bool, Odometry, Pose2D, Range  # noqa: E402


def bench_bus(messages: int = 100_000, subscribers: int = 10) -> tuple[float, float]:
    rt = Runtime()
    delivered = {"queue": 0, "listen": 0}

    async def main(rt):
        subs = [rt.bus.subscribe("/bench", Range, maxlen=64) for _ in range(subscribers)]

        async def reader(sub):
            async for _ in sub:
                delivered["queue"] += 1

        for sub in subs:
            rt.spawn(reader(sub), "reader")
        pub = rt.bus.advertise("/bench", Range)
        msg = default_robot().sonars[0].reading(1.0, 0.0)
        await rt.clock.sleep(0)
        t0 = time.perf_counter()
        for k in range(messages):
            pub.publish(msg)
            if k % 32 == 31:
                await rt.clock.sleep(0)  # let the readers drain (no drops)
        await rt.clock.sleep(0.001)
        queue_rate = delivered["queue"] / (time.perf_counter() - t0)
        for sub in subs:
            sub.close()
        pub2 = rt.bus.advertise("/bench2", Range)
        for _ in range(subscribers):
            rt.bus.listen("/bench2", Range, lambda m: delivered.__setitem__("listen", delivered["listen"] + 1))
        t0 = time.perf_counter()
        for _ in range(messages):
            pub2.publish(msg)
        listen_rate = delivered["listen"] / (time.perf_counter() - t0)
        return queue_rate, listen_rate

    return rt.run(main)


def thirty_line_state() -> str:
    lines = []
    for k in range(10):
        lines.append(f"    timer(name: t{k})")
        lines.append(f"    after(name: t{k}, time: 1000) && near(us_number: {k}, distance: 0.5) >> go(next: b)")
        lines.append(f"    bigger(first: pose.x, second: {100 + k}) && touch(min_times: 3) >> count(name: c{k})")
    return """@Actions
+ go : change_state
+ timer : add_timer
+ count : increment_counter
@Conditions
+ after : check_timer
+ near : us_reading_smaller
+ bigger : is_bigger
+ touch : check_touch_sensor
@States
+ a
+ b
@FSM
+ a
""" + "\n".join(lines) + "\n+ b\n"


def bench_tick(ticks: int = 20_000) -> tuple[float, float, int]:
    library = build_library()
    result = check_source(decode_source(thirty_line_state().encode(), "bench.fsm"), library)
    assert result.machine is not None, result.problems
    rt = Runtime()
    world = WorldModel(rt, library)
    controller = Controller(rt, result.machine, world)
    samples: list[float] = []

    async def main(rt):
        rt.bus.publish(topics.ODOM, Odometry(pose=Pose2D(x=1.0)))
        rt.bus.publish(topics.BUMPER, Bool(data=False))
        for sonar in default_robot().sonars:
            rt.bus.publish(topics.sonar_topic(sonar.name), sonar.reading(2.0, 0.0))
        clock = time.perf_counter_ns
        for _ in range(ticks):
            t0 = clock()
            controller.tick()
            samples.append((clock() - t0) / 1000.0)

    rt.run(main)
    assert controller.current == "a"
    samples.sort()
    return statistics.median(samples), samples[int(0.99 * len(samples))], len(result.machine.states["a"].lines)


def two_thousand_lines() -> str:
    head = """@Actions
+ go : change_state
+ say : print
+ vel : set_velocity
+ timer : add_timer
@Conditions
+ after : check_timer
+ near : us_reading_smaller
@States
"""
    states = [f"s{k}" for k in range(400)]
    body = []
    for k, s in enumerate(states):
        nxt = states[(k + 1) % len(states)]
        body += [f"+ {s}", f"    timer(name: t{k})", "    vel(linear: 0.5, angular: 0.1)",
                 f"    after(name: t{k}, time: 2) && near(us_number: 3, distance: 1.5)"
                 f" >> say(message: leaving {s}) && go(next: {nxt})"]
    text = head + "".join(f"+ {s}\n" for s in states) + "@FSM\n" + "\n".join(body) + "\n"
    return text


def bench_check(repeats: int = 5) -> tuple[float, int]:
    library = build_library()
    text = two_thousand_lines().encode()
    n_lines = text.count(b"\n")
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = check_source(decode_source(text, "big.fsm"), library)
        best = min(best, time.perf_counter() - t0)
        assert result.machine is not None
    return best, n_lines


def bench_virtual_hour(repeats: int = 5) -> float:
    """Wall seconds (best of ``repeats``) for a task to sleep one simulated hour."""
    async def main(rt):
        await rt.clock.sleep(3600.0)
        return rt.clock.now()

    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        assert Runtime().run(main) == 3600.0
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    queue_rate, listen_rate = bench_bus()
    print(f"bus: {queue_rate:,.0f} messages/s delivered to 10 async subscribers (keep-last-64 queues)")
    print(f"bus: {listen_rate:,.0f} messages/s delivered to 10 synchronous listeners")
    median, p99, lines = bench_tick()
    print(f"controller tick, {lines}-line state: median {median:.1f} us, p99 {p99:.1f} us")
    seconds, n = bench_check()
    print(f"check, {n:,}-line file: {seconds * 1000:.0f} ms (best of 5)")
    print(f"an hour of simulated sleep: {bench_virtual_hour() * 1000:.1f} ms of wall time (best of 5; goal < 1000)")


if __name__ == "__main__":
    main()
