"""The BNO055 module against the stand-in chip on virtual time.

How it starts the chip (the requests in the stand-in's log), what a reading
becomes on /imu (the simulator's meaning of yaw and yaw rate: map frame,
radians counter-clockwise from east), and what happens - to /imu and on
/diagnostics - when the chip is uncalibrated, drops requests, garbles
answers, falls silent, is another device, reports a system error, or is not
plugged in. The same module over a real pseudo-terminal is in
test_imu_pty.py.

The expected yaws are worked out by hand in the comments: the chip's heading
is degrees clockwise from magnetic north, the true heading is the magnetic
one plus the east declination, the map's yaw is 90 degrees minus the true
heading.
"""

from __future__ import annotations

import asyncio
import itertools
import math

import pytest

from robomagellan.executive import topics
from robomagellan.functional.localization.module import LocalizationModule
from robomagellan.hardware.backend import HardwareBackend
from robomagellan.hardware.imu import Bno055Module, ChipState
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Diagnostic, Imu, Level, ModuleReport

from .bno055_stand_in import Bno055StandIn, FakeBno055Port, Truth

PORT = "/dev/ttyFAKEIMU"
OPEN = f"{PORT} open; waiting for the BNO055 at 115200 baud"
ANSWERS_NDOF = f"the BNO055 on {PORT} answers: NDOF mode, read 50 times a second"
#: the start-up, byte by byte (datasheet 4.7 and its register map)
START_UP = [
    bytes([0xAA, 0x01, 0x00, 0x01]),  # read CHIP_ID
    bytes([0xAA, 0x00, 0x3D, 0x01, 0x00]),  # OPR_MODE <- CONFIG
    bytes([0xAA, 0x00, 0x3B, 0x01, 0x80]),  # UNIT_SEL <- degrees, dps, m/s^2, Celsius (Android orientation)
    bytes([0xAA, 0x00, 0x41, 0x02, 0x24, 0x00]),  # AXIS_MAP_CONFIG, AXIS_MAP_SIGN <- P1 (the right way up)
    bytes([0xAA, 0x00, 0x3D, 0x01, 0x0C]),  # OPR_MODE <- NDOF
]
#: each sample: 0x14..0x3A, the gyro and heading with the status block (39 registers)
READ_SAMPLE = bytes([0xAA, 0x01, 0x14, 0x27])


def _run(port: FakeBno055Port, script, until: float = 30.0, with_localization: bool = False, **params):
    runtime = Runtime(seed=1, simulated=True)
    module = runtime.add_module(Bno055Module, opener=port.open, port=PORT, **params)
    if with_localization:
        runtime.add_module(LocalizationModule)
    diagnostics: list[Diagnostic] = []
    readings: list[Imu] = []
    runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic, diagnostics.append)
    runtime.bus.listen(topics.IMU, Imu, readings.append)
    result = runtime.run(lambda rt: script(rt, module), until=until)
    return result, module, readings, diagnostics


def _imu(diagnostics: list[Diagnostic]) -> list[tuple[Level, str]]:
    return [(d.level, d.message) for d in diagnostics if d.name == "imu"]


def _sleep(seconds: float):
    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(seconds)
        return module.state
    return script


# Start-up and readings ------------------------------------------------------------


