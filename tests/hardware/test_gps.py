"""The GPS receiver module against a scripted fake port, on virtual time.

What one epoch's sentences become on /gps/fix (the simulator's meaning of
status and covariance), how GGA and RMC are paired, what the operator is told
about a missing, silent, mistuned or fixless receiver, and that localization
takes the fixes as it takes the simulator's. The same module over a real
pseudo-terminal on the wall clock is in test_gps_pty.py.
"""

from __future__ import annotations

import asyncio
import math

import pytest

from robomagellan.executive import topics
from robomagellan.functional.localization.module import LocalizationModule
from robomagellan.hardware.backend import HardwareBackend
from robomagellan.hardware.gps import Epoch, EpochAssembler, GpsReceiverModule, ReceiverState, fix_message
from robomagellan.hardware.nmea import Gga, Rmc
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import CovarianceType, Diagnostic, FixStatus, Level, NavSatFix

from .nmea_stand_in import Sky, epoch, sentence
from .serial_fakes import FakePort

PORT = "/dev/ttyFAKEGPS"


def _gga(utc: float | None = 45000.0, quality: int = 1, hdop: float | None = 0.8, satellites: int = 7) -> Gga:
    fixed = quality > 0
    return Gga(talker="GN", utc=utc, latitude=37.5 if fixed else None, longitude=-121.5 if fixed else None,
               quality=quality, satellites=satellites, hdop=hdop, altitude=100.0, geoid_separation=-30.0)


def _rmc(utc: float | None = 45000.0, valid: bool = True, mode: str | None = None) -> Rmc:
    return Rmc(talker="GN", utc=utc, valid=valid, latitude=37.5 if valid else None,
               longitude=-121.5 if valid else None, speed=0.0, course=None, mode=mode)


# One epoch -> /gps/fix --------------------------------------------------------


def test_a_fix_carries_position_ellipsoid_altitude_and_the_simulators_covariance_shape() -> None:
    fix = fix_message(Epoch(_gga(hdop=0.8), _rmc(), stamp=12.5), uere=2.0)
    var = (0.8 * 2.0) ** 2
    assert fix == NavSatFix(latitude=37.5, longitude=-121.5, altitude=70.0, status=FixStatus.FIX,
                            position_covariance=(var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var),
                            position_covariance_type=CovarianceType.APPROXIMATED, stamp=12.5)


@pytest.mark.parametrize(("quality", "status"), [
    (1, FixStatus.FIX), (2, FixStatus.SBAS_FIX), (3, FixStatus.FIX), (4, FixStatus.GBAS_FIX),
    (5, FixStatus.GBAS_FIX), (9, FixStatus.SBAS_FIX),
    (0, FixStatus.NO_FIX), (6, FixStatus.NO_FIX), (7, FixStatus.NO_FIX), (8, FixStatus.NO_FIX)])
def test_the_fix_quality_gives_the_status(quality: int, status: FixStatus) -> None:
    gga = Gga(talker="GP", utc=1.0, latitude=1.0, longitude=2.0, quality=quality, satellites=5, hdop=1.0,
              altitude=None, geoid_separation=None)
    assert fix_message(Epoch(gga, None, 0.0), uere=2.0).status is status


@pytest.mark.parametrize("epoch_", [Epoch(_gga(quality=0), None, 3.0), Epoch(_gga(), _rmc(valid=False), 3.0)],
                         ids=["quality_0", "rmc_status_V"])
def test_no_fix_is_what_the_simulator_publishes_in_an_outage(epoch_: Epoch) -> None:
    fix = fix_message(epoch_, uere=2.0)
    assert fix.status is FixStatus.NO_FIX and math.isnan(fix.latitude) and math.isnan(fix.longitude)
    assert fix.position_covariance == (math.inf, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0, math.inf)
    assert fix.position_covariance_type is CovarianceType.UNKNOWN
    assert fix.stamp == 3.0


