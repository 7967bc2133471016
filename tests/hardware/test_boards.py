"""The link and the conversion layer against a scripted fake board.

No port and no emulator: a fake transport stands in for the serial port and
the runtime runs on virtual time, so reconnect back-off, heartbeat timeouts
and stale commands are checked deterministically in milliseconds. The
emulated-board tests cover the same paths against the real firmware.
"""

from __future__ import annotations

import asyncio
import math

import pytest

from robomagellan.executive import topics
from robomagellan.hardware import protocol as p
from robomagellan.hardware.actions import link_ok
from robomagellan.hardware.backend import HardwareBackend
from robomagellan.hardware.boards import BoardsModule
from robomagellan.hardware.conversion import WheelGeometry
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Bool, Diagnostic, Level, RfMode, Twist, float32

from .serial_fakes import FakePort

ID = p.DatumId
PORT = "/dev/ttyFAKE"


class FakeBoard(FakePort):
    """A sensor board that exists when ``present``, answers when ``alive``."""

    def __init__(self) -> None:
        super().__init__()
        self.alive = True
        self.opens = 0
        self.decoder = p.FrameDecoder()
        self.received: list[tuple[float, p.Frame]] = []
        self.status = {ID.SENSOR_STOP_REASON: 0, ID.RF_MODE: 1, ID.RF_TRIGGER: 1, ID.BUMPER: 0, ID.BUTTONS: 0,
                       ID.MOTOR_LINK: 1}
        self._seq = 0

    def opened(self) -> None:
        self.opens += 1
        self.decoder = p.FrameDecoder()

    def written(self, data: bytes) -> None:
        """What the module wrote, decoded into frames and stamped (loop time)."""
        for frame in self.decoder.feed(data):
            self.received.append((asyncio.get_running_loop().time(), frame))

    def send_frame(self, *datums: p.Datum, raw: bytes | None = None) -> None:
        """A frame of ``datums`` (or the bytes ``raw``) to the module, while the port is open."""
        if self.transport is None or self.transport.closed:
            return
        data = raw if raw is not None else p.encode_frame(self._seq, list(datums))
        self._seq += 1
        self.send(data)

    async def serve(self, period: float = 0.1) -> None:
        """Status frames with the board's heartbeat, as the firmware sends them."""
        uptime = 0
        while True:
            if self.alive:
                self.send_frame(p.Datum(ID.HEARTBEAT_SENSOR, uptime), *(p.Datum(k, v) for k, v in self.status.items()))
            uptime += int(period * 1000)
            await asyncio.sleep(period)

    def setpoints(self, since: float = 0.0) -> list[tuple[float, int, int]]:
        out = []
        for t, frame in self.received:
            values = {d.id: d.value for d in frame.datums}
            if t >= since and ID.SETPOINT_LEFT in values:
                out.append((t, values[ID.SETPOINT_LEFT], values[ID.SETPOINT_RIGHT]))
        return out


def _run(board: FakeBoard, script, until: float = 30.0, **params):
    runtime = Runtime(seed=1, simulated=True)
    module = runtime.add_module(BoardsModule, opener=board.open, port=PORT, **params)
    diagnostics: list[Diagnostic] = []
    runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic, diagnostics.append)

    async def main(rt: Runtime):
        server = asyncio.ensure_future(board.serve())
        try:
            return await script(rt, module)
        finally:
            server.cancel()

    result = runtime.run(main, until=until)
    return result, module, diagnostics


def _messages(diagnostics: list[Diagnostic]) -> list[str]:
    return [d.message for d in diagnostics if d.name == "boards"]


def test_heartbeat_both_ways_and_link_up() -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(1.0)
        return rt.bus.latest(topics.LINK).message

    link, module, diagnostics = _run(board, script)
    assert link == Bool(data=True, stamp=link.stamp)
    beats = [d.value for _, f in board.received for d in f.datums if d.id == ID.HEARTBEAT_PI]
    assert 45 <= len(beats) <= 52  # every 20 ms
    assert beats == sorted(beats)
    assert any("answering" in m for m in _messages(diagnostics))