def test_it_starts_the_chip_in_ndof_mode_and_publishes_at_the_rate() -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=90.0, gyro=(0.0, 0.0, 10.0))))

    state, module, readings, diagnostics = _run(port, _sleep(2.0))
    assert [entry.request for entry in port.chip.log[:5]] == START_UP
    assert all(entry.request == READ_SAMPLE for entry in port.chip.log[5:])
    assert state is ChipState.RUNNING and not module.failed
    assert _imu(diagnostics) == [(Level.OK, OPEN), (Level.OK, ANSWERS_NDOF)]
    assert 98 <= len(readings) <= 100  # 50 Hz for 2 s, less the start-up's few milliseconds
    stamps = [r.stamp for r in readings]
    # each stamped when its answer arrived: 2 ms after the request (the stand-in's latency), every 20 ms
    assert port.chip.log[5].at + 0.002 == pytest.approx(stamps[0])
    assert all(b - a == pytest.approx(0.02, abs=1e-9) for a, b in itertools.pairwise(stamps))
    r = readings[-1]
    assert r.yaw == pytest.approx(0.0, abs=1e-12)  # heading 90 (east): yaw 0
    assert r.yaw_rate == pytest.approx(10.0 * math.pi / 180.0)  # 10 dps counter-clockwise
    assert r.yaw_variance == pytest.approx((math.pi / 180.0) ** 2)  # 1 degree, the simulator's Bruce
    assert r.yaw_rate_variance == pytest.approx(0.01 ** 2)
    assert r.linear_acceleration == 0.0 and r.frame_id == "imu"
    s = module.summary()
    assert s["readings"] == len(readings) and s["readings_without_yaw"] == 0 and s["configurations"] == 1
    assert s["mode"] == "NDOF" and s["heading"] == 90.0
    assert s["calibration"] == {"system": 3, "gyro": 3, "accel": 3, "mag": 3}
    assert s["retries"] == s["timeouts"] == s["wrong_answers"] == s["garbage_bytes"] == 0
    assert len(port.chip.log) == 5 + len(readings)  # the start-up, then one read per reading


@pytest.mark.parametrize(("heading", "declination", "yaw_offset", "yaw_degrees"), [
    (0.0, 0.0, 0.0, 90.0),  # magnetic north, no declination: north is 90 degrees CCW from east
    (90.0, 0.0, 0.0, 0.0),  # east
    (180.0, 0.0, 0.0, -90.0),  # south
    (270.0, 0.0, 0.0, 180.0),  # west: +180 (the wrap is (-180, 180])
    (45.0, 10.0, 0.0, 35.0),  # true heading 45 + 10 east = 55; 90 - 55 = 35
    (350.0, -20.0, 0.0, 120.0),  # true 350 - 20 = 330; 90 - 330 = -240 = 120
    (0.0, 0.0, 90.0, 180.0),  # the chip faces the robot's right: offset +90 CCW
    (123.4375, 0.0, 0.0, -33.4375),  # a heading in sixteenths of a degree, kept to the last bit
])
def test_the_heading_becomes_the_map_yaw(heading, declination, yaw_offset, yaw_degrees) -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=heading)))
    _, _, readings, _ = _run(port, _sleep(0.5), declination=declination, yaw_offset=yaw_offset)
    assert readings and all(r.yaw == pytest.approx(math.radians(yaw_degrees), abs=1e-9) for r in readings)


def test_turning_clockwise_is_a_negative_yaw_rate() -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(gyro=(3.0, -4.0, -45.0))))
    _, _, readings, _ = _run(port, _sleep(0.5))
    assert readings[-1].yaw_rate == pytest.approx(-math.pi / 4)  # only z counts


@pytest.mark.parametrize("told", [True, False])
def test_a_chip_mounted_upside_down_is_told_so_in_its_axis_map(told: bool) -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=0.0, gyro=(0.0, 0.0, 20.0), upside_down=True)))
    _, _, readings, _ = _run(port, _sleep(0.5), upside_down=told)
    axis_map = next(e.request for e in port.chip.log if e.request[2] == 0x41)
    assert axis_map == bytes([0xAA, 0x00, 0x41, 0x02, 0x24, 0x03 if told else 0x00])  # P4: y and z negated
    # told, the chip's fusion sees z up: counter-clockwise stays positive; not told, the chip's z points down
    assert readings[-1].yaw_rate == pytest.approx(math.radians(20.0) * (1 if told else -1))
    assert readings[-1].yaw == pytest.approx(math.pi / 2)


