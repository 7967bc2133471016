"""The whole executive level end to end, on the wall clock.

The runtime with the HardwareBackend talks over the emulator's pty to the
real sensor-board firmware, wired to the real motor-board firmware, which
drives the harness's motor models. What the wheels do is judged on the
models (ground truth) and in emulated cycles; what the upper levels see is
judged on the bus.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path

from robomagellan import app
from robomagellan.executive import topics
from robomagellan.hardware import HardwareBackend
from robomagellan.hardware.emulator import BoardEmulator, seconds
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Diagnostic, Twist

WHEEL_RADIUS = 0.06


async def _until(rt: Runtime, condition: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = rt.clock.now() + timeout
    while not condition():
        assert rt.clock.now() < deadline, f"timed out waiting for {what}"
        await rt.clock.sleep(0.02)


def _link_is(rt: Runtime, up: bool) -> Callable[[], bool]:
    def check() -> bool:
        link = rt.bus.latest(topics.LINK).message
        return link is not None and link.data == up

    return check


def _end_of_steady_drive(emu: BoardEmulator, before: int, hold: float) -> int | None:
    """The cycle ending the last stretch (before cycle ``before``) of at least ``hold`` emulated seconds in
    which the sensor board forwarded a non-zero setpoint to the motor board every forward period."""
    frames = [f for f in emu.frames("sensor") if f.cycle < before and f.value(0) is not None]
    found, start, last = None, None, None
    for f in frames:
        driving = f.value(0) != 0
        if not driving or (last is not None and seconds(f.cycle - last) > 0.06):  # three 20 ms periods
            start = None
        if driving:
            start = f.cycle if start is None else start
            if seconds(f.cycle - start) >= hold:
                found = f.cycle
        last = f.cycle
    return found


def test_cmd_vel_turns_the_emulated_wheels_and_the_sensors_come_back(firmware_built: None) -> None:
    with BoardEmulator(sensor=True, motor=True, realtime=True) as emu:
        emu.trace(5)
        emu.rf(1000, 1900, 1500)  # autonomous, trigger held
        emu.sonar(3, 1.25)
        runtime = Runtime(simulated=False)
        HardwareBackend(emu.port, wheel_radius=WHEEL_RADIUS).install(runtime)

        async def main(rt: Runtime):
            await _until(rt, _link_is(rt, True), 10.0, "the link")
            # Driven for 1.5 s, until the odometry has 0.3 m and the setpoints have flowed for half a second
            # on end: a loaded machine runs the emulated boards slower than the wall clock (and can starve
            # this process past the boards' setpoint timeout), so both are waited for, not assumed.
            start = rt.clock.now()
            while True:
                rt.bus.publish(topics.CMD_VEL, Twist(linear=0.3, stamp=rt.clock.now()))
                await rt.clock.sleep(0.05)
                odom = rt.bus.latest(topics.ODOM)
                if (rt.clock.now() - start >= 1.5 and odom is not None and odom.message.pose.x >= 0.3
                        and _end_of_steady_drive(emu, 2**63, hold=0.5) is not None):
                    break
                assert rt.clock.now() - start < 60.0, "the emulated robot did not drive steadily in 60 s"
            driving = (rt.bus.latest(topics.WHEELS_MEASURED).message, rt.bus.latest(topics.ODOM).message,
                       rt.bus.latest("/sonar/us3").message, rt.bus.latest(topics.RF).message)
            released = emu.rf(1000, 1500, 1500)
            let_go = rt.clock.now()
            while rt.clock.now() - let_go < 1.0:
                rt.bus.publish(topics.CMD_VEL, Twist(linear=0.3, stamp=rt.clock.now()))
                await rt.clock.sleep(0.05)
            return driving, released, rt.bus.latest(topics.RF).message

        (measured, odom, us3, rf), released, rf_after = runtime.run(main, until=30.0)

        target = 0.3 / (2 * math.pi * WHEEL_RADIUS)  # rev/s
        # The wheels hold the target once the drive's setpoints have reached the motor board for 0.5 s
        # without a stop. On an idle machine that is the whole drive; on an overloaded one the Pi's own
        # process can miss the boards' 80 ms setpoint timeout, and the firmware rightly stops the motors
        # meanwhile: the speed is judged at the end of the last uninterrupted half second.
        steady = _end_of_steady_drive(emu, released, hold=0.5)
        assert steady is not None, "the drive's setpoints never reached the motor board for 0.5 s on end"
        held = max((m for m in emu.motor_samples() if m.cycle <= steady), key=lambda m: m.cycle)
        assert abs(held.left - target) < 0.05 * target and abs(held.right - target) < 0.05 * target
        assert abs(measured.left - 0.3) < 0.02 and abs(measured.right - 0.3) < 0.02
        assert odom.pose.x >= 0.3 and abs(odom.pose.y) < 0.02  # straight
        assert abs(us3.range - 1.25) <= 0.003
        assert rf.trigger and not rf_after.trigger

        # the trigger let go: the motor board gets zero, and stops driving, within 100 ms of emulated time
        zero = next(f for f in emu.frames("sensor", since=released) if f.value(0) == 0 and f.value(1) == 0)
        assert seconds(zero.cycle - released) <= 0.100
        braking = next(m for m in emu.motor_samples(since=released) if m.left_duty <= 0 and m.right_duty <= 0)
        assert seconds(braking.cycle - released) <= 0.100
        stopped = next(m for m in emu.motor_samples(since=released) if abs(m.left) < 0.05 * target)
        assert seconds(stopped.cycle - released) <= 0.5


def test_the_link_survives_the_board_vanishing_and_coming_back(firmware_built: None, tmp_path: Path) -> None:
    port = tmp_path / "ttyROBOT"  # a stable name, as a udev rule would give the board
    first = BoardEmulator(sensor=True, realtime=True).start()
    os.symlink(first.port, port)
    diagnostics: list[Diagnostic] = []
    runtime = Runtime(simulated=False)
    runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic, diagnostics.append)
    HardwareBackend(str(port)).install(runtime)
    second: list[BoardEmulator] = []

    async def main(rt: Runtime):
        await _until(rt, _link_is(rt, True), 10.0, "the link")
        first.kill()  # the USB cable pulled: the board's device and the udev name pointing at it go
        port.unlink()  # (the dead pty's number is free for any process on the machine to take meanwhile)
        await _until(rt, _link_is(rt, False), 2.0, "the link to drop")
        setpoint_down = rt.bus.latest(topics.WHEELS_SETPOINT).message
        ticks_before = rt.bus.topics()[topics.WHEELS_SETPOINT]["published"]
        await rt.clock.sleep(1.0)
        alive = rt.bus.topics()[topics.WHEELS_SETPOINT]["published"] > ticks_before  # the runtime kept going
        replacement = BoardEmulator(sensor=True, realtime=True).start()
        second.append(replacement)
        os.symlink(replacement.port, port)
        await _until(rt, _link_is(rt, True), 10.0, "the link to come back")
        return setpoint_down, alive, rt.module_named("boards").link.counters.reconnects

    try:
        setpoint_down, alive, reconnects = runtime.run(main, until=40.0)
    finally:
        first.close()
        for emulator in second:
            emulator.close()
    assert setpoint_down.left == 0.0 and setpoint_down.right == 0.0
    assert alive
    assert reconnects == 1
    messages = [d.message for d in diagnostics if d.name == "boards"]
    lost = next(k for k, m in enumerate(messages) if m.startswith(f"{port} lost: "))
    assert any(m.startswith(f"cannot open {port}: No such file or directory") for m in messages[lost:])
    assert f"sensor board answering on {port}" in messages[lost:]


def test_a_port_that_does_not_exist_is_a_diagnostic_not_a_crash() -> None:
    runtime = Runtime(simulated=False)
    diagnostics: list[Diagnostic] = []
    runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic, diagnostics.append)
    HardwareBackend("/dev/ttyDOES_NOT_EXIST").install(runtime)

    async def main(rt: Runtime):
        await rt.clock.sleep(0.5)
        rt.bus.publish(topics.CMD_VEL, Twist(linear=1.0, stamp=rt.clock.now()))
        await rt.clock.sleep(0.1)
        return rt.bus.latest(topics.LINK).message, rt.bus.latest(topics.WHEELS_SETPOINT).message

    link, setpoint = runtime.run(main, until=5.0)
    assert not link.data
    assert setpoint.left == 0.0 and setpoint.right == 0.0
    assert not runtime.module_named("boards").failed
    assert diagnostics[0].message.startswith("cannot open /dev/ttyDOES_NOT_EXIST: No such file or directory")


DRIVE_HALF_A_METRE = """\
@Actions
+ mudar_estado : change_state
+ definir_odometria : set_odometry
+ definir_velocidade : set_velocity

