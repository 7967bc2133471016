"""Every reader and decoder on arbitrary input: a value or its own error, never anything else.

The corpus holds the inputs someone thought of; these hold the ones nobody
did. Each reader gets random bytes and random near-valid text (fragments of
its own format), and must return or raise its documented error - never
another exception, never hang (hypothesis' deadline), never a message of
more than one printable line.
"""

from __future__ import annotations

import functools
import json
import struct
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robomagellan import fileio
from robomagellan.fileio import ConfigError

FUZZ = settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])

_YAML_PIECES = st.sampled_from(["a", "b", ":", " ", "\n", "  ", "- ", "[", "]", "{", "}", ",", "&x ", "*x", "<<",
                                "1", "1e400", "9" * 30, "'", '"', "#", "!!binary", "!!python/name:x", "?", "|",
                                "\t", "---", "...", "\x00", "\x1b", "é", "\ud800"])
_JSON_PIECES = st.sampled_from(['{', '}', '[', ']', ',', ':', '"a"', '"b"', '1', '-0.5e3', 'true', 'null', 'NaN',
                                '9' * 25, ' ', '\n', '"\\ud800"', '"\\x"', "'", '/', '"\x01"'])


def _one_line(exc: Exception) -> None:
    assert str(exc).isprintable(), str(exc)  # one line: a newline or a control character is not printable


@functools.cache
def _library():
    from robomagellan.app import build_library

    return build_library()


@FUZZ
@given(st.one_of(st.text(max_size=300), st.lists(_YAML_PIECES, max_size=80).map("".join)))
def test_the_yaml_reader_returns_a_document_or_its_own_error(text):
    try:
        doc = fileio.parse_yaml(text)
    except ConfigError as exc:
        _one_line(exc)
    else:
        assert isinstance(doc.lines, dict)


@FUZZ
@given(st.one_of(st.text(max_size=300), st.lists(_JSON_PIECES, max_size=80).map("".join)))
def test_the_json_reader_agrees_with_python_s_json_on_what_it_accepts(text):
    try:
        doc = fileio.parse_json(text)
    except ConfigError as exc:
        _one_line(exc)
    else:
        # anything accepted is JSON Python reads the same way (strict: no NaN)
        assert doc.data == json.loads(text, parse_constant=lambda c: pytest.fail(f"accepted {c}"))


@FUZZ
@given(st.binary(max_size=200), st.sampled_from([b"", b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR", b"P5\n", b"BM",
                                                  b"\xff\xd8", b"II*\x00", b"MM\x00*", b"RIFF\x00\x00\x00\x00WEBP"]))
def test_an_image_header_is_read_or_refused_from_any_bytes(tail, head):
    header = fileio.image_header(head + tail)
    assert header is None or (header.width >= 0 and header.height >= 0)


@FUZZ
@given(st.integers(0, 70_000), st.integers(0, 70_000), st.binary(max_size=64))
def test_reading_an_image_whatever_its_header_claims_is_an_image_or_one_error(tmp_path_factory, width, height, tail):
    ihdr = b"IHDR" + struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + ihdr + struct.pack(">I", zlib.crc32(ihdr)) + tail
    path = tmp_path_factory.mktemp("img") / "map.png"
    path.write_bytes(data)
    try:
        image = fileio.read_image(path, "map image", max_side=2000, max_pixels=1_000_000, why="test")
    except ConfigError as exc:
        _one_line(exc)
    else:
        assert image.shape[:2] == (height, width)


@FUZZ
@given(st.binary(max_size=400))
def test_a_behaviour_file_of_any_bytes_is_checked_never_raises(data):
    from robomagellan.organizational.checker import check_source
    from robomagellan.organizational.source import SourceError, decode_source

    try:
        source = decode_source(data, "b.fsm")
    except SourceError:
        return
    result = check_source(source, _library())
    assert result.ok == (result.machine is not None)


_BEHAVIOUR_PIECES = st.sampled_from(["@Actions\n", "@Conditions\n", "@States\n", "@FSM\n", "+ a\n", "+ b\n",
                                     "+ go : change_state\n", "+ t : check_timer\n", "go(next: b)\n",
                                     "t(name: x, time: ١) >> go(next: a)\n", "go(next: terminate)\n", "(", ")",
                                     ">>", "&&", '"', "\\", "#", " ", "\t", "\x1b", "da\u0301nc\u0327ar", "1e400"])


@FUZZ
@given(st.lists(_BEHAVIOUR_PIECES, max_size=40).map("".join))
def test_a_near_valid_behaviour_is_checked_and_its_messages_are_printable(text):
    from robomagellan.organizational.checker import check_source
    from robomagellan.organizational.diagnostics import format_report
    from robomagellan.organizational.source import decode_source

    result = check_source(decode_source(text.encode(), "b.fsm"), _library())
    report = format_report(result.path, result.problems, result.lines)
    assert not any(ord(c) < 32 and c not in "\n\t" for c in report)


@FUZZ
@given(st.lists(_JSON_PIECES, max_size=60).map("".join))
def test_a_queries_file_is_read_or_refused_in_one_line(tmp_path_factory, text):
    from robomagellan.mission.plan import read_queries

    path = tmp_path_factory.mktemp("q") / "q.json"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        queries = read_queries(path)
    except ValueError as exc:
        _one_line(exc)
    else:
        assert all(q.error or (q.start is not None and q.goal is not None) for q in queries)


_PARAM_PIECES = st.sampled_from(["trajectory:\n", "  max_speed: ", "1.2", "1e300", "-1", ".nan", "true", "[1]",
                                 "{}", "\n", "planner:\n", "  margin: ", "vision:\n", "  nope: 1\n", "x: 1\n", "&a ",
                                 "*a", "9" * 25])


@FUZZ
@given(st.lists(_PARAM_PIECES, max_size=30).map("".join))
def test_a_parameter_file_is_read_or_refused_in_one_line(tmp_path_factory, text):
    from robomagellan.app import run_modules
    from robomagellan.runtime.param_file import read_parameter_file

    path = tmp_path_factory.mktemp("p") / "p.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        values = read_parameter_file(path, run_modules())
    except ConfigError as exc:
        _one_line(exc)
    else:
        assert all(isinstance(v, dict) for v in values.values())


@FUZZ
@given(st.binary(max_size=300), st.sampled_from([bytes, bytearray, memoryview]))
def test_the_frame_decoder_takes_any_bytes_like_object_and_never_raises(data, kind):
    from robomagellan.hardware.protocol import FrameDecoder

    decoder = FrameDecoder()
    frames = decoder.feed(kind(data)) + decoder.feed(np.frombuffer(data, np.uint8))
    assert all(1 <= len(f.datums) <= 16 for f in frames)


@FUZZ
@given(st.one_of(st.text(max_size=200), st.lists(_JSON_PIECES, max_size=40).map("".join)))
def test_a_recording_s_stored_report_is_read_or_refused(text):
    from robomagellan.mission.inspect import RecordingError, _parse_report

    try:
        report = _parse_report("r.rrd", text)
    except RecordingError as exc:
        _one_line(exc)
    else:
        assert isinstance(report, dict)