def test_without_the_compass_the_chip_runs_in_imu_mode_and_no_yaw_is_published() -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=30.0, gyro=(0.0, 0.0, 5.0), calibration=(0, 3, 3, 0))))
    _, module, readings, diagnostics = _run(port, _sleep(1.0), compass=False)
    assert port.chip.log[4].request == bytes([0xAA, 0x00, 0x3D, 0x01, 0x08])  # OPR_MODE <- IMU
    assert readings and all(math.isnan(r.yaw) for r in readings)
    assert readings[-1].yaw_rate == pytest.approx(math.radians(5.0))
    assert module.counters.readings_without_yaw == len(readings)
    # no word about the compass: it is off by choice
    assert _imu(diagnostics) == [(Level.OK, OPEN), (Level.OK, (f"the BNO055 on {PORT} answers: IMU mode, read 50 "
                                                             "times a second"))]


def test_no_yaw_while_the_compass_is_uncalibrated_then_yaw_once_it_is() -> None:
    chip = Bno055StandIn(truth=Truth(heading=180.0, gyro=(0.0, 0.0, 1.0), calibration=(0, 3, 3, 1)))
    port = FakeBno055Port(chip)

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(3.0)
        chip.truth.calibration = (1, 3, 3, 2)  # the figure eights done: mag 2, sys 1 (the defaults' minimum)
        await rt.clock.sleep(2.0)
        return rt.clock.now()

    _end, module, readings, diagnostics = _run(port, script)
    early = [r for r in readings if r.stamp < 3.0]
    late = [r for r in readings if r.stamp > 3.6]  # after the next status read (every 0.5 s)
    assert early and all(math.isnan(r.yaw) and r.yaw_rate == pytest.approx(math.radians(1.0)) for r in early)
    assert late and all(r.yaw == pytest.approx(-math.pi / 2) for r in late)
    assert _imu(diagnostics) == [
        (Level.OK, OPEN), (Level.OK, ANSWERS_NDOF),
        (Level.WARN, (f"compass not calibrated on {PORT} (sys 0, gyro 3, accel 3, mag 1; the yaw needs mag 2 and sys "
                     "1): no yaw published until it is; turn the robot slowly through a few figure eights, away "
                     "from steel and the motors")),
        (Level.OK, f"compass calibrated on {PORT} (sys 1, gyro 3, accel 3, mag 2): yaw published")]
    assert module.counters.readings_without_yaw == len(readings) - sum(not math.isnan(r.yaw) for r in readings)
    assert module.counters.readings_without_yaw >= len(early)


def test_the_calibration_needed_is_a_parameter() -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=90.0, calibration=(0, 3, 3, 1))))
    _, _, readings, diagnostics = _run(port, _sleep(1.0), min_mag_calibration=1, min_sys_calibration=0)
    assert readings and all(r.yaw == pytest.approx(0.0, abs=1e-12) for r in readings)
    assert not any("compass" in m for _, m in _imu(diagnostics))


# Faults ------------------------------------------------------------------------------


def test_dropped_requests_are_sent_again_and_the_readings_keep_coming() -> None:
    chip = Bno055StandIn(truth=Truth(heading=90.0), drop_every=7)  # BUS_OVER_RUN_ERROR once in 7 requests
    port = FakeBno055Port(chip)

    state, module, readings, diagnostics = _run(port, _sleep(4.0), until=5.0)
    assert state is ChipState.RUNNING
    assert len(readings) >= 190  # 50 Hz for 4 s: a retry costs a few milliseconds, not a reading
    dropped = sum(entry.answer == bytes([0xEE, 0x07]) for entry in chip.log)
    assert dropped >= 30
    assert module.error_statuses == {"BUS_OVER_RUN_ERROR": dropped}
    assert module.counters.retries == dropped and module.counters.unanswered == 0
    bad = [(level, m) for level, m in _imu(diagnostics) if "BUS_OVER_RUN_ERROR" in m]
    # Summed up at the first check (4 Hz) after the first drop, then every 10 s: here once, at 0.25 s. By then
    # (polling from 0.036 s: 19 + 7 ms of mode switches, 5 requests of 2 ms) 11 sample reads, the 5 of the
    # start-up and the 2 drops sent again: 18 requests. The chip's log numbers them: 6 and 13 dropped. The
    # answer to 13 starts at byte 300: 3 (CHIP_ID) + 4 x 2 (writes) + 41 (sample 5) + 2 (drop 6) + 6 x 41.
    assert bad == [(Level.WARN, (f"the BNO055 on {PORT}: 2 BUS_OVER_RUN_ERROR in 18 requests over the last 0.25 s "
                                "(each sent again up to 3 times); the latest: BUS_OVER_RUN_ERROR (0x07) answering the "
                                "read of 39 bytes at 0x14 (GYR_DATA) (byte 300 of the stream)"))]