def test_missing_port_backs_off_then_connects_when_it_appears() -> None:
    board = FakeBoard()
    board.present = False

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(6.0)
        down = rt.bus.latest(topics.LINK).message
        board.present = True
        await rt.clock.sleep(3.0)
        return down, rt.bus.latest(topics.LINK).message

    (down, up), module, diagnostics = _run(board, script)
    assert not down.data and up.data
    gaps = [b - a for a, b in zip(board.open_attempts, board.open_attempts[1:])]
    assert gaps[:4] == pytest.approx([0.1, 0.2, 0.4, 0.8])
    assert max(gaps) == pytest.approx(2.0)  # capped
    errors = [m for m in _messages(diagnostics) if m.startswith("cannot open")]
    assert errors[0] == f"cannot open {PORT}: No such file or directory; retrying every 0.1 s to 2 s"
    assert len(errors) < len(board.open_attempts)  # not one diagnostic per attempt
    assert module.link.counters.reconnects == 0  # the first connection is not a reconnection


def test_port_vanishing_mid_run_stops_commanding_and_reconnects() -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        for _ in range(50):
            rt.bus.publish(topics.CMD_VEL, Twist(linear=0.5, stamp=rt.clock.now()))
            await rt.clock.sleep(0.02)
        board.unplug()
        await rt.clock.sleep(0.05)
        lost = rt.bus.latest(topics.LINK).message
        setpoint_while_down = rt.bus.latest(topics.WHEELS_SETPOINT).message
        await rt.clock.sleep(1.0)
        board.present = True
        replugged = rt.clock.now()
        for _ in range(100):
            rt.bus.publish(topics.CMD_VEL, Twist(linear=0.5, stamp=rt.clock.now()))
            await rt.clock.sleep(0.02)
        return lost, setpoint_while_down, rt.bus.latest(topics.LINK).message, replugged

    (lost, while_down, back, replugged), module, diagnostics = _run(board, script)
    assert not lost.data and back.data
    assert while_down.left == 0.0 and while_down.right == 0.0
    assert module.link.counters.reconnects == 1
    assert any(m == f"{PORT} lost: Input/output error; reconnecting" for m in _messages(diagnostics))
    assert any(left > 0 for _, left, _ in board.setpoints(since=replugged))  # commanding again
    assert board.setpoints()[-1][1:] == (0, 0)  # and the shutdown left the wheels stopped


def test_cmd_vel_becomes_wheel_setpoints_in_milli_rev_per_second() -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0.5)
        for _ in range(10):
            rt.bus.publish(topics.CMD_VEL, Twist(linear=0.5, angular=0.5, stamp=rt.clock.now()))
            await rt.clock.sleep(0.02)
        return rt.bus.latest(topics.WHEELS_SETPOINT).message, board.setpoints()[-1]

    (setpoint, (_, left, right)), module, _ = _run(board, script, track_width=0.4)
    # left 0.5 - 0.1 = 0.4 m/s, right 0.6 m/s on 0.06 m wheels
    assert left == round(0.4 / (2 * math.pi * 0.06) * 1000)
    assert right == round(0.6 / (2 * math.pi * 0.06) * 1000)
    assert setpoint.left == pytest.approx(0.4, abs=1e-3) and setpoint.right == pytest.approx(0.6, abs=1e-3)


@pytest.mark.parametrize(
    ("status", "reason"),
    [({ID.RF_TRIGGER: 0}, "dead-man trigger released"), ({ID.RF_MODE: 0}, "manual"),
     ({ID.RF_MODE: 2, ID.RF_TRIGGER: 0}, "dead-man trigger released")],
    ids=["trigger_released", "manual_mode", "no_rc_signal"],
)
def test_the_remote_gates_the_pi_side_too(status: dict[int, int], reason: str) -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0.3)
        board.status.update(status)
        for _ in range(20):
            rt.bus.publish(topics.CMD_VEL, Twist(linear=1.0, stamp=rt.clock.now()))
            await rt.clock.sleep(0.02)
        return module.gate.reason, rt.bus.latest(topics.RF).message, board.setpoints()[-1]

    (gate_reason, rf, last), module, _ = _run(board, script)
    assert reason in gate_reason
    assert last[1:] == (0, 0)
    assert rf.mode is (RfMode.MANUAL if status.get(ID.RF_MODE) == 0 else RfMode.AUTONOMOUS)


