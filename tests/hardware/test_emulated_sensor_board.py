"""The real sensor-board firmware in simavr: what reaches the motor board and
the Pi. Stop latencies are measured on the emulator's cycle counter
(emulated time), not on the wall clock."""

from __future__ import annotations

import pytest

from robomagellan.hardware import protocol as p
from robomagellan.hardware.emulator import BoardEmulator, CapturedFrame, seconds

from .pi_stand_in import PiStandIn

ID = p.DatumId
AUTONOMOUS_HELD = (1000, 1900, 1500)  # mode switch autonomous, trigger held, steering centred


def _forwarded(frame: CapturedFrame) -> tuple[int, int] | None:
    left, right = frame.value(ID.SETPOINT_LEFT), frame.value(ID.SETPOINT_RIGHT)
    return None if left is None or right is None else (left, right)


def _wait_forwarded(emu: BoardEmulator, wanted: tuple[int, int], since: int = 0, timeout: float = 3.0) -> CapturedFrame:
    found: list[CapturedFrame] = []

    def seen() -> bool:
        for f in emu.frames("sensor", since=since):
            if _forwarded(f) == wanted:
                found.append(f)
                return True
        return False

    emu.wait_for(seen, timeout, f"setpoints {wanted} on the motor link")
    return found[0]


