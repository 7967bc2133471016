"""The Pi's end of the link at its simplest, for the firmware tests."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import serial

from robomagellan.hardware import protocol as p


class PiStandIn:
    """The Pi's end of the link at its simplest, for firmware tests.

    A thread that writes a heartbeat and the wheel setpoints every 20 ms
    over the emulator's pty (raw pyserial, no runtime) and decodes every
    frame the board sends back. The real link is tested on its own.
    """

    def __init__(self, port: str) -> None:
        self.serial = serial.Serial(port, 115200, timeout=0.005)
        self.decoder = p.FrameDecoder()
        self.latest: dict[int, int] = {}
        self.setpoints: tuple[int, int] | None = (0, 0)
        self.heartbeat = True
        self.sending = True
        self.extra: list[p.Datum] = []
        self._seq = 0
        self._lock = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pi-stand-in", daemon=True)
        self.serial.write(b"\x00")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                datums = list(self.extra)
                self.extra.clear()
                if self.sending and self.heartbeat:
                    datums.append(p.Datum(p.DatumId.HEARTBEAT_PI, self._seq & 0x7FFFFFFF))
                if self.sending and self.setpoints is not None:
                    datums += [p.Datum(p.DatumId.SETPOINT_LEFT, self.setpoints[0]),
                               p.Datum(p.DatumId.SETPOINT_RIGHT, self.setpoints[1])]
            if datums:
                self.serial.write(p.encode_frame(self._seq, datums))
                self._seq += 1
            deadline = time.monotonic() + 0.02
            while time.monotonic() < deadline:
                for frame in self.decoder.feed(self.serial.read(4096)):
                    with self._lock:
                        for d in frame.datums:
                            self.latest[d.id] = d.value
                        self._lock.notify_all()

    def write_raw(self, data: bytes) -> None:
        self.serial.write(data)

    def send_once(self, *datums: p.Datum) -> None:
        with self._lock:
            self.extra.extend(datums)

    def wait_value(self, datum_id: int, accept: Callable[[int], bool], timeout: float = 3.0) -> int:
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                value = self.latest.get(datum_id)
                if value is not None and accept(value):
                    return value
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    name = p.DATUMS[datum_id].name
                    raise AssertionError(f"{name} never satisfied the test (last value {value})")
                self._lock.wait(remaining)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.serial.close()