class _LateAtFirst(FakeBno055Port):
    """No answer reaches the module before ``until`` (s, loop time): what the Pi reads when the chip, or on a
    loaded bench the stand-in's thread, answers late at first; from then on the usual latency."""

    def __init__(self, chip: Bno055StandIn, until: float) -> None:
        super().__init__(chip)
        self.until = until

    def written(self, data: bytes) -> None:
        loop = asyncio.get_running_loop()
        answer = self.chip.handle(data, loop.time())
        if answer:
            loop.call_later(max(self.latency, self.until - loop.time()), self.send, answer)


@pytest.mark.parametrize("until", [0.3, 0.7])
def test_late_first_answers_are_taken_each_try_waiting_twice_as_long_as_the_one_before(until: float) -> None:
    """Tries at 0, 50, 150 and 350 ms, waiting until 50, 150, 350 and 750 ms: answers 0.3 or 0.7 s late still
    start the chip, with no error and nothing given up (with a fixed 50 ms wait, all four tries were over at
    200 ms: the chip was reported missing and tried again a second later)."""
    port = _LateAtFirst(Bno055StandIn(truth=Truth(heading=90.0)), until)
    state, module, readings, diagnostics = _run(port, _sleep(2.0))
    assert state is ChipState.RUNNING and module.counters.configurations == 1
    assert module.counters.unanswered == 0 and not [m for level, m in _imu(diagnostics) if level is Level.ERROR]
    assert module.counters.retries == {0.3: 2, 0.7: 3}[until]  # sent again until the first answer came
    assert _imu(diagnostics)[:2] == [(Level.OK, OPEN), (Level.OK, ANSWERS_NDOF)]
    assert len(readings) >= 50 * (2.0 - until) - 5  # read at the rate from then on
    # but 0.75 s is the patience: a chip that answers nothing for longer is not answering
    port = _LateAtFirst(Bno055StandIn(truth=Truth(heading=90.0)), 0.8)
    _, module, _, diagnostics = _run(port, _sleep(0.9))
    assert module.counters.unanswered == 1 and module.counters.configurations == 0


def test_garbage_and_a_cut_answer_are_refused_and_the_readings_go_on() -> None:
    chip = Bno055StandIn(truth=Truth(heading=0.0))
    port = FakeBno055Port(chip)

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(1.01)
        chip.garbage_before_next = bytes([0x12, 0x34])
        await rt.clock.sleep(0.5)
        chip.cut_next_to = 5  # the answer's start byte, length and 3 of its 39 data bytes
        await rt.clock.sleep(1.0)
        return rt.clock.now()

    _, module, readings, diagnostics = _run(port, script)
    c = module.decoder.counters
    assert (c.wrong_start, c.short, c.malformed) == (1, 1, 0)
    assert c.garbage_bytes == 2 + 5
    assert module.counters.timeouts == 1 and module.counters.retries == 1  # the cut answer's request, sent again
    assert module.state is ChipState.CLOSED  # (the run is over)
    assert all(r.yaw == pytest.approx(math.pi / 2) for r in readings)  # nothing made up from the bad bytes
    stamps = [r.stamp for r in readings]
    assert max(b - a for a, b in itertools.pairwise(stamps)) < 0.02 + 0.06  # at most one reading late by the retry
    warnings = [m for level, m in _imu(diagnostics) if level is Level.WARN]
    assert len(warnings) == 1  # the garbage, reported at once; the cut answer 0.5 s later waits for the next window
    assert warnings[0].startswith(f"the BNO055 on {PORT}: 1 wrong start byte in ")
    assert "the latest: wrong start byte 0x12: skipped 2 bytes (12 34) to the next 0xBB or 0xEE (byte " in warnings[0]


