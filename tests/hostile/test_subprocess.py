"""Hostile inputs through the real ``python -m robomagellan``, with 1 GiB of address space and a time limit.

What only a process shows: the interpreter's exit status, a traceback no
``except`` of ours saw, memory that a bounded reader never takes (an
image decoded in full, an alias bomb expanded), a read that blocks for
ever. A sample of the corpus (one case per format and kind of hostility)
and two images that are real bombs - valid files that decode to more
than the process may hold - run here; the rest of the corpus runs in
process (``test_corpus.py``).
"""

from __future__ import annotations

import struct
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from .corpus import CASES, MAP, SITE
from .harness import Case, Generated, judge, prepare, run_in_subprocess, show

#: the robot's Raspberry Pi has 1 GB: what a refused input may cost is far less
MEMORY = 1 << 30

SAMPLE = [
    "yaml-params-run-alias-bomb", "yaml-course-deep-lists", "yaml-map-int-5000-digits", "yaml-robot-duplicate-key",
    "yaml-params-run-char-device", "json-queries-fifo", "json-queries-deep", "behaviour-check-fifo",
    "behaviour-run-escape-in-name", "behaviour-check-too-large", "inspect-fifo", "plugin-run-str-raises",
    "args-unknown-command", "args-run-rate-inf", "image-colors-png-20000-square", "output-run-report-fifo",
    "course-mover-through-wall",
]


def _bomb(width: int, height: int) -> Generated:
    """A valid grey PNG of ``width`` x ``height`` zeros: a few hundred KB that decode to width x height bytes."""

    def make(path: Path) -> None:
        ihdr = b"IHDR" + struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
        packer = zlib.compressobj(1)
        row = bytes(width + 1)
        idat = b"IDAT" + b"".join(packer.compress(row) for _ in range(height)) + packer.flush()
        chunks = [ihdr, idat, b"IEND"]
        path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"".join(
            struct.pack(">I", len(c) - 4) + c + struct.pack(">I", zlib.crc32(c)) for c in chunks))

    return make


BOMBS = [
    Case("bomb-png-12000-square", ("plan", MAP, "--start", "1,1", "--goal", "3,3"),
         {**SITE, "site/map.png": Generated(_bomb(12000, 12000))},
         says=(f"{MAP}:1: field 'image'", "is 12000 x 12000 pixels (PNG); the limit is 10000 pixels on a side")),
    Case("bomb-png-million-by-two", ("plan", MAP, "--start", "1,1", "--goal", "3,3"),
         {**SITE, "site/map.png": Generated(_bomb(1_000_000, 2))},
         says=(f"{MAP}:1: field 'image'", "is 1000000 x 2 pixels (PNG)")),
    Case("bomb-png-cells", ("plan", MAP, "--start", "1,1", "--goal", "3,3"),
         {**SITE, "site/map.png": Generated(_bomb(5000, 2001))},
         says=(f"{MAP}:1: field 'image'", "and 10 million in all: the planner's tables take ~55 bytes a cell")),
]

CHOSEN = [c for c in CASES if c.id in SAMPLE] + BOMBS


def test_the_sample_names_cases_of_the_corpus():
    assert sorted(c.id for c in CHOSEN if not c.id.startswith("bomb-")) == sorted(SAMPLE)


def test_a_hostile_input_in_a_process_of_1_gib_gets_exactly_its_outcome(tmp_path):
    """All at once, two at a time (each process is a second of imports): one test, every case judged."""
    folders = {}
    for case in CHOSEN:
        folders[case.id] = tmp_path / case.id
        folders[case.id].mkdir()
        prepare(case, folders[case.id])
    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(lambda c: run_in_subprocess(c.argv, folders[c.id], MEMORY), CHOSEN))
    failures = [f"{'; '.join(problems)}\n{show(case, outcome)}" for case, outcome in zip(CHOSEN, outcomes)
                if (problems := judge(case, outcome))]
    assert not failures, "\n\n".join(failures)


@pytest.mark.parametrize("bomb", BOMBS[:1], ids=lambda c: c.id)
def test_the_bomb_is_real_it_would_not_fit_once_decoded(bomb, tmp_path):
    """The 12000 x 12000 map is a valid PNG of 144 million pixels: decoded whole, it alone takes 144 MB,
    and the planner's tables over it 8 GB (the refusal above is the header's, not a failed decode)."""
    from robomagellan.fileio import image_header

    prepare(bomb, tmp_path)
    data = (tmp_path / "site" / "map.png").read_bytes()
    header = image_header(data)
    assert (header.width, header.height) == (12000, 12000) and len(data) < 2_000_000
    at = 8 + 25  # after the signature and IHDR: the IDAT chunk
    (length,) = struct.unpack(">I", data[at:at + 4])
    assert data[at + 4:at + 8] == b"IDAT"
    stream = zlib.decompressobj()
    rows = stream.decompress(data[at + 8:at + 8 + length], 3 * 12001)  # the first three rows, not all 144 MB
    assert rows == bytes(3 * 12001) and stream.unconsumed_tail  # and far more to come
