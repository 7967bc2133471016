"""The whole robot on the bench: everything the Pi talks to at once, on the wall clock.

``python -m robomagellan run --hardware PORT --gps PORT --imu PORT``, as the
robot is started, with the two boards' real firmware in simavr (the sensor
board on the emulator's pty, the motor board behind it driving the
harness's motor models), the BNO055 stand-in behind one real pty and the
GPS receiver's NMEA stand-in behind another. The behaviour waits for the GPS
origin as the competition's does, then drives half a metre and stops. What
the wheels did is judged on the motor models (ground truth); what the Pi
read, on the run's report; what localization believed, on the behaviour's
own prints.

The dead-man trigger released mid-run is not tested again here: the
firmware's gate (the wheels stop although the Pi keeps commanding speed) is
``test_emulated_robot.py::test_cmd_vel_turns_the_emulated_wheels_and_the_sensors_come_back``
and the Pi side's is ``test_boards.py::test_the_remote_gates_the_pi_side_too``;
a behaviour's commands reach them as that test's ``/cmd_vel`` does.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from robomagellan.bag.reader import open_bag
from robomagellan.hardware.emulator import BoardEmulator, first_on_the_cpu, seconds
from robomagellan.sim.course import DEFAULT_COURSE, load_course
from robomagellan.robot import load_robot

from .bno055_stand_in import PtyBno055, Truth
from .nmea_stand_in import PtyReceiver, Sky

ROOT = Path(__file__).resolve().parents[2]
ROBOT = load_robot("bruce")  # the run's --robot: its wheel radius turns the motor models' rev/s into metres
COURSE = load_course(DEFAULT_COURSE)  # the run's --course: its site gives the compass's magnetic declination

WAIT_FOR_THE_ORIGIN_THEN_DRIVE_HALF_A_METRE = """\
@Actions
+ mudar_estado : change_state
+ requisitar_origem : request_set_origin
+ definir_odometria : set_odometry
+ definir_velocidade : set_velocity
+ imprimir_numero : print_float

@Conditions
+ origem_recebida : check_origin_received
+ odometria_x_maior : odometry_x_bigger

@States
+ esperar_origem
+ andar
+ parar

@FSM
+ esperar_origem
    definir_velocidade(x: 0, angular: 0)
    requisitar_origem()
    origem_recebida() >> definir_odometria(x: 0, y: 0) & mudar_estado(next: andar)
+ andar
    definir_velocidade(x: 0.5, angular: 0)
    odometria_x_maior(value: 0.5) >> definir_velocidade(x: 0, angular: 0) & mudar_estado(next: parar)
+ parar
    definir_velocidade(x: 0, angular: 0)
    imprimir_numero(value: pose.theta)
    imprimir_numero(value: pose.x)
    imprimir_numero(value: pose.y)
"""


@pytest.fixture
def chip(tmp_path: Path) -> Iterator[PtyBno055]:
    """The BNO055 on its UART, pointing true east: magnetic heading 90 less the site's (east) declination."""
    stand_in = PtyBno055(tmp_path / "serial0")
    stand_in.chip.truth = Truth(heading=90.0 - COURSE.site.costmap.geo.magnetic_declination)
    stand_in.plug()
    yield stand_in
    stand_in.close()


@pytest.fixture
def receiver(tmp_path: Path) -> Iterator[PtyReceiver]:
    stand_in = PtyReceiver(tmp_path / "ttyGPS")
    stand_in.plug()
    yield stand_in
    stand_in.close()


def _printed(stderr: str, variable: str) -> float:
    """The first value of ``variable`` the behaviour's print_float wrote on the run's log."""
    found = re.search(rf"\] \S+:\d+: {re.escape(variable)} = (\S+)$", stderr, re.MULTILINE)
    assert found is not None, f"{variable} was never printed:\n{stderr}"
    return float(found.group(1))


#: the IMU's summary of requests answered only on a retry (the late answer itself then "unexpected")
_LATE_IMU_ANSWERS = re.compile(r"the BNO055 on \S+: \d+ (no answer|unexpected)(, \d+ (no answer|unexpected))? in ")


_BOARD_SILENT = "no heartbeat from the sensor board for 0.3 s"