def test_a_chip_that_stops_answering_is_an_error_publishes_nothing_and_is_read_again_when_it_answers() -> None:
    chip = Bno055StandIn(truth=Truth(heading=90.0))
    port = FakeBno055Port(chip)

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(1.0)
        chip.answering = False  # its TX wire off
        # found silent (0.75 s of tries), the port reopened, silent again at its CHIP_ID (0.75 s): SILENT from
        # 2.6 s to 3.6 s, when it is tried again (retry_interval)
        await rt.clock.sleep(2.5)
        silent = module.state
        chip.answering = True
        await rt.clock.sleep(2.0)
        return silent

    silent, module, readings, diagnostics = _run(port, script, with_localization=True)
    assert silent is ChipState.SILENT and not module.failed
    assert not [r for r in readings if 1.0 + 0.02 < r.stamp < 3.5]
    assert [r for r in readings if r.stamp > 3.5] and module.state is ChipState.CLOSED
    assert _imu(diagnostics)[2:] == [
        (Level.ERROR, (f"{PORT} lost: the BNO055 stopped answering (4 tries at the read of 39 bytes at 0x14 (GYR_DATA), "
                      "the last: no answer within 400 ms); reconnecting")),
        (Level.OK, OPEN),
        (Level.ERROR, (f"no answer from a BNO055 on {PORT} (4 tries at the read of 1 byte at 0x00 (CHIP_ID), the "
                      "last: no answer within 400 ms): is it powered, in UART mode (PS1 high), its TX on the Pi's RX "
                      "and its RX on the Pi's TX?")),
        (Level.OK, ANSWERS_NDOF)]
    assert module.counters.reconnects == 1 and module.counters.configurations == 2
    # and localization, fed nothing meanwhile, says so - as it does when the simulator's IMU is silent
    localization = [(d.level, d.message) for d in diagnostics if d.name == "localization"]
    assert any(level is Level.STALE and m.startswith("imu input stale") for level, m in localization)
    assert (Level.OK, "imu input back") in localization


def test_bytes_from_something_that_is_not_a_bno055_are_told_apart_from_silence() -> None:
    port = FakeBno055Port(Bno055StandIn(answering=False))

    async def script(rt: Runtime, module: Bno055Module):
        for _ in range(30):  # what a GPS's NMEA looks like, and no answer to any request
            port.send(b"$GPGSV,1,1,09*7A\r\n")
            await rt.clock.sleep(0.1)

    _, _module, readings, diagnostics = _run(port, script)
    assert readings == []
    errors = [m for level, m in _imu(diagnostics) if level is Level.ERROR]
    assert errors[0] == (f"bytes arrive on {PORT} but no valid answer from a BNO055 (4 tries at the read of 1 byte "
                         "at 0x00 (CHIP_ID), the last: no answer within 400 ms): is it in UART mode (PS1 high) and "
                         "at 115200 baud? the Pi's serial console off?")
    assert len(errors) == 1  # not repeated at each try


def test_another_device_on_the_port_is_named_by_its_chip_id() -> None:
    chip = Bno055StandIn(chip_id=0x32)
    port = FakeBno055Port(chip)
    state, _module, readings, diagnostics = _run(port, _sleep(3.5))
    assert state is ChipState.WRONG_CHIP and readings == []
    assert _imu(diagnostics) == [
        (Level.OK, OPEN),
        (Level.ERROR, (f"not a BNO055 on {PORT} (chip id 0x32; a BNO055's is 0xA0): another device on this port? "
                      "(--imu PORT names the BNO055's)"))]
    # asked again every retry_interval (1 s): its id, page 0 (a BNO055 left on page 1 reads another id), its
    # id again; nothing else written to it
    read_id, page_0 = bytes([0xAA, 0x01, 0x00, 0x01]), bytes([0xAA, 0x00, 0x07, 0x01, 0x00])
    assert [entry.request for entry in chip.log] == [read_id, page_0, read_id] * 4
    asked = [entry.at for entry in chip.log[::3]]
    assert all(b - a == pytest.approx(1.0, abs=0.01) for a, b in itertools.pairwise(asked))


