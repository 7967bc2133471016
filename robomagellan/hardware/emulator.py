"""Drive the board emulator: the real firmware running in simavr.

``firmware/build/board_emulator`` (built by ``make -C firmware``) runs the
sensor board and/or the motor board firmware with models of their wiring and
puts the sensor board's USB serial port on a pseudo-terminal: point a
:class:`~robomagellan.hardware.link.SerialLink` (or ``run --hardware``) at
:attr:`BoardEmulator.port` and the Pi side cannot tell it from a board.

This class talks to the harness's stdin/stdout: commands that move the
emulated world (RC sticks, sonar distances, switches, bytes injected into
the inter-board UART) and events out of it (every frame a board sends on its
UART2, motor-model traces), all stamped with the emulator's cycle counter so
tests measure *emulated* time, whatever the host's speed.

Used by the tests and ``benchmarks/link_bench.py``; also handy by hand::

    python -m robomagellan.hardware.emulator --sensor --motor
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .protocol import Datum, FrameDecoder

FREQUENCY = 16_000_000
FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
BUILD_DIR = FIRMWARE_DIR / "build"
SENSOR_ELF = BUILD_DIR / "sensor_board.elf"
MOTOR_ELF = BUILD_DIR / "motor_board.elf"
HARNESS = BUILD_DIR / "board_emulator"


class EmulatorError(RuntimeError):
    """The emulator could not be built, started, or refused a command."""


def build_firmware(target: str = "all") -> None:
    """``make -C firmware <target>``; raises EmulatorError with make's output."""
    if not (FIRMWARE_DIR / "Makefile").is_file():
        raise EmulatorError(f"{FIRMWARE_DIR} not found: the emulator needs a source checkout")
    jobs = f"-j{os.cpu_count() or 1}"
    result = subprocess.run(["make", "-s", jobs, "-C", str(FIRMWARE_DIR), target], capture_output=True, text=True)
    if result.returncode != 0:
        raise EmulatorError(f"make -C firmware {target} failed:\n{result.stdout}\n{result.stderr}")


def seconds(cycles: int) -> float:
    """Emulated seconds for a cycle count."""
    return cycles / FREQUENCY


@dataclass(frozen=True, slots=True)
class CapturedFrame:
    """A frame a board sent (``received`` False) or received, at emulated ``cycle``."""

    board: str
    uart: int
    cycle: int
    raw: bytes
    datums: tuple[Datum, ...]
    received: bool = False

    def value(self, datum_id: int) -> int | None:
        for d in self.datums:
            if d.id == datum_id:
                return d.value
        return None


@dataclass(frozen=True, slots=True)
class MotorSample:
    """The motor model's ground truth at emulated ``cycle``."""

    cycle: int
    left: float  # rev/s
    right: float
    left_duty: float  # -1 .. 1
    right_duty: float


