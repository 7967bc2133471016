"""The BNO055 module over a real pseudo-terminal, on the wall clock.

A thread answers the module's requests from the pty's master, as the chip
does on the Pi's UART; the module opens the slave by a stable name (a
symlink, as /dev/serial0 names the UART) with pyserial-asyncio as on the
robot. Each test takes a few seconds of real time.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from robomagellan.executive import topics
from robomagellan.hardware.emulator import first_on_the_cpu
from robomagellan.hardware.imu import Bno055Module, ChipState
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Imu, Level

from .bno055_stand_in import PtyBno055, Truth
from .serial_fakes import DeviceRun

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def chip(tmp_path: Path) -> Iterator[PtyBno055]:
    stand_in = PtyBno055(tmp_path / "serial0")
    stand_in.chip.truth = Truth(heading=90.0, gyro=(0.0, 0.0, -30.0))
    yield stand_in
    stand_in.close()


def device_run(port: Path, **params) -> DeviceRun:
    """The BNO055 module on the chip's port, on the wall clock."""
    return DeviceRun(Bno055Module, topics.IMU, Imu, port, **params)


def test_readings_arrive_at_the_rate_and_a_chip_missing_then_unplugged_is_read_again_when_back(
        chip: PtyBno055, pi_first_on_the_cpu: None) -> None:
    port = chip.link
    run = device_run(port, declination=90.0)  # heading 90 magnetic + 90 east = 180 true (south): yaw -90

    def readings_since(t: float, n: int = 1) -> Callable[[], bool]:
        return lambda: sum(r.stamp > t for r in run.published) >= n

    async def main(rt: Runtime):
        await rt.clock.sleep(0.3)
        missing = (run.module.state, list(run.messages()))
        chip.plug()
        await run.until(readings_since(0.0, 50), 4.0, "fifty readings")
        chip.unplug()
        unplugged = rt.clock.now()
        await run.until(lambda: any(m.startswith(f"{port} lost: ") for m in run.messages()), 2.0, "the loss")
        await rt.clock.sleep(0.3)
        during = [r for r in run.published if r.stamp > unplugged + 0.1]
        chip.plug()
        replugged = rt.clock.now()
        await run.until(readings_since(replugged, 10), 5.0, "readings after the chip came back")
        return missing, during

    (state, early), during = run.runtime.run(main, until=20.0)
    assert state is ChipState.CLOSED and not run.module.failed
    assert early == [f"cannot open {port}: No such file or directory; retrying every 0.1 s to 2 s"]
    assert during == []
    first = run.published[:50]
    assert all(r.yaw == pytest.approx(-math.pi / 2) and r.yaw_rate == pytest.approx(math.radians(-30.0))
               for r in first)
    gaps = sorted(b.stamp - a.stamp for a, b in itertools.pairwise(first))
    assert 0.01 < gaps[len(gaps) // 2] < 0.03, gaps  # 50 Hz, stamped on arrival
    messages = run.messages()
    lost = next(k for k, m in enumerate(messages) if m.startswith(f"{port} lost: "))
    assert run.diagnostics[lost].level is Level.ERROR
    assert messages[lost + 1:][-2:] == [f"{port} open; waiting for the BNO055 at 115200 baud",
                                        f"the BNO055 on {port} answers: NDOF mode, read 50 times a second"]
    assert run.module.counters.reconnects == 1 and run.module.counters.configurations == 2
    assert run.module.decoder.counters.wrong_start == run.module.decoder.counters.malformed == 0


def test_run_hardware_with_imu_reports_the_imus_counters_and_readings(chip: PtyBno055, tmp_path: Path) -> None:
    """``python -m robomagellan run --hardware PORT --imu PORT``: no board answers on its port (a serial
    device, as --hardware wants, with nobody behind it); the IMU's part of the run report is what the chip
    was asked and answered."""
    chip.plug()
    report = tmp_path / "report.json"
    master, slave = os.openpty()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "robomagellan", "run", str(ROOT / "behaviours" / "square_dance.fsm"),
             "--hardware", os.ttyname(slave), "--imu", f"{chip.link}:115200", "--time-limit", "3",
             "--report", str(report), "--quiet"],
            check=False, capture_output=True, text=True, cwd=tmp_path, timeout=120,
            env=dict(os.environ, PYTHONPATH=str(ROOT)), preexec_fn=first_on_the_cpu)  # the Pi: a machine of its own
    finally:
        os.close(master)
        os.close(slave)
    assert done.returncode == 0, done.stderr
    imu = json.loads(report.read_text(encoding="utf-8"))["ground_truth"]["imu"]
    # a hardware run records itself by default, where it was started
    (bag,) = (tmp_path / "bags").iterdir()
    assert bag.name.startswith("run-") and (bag / f"{bag.name}.mcap").stat().st_size > 0
    assert imu["port"] == str(chip.link) and imu["baudrate"] == 115200 and imu["mode"] == "NDOF"
    assert imu["configurations"] == 1 and imu["unanswered"] == 0 and imu["garbage_bytes"] == 0
    assert imu["readings"] >= 75  # 50 Hz for most of 3 s (the run's start-up takes its share)
    assert imu["readings_without_yaw"] == 0 and imu["heading"] == 90.0
    assert imu["calibration"] == {"system": 3, "gyro": 3, "accel": 3, "mag": 3}
    assert imu["requests"] >= imu["readings"] + 5  # the start-up's five, and the status reads
    assert f"imu: the BNO055 on {chip.link} answers: NDOF mode" in done.stderr
