"""The boards' serial protocol: datums in COBS frames with a CRC-16.

The unit is the thesis's datum: a 1-byte identifier and an 8-byte value, here
a signed 64-bit little-endian integer whose unit the identifier fixes
(millimetres, milli-revolutions per second, microseconds ...). Integers
rather than floats because ``double`` is 32-bit on the AVR: fixed point is
exact on both sides.

A frame is ``COBS(seq | datum * N | crc16) 0x00``: ``seq`` counts the
sender's frames (gaps reveal lost frames), ``crc16`` is CRC-16/CCITT-FALSE
of ``seq`` and the datums, most significant byte first. COBS leaves 0x00
only as the frame delimiter, so a damaged frame is dropped and counted and
the decoder is back in step at the next 0x00.

This module is the Python twin of ``firmware/common/protocol.h``; the shared
vectors in ``firmware/tests/protocol_vectors.txt`` keep the two
byte-compatible, and a test checks the identifier tables are the same.
"""

from __future__ import annotations

import binascii
import enum
import numbers
import struct
from itertools import starmap
from dataclasses import dataclass, field

PROTOCOL_VERSION = 1
DATUM_SIZE = 9
MAX_DATUMS = 16
MAX_PAYLOAD = 1 + MAX_DATUMS * DATUM_SIZE + 2
MAX_ENCODED = MAX_PAYLOAD + MAX_PAYLOAD // 254 + 1
MAX_FRAME = MAX_ENCODED + 1

_INT32_MAX = 2**31 - 1
_INT32_MIN = -(2**31)
_INT64_MIN = -(2**63)
_INT64_MAX = 2**63 - 1


class Links(enum.IntFlag):
    """Which links may carry a datum."""

    PI_TO_SENSOR = 1 << 0
    SENSOR_TO_PI = 1 << 1
    SENSOR_TO_MOTOR = 1 << 2
    MOTOR_TO_SENSOR = 1 << 3


@dataclass(frozen=True, slots=True)
class DatumSpec:
    """One row of the identifier table."""

    id: int
    name: str
    unit: str
    minimum: int
    maximum: int
    links: Links

    def in_range(self, value: int) -> bool:
        return self.minimum <= value <= self.maximum


class DatumId(enum.IntEnum):
    SETPOINT_LEFT = 0x00
    SETPOINT_RIGHT = 0x01
    MEASURED_LEFT = 0x02
    MEASURED_RIGHT = 0x03
    DUTY_LEFT = 0x04
    DUTY_RIGHT = 0x05
    HEARTBEAT_PI = 0x08
    HEARTBEAT_SENSOR = 0x09
    HEARTBEAT_MOTOR = 0x0A
    ECHO_REQUEST = 0x0B
    ECHO_REPLY = 0x0C
    FIRMWARE_VERSION = 0x0D
    SENSOR_STOP_REASON = 0x0E
    MOTOR_STOP_REASON = 0x0F
    SONAR_1 = 0x10
    SONAR_2 = 0x11
    SONAR_3 = 0x12
    SONAR_4 = 0x13
    SONAR_5 = 0x14
    SONAR_6 = 0x15
    SONAR_7 = 0x16
    SONAR_8 = 0x17
    SONAR_9 = 0x18
    SONAR_10 = 0x19
    SONAR_11 = 0x1A
    BUMPER = 0x20
    BUTTONS = 0x21
    RF_MODE = 0x22
    RF_TRIGGER = 0x23
    RF_CH1 = 0x24
    RF_CH2 = 0x25
    RF_CH3 = 0x26
    MOTOR_LINK = 0x27
    PI_RX_FRAMES = 0x30
    PI_RX_CRC_ERRORS = 0x31
    PI_RX_FRAMING_ERRORS = 0x32
    PI_RX_UNKNOWN_IDS = 0x33
    PI_RX_OUT_OF_RANGE = 0x34
    PI_RX_SEQ_GAPS = 0x35
    PI_TX_DROPPED = 0x36
    MOTOR_LINK_RX_FRAMES = 0x38
    MOTOR_LINK_RX_CRC_ERRORS = 0x39
    MOTOR_LINK_RX_FRAMING_ERRORS = 0x3A
    MOTOR_LINK_RX_UNKNOWN_IDS = 0x3B
    MOTOR_LINK_RX_OUT_OF_RANGE = 0x3C
    MOTOR_LINK_RX_SEQ_GAPS = 0x3D
    MOTOR_LINK_TX_DROPPED = 0x3E
    MOTOR_RX_FRAMES = 0x40
    MOTOR_RX_CRC_ERRORS = 0x41
    MOTOR_RX_FRAMING_ERRORS = 0x42
    MOTOR_RX_UNKNOWN_IDS = 0x43
    MOTOR_RX_OUT_OF_RANGE = 0x44
    MOTOR_RX_SEQ_GAPS = 0x45
    MOTOR_TX_DROPPED = 0x46