@pytest.mark.parametrize(("epoch_", "why"), [
    (Epoch(_gga(satellites=0), None, 0.0), "0 satellites in use (and no valid RMC to vouch for the fix)"),
    (Epoch(_gga(satellites=0), _rmc(valid=False), 0.0), "0 satellites in use (and no valid RMC to vouch for the fix)"),
    (Epoch(_gga(), _rmc(valid=False, mode="N"), 0.0), "RMC mode N (the receiver's word that the data are not valid)"),
    (Epoch(_gga(), _rmc(valid=False), 0.0), "RMC status V (the receiver's warning)"),
    (Epoch(_gga(quality=6), None, 0.0), "fix quality 6 (estimated)"),
], ids=["0_satellites", "0_satellites_rmc_v", "rmc_mode_n", "rmc_status_v", "estimated"])
def test_a_quality_without_a_measurement_behind_it_is_no_fix_and_says_why(epoch_: Epoch, why: str) -> None:
    assert fix_message(epoch_, uere=2.0).status is FixStatus.NO_FIX
    assert epoch_.why_no_fix() == why


def test_zero_satellites_beside_a_valid_rmc_is_a_receiver_that_does_not_count_them() -> None:
    assert fix_message(Epoch(_gga(quality=2, satellites=0), _rmc(mode="D"), 0.0), uere=2.0).status is \
        FixStatus.SBAS_FIX


def test_no_hdop_is_an_unknown_covariance_and_no_altitude_is_nan() -> None:
    gga = Gga(talker="GP", utc=1.0, latitude=1.0, longitude=2.0, quality=1, satellites=5, hdop=None,
              altitude=None, geoid_separation=None)
    fix = fix_message(Epoch(gga, None, 0.0), uere=2.0)
    assert fix.position_covariance == (0.0,) * 9 and math.isnan(fix.altitude)
    assert fix.position_covariance_type is CovarianceType.UNKNOWN


# Pairing GGA with RMC ----------------------------------------------------------
#
# In each case: the sentences in arrival order with their stamps, and the
# epochs that come out after each.


def test_rmc_first_completes_on_the_gga() -> None:
    a = EpochAssembler()
    assert a.add(_rmc(45000.0), 1.00) == []
    assert a.add(_gga(45000.0), 1.05) == [Epoch(_gga(45000.0), _rmc(45000.0), 1.05)]


def test_gga_first_waits_for_its_rmc_once_the_receiver_is_known_to_send_rmc() -> None:
    a = EpochAssembler()
    assert a.add(_gga(45000.0), 1.00) == [Epoch(_gga(45000.0), None, 1.00)]  # no RMC heard yet: at once
    assert a.add(_rmc(45000.0), 1.04) == []  # too late for its GGA; it waits for a GGA of its time
    assert a.add(_gga(45000.2), 1.20) == []  # not its time: that RMC is dropped; RMC is sent, so wait
    assert a.add(_rmc(45000.2, valid=False), 1.24) == [Epoch(_gga(45000.2), _rmc(45000.2, valid=False), 1.20)]


def test_a_lost_rmc_costs_nothing_but_the_wait() -> None:
    a = EpochAssembler()
    a.add(_rmc(44999.8), 0.9)
    assert a.add(_gga(45000.0), 1.0) == []
    # its RMC lost; the next epoch's GGA comes first: the waiting one goes alone
    assert a.add(_gga(45000.2), 1.2) == [Epoch(_gga(45000.0), None, 1.0)]
    # an RMC of another time ends the wait too
    assert a.add(_rmc(45000.4), 1.4) == [Epoch(_gga(45000.2), None, 1.2)]
    assert a.add(_gga(45000.4), 1.45) == [Epoch(_gga(45000.4), _rmc(45000.4), 1.45)]


def test_a_receiver_that_stopped_sending_rmc_is_published_at_once_after_the_timeout() -> None:
    a = EpochAssembler(rmc_timeout=2.0)
    a.add(_rmc(45000.0), 1.0)
    a.add(_gga(45000.0), 1.0)
    assert a.add(_gga(45001.0), 2.0) == []  # RMC heard 1 s ago: wait
    assert a.add(_gga(45002.0), 3.5) == [Epoch(_gga(45001.0), None, 2.0), Epoch(_gga(45002.0), None, 3.5)]