@Conditions
+ odometria_x_maior : odometry_x_bigger

@States
+ inicio
+ andar
+ parar

@FSM
+ inicio
    definir_odometria(x: 0, y: 0)
    mudar_estado(next: andar)
+ andar
    definir_velocidade(x: 0.5, angular: 0)
    odometria_x_maior(value: 0.5) >> definir_velocidade(x: 0, angular: 0) && mudar_estado(next: parar)
+ parar
    definir_velocidade(x: 0, angular: 0)
"""


def test_a_behaviour_file_drives_the_emulated_robot(firmware_built: None, tmp_path: Path) -> None:
    """``run --hardware``: the same behaviour file, the boards instead of the simulator.

    ``app.run`` gives the hardware backend a wall-clock runtime
    (``HardwareBackend.simulated`` is False).
    """
    behaviour = tmp_path / "drive.fsm"
    behaviour.write_text(DRIVE_HALF_A_METRE, encoding="utf-8")
    with BoardEmulator(sensor=True, motor=True, realtime=True) as emu:
        emu.trace(5)
        emu.rf(1000, 1900, 1500)
        outcome = app.run(app.RunConfig(behaviour=str(behaviour), time_limit=15.0),
                          backend=HardwareBackend(emu.port, wheel_radius=WHEEL_RADIUS))
        samples = emu.motor_samples()
    assert outcome.final_state == "parar" and outcome.end_reason == "settled"
    assert outcome.backend == "hardware" and outcome.ground_truth["state"] in ("up", "closed")
    # ground truth: the distance the modelled wheels rolled
    rolled = sum(0.5 * (a.left + a.right) * seconds(b.cycle - a.cycle) for a, b in zip(samples, samples[1:]))
    rolled *= 2 * math.pi * WHEEL_RADIUS
    assert 0.5 < rolled < 0.65, f"the wheels rolled {rolled:.3f} m"
    assert abs(samples[-1].left) < 0.02 and abs(samples[-1].right) < 0.02  # and stopped