def test_a_chip_left_on_register_page_1_is_put_back_on_page_0() -> None:
    chip = Bno055StandIn(truth=Truth(heading=90.0))
    chip.page = 1  # another program's doing: page 1 has other registers at the addresses read here
    port = FakeBno055Port(chip)
    state, _module, readings, diagnostics = _run(port, _sleep(1.0))
    assert state is ChipState.RUNNING and readings and all(r.yaw == pytest.approx(0.0, abs=1e-12) for r in readings)
    assert _imu(diagnostics) == [(Level.OK, OPEN), (Level.OK, ANSWERS_NDOF)]
    assert chip.log[0].answer == bytes([0xBB, 0x01, 0x00])  # page 1's 0x00
    assert chip.log[1].request == bytes([0xAA, 0x00, 0x07, 0x01, 0x00]) and chip.page == 0


def test_a_system_error_resets_the_chip_which_is_then_configured_again() -> None:
    chip = Bno055StandIn(truth=Truth(heading=90.0))
    port = FakeBno055Port(chip)

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(1.0)
        chip.forced_status = (1, 3)  # SYS_STATUS system error, SYS_ERR self-test failed
        await rt.clock.sleep(3.0)

    _, module, readings, diagnostics = _run(port, script)
    assert _imu(diagnostics)[2:] == [
        (Level.ERROR, (f"the BNO055 on {PORT} reports a system error (SYS_ERR 3: self-test failed): resetting it; if "
                      "this repeats, power it off and on, and check its supply")),
        (Level.OK, ANSWERS_NDOF)]
    writes = chip.writes
    reset = writes.index((0x3F, b"\x20"))
    assert writes[reset - 1] == (0x3D, b"\x00")  # CONFIG mode first
    assert writes[reset + 1:] == [(0x3D, b"\x00"), (0x3B, b"\x80"), (0x41, b"\x24\x00"), (0x3D, b"\x0C")]
    assert module.counters.resets == 1 and module.counters.configurations == 2
    gap = max(b.stamp - a.stamp for a, b in itertools.pairwise(readings))
    assert 0.65 < gap < 1.0  # the reset's 650 ms, then the start-up
    assert readings[-1].stamp > 3.9


def test_a_chip_that_never_finishes_starting_its_fusion_is_reported_and_read_once_it_runs() -> None:
    chip = Bno055StandIn(truth=Truth(heading=90.0))
    chip.forced_status = (4, 0)  # SYS_STATUS 4: executing self-test, for good
    port = FakeBno055Port(chip)

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(5.0)
        chip.forced_status = None
        await rt.clock.sleep(1.0)

    _, module, readings, diagnostics = _run(port, script)
    assert _imu(diagnostics) == [
        (Level.OK, OPEN),
        (Level.WARN, (f"the BNO055 on {PORT} has been in SYS_STATUS 4 (executing self-test) for 3 s, which takes it "
                      "under a second: no readings until it runs its fusion; power it off and on")),
        (Level.OK, ANSWERS_NDOF)]
    assert readings and min(r.stamp for r in readings) > 5.0  # nothing while it was not running