def test_a_gga_whose_rmc_never_comes_is_published_alone_once_it_has_waited() -> None:
    a = EpochAssembler(rmc_timeout=2.0)
    a.add(_rmc(45000.0), 1.0)
    assert a.add(_gga(45001.0), 2.0) == []  # RMC heard 1 s ago: wait
    assert a.expire(3.9) == []
    assert a.expire(4.0) == [Epoch(_gga(45001.0), None, 2.0)]  # stamped when it arrived
    assert a.expire(5.0) == []


# The module on a fake port ------------------------------------------------------


class FakeReceiver(FakePort):
    """A receiver whose port exists when ``present``; ``talking`` says whether it sends its epochs."""

    def __init__(self) -> None:
        super().__init__()
        self.talking = True
        self.sky = Sky()

    async def talk(self, rate: float = 5.0) -> None:
        t = 45000.0
        while True:
            if self.talking:
                self.send(epoch(self.sky, t))
            t += 1.0 / rate
            await asyncio.sleep(1.0 / rate)


def _run(receiver: FakeReceiver, script, until: float = 60.0, with_localization: bool = False, **params):
    runtime = Runtime(seed=1, simulated=True)
    module = runtime.add_module(GpsReceiverModule, opener=receiver.open, port=PORT, **params)
    if with_localization:
        runtime.add_module(LocalizationModule)
    diagnostics: list[Diagnostic] = []
    fixes: list[NavSatFix] = []
    runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic, diagnostics.append)
    runtime.bus.listen(topics.GPS_FIX, NavSatFix, fixes.append)

    async def main(rt: Runtime):
        talker = asyncio.ensure_future(receiver.talk())
        try:
            return await script(rt, module)
        finally:
            talker.cancel()

    result = runtime.run(main, until=until)
    return result, module, fixes, [d for d in diagnostics if d.name == "gps"]


def test_each_epoch_becomes_one_fix_stamped_at_the_ggas_arrival() -> None:
    receiver = FakeReceiver()

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(2.0)
        return rt.clock.now(), module.state

    (end, state), module, fixes, diagnostics = _run(receiver, script, uere=2.0)
    assert 9 <= len(fixes) <= 11  # 5 Hz for 2 s
    assert all(f.status is FixStatus.FIX for f in fixes)
    assert fixes[0].latitude == pytest.approx(37.6596071, abs=1e-7)
    assert fixes[0].longitude == pytest.approx(-121.8862376, abs=1e-7)
    assert fixes[0].altitude == pytest.approx(120.5 - 29.9)
    assert fixes[0].position_covariance[0] == pytest.approx((0.9 * 2.0) ** 2)
    stamps = [f.stamp for f in fixes]
    assert stamps == sorted(stamps) and stamps[1] - stamps[0] == pytest.approx(0.2) and stamps[-1] <= end
    assert state is ReceiverState.FIX
    assert [d.message for d in diagnostics] == [
        f"{PORT} open; waiting for NMEA sentences at 9600 baud",
        f"fix on {PORT}: 9 satellites, HDOP 0.9 (GPS)"]
    s = module.summary()
    assert (s["epochs"], s["fixes"], s["no_fix_epochs"]) == (len(fixes), len(fixes), 0)
    assert s["gga"] == s["rmc"] == len(fixes) and s["other_sentences"] == {"GPGSV": len(fixes)}
    assert s["state"] == "closed"  # the run is over: the port closed at shutdown
    assert s["satellites"] == 9 and s["hdop"] == 0.9
    assert s["checksum_errors"] == s["framing_errors"] == s["field_errors"] == s["garbage_bytes"] == 0


