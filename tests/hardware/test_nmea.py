"""The NMEA parser on sentences as receivers write them, and on each way a sentence can be wrong.

Checksums are computed by XOR in the tests (``nmea_stand_in.sentence``), not
by the code under test; the two textbook sentences carry the checksums their
sources print (47, 6A), which checks that helper itself.
"""

from __future__ import annotations

import math

import pytest

from robomagellan.hardware.nmea import KNOT, Gga, NmeaParser, RejectKind, Rejected, Rmc

from .nmea_stand_in import sentence


TEXTBOOK_GGA = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"
TEXTBOOK_RMC = b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n"
# u-blox 8 (NMEA 4.10) at 5 Hz, multi-GNSS talker GN, in its order: RMC, VTG, GGA, GSA, GSV, GLL
UBLOX_EPOCH = b"".join(sentence(b) for b in (
    "GNRMC,083559.20,A,4717.11437,N,00833.91522,E,0.004,77.52,091202,,,A,V",
    "GNVTG,77.52,T,,M,0.004,N,0.008,K,A",
    "GNGGA,083559.20,4717.11399,N,00833.91590,E,1,08,1.01,499.6,M,48.0,M,,",
    "GNGSA,A,3,23,29,07,08,09,18,26,28,,,,,1.94,1.18,1.54,1",
    "GPGSV,3,1,10,23,38,230,44,29,71,156,47,07,29,116,41,08,09,081,36,0",
    "GNGLL,4717.11364,N,00833.91565,E,083559.20,A,A",
))


def parse(data: bytes) -> tuple[list[Gga | Rmc | Rejected], NmeaParser]:
    parser = NmeaParser()
    return parser.feed(data), parser


def test_the_checksum_helper_agrees_with_the_textbook() -> None:
    assert sentence("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,") == TEXTBOOK_GGA
    assert sentence("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W") == TEXTBOOK_RMC


def test_gga_gives_position_quality_satellites_hdop_altitude_and_time() -> None:
    (gga,), parser = parse(TEXTBOOK_GGA)
    assert gga == Gga(talker="GP", utc=12 * 3600 + 35 * 60 + 19.0, latitude=pytest.approx(48 + 7.038 / 60),
                      longitude=pytest.approx(11 + 31.0 / 60), quality=1, satellites=8, hdop=0.9, altitude=545.4,
                      geoid_separation=46.9)
    assert (parser.counters.sentences, parser.counters.gga, parser.counters.rejected) == (1, 1, 0)


def test_rmc_gives_status_speed_in_metres_per_second_and_course() -> None:
    (rmc,), _ = parse(TEXTBOOK_RMC)
    assert rmc == Rmc(talker="GP", utc=45319.0, valid=True, latitude=pytest.approx(48 + 7.038 / 60),
                      longitude=pytest.approx(11 + 31.0 / 60), speed=pytest.approx(22.4 * 1852 / 3600),
                      course=84.4)
    assert KNOT == pytest.approx(0.514444, abs=1e-6)


def test_south_and_west_are_negative() -> None:
    (gga,), _ = parse(sentence("GPGGA,000001.5,3339.5764,S,07033.8712,W,2,11,0.7,520.0,M,,M,,"))
    assert gga.latitude == pytest.approx(-(33 + 39.5764 / 60)) and gga.longitude == pytest.approx(-(70 + 33.8712 / 60))
    assert gga.utc == 1.5 and gga.quality == 2 and gga.geoid_separation is None


def test_a_ublox_epoch_gives_its_rmc_and_gga_and_counts_the_rest() -> None:
    out, parser = parse(UBLOX_EPOCH)
    assert [type(s) for s in out] == [Rmc, Gga]
    rmc, gga = out
    assert rmc.valid and rmc.utc == gga.utc == 8 * 3600 + 35 * 60 + 59.2
    assert gga.talker == "GN" and gga.hdop == 1.01 and gga.latitude == pytest.approx(47 + 17.11399 / 60)
    assert parser.ignored == {"GNVTG": 1, "GNGSA": 1, "GPGSV": 1, "GNGLL": 1}
    assert parser.counters.ignored == 4 and parser.counters.sentences == 6 and parser.counters.rejected == 0