def test_a_chip_found_idle_has_reset_itself_and_is_configured_again() -> None:
    chip = Bno055StandIn(truth=Truth(heading=90.0))
    port = FakeBno055Port(chip)

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(1.0)
        chip.power_on()  # a brown-out: the register map back to its reset state, CONFIG mode, no fusion
        await rt.clock.sleep(1.0)

    _, module, readings, diagnostics = _run(port, script)
    assert _imu(diagnostics)[2:] == [
        (Level.WARN, (f"the BNO055 on {PORT} is not running its fusion (SYS_STATUS 0: idle): it has reset (a power "
                     "dip? check its supply and wiring); configuring it again")),
        (Level.OK, ANSWERS_NDOF)]
    assert module.counters.configurations == 2 and module.counters.resets == 0
    # The sample after the brown-out carries the status that says so: none of the CONFIG mode's zeros (heading
    # 0: north, yaw pi/2) is published, only a gap while the chip is configured again
    assert all(r.yaw == pytest.approx(0.0, abs=1e-12) for r in readings)  # heading 90: east
    gap = max(b.stamp - a.stamp for a, b in itertools.pairwise(readings))
    assert 0.02 < gap < 0.1
    assert readings[-1].stamp > 1.9


def test_a_port_missing_at_start_is_retried_and_read_once_it_appears() -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=90.0)))
    port.present = False

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(3.0)
        missing = module.state
        port.present = True
        await rt.clock.sleep(3.0)
        return missing

    missing, module, readings, diagnostics = _run(port, script)
    assert missing is ChipState.CLOSED and not module.failed
    gaps = [b - a for a, b in zip(port.open_attempts, port.open_attempts[1:])]
    assert gaps[:4] == pytest.approx([0.1, 0.2, 0.4, 0.8])
    assert _imu(diagnostics) == [
        (Level.ERROR, f"cannot open {PORT}: No such file or directory; retrying every 0.1 s to 2 s"),
        (Level.OK, OPEN), (Level.OK, ANSWERS_NDOF)]
    assert readings and readings[0].stamp > 3.0 and module.counters.reconnects == 0


def test_an_unplugged_chip_is_reported_and_read_again_when_it_comes_back() -> None:
    port = FakeBno055Port(Bno055StandIn(truth=Truth(heading=90.0)))

    async def script(rt: Runtime, module: Bno055Module):
        await rt.clock.sleep(1.0)
        port.unplug()
        await rt.clock.sleep(1.0)
        port.present = True
        await rt.clock.sleep(3.0)

    _, module, readings, diagnostics = _run(port, script)
    messages = [m for _, m in _imu(diagnostics)]
    lost = messages.index(f"{PORT} lost: Input/output error; reconnecting")
    assert messages[lost + 1] == f"cannot open {PORT}: No such file or directory; retrying every 0.1 s to 2 s"
    assert messages[-2:] == [OPEN, ANSWERS_NDOF]
    assert module.counters.reconnects == 1 and readings[-1].stamp > 4.9
    assert not [r for r in readings if 1.0 < r.stamp < 2.0]


def test_the_counters_are_reported_every_second() -> None:
    port = FakeBno055Port()
    runtime = Runtime(seed=1, simulated=True)
    runtime.add_module(Bno055Module, opener=port.open, port=PORT)
    reports: list[ModuleReport] = []
    runtime.bus.listen("/modules/imu/report", ModuleReport, reports.append)
    runtime.run(lambda rt: rt.clock.sleep(3.1), until=5.0)
    assert [round(r.stamp, 6) for r in reports] == [0.0, 1.0, 2.0, 3.0]
    latest = dict(reports[-1].values)
    assert latest["state"] == "running" and 145 <= latest["readings"] <= 150 and latest["requests"] > latest["readings"]


def test_the_hardware_backend_adds_the_imu_only_when_asked() -> None:
    runtime = Runtime(simulated=False)
    HardwareBackend("/dev/ttyACM0").install(runtime)
    assert not runtime.has_module("imu")
    runtime = Runtime(simulated=False)
    backend = HardwareBackend("/dev/ttyACM0", imu={"port": "/dev/ttyAMA0", "baudrate": 57600, "declination": -13.5})
    backend.install(runtime)
    module = runtime.module_named("imu")
    assert isinstance(module, Bno055Module)
    assert (module.params["port"], module.params["baudrate"], module.params["declination"]) == (
        "/dev/ttyAMA0", 57600, -13.5)
    summary = backend.summary()
    assert summary["imu"]["state"] == "closed" and summary["imu"]["readings"] == 0 and "gps" not in summary