def test_stale_cmd_vel_and_a_silent_board_stop_the_wheels() -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0.3)
        rt.bus.publish(topics.CMD_VEL, Twist(linear=1.0, stamp=rt.clock.now()))
        await rt.clock.sleep(0.2)
        moving = board.setpoints()[-1][1]
        await rt.clock.sleep(0.5)  # command_timeout 0.5 s passes
        stale = board.setpoints()[-1][1]
        board.alive = False
        rt.bus.publish(topics.CMD_VEL, Twist(linear=1.0, stamp=rt.clock.now()))
        await rt.clock.sleep(0.5)
        return moving, stale, rt.bus.latest(topics.LINK).message, module.gate.reason

    (moving, stale, link, reason), _, diagnostics = _run(board, script)
    assert moving > 0 and stale == 0
    assert not link.data and reason == "link to the boards lost"
    assert any("no heartbeat from the sensor board" in m for m in _messages(diagnostics))


def test_board_readings_become_the_simulator_topics() -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0.2)
        board.status.update({ID.BUMPER: 1, ID.BUTTONS: p.BUTTON_GREEN})
        board.send_frame(p.Datum(ID.SONAR_3, 1250), p.Datum(ID.SONAR_11, p.SONAR_NO_ECHO), p.Datum(ID.SONAR_6, 4))
        for _ in range(50):  # one second of samples at 1 rev/s forward
            board.send_frame(p.Datum(ID.MEASURED_LEFT, 1000), p.Datum(ID.MEASURED_RIGHT, 1000))
            await rt.clock.sleep(0.02)
        bus = rt.bus
        assert bus.latest("/sonar/us6").message.range == float32(0.02)  # 4 mm: below what an HC-SR04 can tell
        return (bus.latest("/sonar/us3").message, bus.latest("/sonar/us11").message, bus.latest(topics.BUMPER).message,
                bus.latest(topics.BUTTONS).message, bus.latest(topics.WHEELS_MEASURED).message,
                bus.latest(topics.ODOM).message)

    (us3, us11, bumper, buttons, measured, odom), _, _ = _run(board, script)
    assert us3.range == 1.25 and us3.frame_id == "us3" and us3.max_range == 4.0
    assert us11.range == math.inf
    assert bumper.data and buttons.green and not buttons.black
    assert measured.left == pytest.approx(2 * math.pi * 0.06)
    assert odom.pose.x == pytest.approx(50 * 0.02 * 2 * math.pi * 0.06) and odom.pose.y == pytest.approx(0.0)
    assert odom.covariance[0] > 0.0


def test_damaged_and_unknown_input_from_the_board_is_counted_not_fatal() -> None:
    board = FakeBoard()

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0.3)
        good = bytearray(p.encode_frame(99, [p.Datum(ID.SONAR_1, 500)]))
        good[2] ^= 0xFF
        board.send_frame(raw=bytes(good))  # CRC error
        board.send_frame(raw=b"\x09\x01\x02\x00")  # framing error
        board.send_frame(p.Datum(0x7D, 1), p.Datum(ID.SONAR_2, 9_999_999), p.Datum(ID.SETPOINT_LEFT, 5))  # unknown, range, direction
        board.send_frame(p.Datum(ID.SONAR_2, 800))
        await rt.clock.sleep(0.5)
        return rt.bus.latest("/sonar/us2").message, rt.bus.latest(topics.LINK).message

    (us2, link), module, diagnostics = _run(board, script)
    c = module.link.counters
    assert (c.crc_errors, c.framing_errors, c.out_of_range) == (1, 1, 1)
    assert c.unknown_ids == 2  # 0x7D, and a setpoint travelling the wrong way
    assert c.resyncs == 2
    assert us2.range == float32(0.8) and link.data
    assert sum("0x7d" in m for m in _messages(diagnostics)) == 1


