"""The GPS receiver module over a real pseudo-terminal, on the wall clock.

A thread writes NMEA into the pty's master at 5 Hz, as a receiver does into
a USB serial adapter; the module opens the slave, by a stable name (a
symlink, as a udev rule names the device), with pyserial-asyncio as on the
robot. Each test takes about two seconds of real time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from robomagellan import app
from robomagellan.executive import topics
from robomagellan.hardware import HardwareBackend
from robomagellan.hardware.gps import GpsReceiverModule
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import FixStatus, Level, NavSatFix

from .nmea_stand_in import PtyReceiver
from .serial_fakes import DeviceRun


@pytest.fixture
def receiver(tmp_path: Path) -> Iterator[PtyReceiver]:
    stand_in = PtyReceiver(tmp_path / "ttyGPS")
    yield stand_in
    stand_in.close()


def device_run(port: Path, **params) -> DeviceRun:
    """The GPS receiver module on the receiver's port, on the wall clock."""
    return DeviceRun(GpsReceiverModule, topics.GPS_FIX, NavSatFix, port, **params)


def test_fixes_arrive_with_their_position_covariance_and_status_and_no_fix_gives_none(
        receiver: PtyReceiver) -> None:
    receiver.plug()
    run = device_run(receiver.link, silence_timeout=0.6)
    fixed = lambda: [f for f in run.published if f.status is not FixStatus.NO_FIX]  # noqa: E731

    async def main(rt: Runtime):
        await run.until(lambda: len(fixed()) >= 5, 3.0, "five fixes")
        receiver.sky.quality = 0  # the sky lost (under a tree)
        lost_at = rt.clock.now()
        await run.until(lambda: any("no fix" in m for m in run.messages()), 2.0, "the no-fix diagnostic")
        await rt.clock.sleep(0.4)
        receiver.sky.quality = 2  # back, with SBAS corrections
        back_at = rt.clock.now()
        await run.until(lambda: run.messages()[-1].startswith("fix on"), 2.0, "a fix again")
        return lost_at, back_at

    lost_at, back_at = run.runtime.run(main, until=10.0)
    first = fixed()[:5]
    for fix in first:
        assert fix.status is FixStatus.FIX
        assert fix.latitude == pytest.approx(37.6596071, abs=1e-6)
        assert fix.longitude == pytest.approx(-121.8862376, abs=1e-6)
        assert fix.altitude == pytest.approx(120.5 - 29.9)
        var = (0.9 * 2.1) ** 2  # HDOP x the default uere
        assert fix.position_covariance == pytest.approx((var, 0, 0, 0, var, 0, 0, 0, 4 * var))
    gaps = [b.stamp - a.stamp for a, b in zip(first, first[1:])]
    assert all(0.1 < g < 0.3 for g in gaps), gaps  # 5 Hz, stamped on arrival
    # an epoch already on its way may still be a fix; after that, none until the sky is back
    during = [f for f in run.published if lost_at + 0.3 < f.stamp < back_at]
    assert len(during) >= 2
    assert all(f.status is FixStatus.NO_FIX and math.isnan(f.latitude) and math.isnan(f.longitude) for f in during)
    levels = {d.message: d.level for d in run.diagnostics}
    no_fix = next(m for m in levels if m.startswith("no fix on"))
    assert levels[no_fix] is Level.WARN and "(fix quality 0 (no fix), 9 satellites)" in no_fix
    assert run.messages()[-1] == f"fix on {receiver.link}: 9 satellites, HDOP 0.9 (differential)"
    assert run.published[-1].status is FixStatus.SBAS_FIX
    assert run.module.parser.counters.rejected == 0


def test_a_receiver_missing_at_start_then_unplugged_is_a_diagnostic_and_read_again_when_back(
        receiver: PtyReceiver) -> None:
    port = receiver.link
    run = device_run(port)

    def fixes_since(t: float) -> Callable[[], bool]:
        return lambda: any(f.status is FixStatus.FIX and f.stamp > t for f in run.published)

    async def main(rt: Runtime):
        await rt.clock.sleep(0.5)
        missing = (run.module.state.value, list(run.messages()))
        receiver.plug()
        await run.until(fixes_since(0.0), 3.0, "the first fix")
        receiver.unplug()  # the USB cable pulled
        unplugged = rt.clock.now()
        await run.until(lambda: any(m.startswith(f"{port} lost: ") for m in run.messages()), 2.0, "the loss")
        await rt.clock.sleep(0.5)
        during = [f for f in run.published if f.stamp > unplugged + 0.1]
        receiver.plug()
        replugged = rt.clock.now()
        await run.until(fixes_since(replugged), 4.0, "a fix after the receiver came back")
        await run.until(lambda: run.messages()[-1].startswith("fix on"), 1.0, "the fix reported")
        return missing, during

    (state, early), during = run.runtime.run(main, until=15.0)
    assert state == "closed" and not run.module.failed
    assert early == [f"cannot open {port}: No such file or directory; retrying every 0.1 s to 2 s"]
    assert during == []
    messages = run.messages()
    lost = next(k for k, m in enumerate(messages) if m.startswith(f"{port} lost: "))
    assert run.diagnostics[lost].level is Level.ERROR
    after = messages[lost + 1:]
    assert f"cannot open {port}: No such file or directory; retrying every 0.1 s to 2 s" in after
    assert after[-2:] == [f"{port} open; waiting for NMEA sentences at 9600 baud",
                          f"fix on {port}: 9 satellites, HDOP 0.9 (GPS)"]
    assert run.module.counters.reconnects == 1


WAIT_FOR_THE_ORIGIN = """\
@Actions
+ mudar_estado : change_state

@Conditions
+ origem_recebida : check_origin_received

@States
+ esperar_definicao_origem

@FSM
+ esperar_definicao_origem
    origem_recebida() >> mudar_estado(next: terminate)
"""


def test_a_behaviour_waiting_for_the_gps_origin_gets_it_on_the_hardware_backend(
        receiver: PtyReceiver, tmp_path: Path) -> None:
    """``run --hardware PORT --gps PORT``: the fixes reach localization, which sets the origin.

    No board is plugged in (its port is only retried): the GPS path alone.
    """
    behaviour = tmp_path / "origin.fsm"
    behaviour.write_text(WAIT_FOR_THE_ORIGIN, encoding="utf-8")
    receiver.plug()
    backend = HardwareBackend("/dev/ttyNO_BOARD", gps={"port": str(receiver.link)})
    outcome = app.run(app.RunConfig(behaviour=str(behaviour), time_limit=10.0), backend=backend)
    assert outcome.end_reason == "terminated" and outcome.sim_time_s < 5.0
    origin = next(d for d in outcome.diagnostics if d["message"].startswith("origin set automatically"))
    latitude, longitude = (float(v) for v in origin["message"].removeprefix("origin set automatically at ").split(", "))
    assert latitude == pytest.approx(37.6596071, abs=1e-6) and longitude == pytest.approx(-121.8862376, abs=1e-6)
    gps = outcome.ground_truth["gps"]
    assert gps["fixes"] >= 10 and gps["no_fix_epochs"] == 0 and gps["checksum_errors"] == 0