def test_no_fix_epochs_are_published_as_no_fix_and_reported() -> None:
    receiver = FakeReceiver()
    receiver.sky.quality = 0

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(2.5)
        receiver.sky.quality, receiver.sky.rmc_status = 1, "V"  # a position, but the receiver's warning
        await rt.clock.sleep(1.0)
        receiver.sky.rmc_status = "A"
        await rt.clock.sleep(1.0)

    _, module, fixes, diagnostics = _run(receiver, script, silence_timeout=2.0)
    statuses = [f.status for f in fixes]
    assert FixStatus.FIX in statuses and 17 <= statuses.index(FixStatus.FIX) <= 19  # only after 3.5 s
    assert all(math.isnan(f.latitude) for f in fixes if f.status is FixStatus.NO_FIX)
    messages = [(d.level, d.message) for d in diagnostics]
    assert (Level.WARN, f"no fix on {PORT} for 2 s (fix quality 0 (no fix), 9 satellites): the antenna needs "
                        "open sky; a cold start takes a minute or more") in messages
    assert messages[-1] == (Level.OK, f"fix on {PORT}: 9 satellites, HDOP 0.9 (GPS)")
    assert module.counters.no_fix_epochs == statuses.index(FixStatus.FIX)


def test_localization_takes_these_fixes_as_it_takes_the_simulators() -> None:
    receiver = FakeReceiver()
    receiver.sky.quality = 0

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(2.0)
        before = rt.bus.latest(topics.ORIGIN)
        receiver.sky.quality = 1
        await rt.clock.sleep(3.0)  # 10 fixes make the origin
        return before, rt.bus.latest(topics.ORIGIN).message, rt.module_named("localization")

    (before, origin, localization), _, fixes, _ = _run(receiver, script, with_localization=True)
    assert before is None  # no-fix epochs make no origin
    assert localization.counts["no_fix"] >= 9
    assert origin.latitude == pytest.approx(37.6596071, abs=1e-7)
    assert origin.longitude == pytest.approx(-121.8862376, abs=1e-7)


def test_a_missing_port_is_retried_with_backoff_and_found_when_plugged() -> None:
    receiver = FakeReceiver()
    receiver.present = False

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(5.0)
        missing = module.state
        receiver.present = True
        await rt.clock.sleep(3.0)
        return missing, module.state

    (missing, found), module, fixes, diagnostics = _run(receiver, script, baudrate=4800)
    assert missing is ReceiverState.CLOSED and not module.failed
    gaps = [b - a for a, b in zip(receiver.open_attempts, receiver.open_attempts[1:])]
    assert gaps[:4] == pytest.approx([0.1, 0.2, 0.4, 0.8]) and max(gaps) == pytest.approx(2.0)
    assert set(receiver.open_bauds) == {4800}
    assert diagnostics[0].level is Level.ERROR
    assert diagnostics[0].message == f"cannot open {PORT}: No such file or directory; retrying every 0.1 s to 2 s"
    assert fixes and found is ReceiverState.FIX and module.counters.reconnects == 0


def test_an_unplugged_receiver_is_reported_and_read_again_when_it_comes_back() -> None:
    receiver = FakeReceiver()

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(1.0)
        receiver.unplug()
        await rt.clock.sleep(0.3)
        unplugged, epochs = module.state, module.counters.epochs
        await rt.clock.sleep(1.0)
        epochs_while_unplugged = module.counters.epochs - epochs
        receiver.present = True
        await rt.clock.sleep(3.0)
        return unplugged, epochs_while_unplugged, module.state

    (unplugged, epochs_while_unplugged, back), module, fixes, diagnostics = _run(receiver, script)
    assert unplugged is ReceiverState.CLOSED and epochs_while_unplugged == 0
    messages = [d.message for d in diagnostics]
    lost = messages.index(f"{PORT} lost: Input/output error; reconnecting")
    assert messages[lost + 1] == f"cannot open {PORT}: No such file or directory; retrying every 0.1 s to 2 s"
    assert messages[-2:] == [f"{PORT} open; waiting for NMEA sentences at 9600 baud",
                             f"fix on {PORT}: 9 satellites, HDOP 0.9 (GPS)"]
    assert module.counters.reconnects == 1 and back is ReceiverState.FIX
    assert fixes[-1].stamp > 5.0


