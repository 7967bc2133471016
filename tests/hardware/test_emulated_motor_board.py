"""The real motor-board firmware in simavr, driving the harness's motor model
(first order: 7.5 rev/s at full duty, tau = 0.14 s - deliberately not the
nominal 8 rev/s / 0.12 s the gains were designed for) through its PWM and
direction pins and reading its quadrature encoders. Judged on the model's
speed (ground truth), in emulated time."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from robomagellan.hardware import protocol as p
from robomagellan.hardware.emulator import BoardEmulator, MotorSample, seconds

ID = p.DatumId
# The stated performance of the wheel speed loop for a 0 -> 3 rev/s step.
SETTLING_S = 0.30  # within 5 % of the setpoint for good after this long
MAX_OVERSHOOT = 0.10


@pytest.fixture
def motor_board(firmware_built: None) -> Iterator[BoardEmulator]:
    # Unpaced: the setpoints are injected on emulated time, so host speed is irrelevant.
    with BoardEmulator(sensor=False, motor=True) as emulator:
        emulator.trace(1)
        yield emulator


def _setpoints(left: int, right: int) -> bytes:
    return b"\x00" + p.encode_frame(0, [p.Datum(ID.SETPOINT_LEFT, left), p.Datum(ID.SETPOINT_RIGHT, right)])


def _samples_until(emu: BoardEmulator, since: int, duration_s: float) -> list[MotorSample]:
    end = since + int(duration_s * 16e6)
    emu.wait_for(lambda: any(m.cycle >= end for m in emu.motor_samples(since)), 30.0, f"{duration_s} s of motor trace")
    return [m for m in emu.motor_samples(since) if m.cycle <= end]


def _step_metrics(samples: list[MotorSample], start: int, target: float, side: str) -> tuple[float, float]:
    speeds = [(seconds(m.cycle - start), getattr(m, side)) for m in samples]
    overshoot = max(s / target for _, s in speeds) - 1.0
    outside = [t for t, s in speeds if abs(s - target) > 0.05 * abs(target)]
    return overshoot, max(outside, default=0.0)


def test_speed_step_settles_within_the_stated_time_and_overshoot(motor_board: BoardEmulator) -> None:
    start = motor_board.repeat("motor", 2, 20, _setpoints(3000, -2000))
    samples = _samples_until(motor_board, start, 1.0)
    overshoot, settling = _step_metrics(samples, start, 3.0, "left")
    assert overshoot <= MAX_OVERSHOOT, f"left overshoot {overshoot:.1%}"
    assert settling <= SETTLING_S, f"left settled after {settling:.3f} s"
    overshoot, settling = _step_metrics(samples, start, -2.0, "right")
    assert overshoot <= MAX_OVERSHOOT and settling <= SETTLING_S, "the right side drives backwards as well"
    # the board's own measurement agrees with the model once settled
    late = [f for f in motor_board.frames("motor", since=start + int(0.6 * 16e6)) if f.value(ID.MEASURED_LEFT)]
    assert late
    for frame in late:
        assert abs(frame.value(ID.MEASURED_LEFT) - 3000) <= 100
        assert abs(frame.value(ID.MEASURED_RIGHT) + 2000) <= 100
        assert frame.value(ID.DUTY_LEFT) > 0 > frame.value(ID.DUTY_RIGHT)


def test_missing_setpoints_switch_the_motors_off(motor_board: BoardEmulator) -> None:
    start = motor_board.repeat("motor", 2, 20, _setpoints(2500, 2500))
    _samples_until(motor_board, start, 0.5)
    stopped = motor_board.repeat("motor", 2, 20, None)
    samples = _samples_until(motor_board, stopped, 0.3)
    off = [m for m in samples if m.left_duty == 0.0 and m.right_duty == 0.0]
    assert off, "the duty never went to zero"
    # the last setpoint frame left at most 20 ms before `stopped` and took 3 ms
    # on the line; the board allows 100 ms, then switches off on that loop pass
    assert seconds(off[0].cycle - stopped) <= 0.100 + 0.005
    assert all(m.left_duty == 0.0 for m in samples if m.cycle >= off[0].cycle)
    reasons = [f.value(ID.MOTOR_STOP_REASON) for f in motor_board.frames("motor", since=stopped)]
    assert p.StopReason.SETPOINT_TIMEOUT in reasons


def test_a_setpoint_beyond_the_limit_is_clamped_never_obeyed(motor_board: BoardEmulator) -> None:
    motor_board.motor_model(12.0, 0.14)  # a motor that could go much faster than the limit
    start = motor_board.repeat("motor", 2, 20, _setpoints(9000, 0))
    samples = _samples_until(motor_board, start, 1.0)
    assert max(m.left for m in samples) <= p.MAX_SETPOINT_MREV / 1000 * 1.1
    assert abs(samples[-1].left - p.MAX_SETPOINT_MREV / 1000) <= 0.15
    motor_board.wait_for(  # the counters go out once a second
        lambda: any((f.value(ID.MOTOR_RX_OUT_OF_RANGE) or 0) > 0 for f in motor_board.frames("motor", since=start)),
        5.0, "the out-of-range counter",
    )