def test_setpoints_pass_only_with_the_trigger_held(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.setpoints = (1500, -700)
    pi.wait_value(ID.SENSOR_STOP_REASON, lambda v: v == p.StopReason.RF_SIGNAL_LOST)
    assert all(_forwarded(f) in (None, (0, 0)) for f in sensor_board.frames("sensor"))
    sensor_board.rf(*AUTONOMOUS_HELD)
    _wait_forwarded(sensor_board, (1500, -700))
    pi.wait_value(ID.SENSOR_STOP_REASON, lambda v: v == p.StopReason.DRIVING)
    pi.wait_value(ID.RF_TRIGGER, lambda v: v == 1)
    pi.wait_value(ID.RF_CH2, lambda v: abs(v - 1900) <= 8)


def test_releasing_the_trigger_stops_the_motors_within_100_ms(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.setpoints = (2000, 2000)
    sensor_board.rf(*AUTONOMOUS_HELD)
    _wait_forwarded(sensor_board, (2000, 2000))
    released = sensor_board.rf(1000, 1500, 1500)
    stop = _wait_forwarded(sensor_board, (0, 0), since=released)
    latency = seconds(stop.cycle - released)
    assert latency <= 0.100, f"stopped {latency * 1000:.1f} ms after the release"
    pi.wait_value(ID.SENSOR_STOP_REASON, lambda v: v == p.StopReason.TRIGGER_RELEASED)


@pytest.mark.parametrize("setpoints_keep_coming", [False, True], ids=["pi_silent", "setpoints_without_heartbeat"])
def test_a_missing_heartbeat_stops_the_motors_within_100_ms(
    sensor_board: BoardEmulator, pi: PiStandIn, setpoints_keep_coming: bool
) -> None:
    pi.setpoints = (1800, 1200)
    sensor_board.rf(*AUTONOMOUS_HELD)
    driving = _wait_forwarded(sensor_board, (1800, 1200))
    if setpoints_keep_coming:
        pi.heartbeat = False
    else:
        pi.sending = False
    stop = _wait_forwarded(sensor_board, (0, 0), since=driving.cycle)
    heartbeats = [f for f in sensor_board.frames("sensor", received=True) if f.value(ID.HEARTBEAT_PI) is not None]
    last = max(f.cycle for f in heartbeats if f.cycle < stop.cycle)
    latency = seconds(stop.cycle - last)
    assert latency <= 0.100, f"stopped {latency * 1000:.1f} ms after the last heartbeat"
    assert latency >= 0.060, "stopped before the heartbeat could have been missed"
    pi.wait_value(ID.SENSOR_STOP_REASON, lambda v: v == p.StopReason.HEARTBEAT_LOST)


def test_rc_signal_loss_stops_the_motors(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.setpoints = (1000, 1000)
    sensor_board.rf(*AUTONOMOUS_HELD)
    _wait_forwarded(sensor_board, (1000, 1000))
    lost = sensor_board.rf(0, 0, 0)  # receiver out of range: no pulses at all
    stop = _wait_forwarded(sensor_board, (0, 0), since=lost)
    assert seconds(stop.cycle - lost) <= 0.120  # 20 ms frame + 80 ms timeout + slack
    pi.wait_value(ID.RF_MODE, lambda v: v == p.RfModeValue.NO_SIGNAL)
    pi.wait_value(ID.SENSOR_STOP_REASON, lambda v: v == p.StopReason.RF_SIGNAL_LOST)


def test_manual_mode_drives_from_the_remote_and_ignores_the_pi(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.setpoints = (-3000, -3000)
    sensor_board.rf(1900, 1900, 1500)  # manual, throttle fully forward
    _wait_forwarded(sensor_board, (2000, 2000))  # kManualMaxMrev on both sides
    sensor_board.rf(1900, 1500, 1900)  # throttle neutral, steering full right: spin on the spot
    _wait_forwarded(sensor_board, (2000, -2000))
    pi.wait_value(ID.RF_MODE, lambda v: v == p.RfModeValue.MANUAL)
    pi.wait_value(ID.SENSOR_STOP_REASON, lambda v: v == p.StopReason.MANUAL_MODE)


def test_sonar_distances_come_back_in_millimetres(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    distances = {1: 0.35, 4: None, 6: 1.8, 9: 2.5, 11: 3.2}
    for number, metres in distances.items():
        sensor_board.sonar(number, metres)
    for number, metres in distances.items():
        ident = ID.SONAR_1 + number - 1
        if metres is None:
            pi.wait_value(ident, lambda v: v == p.SONAR_NO_ECHO)
        else:
            expected = round(metres * 1000)
            pi.wait_value(ident, lambda v, e=expected: abs(v - e) <= 3)
    pings = sensor_board.query()
    assert all(int(pings[f"pings{k}"]) >= 1 for k in range(1, 12)), "every sonar is fired in turn"


def test_bumper_and_buttons_are_reported(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.wait_value(ID.BUTTONS, lambda v: v == 0)
    sensor_board.switch("green", True)
    pi.wait_value(ID.BUTTONS, lambda v: v == p.BUTTON_GREEN)
    sensor_board.switch("bumper", True)
    pi.wait_value(ID.BUMPER, lambda v: v == 1)
    sensor_board.switch("green", False)
    sensor_board.switch("black", True)
    pi.wait_value(ID.BUTTONS, lambda v: v == p.BUTTON_BLACK)


def test_bad_input_is_counted_and_the_stream_recovers(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.setpoints = (1200, 1200)
    sensor_board.rf(*AUTONOMOUS_HELD)
    _wait_forwarded(sensor_board, (1200, 1200))
    good = bytearray(p.encode_frame(200, [p.Datum(ID.HEARTBEAT_PI, 1)]))
    good[2] ^= 0x40  # the identifier byte: still valid COBS, wrong CRC
    pi.write_raw(bytes(good))
    pi.write_raw(b"\x07\x33\x00")  # COBS claims more bytes than the frame has: framing error
    pi.write_raw(p.encode_frame(201, [p.Datum(0x7E, 5)]))  # an identifier nobody defined
    pi.send_once(p.Datum(ID.SETPOINT_LEFT, 99_999))  # far beyond the motor's limit
    pi.wait_value(ID.PI_RX_CRC_ERRORS, lambda v: v >= 1)
    pi.wait_value(ID.PI_RX_FRAMING_ERRORS, lambda v: v >= 1)
    pi.wait_value(ID.PI_RX_UNKNOWN_IDS, lambda v: v >= 1)
    pi.wait_value(ID.PI_RX_OUT_OF_RANGE, lambda v: v >= 1)
    # the clamped setpoint may have been forwarded once; never the raw value
    assert all((_forwarded(f) or (0, 0))[0] <= p.MAX_SETPOINT_MREV for f in sensor_board.frames("sensor"))
    # and the valid stream carries on
    since = sensor_board.query()["cycle"]
    _wait_forwarded(sensor_board, (1200, 1200), since=int(since))


def test_motor_board_datums_are_relayed_to_the_pi(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    motor_frame = p.encode_frame(0, [p.Datum(ID.HEARTBEAT_MOTOR, 77), p.Datum(ID.MEASURED_LEFT, 2345),
                                     p.Datum(ID.MEASURED_RIGHT, -1234), p.Datum(ID.MOTOR_STOP_REASON, 0)])
    sensor_board.repeat("sensor", 2, 20, b"\x00" + motor_frame)
    pi.wait_value(ID.MEASURED_LEFT, lambda v: v == 2345)
    pi.wait_value(ID.MEASURED_RIGHT, lambda v: v == -1234)
    pi.wait_value(ID.MOTOR_LINK, lambda v: v == 1)
    sensor_board.repeat("sensor", 2, 20, None)
    pi.wait_value(ID.MOTOR_LINK, lambda v: v == 0, timeout=2.0)


def test_echo_requests_are_answered(sensor_board: BoardEmulator, pi: PiStandIn) -> None:
    pi.send_once(p.Datum(ID.ECHO_REQUEST, -424242))
    pi.wait_value(ID.ECHO_REPLY, lambda v: v == -424242)
    version = p.FirmwareVersion.unpack(pi.wait_value(ID.FIRMWARE_VERSION, lambda v: v > 0))
    assert version.board == p.BoardKind.SENSOR and version.protocol == p.PROTOCOL_VERSION