def _harmless(diagnostic: dict, diagnostics: list[dict], loaded: bool) -> bool:
    """The warnings a loaded machine may give a healthy run: a late answer from the IMU, and - when the
    machine is overloaded - a lapse of the emulated sensor board's heartbeat, with what follows from it.

    A loaded machine can miss the module's 50 ms response timeout; the retry
    is the designed recovery (a request given up is counted as unanswered,
    and asserted on). With more runnable processes than cores (load average
    above the core count: seen at 15 on 2 cores), simavr itself is
    descheduled for more than the link's 0.3 s: the Pi then rightly stops
    the motors until the board speaks again, and the drive's distance,
    asserted below, still holds. Descheduled for more than 0.5 s (seen at
    load 15-23), the board's odometry goes stale in localization too: that
    is harmless only after such a lapse, and only if the odometry came back.
    """
    source, message, t = diagnostic["source"], diagnostic["message"], diagnostic["t"]
    if source == "imu":
        return _LATE_IMU_ANSWERS.match(message) is not None
    if not loaded:
        return False
    if source == "boards":
        return message == _BOARD_SILENT
    if source == "localization" and message.startswith("odom input stale"):
        board_silent = any(d["source"] == "boards" and d["message"] == _BOARD_SILENT and d["t"] <= t
                           for d in diagnostics)
        back = any(d["source"] == "localization" and d["message"] == "odom input back" and d["t"] > t
                   for d in diagnostics)
        return board_silent and back
    return False