def test_a_silent_receiver_and_one_at_another_baud_rate_are_told_apart() -> None:
    receiver = FakeReceiver()
    receiver.talking = False

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(1.5)
        silent = module.state
        receiver.talking = True
        await rt.clock.sleep(1.0)
        receiver.talking = False
        for _ in range(20):  # what 4800 baud looks like read at 9600: bytes, never a '$'
            receiver.send(bytes([0x80, 0xF8, 0x00, 0xE6, 0x1E]))
            await rt.clock.sleep(0.1)
        return silent, module.state

    (silent, garbled), module, _, diagnostics = _run(receiver, script, silence_timeout=1.0)
    assert silent is ReceiverState.SILENT and garbled is ReceiverState.SILENT
    messages = [(d.level, d.message) for d in diagnostics]
    assert messages == [
        (Level.OK, f"{PORT} open; waiting for NMEA sentences at 9600 baud"),
        (Level.ERROR, f"nothing from the receiver on {PORT} for 1 s: wrong port, receiver unpowered, or its TX "
                      "not wired to the adapter's RX?"),
        (Level.OK, f"fix on {PORT}: 9 satellites, HDOP 0.9 (GPS)"),
        (Level.ERROR, f"bytes arrive on {PORT} but no valid NMEA sentence for 1 s: is the receiver set to 9600 "
                      f"baud? (--gps {PORT}:BAUD; 4800 and 9600 are usual)"),
    ]
    assert module.parser.counters.garbage_bytes == 100


def test_a_receiver_without_gga_output_is_told_to_enable_it() -> None:
    receiver = FakeReceiver()
    receiver.talking = False

    async def script(rt: Runtime, module: GpsReceiverModule):
        for k in range(15):
            receiver.send(sentence(f"GPRMC,{120000 + k}.00,A,3739.57643,N,12153.17426,W,0.0,,230394,,,A")
                          + sentence("GPGSV,1,1,09") + sentence("GPGSA,A,3,,,,,,,,,,,,,1.9,0.9,1.6"))
            await rt.clock.sleep(0.2)

    _, _, fixes, diagnostics = _run(receiver, script, silence_timeout=2.0)
    assert fixes == []
    assert diagnostics[-1].message == (f"the receiver on {PORT} sends RMC, GPGSV, GPGSA but no GGA: enable GGA output "
                                       "in its configuration; no fix is published without it")


def test_a_receiver_whose_gga_are_all_refused_is_told_so_not_to_enable_gga() -> None:
    receiver = FakeReceiver()
    receiver.talking = False

    async def script(rt: Runtime, module: GpsReceiverModule):
        for k in range(15):
            receiver.send(sentence(f"GPRMC,{120000 + k}.00,A,3739.57643,N,12153.17426,W,0.0,,230394,,,A")
                          + sentence(f"GPGGA,{120000 + k}.00,3739.57643,N,12153.17426,W,1,09,x,1.0,M,,M,,"))
            await rt.clock.sleep(0.2)

    _, _, fixes, diagnostics = _run(receiver, script, silence_timeout=2.0)
    assert not any(f.status is not FixStatus.NO_FIX for f in fixes)
    assert not any("no GGA" in d.message for d in diagnostics)
    refused = [d for d in diagnostics if d.message.startswith("every GGA")]
    assert len(refused) == 1 and refused[0].level is Level.ERROR
    assert refused[0].message.startswith(f"every GGA from {PORT} for 2 s was refused, so no fix is published; the "
                                         "latest: GGA field 8 (HDOP) 'x' is not a number: $GPGGA,")


