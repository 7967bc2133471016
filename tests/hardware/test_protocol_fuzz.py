"""Property tests: whatever the line does to the bytes, the decoder never
crashes, never invents a frame, and is back in step within one frame."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robomagellan.hardware import protocol as p

# The examples are fixed in CI (tests/conftest.py); a random CRC collision
# (odds 1 in 65536 per well-formed damaged frame) cannot make it flaky.
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

datum = st.builds(p.Datum, st.integers(0, 255), st.integers(-(2**63), 2**63 - 1))
frame_contents = st.lists(datum, min_size=1, max_size=p.MAX_DATUMS)


def _stream(contents: list[list[p.Datum]]) -> tuple[list[p.Frame], list[bytes]]:
    frames = [p.Frame(k % 256, tuple(c)) for k, c in enumerate(contents)]
    return frames, [p.encode_frame(f.seq, f.datums) for f in frames]


def _decode(data: bytes, chunk: int) -> tuple[list[p.Frame], p.FrameDecoder]:
    decoder = p.FrameDecoder()
    decoder.feed(b"\x00")
    out = [f for k in range(0, len(data), chunk) for f in decoder.feed(data[k : k + chunk])]
    return out, decoder


def _is_subsequence(found: list[p.Frame], sent: list[p.Frame]) -> bool:
    it = iter(sent)
    return all(any(f == s for s in it) for f in found)


@FUZZ
@given(st.binary(max_size=4000), st.integers(1, 300))
def test_random_bytes_never_crash_the_decoder_nor_make_frames(data: bytes, chunk: int) -> None:
    frames, decoder = _decode(data, chunk)
    # Nothing was sent, so any frame would be invented: only a CRC collision
    # (with a length of seq + N datums + crc) could pass, far below one in
    # these fixed examples.
    assert frames == []
    assert decoder.counters.frames == 0
    assert decoder.counters.discarded_bytes <= len(data)


@FUZZ
@given(st.lists(frame_contents, min_size=1, max_size=8), st.integers(1, 64))
def test_clean_stream_decodes_exactly_in_any_chunking(contents: list[list[p.Datum]], chunk: int) -> None:
    frames, wires = _stream(contents)
    found, decoder = _decode(b"".join(wires), chunk)
    assert found == frames
    assert decoder.counters.resyncs == 0 and decoder.counters.seq_gaps == 0


@FUZZ
@given(st.lists(frame_contents, min_size=3, max_size=8), st.data())
def test_bit_flips_lose_at_most_the_frames_they_touch(contents: list[list[p.Datum]], data: st.DataObject) -> None:
    frames, wires = _stream(contents)
    victim = data.draw(st.integers(0, len(wires) - 1), label="victim")
    wire = bytearray(wires[victim])
    for _ in range(data.draw(st.integers(1, 3), label="flips")):
        position = data.draw(st.integers(0, len(wire) - 1))
        wire[position] ^= 1 << data.draw(st.integers(0, 7))
    damaged = [*wires[:victim], bytes(wire), *wires[victim + 1 :]]
    found, _ = _decode(b"".join(damaged), 17)
    assert _is_subsequence(found, frames), "a damaged frame decoded to something never sent"
    # A flipped delimiter merges the victim with the next frame: both lost, no more.
    lost = {victim, victim + 1}
    for k, frame in enumerate(frames):
        if k not in lost:
            assert frame in found, f"frame {k} was intact but not decoded"


@FUZZ
@given(st.lists(frame_contents, min_size=2, max_size=8), st.data())
def test_truncated_frames_cost_only_themselves(contents: list[list[p.Datum]], data: st.DataObject) -> None:
    frames, wires = _stream(contents)
    victim = data.draw(st.integers(0, len(wires) - 1), label="victim")
    cut = data.draw(st.integers(0, len(wires[victim]) - 1), label="bytes kept")
    truncated = [*wires[:victim], wires[victim][:cut], *wires[victim + 1 :]]
    found, _ = _decode(b"".join(truncated), 29)
    assert _is_subsequence(found, frames)
    # the truncated frame has lost its delimiter, so it swallows the next one
    for k, frame in enumerate(frames):
        if k not in (victim, victim + 1):
            assert frame in found


@FUZZ
@given(st.lists(frame_contents, min_size=2, max_size=8), st.binary(min_size=1, max_size=600), st.data())
def test_inserted_garbage_is_survived_within_one_frame(
    contents: list[list[p.Datum]], garbage: bytes, data: st.DataObject
) -> None:
    frames, wires = _stream(contents)
    at = data.draw(st.integers(0, len(wires)), label="insert before frame")
    noisy = [*wires[:at], garbage, *wires[at:]]
    found, decoder = _decode(b"".join(noisy), 41)
    assert _is_subsequence(found, frames)
    # garbage without a trailing 0x00 merges with the next frame: at most that one is lost
    for k, frame in enumerate(frames):
        if k != at:
            assert frame in found
    assert decoder.counters.frames == len(found)