def test_the_robot_on_the_bench_waits_for_the_gps_origin_then_drives_half_a_metre_on_every_device(
        firmware_built: None, chip: PtyBno055, receiver: PtyReceiver, tmp_path: Path) -> None:
    behaviour = tmp_path / "bench.fsm"
    behaviour.write_text(WAIT_FOR_THE_ORIGIN_THEN_DRIVE_HALF_A_METRE, encoding="utf-8")
    report_path = tmp_path / "report.json"
    with BoardEmulator(sensor=True, motor=True, realtime=True) as emu:
        emu.trace(5)
        emu.rf(1000, 1900, 1500)  # autonomous, the dead-man trigger held
        done = subprocess.run(
            [sys.executable, "-m", "robomagellan", "run", str(behaviour), "--course", DEFAULT_COURSE,
             "--robot", "bruce", "--hardware", emu.port, "--gps", str(receiver.link),
             "--imu", f"{chip.link}:115200", "--time-limit", "20", "--report", str(report_path), "--quiet"],
            check=False, capture_output=True, text=True, cwd=tmp_path, timeout=120,
            env=dict(os.environ, PYTHONPATH=str(ROOT)), preexec_fn=first_on_the_cpu)  # the Pi: a machine of its own
        samples = emu.motor_samples()
    assert done.returncode == 0, done.stderr
    report = json.loads(report_path.read_text(encoding="utf-8"))
    # the run recorded itself (by default, where it was started): every device's readings
    (bag_folder,) = (tmp_path / "bags").iterdir()
    recorded = open_bag(bag_folder)
    assert recorded.broken is None and recorded.metadata["backend"] == "hardware"
    assert all(recorded.topics[t].count > 0 for t in ("/imu", "/gps/fix", "/odom", "/sonar/us1", "/cmd_vel"))
    truth, diagnostics = report["ground_truth"], report["diagnostics"]
    run_time = report["sim_time_s"]  # wall-clock seconds on the hardware backend

    # The behaviour: the origin first (set by the request, from the receiver's position), then the drive,
    # then at rest in its final state until the run settled - well before the time limit.
    assert report["end_reason"] == "settled" and report["final_state"] == "parar", done.stderr
    assert [(t["from"], t["to"]) for t in report["transitions"]] == [("esperar_origem", "andar"), ("andar", "parar")]
    origin = next(d for d in diagnostics if d["source"] == "localization" and d["message"].startswith("origin set"))
    assert origin["message"].startswith("origin set as requested at ")
    latitude, longitude = (float(v) for v in origin["message"].removeprefix("origin set as requested at ").split(", "))
    assert latitude == pytest.approx(Sky.latitude, abs=1e-6) and longitude == pytest.approx(Sky.longitude, abs=1e-6)
    assert origin["t"] <= report["transitions"][0]["t"]

    # Ground truth: the distance the modelled wheels rolled, and that they stopped. The band is the one
    # test_emulated_robot.py uses: odometry_x_bigger(0.5) fires a tick (50 ms, 2.5 cm at 0.5 m/s) after
    # 0.5 m, and the wheels coast to rest on the motor model's time constant after the zero setpoint.
    rolled = sum(0.5 * (a.left + a.right) * seconds(b.cycle - a.cycle) for a, b in itertools.pairwise(samples))
    rolled *= 2 * math.pi * ROBOT.wheel_radius
    assert 0.5 < rolled < 0.65, f"the wheels rolled {rolled:.3f} m"
    assert abs(samples[-1].left) < 0.02 and abs(samples[-1].right) < 0.02  # rev/s: at rest
    # What the Pi measured from the boards agrees with the wheels: it sums the motor board's 20 ms speed
    # samples, the trace is the model every 5 ms (about 1 mm apart on an idle machine; 1 cm allowed).
    assert truth["odometry_distance_m"] == pytest.approx(rolled, abs=0.01)

    # The boards' link: up throughout, no frame damaged. The Pi opens the port while the sensor board
    # streams, so what it reads first may be the tail of a frame, or frames run together: one damaged
    # stretch, of any kind, before the first good frame. A frame lost whole leaves only a sequence gap: the
    # emulator's pty drops what a reader starved of CPU does not take in time (seen on a loaded 2-core
    # machine, one frame in a run), so a few are allowed, and counted, as the robot's link counts them.
    # On an overloaded machine (load above the core count) the pty may drop part of a frame too: a damaged
    # stretch the CRC catches (two seen at load 9 on 2 cores), allowed at the rate of the sequence gaps.
    loaded = os.getloadavg()[0] > (os.cpu_count() or 1)
    damaged = truth["framing_errors"] + truth["crc_errors"] + truth["oversize"]
    assert truth["reconnects"] == 0 and truth["open_failures"] == 0
    assert damaged <= 1 + (truth["frames_received"] // 100 if loaded else 0), (damaged, truth["frames_received"])
    assert truth["frames_received"] > 100 and truth["seq_gaps"] <= truth["frames_received"] // 100

    # The IMU, read 50 times a second throughout: at least 90 % of 50 Hz x the run's time less its first
    # 0.5 s (opening and configuring the chip takes ~0.05 s; a loaded machine may skip a tick now and then),
    # and never more than the rate allows; 75 % on an overloaded machine (87 % seen at load 10 on 2 cores, the
    # boards, the stand-ins and the Pi's process all first on the CPU). Retries after a late answer are
    # allowed, a request given up is not.
    imu = truth["imu"]
    floor = 0.75 if loaded else 0.9
    assert floor * 50 * (run_time - 0.5) <= imu["readings"] <= 50 * run_time + 1, (imu["readings"], run_time)
    assert imu["unanswered"] == imu["wrong_answers"] == imu["garbage_bytes"] == 0
    assert imu["wrong_start"] == imu["malformed"] == imu["short"] == 0
    assert imu["readings_without_yaw"] == 0 and imu["configurations"] == 1 and imu["reconnects"] == 0
    # The GPS: an epoch every 0.2 s, each a fix. The stand-in's writer sleeps 0.2 s between epochs (late,
    # never early, on a loaded machine): 4 Hz after the first second is the floor; the ceiling is what it
    # wrote while the run read the port (what it wrote before is flushed when the port is opened).
    gps = truth["gps"]
    assert gps["fixes"] >= 4 * (run_time - 1.0) and gps["fixes"] <= 5 * run_time + 2, (gps["fixes"], run_time)
    assert gps["fixes"] == gps["epochs"] and gps["no_fix_epochs"] == 0
    assert gps["checksum_errors"] == gps["framing_errors"] == gps["field_errors"] == gps["garbage_bytes"] == 0

    # Nothing went stale or wrong: no input stale or GPS dead reckoning (localization), no link lost, no
    # motors stopped by the boards, no error from any device.
    problems = [d for d in diagnostics if d["level"] != "ok" and not _harmless(d, diagnostics, loaded)]
    assert problems == [], (problems, diagnostics)
    assert "compass: heading initialised from the compass" in [
        d["message"] for d in diagnostics if d["source"] == "localization"]

    # Localization's belief when the robot stopped: facing east (yaw 0) as the chip says - within 1 degree,
    # the compass's noise; the declination's sign wrong would be 26 degrees off. It drove along +x (east),
    # with no y to speak of. How far is loose: the stand-in's fixes stay at the origin and pull the estimate
    # back (0.42 m on an idle machine), while the filter integrates /odom's speeds - per emulated second -
    # over wall-clock stamps, so when simavr falls behind real time on a loaded machine it runs ahead of the
    # wheels (0.67 m seen with the emulator at ~60 % of real time; on the robot both clocks are the same).
    assert imu["heading"] == pytest.approx(chip.chip.truth.heading, abs=1 / 16)  # the chip's resolution
    assert abs(_printed(done.stderr, "pose.theta")) < math.radians(1.0)
    # the ceiling scales with how far simavr fell behind the wall clock (its emulated seconds per second)
    pace = min(1.0, seconds(samples[-1].cycle - samples[0].cycle) / run_time)
    assert 0.2 < _printed(done.stderr, "pose.x") < 1.0 / pace, pace
    assert abs(_printed(done.stderr, "pose.y")) < 0.02