def test_a_receiver_with_sentences_longer_than_82_characters_gives_every_fix_and_no_warning() -> None:
    # an MT3339 (the Adafruit Ultimate GPS): 84-character GGA, RMC with mode D
    receiver = FakeReceiver()
    receiver.talking = False

    async def script(rt: Runtime, module: GpsReceiverModule):
        while module.state is ReceiverState.CLOSED:
            await rt.clock.sleep(0.05)
        for k in range(20):
            t = f"2026{k:02d}.000"
            receiver.send(sentence(f"GPGGA,{t},4404.1306,N,12118.8515,W,2,10,0.98,1127.7,M,-19.6,M,0000,0000")
                          + sentence("GPGSA,A,3,20,16,09,03,07,10,23,19,27,30,,,1.64,0.98,1.31")
                          + sentence(f"GPRMC,{t},A,4404.1306,N,12118.8515,W,0.03,225.97,130415,,,D"))
            await rt.clock.sleep(0.2)
        await rt.clock.sleep(0.5)
        return module

    module, _, fixes, diagnostics = _run(receiver, script, silence_timeout=2.0)
    assert len(fixes) == 20 and all(f.status is FixStatus.SBAS_FIX for f in fixes)
    assert fixes[0].latitude == pytest.approx(44 + 4.1306 / 60) and fixes[0].longitude == pytest.approx(
        -(121 + 18.8515 / 60))
    assert all(d.level is Level.OK for d in diagnostics), [d.message for d in diagnostics]
    assert module.parser.counters.long_sentences == 20 and module.parser.counters.rejected == 0


def test_bad_sentences_are_reported_with_the_latest_reason_at_most_every_ten_seconds() -> None:
    receiver = FakeReceiver()
    body = "GNGGA,120000.00,3739.57643,N,12153.17426,W,1,09,0.9,1.0,M,,M,,"
    right = sentence(body)[-4:-2].decode()  # its checksum, by the test's XOR

    async def script(rt: Runtime, module: GpsReceiverModule):
        await rt.clock.sleep(1.1)
        for _ in range(12):  # 12 s of two bad sentences a second, between the receiver's epochs
            receiver.send(sentence(body, "00"))
            await rt.clock.sleep(0.5)
            receiver.send(sentence(body.replace(",W,1,", ",W,x,")))
            await rt.clock.sleep(0.5)
        return module.state

    state, module, fixes, diagnostics = _run(receiver, script, until=13.5)
    bad = [d for d in diagnostics if "refused" in d.message]
    assert len(bad) == 2 and bad[1].stamp - bad[0].stamp == pytest.approx(10.0)
    assert bad[0].level is Level.WARN
    # the first at the next check (4 Hz) after the first bad sentence at 1.1 s: by then 7 epochs of 3 sentences
    assert bad[0].stamp == pytest.approx(1.25)
    assert bad[0].message == (f"1 of 22 sentences from {PORT} refused in the last 1 s (1 checksum); the latest: "
                              f"checksum {right}, sentence says 00: ${body}*00")
    # then everything in the ten seconds since: 20 bad ones among 50 epochs, the latest sent at 11.1 s
    assert bad[1].message == (f"20 of 170 sentences from {PORT} refused in the last 10 s (10 checksum, 10 bad "
                              f"field); the latest: checksum {right}, sentence says 00: ${body}*00")
    assert state is ReceiverState.FIX  # the good epochs kept coming


def test_the_hardware_backend_adds_the_receiver_only_when_asked() -> None:
    runtime = Runtime(simulated=False)
    HardwareBackend("/dev/ttyACM0").install(runtime)
    assert not runtime.has_module("gps")
    runtime = Runtime(simulated=False)
    backend = HardwareBackend("/dev/ttyACM0", gps={"port": "/dev/ttyUSB1", "baudrate": 4800})
    backend.install(runtime)
    assert runtime.module_named("gps").params["port"] == "/dev/ttyUSB1"
    assert runtime.module_named("gps").params["baudrate"] == 4800
    summary = backend.summary()
    assert summary["state"] == "closed" and summary["gps"]["state"] == "closed" and summary["gps"]["fixes"] == 0