#: the largest wheel setpoint the motor board obeys (milli-rev/s); beyond it
#: a setpoint is clamped and counted
MAX_SETPOINT_MREV = 5500
SONAR_NO_ECHO = -1

_P2S, _S2P, _S2M, _M2S = Links.PI_TO_SENSOR, Links.SENSOR_TO_PI, Links.SENSOR_TO_MOTOR, Links.MOTOR_TO_SENSOR


def _specs() -> dict[int, DatumSpec]:
    rows: list[tuple[DatumId, str, int, int, Links]] = [
        (DatumId.SETPOINT_LEFT, "mrev/s", -MAX_SETPOINT_MREV, MAX_SETPOINT_MREV, _P2S | _S2M),
        (DatumId.SETPOINT_RIGHT, "mrev/s", -MAX_SETPOINT_MREV, MAX_SETPOINT_MREV, _P2S | _S2M),
        (DatumId.MEASURED_LEFT, "mrev/s", -30000, 30000, _M2S | _S2P),
        (DatumId.MEASURED_RIGHT, "mrev/s", -30000, 30000, _M2S | _S2P),
        (DatumId.DUTY_LEFT, "permille", -1000, 1000, _M2S | _S2P),
        (DatumId.DUTY_RIGHT, "permille", -1000, 1000, _M2S | _S2P),
        (DatumId.HEARTBEAT_PI, "count", 0, _INT32_MAX, _P2S),
        (DatumId.HEARTBEAT_SENSOR, "ms", 0, _INT32_MAX, _S2P),
        (DatumId.HEARTBEAT_MOTOR, "ms", 0, _INT32_MAX, _M2S | _S2P),
        (DatumId.ECHO_REQUEST, "token", _INT32_MIN, _INT32_MAX, _P2S),
        (DatumId.ECHO_REPLY, "token", _INT32_MIN, _INT32_MAX, _S2P),
        (DatumId.FIRMWARE_VERSION, "packed", 0, _INT32_MAX, _S2P | _M2S),
        (DatumId.SENSOR_STOP_REASON, "enum", 0, 7, _S2P),
        (DatumId.MOTOR_STOP_REASON, "enum", 0, 7, _M2S | _S2P),
        *((DatumId(DatumId.SONAR_1 + k), "mm", SONAR_NO_ECHO, 5000, _S2P) for k in range(11)),
        (DatumId.BUMPER, "bool", 0, 1, _S2P),
        (DatumId.BUTTONS, "bits", 0, 3, _S2P),
        (DatumId.RF_MODE, "enum", 0, 2, _S2P),
        (DatumId.RF_TRIGGER, "bool", 0, 1, _S2P),
        (DatumId.RF_CH1, "us", 0, 3000, _S2P),
        (DatumId.RF_CH2, "us", 0, 3000, _S2P),
        (DatumId.RF_CH3, "us", 0, 3000, _S2P),
        (DatumId.MOTOR_LINK, "bool", 0, 1, _S2P),
        *((DatumId(k), "count", 0, _INT32_MAX, _S2P) for k in range(0x30, 0x37)),
        *((DatumId(k), "count", 0, _INT32_MAX, _S2P) for k in range(0x38, 0x3F)),
        *((DatumId(k), "count", 0, _INT32_MAX, _M2S | _S2P) for k in range(0x40, 0x47)),
    ]
    return {int(i): DatumSpec(int(i), i.name, unit, lo, hi, links) for i, unit, lo, hi, links in rows}


