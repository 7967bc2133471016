"""Property tests: whatever the line does to the bytes, the NMEA parser never raises,
never invents a sentence, and loses no sentence that the damage did not touch.

The examples are fixed (tests/conftest.py derandomizes hypothesis), so a run is
reproducible.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robomagellan.hardware.nmea import MAX_LENGTH, Gga, NmeaParser, Rejected, Rmc

from .nmea_stand_in import sentence

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _check_accounting(parser: NmeaParser, out: list, fed: int) -> None:
    """Every byte is counted once, and every sentence ends up in exactly one place."""
    c = parser.counters
    assert c.bytes == fed
    assert c.sentences == c.gga + c.rmc + c.ignored + c.field_errors
    assert sum(isinstance(s, Gga) for s in out) == c.gga
    assert sum(isinstance(s, Rmc) for s in out) == c.rmc
    assert sum(isinstance(s, Rejected) for s in out) == c.rejected
    assert sum(parser.ignored.values()) == c.ignored


def _feed(data: bytes, chunk: int) -> tuple[list, NmeaParser]:
    parser = NmeaParser()
    out = [s for k in range(0, len(data), chunk) for s in parser.feed(data[k:k + chunk])]
    return out, parser


@FUZZ
@given(st.binary(max_size=3000), st.integers(1, 200))
def test_random_bytes_never_raise_and_make_no_sentence(data: bytes, chunk: int) -> None:
    out, parser = _feed(data, chunk)
    # a random line passes the 8-bit checksum 1 time in 256, but then needs a
    # GGA or RMC address and 11-14 fields that parse: not in these examples
    assert not any(isinstance(s, (Gga, Rmc)) for s in out)
    _check_accounting(parser, out, len(data))


# Bytes that look like NMEA, so the framing's every branch is reached.
nmea_ish = st.lists(st.sampled_from([b"$", b"*", b",", b"\r", b"\n", b"\r\n", b"GPGGA", b"GNRMC", b"4807.038",
                                     b"N", b"E", b"A", b"V", b"1", b".", b"47", b"6A", b"\x00", b"\xff", b" "]),
                    max_size=400).map(b"".join)


@FUZZ
@given(nmea_ish, st.integers(1, 64))
def test_nmea_like_noise_never_raises(data: bytes, chunk: int) -> None:
    out, parser = _feed(data, chunk)
    _check_accounting(parser, out, len(data))


# Sentences whose checksum is right but whose fields are anything: the field parsers' turn.
# A real GGA or RMC with some of its fields replaced - by a real value of some
# field or by noise - so that each field's parser is reached with the others right.
GGA_FIELDS = "GNGGA,083559.20,4717.11399,N,00833.91590,E,1,08,1.01,499.6,M,48.0,M,,".split(",")
RMC_FIELDS = "GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W".split(",")
real_values = ["123519", "4807.038", "01131.000", "9000.000", "9000.001", "18000.000", "18000.01", "0059.99", "N",
               "S", "E", "W", "A", "V", "0", "1", "6", "99.99", "-12.5", "M", "", "GPGGA", "PUBX"]
field_value = st.one_of(st.sampled_from(real_values), st.text(alphabet="0123456789.+-NSEWAVMx: ", max_size=12))


@st.composite
def damaged_fields(draw: st.DrawFn) -> list[str]:
    fields = list(draw(st.sampled_from([GGA_FIELDS, RMC_FIELDS])))
    for k in draw(st.sets(st.integers(0, len(fields) - 1), min_size=1, max_size=3)):
        fields[k] = draw(field_value)
    return fields[:draw(st.integers(len(fields) - 3, len(fields)))]


@FUZZ
@given(st.lists(damaged_fields(), min_size=1, max_size=4))
def test_any_fields_behind_a_right_checksum_never_raise(sentences: list[list[str]]) -> None:
    wires = [sentence(",".join(f)) for f in sentences]
    data = b"".join(wires)
    out, parser = _feed(data, len(data))
    _check_accounting(parser, out, len(data))
    assert parser.counters.sentences == sum(len(w) <= MAX_LENGTH for w in wires)
    for s in out:
        if isinstance(s, (Gga, Rmc)):
            fixed = s.quality > 0 if isinstance(s, Gga) else s.valid
            assert not fixed or (s.latitude is not None and s.longitude is not None)
            assert s.latitude is None or -90 <= s.latitude <= 90
            assert s.longitude is None or -180 <= s.longitude <= 180
            assert s.utc is None or 0 <= s.utc < 86401


def _valid_sentences(k: int) -> list[bytes]:
    out = []
    for i in range(k):
        t = f"{12 + i // 3600:02d}{(i // 60) % 60:02d}{i % 60:02d}.{i % 10}0"
        if i % 2:
            out.append(sentence(f"GPRMC,{t},A,4807.{i:03d},N,01131.000,E,0.{i},84.4,230394,003.1,W"))
        else:
            out.append(sentence(f"GNGGA,{t},4807.{i:03d},N,01131.000,W,1,{i % 13:02d},0.9,545.4,M,46.9,M,,"))
    return out


VALID = _valid_sentences(12)
REFERENCE = NmeaParser().feed(b"".join(VALID))
assert len(REFERENCE) == len(VALID) and not any(isinstance(s, Rejected) for s in REFERENCE)

# One change to a sentence: a byte replaced, deleted or inserted, at a position within it.
mutation = st.tuples(st.sampled_from(["replace", "delete", "insert"]), st.floats(0, 1, exclude_max=True),
                     st.integers(0, 255))


def _mutate(raw: bytes, how: str, where: float, byte: int) -> bytes:
    k = int(where * len(raw))
    if how == "replace":
        return raw[:k] + bytes([byte]) + raw[k + 1:]
    if how == "delete":
        return raw[:k] + raw[k + 1:]
    return raw[:k] + bytes([byte]) + raw[k:]


@FUZZ
@given(st.dictionaries(st.integers(0, len(VALID) - 1), mutation, max_size=6), st.integers(1, 40))
def test_damage_loses_only_the_sentences_it_touches(damage: dict, chunk: int) -> None:
    wire = b"".join(_mutate(s, *damage[k]) if k in damage else s for k, s in enumerate(VALID))
    out, parser = _feed(wire, chunk)
    _check_accounting(parser, out, len(wire))
    parsed = [s for s in out if not isinstance(s, Rejected)]
    # An XOR checksum catches any one changed, missing or added byte of a
    # sentence; a damaged line end can at worst cost its own sentence. So what
    # comes out is the sent sentences in order, with every untouched one there.
    positions, k = [], 0
    for s in parsed:
        while k < len(REFERENCE) and REFERENCE[k] != s:
            k += 1
        assert k < len(REFERENCE), f"{s} was never sent (or not in this order)"
        positions.append(k)
        k += 1
    assert set(range(len(VALID))) - set(damage) <= set(positions)
    assert len(out) - len(parsed) <= 2 * len(damage)  # a damaged sentence gives at most two refusals