@pytest.mark.parametrize("talker", ["GP", "GN", "GL", "GA", "GB", "BD"])
def test_every_gnss_talker_is_read(talker: str) -> None:
    (gga,), _ = parse(sentence(f"{talker}GGA,120000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"))
    assert gga.talker == talker


def test_other_talkers_and_proprietary_sentences_are_ignored_not_refused() -> None:
    out, parser = parse(sentence("GQGGA,120000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
                        + sentence("PUBX,00,120000.00,4807.038,N") + sentence("PMTK001,314,3"))
    assert out == []
    assert parser.ignored == {"GQGGA": 1, "PUBX": 1, "PMTK001": 1} and parser.counters.rejected == 0


def test_no_fix_sentences_of_a_cold_start_parse_with_empty_fields() -> None:
    # what a u-blox prints before its first fix
    (gga, rmc), _ = parse(b"$GPGGA,,,,,,0,00,99.99,,,,,,*48\r\n$GPRMC,,V,,,,,,,,,,N*53\r\n")
    assert gga == Gga(talker="GP", utc=None, latitude=None, longitude=None, quality=0, satellites=0, hdop=99.99,
                      altitude=None, geoid_separation=None)
    assert rmc == Rmc(talker="GP", utc=None, valid=False, latitude=None, longitude=None, speed=None, course=None,
                      mode="N")


def test_an_empty_quality_or_status_is_no_fix_not_a_field_error() -> None:
    (gga, rmc), parser = parse(sentence("GPGGA,000428.00,,,,,,00,,,M,,M,,")
                               + sentence("GPRMC,000428.00,,,,,,,,,,,"))
    assert gga.quality == 0 and gga.latitude is None and not rmc.valid and rmc.latitude is None
    assert parser.counters.rejected == 0


@pytest.mark.parametrize("no_fix", [
    # the MediaTek MT3329 before its first fix: 89 degrees 60 minutes, a placeholder
    "GPGGA,235946.005,8960.000000,N,00000.000000,E,0,0,,137.000,M,13.000,M,,",
    "GPRMC,235946.005,V,8960.000000,N,00000.000000,E,0.000,0.00,050180,,,N",
    # 360 degrees of longitude
    "GNGGA,120000.00,0000.0000,N,36000.0000,E,0,00,99.9,,M,,M,,",
    "GNRMC,120000.00,V,0000.0000,N,36000.0000,E,,,010120,,,N",
], ids=["gga_8960", "rmc_8960", "gga_36000", "rmc_36000"])
def test_the_placeholder_position_of_a_no_fix_epoch_is_not_read(no_fix: str) -> None:
    (item,), parser = parse(sentence(no_fix))
    assert isinstance(item, (Gga, Rmc)) and item.latitude is None and item.longitude is None
    assert parser.counters.rejected == 0


def test_the_same_position_with_a_fix_is_a_field_error() -> None:
    (bad,), _ = parse(sentence("GPGGA,235946.005,8960.000000,N,00000.000000,E,1,5,1.2,137.000,M,13.000,M,,"))
    assert bad.kind is RejectKind.FIELD
    assert bad.reason == "GGA field 2 (latitude) '8960.000000' is beyond 90 degrees (or its minutes beyond 59)"


def test_rmc_status_a_with_mode_n_is_not_valid() -> None:
    (rmc,), parser = parse(sentence("GPRMC,120000.00,A,4807.038,N,01131.000,E,0.0,,230394,,,N"))
    assert rmc.valid is False and rmc.mode == "N" and rmc.latitude is None and parser.counters.rejected == 0
    (rmc,), _ = parse(sentence("GPRMC,120000.00,A,4807.038,N,01131.000,E,0.0,,230394,,,D"))
    assert rmc.valid is True and rmc.mode == "D" and rmc.latitude == pytest.approx(48 + 7.038 / 60)


def test_zero_satellites_are_read_and_said() -> None:
    (gga,), _ = parse(sentence("GPGGA,200010,5504.4344,N,01025.5385,E,2,00,2.5,-9.1,M,43.9,M,,"))
    assert gga.quality == 2 and gga.satellites == 0 and gga.no_satellites
    (gga,), _ = parse(sentence("GPGGA,200010,5504.4344,N,01025.5385,E,2,,,,,,,"))
    assert gga.satellites is None and not gga.no_satellites


def test_a_gga_of_13_fields_is_read() -> None:
    # the Saab R4 leaves out the last field (and the unknown ones before it)
    (gga,), parser = parse(sentence("GPGGA,130711,5012.790800,N,00806.879600,W,2,,,,,,,"))
    assert gga.quality == 2 and gga.latitude == pytest.approx(50 + 12.7908 / 60)
    assert gga.longitude == pytest.approx(-(8 + 6.8796 / 60)) and gga.hdop is None and gga.altitude is None
    assert parser.counters.rejected == 0


def test_an_integrated_receiver_talker_in_is_read() -> None:
    out, _ = parse(sentence("INGGA,120000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
                   + sentence("INRMC,120000,A,4807.038,N,01131.000,E,0.1,10.0,230394,,,A"))
    assert [(type(s), s.talker) for s in out] == [(Gga, "IN"), (Rmc, "IN")]


def test_a_doubled_dollar_is_one_skipped_byte_not_a_lost_sentence() -> None:
    (gga,), parser = parse(b"$" + TEXTBOOK_GGA)
    assert gga.quality == 1 and parser.counters.rejected == 0 and parser.counters.garbage_bytes == 1


def test_a_lone_line_feed_ends_a_sentence_too_and_a_doubled_cr_is_one_line_end() -> None:
    (gga,), _ = parse(TEXTBOOK_GGA.replace(b"\r\n", b"\n"))
    assert gga.quality == 1
    (gga,), parser = parse(TEXTBOOK_GGA.replace(b"\r\n", b"\r\r\n"))
    assert gga.quality == 1 and parser.counters.rejected == 0


STREAM = (b"\x00\xffnoise" + TEXTBOOK_GGA + b"$GPGGA,12" + TEXTBOOK_RMC + UBLOX_EPOCH
          + sentence("GPGGA,123520,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "00") + b"\r\n\r\n"
          + sentence("GPGGA,123521,4807.038,N,01131.000,E,x,08,0.9,545.4,M,46.9,M,,") + b"$" + b"9" * 90
          + TEXTBOOK_GGA)


def test_any_chunking_gives_the_same_sentences_and_counters() -> None:
    whole, parser = parse(STREAM)
    assert [type(s).__name__ for s in whole] == ["Gga", "Rejected", "Rmc", "Rmc", "Gga", "Rejected", "Rejected",
                                                 "Rejected", "Gga"]
    expected = (whole, parser.counters, parser.ignored)
    bytewise = NmeaParser()
    out = [s for k in range(len(STREAM)) for s in bytewise.feed(STREAM[k:k + 1])]
    assert (out, bytewise.counters, bytewise.ignored) == expected
    for cut in range(len(STREAM) + 1):
        split = NmeaParser()
        out = split.feed(STREAM[:cut]) + split.feed(STREAM[cut:])
        assert (out, split.counters, split.ignored) == expected, cut


def test_garbage_between_sentences_is_counted_and_skipped() -> None:
    out, parser = parse(b"\x00\xffnoise" + TEXTBOOK_GGA + b"\r\nmore" + TEXTBOOK_RMC)
    assert [type(s) for s in out] == [Gga, Rmc]
    assert parser.counters.garbage_bytes == 11 and parser.counters.bytes == 11 + 2 + len(TEXTBOOK_GGA + TEXTBOOK_RMC)


def test_a_refused_sentence_says_where_it_started_in_the_stream() -> None:
    data = b"xyz" + TEXTBOOK_GGA.replace(b"*47", b"*46") + TEXTBOOK_GGA
    (bad, good), _ = parse(data)
    assert bad.offset == 3 and bad.text == TEXTBOOK_GGA[:-2].replace(b"*47", b"*46").decode()
    assert str(bad) == f"checksum 47, sentence says 46: {bad.text}"
    assert good.quality == 1


def _padded_gga(length: int) -> bytes:
    """A right GGA of exactly ``length`` characters, ``$`` to LF (latitude decimals padded)."""
    base = sentence("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
    pad = "0" * (length - len(base))
    return sentence(f"GPGGA,123519,4807.038{pad},N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")


def test_sentences_longer_than_nmeas_82_characters_are_read_and_counted() -> None:
    # the MT3339 (Adafruit Ultimate GPS) sends an 84-character GGA: four-digit age and station fields
    mt3339 = sentence("GPGGA,202640.000,4404.1306,N,12118.8515,W,2,10,0.98,1127.7,M,-19.6,M,0000,0000")
    assert len(mt3339) == 84
    (gga, standard, longest), parser = parse(mt3339 + _padded_gga(82) + _padded_gga(256))
    assert gga.quality == 2 and gga.hdop == 0.98 and gga.latitude == pytest.approx(44 + 4.1306 / 60)
    assert standard.quality == longest.quality == 1
    assert parser.counters.long_sentences == 2 and parser.counters.rejected == 0


def test_a_line_beyond_256_characters_is_too_long() -> None:
    (bad, after), parser = parse(_padded_gga(257) + TEXTBOOK_GGA)
    assert bad.kind is RejectKind.TOO_LONG and bad.reason == "longer than 256 characters without a line end"
    assert after.quality == 1 and parser.counters.too_long == 1


GOOD = "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"
BAD_INPUT = [
    # (case, bytes, kind, reason)
    ("wrong checksum", sentence(GOOD, "4B"), RejectKind.CHECKSUM, "checksum 47, sentence says 4B"),
    ("lower-case checksum is still compared", sentence(GOOD, "4b"), RejectKind.CHECKSUM,
     "checksum 47, sentence says 4B"),
    ("no checksum", f"${GOOD}\r\n".encode(), RejectKind.FRAMING, "no '*HH' checksum at the end"),
    ("checksum not hex", sentence(GOOD, "G7"), RejectKind.FRAMING, "checksum '*G7' is not '*' and two hex digits"),
    ("checksum too short", sentence(GOOD, "4"), RejectKind.FRAMING, "checksum '*4' is not '*' and two hex digits"),
    ("cut short by the next sentence", b"$GPGGA,1235", RejectKind.FRAMING,
     "sentence cut short after 11 characters by the next '$' (bytes lost on the line?)"),
    ("a byte that is not printable", sentence("GPGGA,\x00" + GOOD[6:]), RejectKind.FRAMING,
     "character 0x00 at position 7 is not printable"),
    ("too long", b"$GPGGA," + b"1," * 130 + b"\r\n", RejectKind.TOO_LONG,
     "longer than 256 characters without a line end"),
    ("fix quality not a number", sentence(GOOD.replace(",E,1,", ",E,x,")), RejectKind.FIELD,
     "GGA field 6 (fix quality) 'x' is not a number"),
    ("fix quality not whole", sentence(GOOD.replace(",E,1,", ",E,1.5,")), RejectKind.FIELD,
     "GGA field 6 (fix quality) '1.5' is not a whole number"),
    ("latitude not ddmm.mmmm", sentence(GOOD.replace("4807.038", "48x7.038")), RejectKind.FIELD,
     "GGA field 2 (latitude) '48x7.038' is not ddmm.mmmm"),
    ("latitude beyond the pole", sentence(GOOD.replace("4807.038", "9107.038")), RejectKind.FIELD,
     "GGA field 2 (latitude) '9107.038' is beyond 90 degrees (or its minutes beyond 59)"),
    ("minutes beyond 59", sentence(GOOD.replace("01131.000", "01171.000")), RejectKind.FIELD,
     "GGA field 4 (longitude) '01171.000' is beyond 180 degrees (or its minutes beyond 59)"),
    ("hemisphere not N or S", sentence(GOOD.replace(",N,", ",X,")), RejectKind.FIELD,
     "GGA field 3 (N/S) 'X' is not N or S"),
    ("hemisphere missing", sentence(GOOD.replace(",E,", ",,")), RejectKind.FIELD,
     "GGA field 5 (E/W) is empty but field 4 (longitude) is not"),
    ("a fix without a position", sentence(GOOD.replace("4807.038,N", ",")), RejectKind.FIELD,
     "GGA field 2 (latitude) is empty but field 6 (fix quality) is 1"),
    ("too few fields", sentence("GPGGA,123519,4807.038,N,01131.000"), RejectKind.FIELD,
     "GGA has 4 fields after the address, needs 9"),
    ("time of day out of range", sentence(GOOD.replace("123519", "256000")), RejectKind.FIELD,
     "GGA field 1 (UTC time) '256000' is not a time of day"),
    ("time not hhmmss", sentence(GOOD.replace("123519", "12:35")), RejectKind.FIELD,
     "GGA field 1 (UTC time) '12:35' is not a time hhmmss.ss"),
    ("negative HDOP", sentence(GOOD.replace(",0.9,", ",-0.9,")), RejectKind.FIELD,
     "GGA field 8 (HDOP) '-0.9' is negative"),
    ("satellites not a number", sentence(GOOD.replace(",08,", ",eight,")), RejectKind.FIELD,
     "GGA field 7 (satellites) 'eight' is not a number"),
    ("altitude a Python-only float", sentence(GOOD.replace("545.4", "nan")), RejectKind.FIELD,
     "GGA field 9 (altitude) 'nan' is not a number"),
    ("RMC status", sentence("GPRMC,123519,X,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W"), RejectKind.FIELD,
     "RMC field 2 (status) 'X' is not A or V"),
    ("RMC speed", sentence("GPRMC,123519,A,4807.038,N,01131.000,E,fast,084.4,230394,003.1,W"), RejectKind.FIELD,
     "RMC field 7 (speed) 'fast' is not a number"),
    ("RMC speed negative", sentence("GPRMC,123519,A,4807.038,N,01131.000,E,-2.0,084.4,230394,003.1,W"),
     RejectKind.FIELD, "RMC field 7 (speed) '-2.0' is outside 0 to 1000 knots"),
    ("RMC speed beyond any vehicle's", sentence("GPRMC,123519,A,4807.038,N,01131.000,E,9999.9,084.4,230394,,"),
     RejectKind.FIELD, "RMC field 7 (speed) '9999.9' is outside 0 to 1000 knots"),
    ("RMC course beyond a turn", sentence("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,361.0,230394,003.1,W"),
     RejectKind.FIELD, "RMC field 8 (course) '361.0' is outside 0 to 360 degrees"),
    ("RMC course negative", sentence("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,-5,230394,003.1,W"),
     RejectKind.FIELD, "RMC field 8 (course) '-5' is outside 0 to 360 degrees"),
    ("RMC too few fields", sentence("GPRMC,123519,A,4807.038,N"), RejectKind.FIELD,
     "RMC has 4 fields after the address, needs 9"),
    ("RMC valid without a position", sentence("GPRMC,123519,A,,,01131.000,E,022.4,084.4,230394,003.1,W"),
     RejectKind.FIELD, "RMC field 3 (latitude) is empty but field 2 (status) is A"),
    ("address", sentence("GPGG,123519"), RejectKind.FIELD,
     "field 0 (address) 'GPGG' is not a talker and a sentence type (as GPGGA)"),
]


@pytest.mark.parametrize(("case", "data", "kind", "reason"), BAD_INPUT, ids=[c[0] for c in BAD_INPUT])
def test_each_bad_sentence_gives_its_reason_is_counted_and_the_next_one_parses(
        case: str, data: bytes, kind: RejectKind, reason: str) -> None:
    out, parser = parse(data + TEXTBOOK_GGA)
    assert len(out) == 2, out
    bad, good = out
    assert isinstance(bad, Rejected) and (bad.kind, bad.reason) == (kind, reason)
    assert isinstance(good, Gga) and good.quality == 1
    counts = {k: getattr(parser.counters, name) for k, name in (
        (RejectKind.FRAMING, "framing_errors"), (RejectKind.TOO_LONG, "too_long"),
        (RejectKind.CHECKSUM, "checksum_errors"), (RejectKind.FIELD, "field_errors"))}
    assert counts == {k: int(k is kind) for k in RejectKind}
    assert parser.counters.rejected == 1


def test_parsed_numbers_are_finite() -> None:
    (gga,), _ = parse(sentence("GPGGA,235959.999,0000.000,N,00000.000,W,1,00,0.0,-12.5,M,-30.1,M,,"))
    assert gga.utc == pytest.approx(86399.999) and gga.latitude == 0.0 and gga.longitude == 0.0
    assert all(math.isfinite(v) for v in (gga.hdop, gga.altitude, gga.geoid_separation))