#: the identifier table, by identifier
DATUMS: dict[int, DatumSpec] = _specs()


class StopReason(enum.IntEnum):
    """Why a board is not obeying the Pi's setpoints (SENSOR/MOTOR_STOP_REASON)."""

    DRIVING = 0
    NO_COMMAND_YET = 1
    HEARTBEAT_LOST = 2
    SETPOINT_TIMEOUT = 3
    TRIGGER_RELEASED = 4
    RF_SIGNAL_LOST = 5
    MANUAL_MODE = 6
    MOTOR_LINK_LOST = 7


class RfModeValue(enum.IntEnum):
    MANUAL = 0
    AUTONOMOUS = 1
    NO_SIGNAL = 2


BUTTON_GREEN = 1 << 0
BUTTON_BLACK = 1 << 1


class BoardKind(enum.IntEnum):
    SENSOR = 1
    MOTOR = 2


@dataclass(frozen=True, slots=True)
class FirmwareVersion:
    board: int
    protocol: int
    major: int
    minor: int

    @classmethod
    def unpack(cls, value: int) -> "FirmwareVersion":
        return cls((value >> 24) & 0xFF, (value >> 16) & 0xFF, (value >> 8) & 0xFF, value & 0xFF)

    def __str__(self) -> str:
        try:
            board = BoardKind(self.board).name.lower()
        except ValueError:
            board = f"board {self.board}"
        return f"{board} firmware {self.major}.{self.minor} (protocol {self.protocol})"


@dataclass(frozen=True, slots=True)
class Datum:
    id: int
    value: int


@dataclass(frozen=True, slots=True)
class Frame:
    seq: int
    datums: tuple[Datum, ...]


class ProtocolError(ValueError):
    """A frame cannot be built from these datums."""


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (``binascii.crc_hqx`` is the same polynomial, non-reflected)."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing, minimal form, without the delimiter."""
    out = bytearray()
    parts = data.split(b"\x00")
    last = len(parts) - 1
    for index, part in enumerate(parts):
        start = 0
        while len(part) - start >= 254:
            out.append(0xFF)
            out += part[start : start + 254]
            start += 254
        rest = part[start:]
        if index == last and not rest and start > 0:
            break  # the data ended with a full block: no trailing code
        out.append(len(rest) + 1)
        out += rest
    return bytes(out)


def cobs_decode(data: bytes) -> bytes | None:
    """Inverse of :func:`cobs_encode`; None when ``data`` is not valid COBS.

    Decoding in place: every code byte but the first becomes the zero it
    stands for (a frame never has a 254-byte run, so the slow path for
    0xFF blocks, which imply no zero, is rare).
    """
    length = len(data)
    out = bytearray(data)
    read = 0
    while read < length:
        code = data[read]
        if code == 0xFF:
            return _cobs_decode_blocks(data)
        end = read + code
        if code == 0 or end > length:
            return None
        out[read] = 0
        read = end
    return bytes(out[1:])


def _cobs_decode_blocks(data: bytes) -> bytes | None:
    out = bytearray()
    read, length = 0, len(data)
    while read < length:
        code = data[read]
        end = read + code
        if code == 0 or end > length:
            return None
        out += data[read + 1 : end]
        read = end
        if code != 0xFF and read < length:
            out.append(0)
    return bytes(out)


_DATUM = struct.Struct("<Bq")


def encode_frame(seq: int, datums: list[Datum] | tuple[Datum, ...]) -> bytes:
    """The wire bytes of one frame, delimiter included."""
    if not _is_integer(seq):
        raise ProtocolError(f"a frame's sequence number is an integer, not {seq!r}")
    if not isinstance(datums, (list, tuple)) or not 1 <= len(datums) <= MAX_DATUMS:
        count = len(datums) if isinstance(datums, (list, tuple)) else repr(datums)
        raise ProtocolError(f"a frame carries a list of 1 to {MAX_DATUMS} datums, not {count}")
    body = bytearray([seq & 0xFF])
    for d in datums:
        if not isinstance(d, Datum) or not _is_integer(d.id) or not _is_integer(d.value):
            raise ProtocolError(f"a frame carries Datum(id, value) with integer id and value, not {d!r}")
        if not 0 <= d.id <= 0xFF or not _INT64_MIN <= d.value <= _INT64_MAX:
            raise ProtocolError(f"datum {d.id}={d.value} does not fit 1 + 8 bytes")
        body += _DATUM.pack(d.id, d.value)
    crc = crc16(bytes(body))
    body += bytes((crc >> 8, crc & 0xFF))
    return cobs_encode(bytes(body)) + b"\x00"


