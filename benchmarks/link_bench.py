"""Serial link figures: round-trip latency and frame rates through the
emulated sensor board, the Python decoder's throughput, and - in emulated
time - how fast the boards stop the motors and settle a speed step.

    python benchmarks/link_bench.py [--echoes 300] [--seconds 3] [--stops 5]

Builds the firmware and the emulator first (make -C firmware). The link
runs at 115200 baud like the robot's; the emulator is paced to the wall
clock, so latencies include the line time (about 1.2 ms per 14-byte frame
each way) and the board's loop, as on the real board. Figures on a shared
machine are noisy: compare the rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robomagellan.hardware import protocol as p  # noqa: E402
from robomagellan.hardware.emulator import BoardEmulator, build_firmware, seconds  # noqa: E402
from robomagellan.hardware.link import LinkState, SerialLink  # noqa: E402
from robomagellan.runtime import Runtime  # noqa: E402


def decoder_throughput(megabytes: int) -> list[tuple[str, float, float]]:
    """(input, MB/s, frames/s) for random bytes and for a stream of valid frames."""
    rng = __import__("numpy").random.default_rng(7)
    random_bytes = rng.integers(0, 256, size=megabytes * 1_000_000, dtype="uint8").tobytes()
    frame = p.encode_frame(0, [p.Datum(int(p.DatumId.SONAR_1) + k, 1000 + k) for k in range(11)])
    valid = frame * (len(random_bytes) // len(frame))
    rows = []
    for name, data in (("random bytes", random_bytes), ("valid 11-datum frames", valid)):
        decoder = p.FrameDecoder()
        start = time.perf_counter()
        frames = 0
        for k in range(0, len(data), 4096):
            frames += len(decoder.feed(data[k : k + 4096]))
        elapsed = time.perf_counter() - start
        rows.append((name, len(data) / elapsed / 1e6, frames / elapsed))
    return rows


async def _link_figures(rt: Runtime, port: str, echoes: int, window_s: float) -> dict[str, object]:
    events: list[str] = []
    link = SerialLink(port, rt.clock, on_datums=lambda d, t: None, on_event=lambda lvl, msg: events.append(msg))
    task = asyncio.ensure_future(link.run())
    try:
        while link.state is not LinkState.UP:
            await rt.clock.sleep(0.02)
        await rt.clock.sleep(0.5)

        # Idle traffic: what the board sends by itself (status, sonars, counters).
        before, t0 = link.counters.frames_received, rt.clock.now()
        await rt.clock.sleep(window_s)
        idle_rate = (link.counters.frames_received - before) / (rt.clock.now() - t0)

        # Round trips, one at a time.
        rtts = [await link.echo() for _ in range(echoes)]

        # Saturation: echo requests pipelined 8 deep, for window_s.
        done = 0
        received_before, sent_before = link.counters.frames_received, link.counters.frames_sent
        t0 = rt.clock.now()

        async def pump() -> None:
            nonlocal done
            while rt.clock.now() - t0 < window_s:
                await link.echo(timeout=2.0)
                done += 1

        await asyncio.gather(*(pump() for _ in range(8)))
        elapsed = rt.clock.now() - t0
        return {
            "idle_rx": idle_rate,
            "rtts": rtts,
            "echo_rate": done / elapsed,
            "rx_rate": (link.counters.frames_received - received_before) / elapsed,
            "tx_rate": (link.counters.frames_sent - sent_before) / elapsed,
            "errors": link.counters.crc_errors + link.counters.framing_errors,
        }
    finally:
        task.cancel()
        link.close()


async def _stop_latencies(rt: Runtime, emulator: BoardEmulator, repeats: int) -> dict[str, list[float]]:
    """Emulated seconds from a trigger release, and from the last heartbeat, to zero on the motor link."""
    held = (1000, 1900, 1500)
    out: dict[str, list[float]] = {"trigger": [], "heartbeat": []}

    def zero_after(cycle: int) -> int | None:
        for f in emulator.frames("sensor", since=cycle):
            if f.value(p.DatumId.SETPOINT_LEFT) == 0 and f.value(p.DatumId.SETPOINT_RIGHT) == 0:
                return f.cycle
        return None

    for _ in range(repeats):
        for kind in out:
            link = SerialLink(emulator.port, rt.clock, on_datums=lambda d, t: None, on_event=lambda lvl, m: None)
            task = asyncio.ensure_future(link.run())
            emulator.rf(*held)
            while not link.board_alive():
                await rt.clock.sleep(0.01)
            for _ in range(15):  # drive for 0.3 s
                link.set_setpoints(1500, 1500)
                await rt.clock.sleep(0.02)
            released = emulator.rf(1000, 1500, 1500) if kind == "trigger" else None
            if kind == "heartbeat":
                task.cancel()  # the Pi falls silent
                link.close()
            stop = None
            while stop is None:
                await rt.clock.sleep(0.02)
                if released is not None:
                    start = released
                else:  # the last heartbeat the board received, stamped in emulated cycles
                    start = max(f.cycle for f in emulator.frames("sensor", received=True)
                                if f.value(p.DatumId.HEARTBEAT_PI) is not None)
                stop = zero_after(start)
            out[kind].append(seconds(stop - start))
            task.cancel()
            link.close()
            await rt.clock.sleep(0.2)
    return out


def stop_latencies(repeats: int) -> dict[str, list[float]]:
    with BoardEmulator(sensor=True, realtime=True) as emulator:
        return Runtime(simulated=False).run(lambda rt: _stop_latencies(rt, emulator, repeats))


def step_response() -> tuple[float, float]:
    """(settling s to 5 %, overshoot) of the emulated motor board for a 0 -> 3 rev/s step."""
    with BoardEmulator(sensor=False, motor=True) as emulator:
        emulator.trace(1)
        frame = b"\x00" + p.encode_frame(0, [p.Datum(p.DatumId.SETPOINT_LEFT, 3000),
                                              p.Datum(p.DatumId.SETPOINT_RIGHT, 3000)])
        start = emulator.repeat("motor", 2, 20, frame)
        end = start + 16_000_000
        emulator.wait_for(lambda: any(m.cycle >= end for m in emulator.motor_samples(start)), 60, "the step")
        samples = [m for m in emulator.motor_samples(start) if m.cycle <= end]
    overshoot = max(m.left for m in samples) / 3.0 - 1.0
    settling = max((seconds(m.cycle - start) for m in samples if abs(m.left - 3.0) > 0.15), default=0.0)
    return settling, overshoot


def link_figures(echoes: int, window_s: float) -> dict[str, object]:
    with BoardEmulator(sensor=True, realtime=True) as emulator:
        emulator.rf(1000, 1900, 1500)
        c0, w0 = int(emulator.query()["cycle"]), time.monotonic()
        runtime = Runtime(simulated=False)
        figures = runtime.run(lambda rt: _link_figures(rt, emulator.port, echoes, window_s))
        figures["emulator_speed"] = seconds(int(emulator.query()["cycle"]) - c0) / (time.monotonic() - w0)
        beats = [f.cycle for f in emulator.frames("sensor", received=True)
                 if f.value(p.DatumId.HEARTBEAT_PI) is not None]
        figures["heartbeat_gaps"] = sorted(1000 * seconds(b - a) for a, b in zip(beats, beats[1:]))
        return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--echoes", type=int, default=300, help="sequential round trips to time")
    parser.add_argument("--seconds", type=float, default=3.0, help="length of each rate window")
    parser.add_argument("--megabytes", type=int, default=8, help="decoder input size")
    parser.add_argument("--stops", type=int, default=5, help="stop latency repeats")
    args = parser.parse_args()
    build_firmware("all")

    print(f"host: {os.cpu_count()} cores, Python {sys.version.split()[0]}")
    print()
    print("Decoder (robomagellan.hardware.protocol.FrameDecoder, 4 KB reads)")
    print(f"  {'input':<24}{'MB/s':>10}{'frames/s':>14}")
    for name, mbps, fps in decoder_throughput(args.megabytes):
        print(f"  {name:<24}{mbps:>10.1f}{fps:>14,.0f}")

    f = link_figures(args.echoes, args.seconds)
    rtts = sorted(1000 * r for r in f["rtts"])  # type: ignore[union-attr]
    q = statistics.quantiles(rtts, n=20)
    print()
    print(f"Link to the emulated sensor board (115200 baud, emulator paced to real time, "
          f"ran at {f['emulator_speed']:.2f}x)")
    print(f"  round trip, {len(rtts)} echoes one at a time: min {rtts[0]:.2f} ms, median "
          f"{statistics.median(rtts):.2f} ms, p95 {q[18]:.2f} ms, max {rtts[-1]:.2f} ms")
    print(f"  board -> Pi frames while idle (status, sonars, counters): {f['idle_rx']:.0f} frames/s")
    print(f"  echoes pipelined 8 deep: {f['echo_rate']:.0f} round trips/s "
          f"({f['tx_rate']:.0f} frames/s out incl. heartbeats, {f['rx_rate']:.0f} frames/s in)")
    print(f"  damaged frames seen: {f['errors']}")
    gaps = f["heartbeat_gaps"]
    late = sum(g > 80.0 for g in gaps)  # type: ignore[union-attr]
    print(f"  Pi heartbeats as the board received them (emulated time), {len(gaps)} gaps: median "
          f"{statistics.median(gaps):.1f} ms, p99 {statistics.quantiles(gaps, n=100)[98]:.1f} ms, "
          f"max {gaps[-1]:.1f} ms, {late} over the board's 80 ms timeout")

    stops = stop_latencies(args.stops)
    print()
    print("Stopping, in emulated time, to zero setpoints on the motor link (sensor board firmware)")
    for kind, label in (("trigger", "after the trigger is released"), ("heartbeat", "after the Pi's last heartbeat")):
        ms = [1000 * v for v in stops[kind]]
        print(f"  {label:<32} min {min(ms):6.1f} ms  max {max(ms):6.1f} ms  ({len(ms)} runs)")
    settling, overshoot = step_response()
    print()
    print("Motor board speed step 0 -> 3 rev/s on the emulated motor (K 7.5 rev/s, tau 0.14 s)")
    print(f"  settles within 5 % after {settling * 1000:.0f} ms, overshoot {overshoot:.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