def test_board_stop_reasons_and_counters_become_diagnostics() -> None:
    board = FakeBoard()

    board.status[ID.SENSOR_STOP_REASON] = p.StopReason.NO_COMMAND_YET  # as every board starts

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0.3)
        board.status[ID.SENSOR_STOP_REASON] = p.StopReason.HEARTBEAT_LOST
        board.send_frame(p.Datum(ID.PI_RX_FRAMES, 10), p.Datum(ID.PI_RX_CRC_ERRORS, 0))
        await rt.clock.sleep(0.3)
        board.send_frame(p.Datum(ID.PI_RX_FRAMES, 60), p.Datum(ID.PI_RX_CRC_ERRORS, 3))
        board.send_frame(p.Datum(ID.FIRMWARE_VERSION, (1 << 24) | (9 << 16) | (1 << 8)))
        await rt.clock.sleep(0.1)

    _, _, diagnostics = _run(board, script)
    messages = _messages(diagnostics)
    assert "sensor board: motors stopped: the Pi's heartbeat is missing" in messages
    # the board's start, before the first setpoints, is no fault: said, not warned
    assert [d.level for d in diagnostics if d.message == "sensor board: no command received yet"] == [Level.OK]
    assert [d.level for d in diagnostics if "heartbeat is missing" in d.message] == [Level.WARN]
    assert "the boards counted 3 damaged frames from the Pi (CRC) in the last second" in messages
    assert any("protocol 9" in m and "reflash" in m for m in messages)
    assert any(d.level is Level.ERROR and "protocol 9" in d.message for d in diagnostics)


def test_link_ok_condition_reads_the_link_topic() -> None:
    runtime = Runtime(simulated=True)

    class Ctx:
        pass

    ctx = Ctx()
    ctx.runtime = runtime

    async def main(rt: Runtime):
        before = link_ok(ctx)
        rt.bus.publish(topics.LINK, Bool(data=True))
        up = link_ok(ctx)
        await rt.clock.sleep(1.0)  # nobody refreshed it
        stale = link_ok(ctx)
        rt.bus.publish(topics.LINK, Bool(data=False))
        return before, up, stale, link_ok(ctx)

    assert runtime.run(main) == (False, True, False, False)


def test_hardware_backend_needs_the_wall_clock() -> None:
    backend = HardwareBackend("/dev/ttyACM0", course={"final.latitude": 37.66})
    with pytest.raises(ValueError, match="wall clock"):
        backend.install(Runtime(simulated=True))
    runtime = Runtime(simulated=False)
    backend.install(runtime)
    assert runtime.module_named("boards").params["port"] == "/dev/ttyACM0"
    assert backend.course_variables() == {"final.latitude": 37.66}
    assert backend.summary()["state"] == "closed"


def test_geometry_clamps_to_the_motor_limit() -> None:
    g = WheelGeometry(0.06, 0.4)
    assert g.setpoint(g.max_speed * 3) == (p.MAX_SETPOINT_MREV, True)
    assert g.setpoint(-1.0) == (round(-1.0 / (2 * math.pi * 0.06) * 1000), False)


def test_a_silent_motor_board_is_reported_once_the_boards_have_booted() -> None:
    board = FakeBoard()
    board.status[ID.MOTOR_LINK] = 0

    async def script(rt: Runtime, module: BoardsModule):
        await rt.clock.sleep(0)
        first_odom = rt.bus.latest(topics.ODOM).message  # the origin, before the board answers
        seen: list[Diagnostic] = []
        rt.bus.listen(topics.DIAGNOSTICS, Diagnostic, seen.append)
        await rt.clock.sleep(0.5)
        early = [m for m in _messages(seen) if "motor board does not answer" in m]
        await rt.clock.sleep(1.5)
        return first_odom, early

    (first_odom, early), _, diagnostics = _run(board, script)
    assert first_odom is not None and first_odom.pose.x == 0.0
    assert early == []  # uptime under a second: both boards are still starting
    assert sum("motor board does not answer" in m for m in _messages(diagnostics)) == 1