def _is_integer(value: object) -> bool:
    """An int (an IntEnum is one), not a bool - True is no identifier - and not a float that happens to be
    whole: a value is fixed point on the wire, and 1.5 mm silently sent as 1 is a bug to say."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


@dataclass
class DecoderCounters:
    """What the decoder saw; ``resyncs`` is every damaged stretch dropped."""

    frames: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    oversize: int = 0
    discarded_bytes: int = 0
    seq_gaps: int = 0

    @property
    def resyncs(self) -> int:
        return self.crc_errors + self.framing_errors + self.oversize


@dataclass
class FrameDecoder:
    """Streaming decoder: ``feed(bytes)`` returns the valid frames completed.

    Bytes before the first 0x00 are a partial frame and are dropped (and
    counted), exactly as after line noise. Never raises on any input.
    """

    counters: DecoderCounters = field(default_factory=DecoderCounters)
    _pending: bytearray = field(default_factory=bytearray)
    _overflow: bool = False
    _expected_seq: int | None = None

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """The frames ``data`` completes: any bytes-like object (a serial read, a ``memoryview`` of a buffer)."""
        if not isinstance(data, bytes):
            data = memoryview(data).cast("B").tobytes()  # a bytearray, memoryview, array of any item size
        if not data:
            return []
        segments = data.split(b"\x00")
        tail = segments.pop()
        frames: list[Frame] = []
        if segments:
            first = segments[0]
            if self._pending or self._overflow:
                self._pending += first
                first = bytes(self._pending)
                self._pending.clear()
            segments[0] = first
            for segment in segments:
                frame = self._segment(segment)
                if frame is not None:
                    frames.append(frame)
        self._append_tail(tail)
        return frames

    def _append_tail(self, tail: bytes) -> None:
        if self._overflow:
            self.counters.discarded_bytes += len(tail)
            return
        self._pending += tail
        if len(self._pending) > MAX_ENCODED:
            self.counters.discarded_bytes += len(self._pending)
            self._pending.clear()
            self._overflow = True

    def _segment(self, segment: bytes) -> Frame | None:
        c = self.counters
        if self._overflow:
            self._overflow = False
            c.oversize += 1
            c.discarded_bytes += len(segment)
            return None
        if not segment:
            return None  # 0x00 0x00: an empty frame, used to flush the line
        if len(segment) > MAX_ENCODED:
            c.oversize += 1
            c.discarded_bytes += len(segment)
            return None
        body = cobs_decode(segment)
        if body is None or len(body) < 3 + DATUM_SIZE or (len(body) - 3) % DATUM_SIZE:
            c.framing_errors += 1
            c.discarded_bytes += len(segment)
            return None
        if crc16(body[:-2]) != (body[-2] << 8) | body[-1]:
            c.crc_errors += 1
            c.discarded_bytes += len(segment)
            return None
        seq = body[0]
        if self._expected_seq is not None:
            c.seq_gaps += (seq - self._expected_seq) & 0xFF
        self._expected_seq = (seq + 1) & 0xFF
        c.frames += 1
        datums = tuple(starmap(Datum, _DATUM.iter_unpack(body[1:-2])))
        return Frame(seq, datums)


__all__ = [
    "BUTTON_BLACK",
    "BUTTON_GREEN",
    "BoardKind",
    "DATUMS",
    "Datum",
    "DatumId",
    "DatumSpec",
    "DecoderCounters",
    "FirmwareVersion",
    "Frame",
    "FrameDecoder",
    "Links",
    "MAX_DATUMS",
    "MAX_FRAME",
    "MAX_SETPOINT_MREV",
    "PROTOCOL_VERSION",
    "ProtocolError",
    "RfModeValue",
    "SONAR_NO_ECHO",
    "StopReason",
    "cobs_decode",
    "cobs_encode",
    "crc16",
    "encode_frame",
]