def first_on_the_cpu() -> None:
    """The emulated boards are microcontrollers of their own on the robot: nothing on the Pi slows them. On a
    loaded host the emulator gets the CPU before the other processes (a lower nice value, where the user
    may set one), so a starved host starves the Pi's software - whose failures the boards must catch - and
    not the boards themselves; where it may not, it runs as it is. A bench test that stands in for the
    Pi as a whole machine of its own gives the Pi's process the same (``preexec_fn``)."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)
    except OSError:
        pass


class BoardEmulator:
    """One ``board_emulator`` process. Use as a context manager."""

    def __init__(self, *, sensor: bool = True, motor: bool = False, realtime: bool = False) -> None:
        if not (sensor or motor):
            raise ValueError("emulate the sensor board, the motor board, or both")
        needed = [HARNESS] + [SENSOR_ELF] * sensor + [MOTOR_ELF] * motor
        for path in needed:
            if not path.is_file():
                raise EmulatorError(f"{path} is missing: run make -C firmware")
        args = [str(HARNESS)]
        if sensor:
            args += ["--sensor", str(SENSOR_ELF)]
        if motor:
            args += ["--motor", str(MOTOR_ELF)]
        if realtime:
            args.append("--realtime")
        self._args = args
        self._process: subprocess.Popen[str] | None = None
        self._lock = threading.Condition()
        self._frames: list[CapturedFrame] = []
        self._motor: list[MotorSample] = []
        self._replies: list[str] = []
        self._decoders: dict[tuple[str, str, int], FrameDecoder] = {}
        self.port: str = ""
        self.stderr_tail: list[str] = []

    # Life cycle ----------------------------------------------------------

    def start(self, timeout: float = 10.0) -> "BoardEmulator":
        self._process = subprocess.Popen(
            self._args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
            preexec_fn=first_on_the_cpu,
        )
        threading.Thread(target=self._read_stdout, name="board-emulator-stdout", daemon=True).start()
        threading.Thread(target=self._read_stderr, name="board-emulator-stderr", daemon=True).start()
        ready = self._wait_reply(lambda line: line.startswith("ready "), timeout)
        fields = dict(part.split("=", 1) for part in ready.split()[2:] if "=" in part)
        self.port = fields.get("pty", "-")
        return self

    def close(self) -> None:
        """End the process (closing its stdin ends it; killed by pid if it lingers)."""
        process = self._process
        if process is None:
            return
        self._process = None
        try:
            if process.stdin:
                process.stdin.close()
        except OSError:
            pass
        try:
            process.wait(timeout=3)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=3)

    def kill(self) -> None:
        """End the process at once, as a board being unplugged."""
        if self._process is not None:
            self._process.kill()
            self._process.wait(timeout=3)
            self._process = None

    def __enter__(self) -> "BoardEmulator":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    # Commands ------------------------------------------------------------

    def _send(self, text: str) -> int:
        """Write one command line; returns how many replies came before it."""
        if self._process is None or self._process.stdin is None:
            raise EmulatorError("the emulator is not running")
        with self._lock:
            start = len(self._replies)
        self._process.stdin.write(text + "\n")
        self._process.stdin.flush()
        return start

    def command(self, text: str, timeout: float = 5.0) -> int:
        """Send one command; returns the emulated cycle at which it took effect."""
        start = self._send(text)
        reply = self._wait_reply(lambda line: line.endswith(" " + text) or line == f"error cannot do: {text}",
                                 timeout, start)
        if reply.startswith("error"):
            raise EmulatorError(f"the emulator refused {text!r}")
        return int(reply.split()[1])

    def rf(self, mode_us: int, trigger_us: int, steering_us: int) -> int:
        """RC receiver pulse widths (0 = that channel silent)."""
        return self.command(f"rf {mode_us} {trigger_us} {steering_us}")

    def sonar(self, number: int, metres: float | None) -> int:
        """Put an obstacle at ``metres`` in front of sonar ``number`` (1..11); None: nothing in range."""
        return self.command(f"sonar {number} {'none' if metres is None else f'{metres:.4f}'}")

    def switch(self, name: str, pressed: bool) -> int:
        return self.command(f"switch {name} {int(pressed)}")

    def inject(self, board: str, uart: int, data: bytes) -> int:
        return self.command(f"inject {board} {uart} {data.hex()}")

    def repeat(self, board: str, uart: int, period_ms: float, data: bytes | None) -> int:
        return self.command(f"repeat {board} {uart} {period_ms:g} {'off' if data is None else data.hex()}")

    def motor_model(self, gain: float, tau: float) -> int:
        return self.command(f"motor {gain:g} {tau:g}")

    def trace(self, period_ms: float) -> int:
        return self.command(f"trace {period_ms:g}")

    def query(self) -> dict[str, str]:
        """The harness's state line: ``cycle``, per-board cycles, sonar pings, model speeds."""
        start = self._send("query")
        line = self._wait_reply(lambda line: line.startswith("state "), 5.0, start)
        fields = dict(part.split("=", 1) for part in line.split()[2:])
        fields["cycle"] = line.split()[1]
        return fields

    # Events --------------------------------------------------------------

    def frames(self, board: str | None = None, since: int = 0, received: bool = False) -> list[CapturedFrame]:
        """Frames ``board`` sent on its UART2 (or, ``received``, got from the Pi) since cycle ``since``."""
        with self._lock:
            return [
                f
                for f in self._frames
                if f.cycle >= since and f.received == received and (board is None or f.board == board)
            ]

    def motor_samples(self, since: int = 0) -> list[MotorSample]:
        with self._lock:
            return [m for m in self._motor if m.cycle >= since]

    def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Wait (wall clock) until ``predicate()`` holds; EmulatorError naming ``what`` if not."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self.running:
                    raise EmulatorError(f"timed out after {timeout} s waiting for {what}; "
                                        f"stderr: {self.stderr_tail[-5:]}")
                self._lock.wait(min(remaining, 0.05))

    # Internals -----------------------------------------------------------

    def _wait_reply(self, match: Callable[[str], bool], timeout: float, start: int = 0) -> str:
        found: list[str] = []

        def seen() -> bool:
            for line in self._replies[start:]:
                if match(line):
                    found.append(line)
                    return True
            return False

        self.wait_for(seen, timeout, "the emulator's answer")
        return found[0]

    def _read_stdout(self) -> None:
        process = self._process
        assert process is not None and process.stdout is not None
        for line in process.stdout:
            line = line.rstrip("\n")
            kind = line.split(" ", 1)[0]
            with self._lock:
                if kind in ("frame", "rx"):
                    frame = self._parse_frame(line)
                    if frame is not None:
                        self._frames.append(frame)
                elif kind == "motor":
                    _, cycle, left, right, dl, dr = line.split()
                    self._motor.append(MotorSample(int(cycle), float(left), float(right), float(dl), float(dr)))
                elif kind in ("ready", "ok", "error", "state", "crashed"):
                    self._replies.append(line)
                self._lock.notify_all()
        with self._lock:
            self._lock.notify_all()

    def _read_stderr(self) -> None:
        process = self._process
        assert process is not None and process.stderr is not None
        for line in process.stderr:
            self.stderr_tail = [*self.stderr_tail[-50:], line.rstrip()]

    def _parse_frame(self, line: str) -> CapturedFrame | None:
        kind, board, uart, cycle, raw_hex = line.split()
        raw = bytes.fromhex(raw_hex)
        decoder = self._decoders.setdefault((kind, board, int(uart)), FrameDecoder())
        frames = decoder.feed(raw)
        if not frames:
            return None
        return CapturedFrame(board, int(uart), int(cycle), raw, frames[-1].datums, kind == "rx")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m robomagellan.hardware.emulator",
        description="Run the board firmware in simavr and print the sensor board's serial port.",
    )
    parser.add_argument("--sensor", action="store_true", help="emulate the sensor board (default)")
    parser.add_argument("--motor", action="store_true", help="emulate the motor board (wired to the sensor board)")
    parser.add_argument("--fast", action="store_true", help="do not pace emulated time to the wall clock")
    args = parser.parse_args(argv)
    sensor = args.sensor or not args.motor
    try:
        build_firmware()
        with BoardEmulator(sensor=sensor, motor=args.motor, realtime=not args.fast) as emulator:
            emulator.rf(1000, 1900, 1500)  # autonomous mode, trigger held
            print(f"serial port: {emulator.port}  (RC: autonomous, trigger held; Ctrl-C to stop)")
            print(f"try: python -m robomagellan run BEHAVIOUR.fsm --hardware {emulator.port}")
            while emulator.running:
                time.sleep(0.5)
    except EmulatorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
