"""The Python codec against the shared vectors, and its table against the C++ header."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
import pytest

from robomagellan.hardware import protocol as p
from robomagellan.hardware.protocol import (
    Datum, DatumId, Frame, FrameDecoder, ProtocolError, cobs_encode, crc16, encode_frame,
)

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"

VECTORS = FIRMWARE_DIR / "tests" / "protocol_vectors.txt"


def _lines(kind: str) -> list[list[str]]:
    rows = [line.split() for line in VECTORS.read_text().splitlines() if line and not line.startswith("#")]
    return [row for row in rows if row[0] == kind]


def _unhex(text: str) -> bytes:
    return b"" if text == "-" else bytes.fromhex(text)


def test_crc_matches_the_catalogue() -> None:
    rows = _lines("crc")
    assert rows
    for _, text, expected in rows:
        assert p.crc16(text.encode()) == int(expected, 16)


@pytest.mark.parametrize("row", _lines("cobs"), ids=lambda r: r[1][:12])
def test_cobs_vectors(row: list[str]) -> None:
    data, encoded = _unhex(row[1]), _unhex(row[2])
    assert p.cobs_encode(data) == encoded
    assert p.cobs_decode(encoded) == data


@pytest.mark.parametrize("row", _lines("frame"), ids=lambda r: r[1])
def test_frame_vectors(row: list[str]) -> None:
    _, _, seq, spec, wire = row
    datums = tuple(p.Datum(int(i, 16), int(v)) for i, v in (item.split("=") for item in spec.split(",")))
    assert p.encode_frame(int(seq), datums).hex() == wire
    decoder = p.FrameDecoder()
    decoder.feed(b"\x00")
    frames = decoder.feed(bytes.fromhex(wire))
    assert frames == [p.Frame(int(seq), datums)]


@pytest.mark.parametrize("row", _lines("reject"), ids=lambda r: r[1])
def test_reject_vectors(row: list[str]) -> None:
    _, _, counter, wire = row
    decoder = p.FrameDecoder()
    decoder.feed(b"\x00")
    assert decoder.feed(bytes.fromhex(wire)) == []
    assert getattr(decoder.counters, counter) == 1
    assert decoder.counters.resyncs == 1


def _integer(expression: str) -> int:
    """A C integer literal, or ``a - b`` (how the header writes INT32_MIN)."""
    first, *rest = expression.split(" - ")
    return int(first) - sum(int(term) for term in rest)


def _header_table() -> dict[int, tuple[str, str, int, int, set[str]]]:
    header = (FIRMWARE_DIR / "common" / "protocol.h").read_text()
    rows = re.findall(
        r'X\((0x[0-9A-F]{2}), (\w+), "([^"]*)", ([-\d ]+), ([-\d ]+), ([\w |]+)\)', header
    )
    table = {}
    for ident, name, unit, lo, hi, links in rows:
        table[int(ident, 16)] = (name, unit, _integer(lo), _integer(hi), {link.strip() for link in links.split("|")})
    return table


_LINK_NAMES = {
    "kPiToSensor": p.Links.PI_TO_SENSOR,
    "kSensorToPi": p.Links.SENSOR_TO_PI,
    "kSensorToMotor": p.Links.SENSOR_TO_MOTOR,
    "kMotorToSensor": p.Links.MOTOR_TO_SENSOR,
}


def test_identifier_table_is_the_same_in_cpp_and_python() -> None:
    header = _header_table()
    # the table as the code builds it (DATUMS is built once, at import; built again here, so that a mutation
    # test's changed table is the one compared)
    table = p._specs()
    assert table == p.DATUMS
    assert len(header) == len(table) > 40
    for ident, (name, unit, lo, hi, links) in header.items():
        spec = table[ident]
        assert (spec.name, spec.unit, spec.minimum, spec.maximum) == (name, unit, lo, hi), name
        expected = p.Links(0)
        for link in links:
            expected |= _LINK_NAMES[link]
        assert spec.links == expected, name


def test_stop_reasons_match_the_header() -> None:
    header = (FIRMWARE_DIR / "common" / "protocol.h").read_text()
    body = header[header.index("enum StopReason") :]
    body = body[: body.index("};")]
    found = [int(v) for v in re.findall(r"= (\d+),", body)]
    assert found == [r.value for r in p.StopReason]


def test_decoder_handles_frames_split_across_reads() -> None:
    wire = p.encode_frame(3, [p.Datum(0x08, 1)]) + p.encode_frame(4, [p.Datum(0x00, -5)])
    decoder = p.FrameDecoder()
    decoder.feed(b"\x00")
    frames = [f for k in range(len(wire)) for f in decoder.feed(wire[k : k + 1])]
    assert [f.seq for f in frames] == [3, 4]
    assert frames[1].datums == (p.Datum(0x00, -5),)


def test_decoder_counts_a_long_stretch_once_and_recovers() -> None:
    decoder = p.FrameDecoder()
    decoder.feed(b"\x00")
    for _ in range(10):
        decoder.feed(b"\x55" * 100)  # 1000 bytes without a delimiter
    frames = decoder.feed(b"\x00" + p.encode_frame(1, [p.Datum(0x08, 2)]))
    assert [f.seq for f in frames] == [1]
    assert decoder.counters.oversize == 1
    assert decoder.counters.discarded_bytes == 1000


def test_encoder_refuses_what_does_not_fit() -> None:
    with pytest.raises(p.ProtocolError, match="1 to 16 datums"):
        p.encode_frame(0, [])
    with pytest.raises(p.ProtocolError, match="does not fit"):
        p.encode_frame(0, [p.Datum(0x100, 0)])
    with pytest.raises(p.ProtocolError, match="does not fit"):
        p.encode_frame(0, [p.Datum(0x08, 2**63)])


def test_firmware_version_unpacks() -> None:
    version = p.FirmwareVersion.unpack(0x02010100)
    assert version == p.FirmwareVersion(2, 1, 1, 0)
    assert str(version) == "motor firmware 1.0 (protocol 1)"


def test_vectors_are_what_the_generator_writes(tmp_path: Path) -> None:
    """The committed vectors are current (regenerate with firmware/tests/make_vectors.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_vectors", FIRMWARE_DIR / "tests" / "make_vectors.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    module.OUT = tmp_path / "vectors.txt"
    module.main()
    assert module.OUT.read_text() == VECTORS.read_text()


def test_the_documented_identifier_table_matches_the_code() -> None:
    doc = (FIRMWARE_DIR.parent / "docs" / "hardware.md").read_text()
    rows = re.findall(r"^\| (0x[0-9A-F]{2}) \| (\w+) \| [^|]+ \| (\S+) \| (-?\d+) \.\. (-?\d+) \|", doc, re.M)
    documented = {int(i, 16): (name, unit, int(lo), int(hi)) for i, name, unit, lo, hi in rows}
    assert documented == {s.id: (s.name, s.unit, s.minimum, s.maximum) for s in p._specs().values()}


def test_a_datums_range_includes_both_its_ends_as_the_firmwares_check_does() -> None:
    """firmware/common/link.h accepts ``minimum <= value <= maximum``: the Pi's link counts the same values out
    of range (a setpoint of exactly MAX_SETPOINT_MREV is obeyed, one more is clamped)."""
    for spec in p.DATUMS.values():
        assert spec.in_range(spec.minimum) and spec.in_range(spec.maximum), spec.name
        assert not spec.in_range(spec.minimum - 1) and not spec.in_range(spec.maximum + 1), spec.name
    setpoint = p.DATUMS[p.DatumId.SETPOINT_LEFT]
    assert setpoint.in_range(p.MAX_SETPOINT_MREV) and not setpoint.in_range(p.MAX_SETPOINT_MREV + 1)



@pytest.mark.parametrize("which", [0, 1], ids=["crc-high-byte", "crc-low-byte"])
@pytest.mark.parametrize("flip", [0x01, 0x80, 0xFF])
def test_a_frame_with_either_crc_byte_damaged_is_rejected(which, flip):
    """Each of the two CRC bytes counts on its own: damage to one alone is a CRC error, no frame."""
    body = bytearray([7]) + struct.pack("<Bq", DatumId.SONAR_3, 1234)
    crc = crc16(bytes(body))
    good = body + bytes((crc >> 8, crc & 0xFF))
    assert FrameDecoder().feed(cobs_encode(bytes(good)) + b"\x00")[0].datums == (Datum(DatumId.SONAR_3, 1234),)
    bad = bytearray(good)
    bad[len(body) + which] ^= flip
    decoder = FrameDecoder()
    assert decoder.feed(cobs_encode(bytes(bad)) + b"\x00") == []
    assert decoder.counters.crc_errors == 1 and decoder.counters.frames == 0


@pytest.mark.parametrize("seq, datums", [
    (1.5, [Datum(1, 2)]), ("3", [Datum(1, 2)]), (True, [Datum(1, 2)]), (1, [Datum(1, 2.0)]), (1, [Datum(1, "2")]),
    (1, [Datum(1.0, 2)]), (1, [Datum(None, 2)]), (1, [(1, 2)]), (1, "ab"), (1, None), (1, [Datum(True, 1)])])
def test_encode_frame_refuses_wrong_types_with_a_protocol_error(seq, datums):
    with pytest.raises(ProtocolError):
        encode_frame(seq, datums)


def test_the_decoder_takes_any_bytes_like_object():
    import array

    wire = encode_frame(3, [Datum(DatumId.BUMPER, 1)])
    for data in (wire, bytearray(wire), memoryview(wire), memoryview(bytearray(wire))[0:], array.array("B", wire)):
        assert FrameDecoder().feed(data) == [Frame(3, (Datum(DatumId.BUMPER, 1),))]
    assert encode_frame(np.int64(3), [Datum(np.int32(DatumId.BUMPER), np.int64(1))]) == wire  # numpy integers


def test_the_decoders_counters_add_up_over_a_stream_of_every_kind_of_damage() -> None:
    """Each counter is a running total (the link's report sums them over a run): two of each damage, and the
    sequence gaps of several skips, the skip across 255 -> 0 included."""
    good = [encode_frame(seq, [Datum(DatumId.BUMPER, 1)]) for seq in (0, 3, 7, 255, 1)]
    crc_damaged = bytearray(good[1])
    crc_damaged[-2] ^= 0x01  # the CRC's low byte, in the COBS-encoded body
    truncated = b"\x09\x01\x02\x00"  # a COBS code pointing past the end: a framing error
    oversize = b"\x01" * (p.MAX_ENCODED + 1) + b"\x00"
    stream = (good[0] + bytes(crc_damaged) + truncated + good[1] + bytes(crc_damaged) + truncated + oversize
              + good[2] + oversize + good[3] + good[4])
    decoder = FrameDecoder()
    frames = decoder.feed(stream)
    c = decoder.counters
    assert [f.seq for f in frames] == [0, 3, 7, 255, 1]
    assert (c.frames, c.crc_errors, c.framing_errors, c.oversize) == (5, 2, 2, 2)
    assert c.seq_gaps == 2 + 3 + 247 + 1  # 0 -> 3, 3 -> 7, 7 -> 255, 255 -> 1
    assert c.discarded_bytes == 2 * (len(crc_damaged) - 1) + 2 * 3 + 2 * (p.MAX_ENCODED + 1)
    # a frame that never ends: discarded as it grows past the largest frame, counted once when it does end
    decoder.feed(b"\x01" * (p.MAX_ENCODED + 5))
    decoder.feed(b"\x01" * 10)
    assert decoder.feed(b"\x01\x01\x00" + good[0]) and c.oversize == 3
    assert c.discarded_bytes == 2 * (len(crc_damaged) - 1) + 2 * 3 + 2 * (p.MAX_ENCODED + 1) + p.MAX_ENCODED + 17


def test_cobs_round_trips_runs_longer_than_one_block_and_refuses_a_code_past_the_end() -> None:
    for data in (b"\x01" * 254, b"\x01" * 255, b"\x01" * 600 + b"\x00" + b"\x02" * 509, b"\x00" * 3, b""):
        assert p.cobs_decode(p.cobs_encode(data)) == data
    assert p.cobs_decode(b"\x05\x01\x02") is None  # the code says 4 bytes follow, 2 do
    assert p.cobs_decode(b"\x02\x01\x00\x01") is None  # a zero is never in COBS data
    assert p.cobs_decode(b"\xff" + b"\x01" * 10) is None  # a full block's code, 10 of its 254 bytes
    assert p.cobs_decode(b"\xff" + b"\x01" * 254 + b"\x00\x01") is None


def test_a_frame_that_cannot_be_built_says_what_was_given() -> None:
    ok = [Datum(DatumId.BUMPER, 1)]
    with pytest.raises(ProtocolError, match=r"^a frame's sequence number is an integer, not 'x'$"):
        encode_frame("x", ok)
    with pytest.raises(ProtocolError, match=rf"^a frame carries a list of 1 to {p.MAX_DATUMS} datums, not 0$"):
        encode_frame(0, [])
    with pytest.raises(ProtocolError, match=rf"^a frame carries a list of 1 to {p.MAX_DATUMS} datums, not 'ab'$"):
        encode_frame(0, "ab")
    with pytest.raises(ProtocolError, match=r"^a frame carries Datum\(id, value\) with integer id and value, not 1.5$"):
        encode_frame(0, [1.5])


def test_a_firmware_version_of_an_unknown_board_names_its_number() -> None:
    assert str(p.FirmwareVersion(9, 3, 1, 2)) == "board 9 firmware 1.2 (protocol 3)"
