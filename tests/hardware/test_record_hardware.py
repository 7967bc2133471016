"""A run on the emulated boards records its bag, written to the disk as it goes.

The behaviour drives half a metre on the real firmware (as in ``test_emulated_robot``);
the run records as ``run --hardware`` does by default: flushed every second.
While the run is still going the bag is read as a power cut would leave it
(no index, no metadata.yaml): what was flushed is all there.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from robomagellan import app
from robomagellan.bag.reader import open_bag, readings
from robomagellan.cli import RECORD_FLUSH, default_record_path, main
from robomagellan.hardware import HardwareBackend
from robomagellan.hardware.emulator import BoardEmulator

from .test_emulated_robot import WHEEL_RADIUS

#: test_emulated_robot's half metre, started once the link is up and the odometry has flowed for 0.5 s
#: (set_odometry needs a fresh reading: on a loaded machine the boards may answer late)
WAIT_THEN_DRIVE_HALF_A_METRE = """\
@Actions
+ mudar_estado : change_state
+ definir_odometria : set_odometry
+ definir_velocidade : set_velocity
+ adicionar_timer : add_timer

@Conditions
+ odometria_x_maior : odometry_x_bigger
+ conectado : link_ok
+ tempo : check_timer

@States
+ esperar
+ aguardar
+ inicio
+ andar
+ parar

@FSM
+ esperar
    definir_velocidade(x: 0, angular: 0)
    conectado() >> mudar_estado(next: aguardar)
+ aguardar
    adicionar_timer(name: odometria)
    tempo(name: odometria, time: 0.5) >> mudar_estado(next: inicio)
+ inicio
    definir_odometria(x: 0, y: 0)
    mudar_estado(next: andar)
+ andar
    definir_velocidade(x: 0.5, angular: 0)
    odometria_x_maior(value: 0.5) >> definir_velocidade(x: 0, angular: 0) && mudar_estado(next: parar)
+ parar
    definir_velocidade(x: 0, angular: 0)
"""


def test_a_hardware_run_records_a_bag_flushed_as_it_goes(firmware_built: None, tmp_path: Path,
                                                         pi_first_on_the_cpu: None) -> None:
    behaviour = tmp_path / "drive.fsm"
    behaviour.write_text(WAIT_THEN_DRIVE_HALF_A_METRE, encoding="utf-8")
    folder = tmp_path / "field-day"
    mcap = folder / "field-day.mcap"
    mid_run: dict[str, object] = {}

    def look_mid_run(rt, _controller) -> None:
        async def look() -> None:
            while rt.bus.latest("/odom") is None:  # the boards answer (late, on a loaded machine)
                await rt.clock.sleep(0.05)
            await rt.clock.sleep(1.5 * RECORD_FLUSH)  # a flush since; the drive takes longer than that
            # what a power cut now would leave: a copy of the file as it is on the disk
            mid_run["at"] = rt.clock.now()
            copy = tmp_path / "cut" / "cut.mcap"
            copy.parent.mkdir()
            copy.write_bytes(mcap.read_bytes())
            try:
                bag = open_bag(copy.parent)
                mid_run["odom"] = [r.time for r in readings(bag) if r.topic == "/odom"]
                mid_run["broken"] = bag.broken
            except Exception as exc:  # noqa: BLE001 - said by the assertion below, not lost in the run's log
                mid_run["error"] = repr(exc)

        rt.spawn(look(), "look")

    started_ns = time.time_ns()
    with BoardEmulator(sensor=True, motor=True, realtime=True) as emu:
        emu.rf(1000, 1900, 1500)  # autonomous, trigger held
        emu.sonar(3, 1.25)
        outcome = app.run(app.RunConfig(behaviour=str(behaviour), time_limit=30.0, record=str(folder),
                                        record_flush=RECORD_FLUSH),
                          backend=HardwareBackend(emu.port, wheel_radius=WHEEL_RADIUS), on_start=look_mid_run)
    assert outcome.final_state == "parar"
    assert "at" in mid_run and "error" not in mid_run, mid_run
    # mid-run: everything up to the last flush (at most a second old) was already on the disk
    assert "cut short" in mid_run["broken"]
    assert mid_run["odom"] and mid_run["at"] - mid_run["odom"][-1] <= RECORD_FLUSH + 0.2
    # at the end: the whole run, as the boards reported it
    bag = open_bag(folder)
    assert bag.broken is None and bag.metadata["backend"] == "hardware"
    # a field day's bag carries the day's dates (not 1970): log times and header stamps are Unix times
    origin = int(bag.metadata["clock_origin_ns"])
    assert started_ns <= origin <= bag.start_ns <= bag.end_ns <= time.time_ns()
    _, _, logged_ns, first_odom = next(bag.raw({"/odom"}))
    stamp_ns = first_odom.header.stamp.sec * 1_000_000_000 + first_odom.header.stamp.nanosec
    assert origin <= stamp_ns <= logged_ns
    by_topic: dict[str, list] = {}
    for r in readings(bag):
        by_topic.setdefault(r.topic, []).append(r.message)
        assert 0 <= r.time <= 30.0 and 0 <= getattr(r.message, "stamp", 0.0) <= 30.0  # read back: the run's seconds
    assert {"/odom", "/link", "/rf", "/bumper", "/buttons", "/cmd_vel", "/wheels/setpoint", "/sonar/us3"} <= set(by_topic)
    assert any(abs(m.range - 1.25) <= 0.003 for m in by_topic["/sonar/us3"])
    assert 0.45 < by_topic["/odom"][-1].pose.x < 0.7  # the half metre it drove
    assert any(m.linear == 0.5 for m in by_topic["/cmd_vel"])
    assert math.isclose(outcome.as_dict()["recording"]["messages"], sum(map(len, by_topic.values())), rel_tol=0.01)
    # the field day's bag replays: the recorded behaviour on the boards' readings, on the virtual clock
    report = tmp_path / "replay.json"
    assert main(["replay", str(folder), "--quiet", "--report", str(report)]) == 0
    replayed = json.loads(report.read_text())
    # the replay ends as the run did, at rest in its final state: on its own ticks, within one 0.25 s
    # look at the rest (the run's were on the wall clock), so a few of the last readings may go unreplayed
    assert 0 <= len(by_topic["/odom"]) - replayed["replay"]["replayed"]["/odom"] <= 20
    assert [t["to"] for t in replayed["transitions"]] == [t["to"] for t in outcome.as_dict()["transitions"]]


def test_a_hardware_run_records_by_default_to_a_new_timestamped_folder(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    first = default_record_path()
    first.mkdir()
    second = default_record_path()
    assert first.parent == second.parent == Path("bags") and first != second
    assert first.name.startswith("run-") and len(first.name) == len("run-20260101-120000")
