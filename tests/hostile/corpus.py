"""The hostile corpus: bad inputs over every command and file format, each with its exact outcome.

Built from a few valid files (a behaviour, a small site and its course, a
robot profile) and, for each format, the ways a file can be wrong: payloads
any YAML or JSON reader must survive (applied to every file of that format
and through every command that reads it), the fields of each format with
values out of range, images whose header lies, special files in place of
files, command-line values. ``CASES`` is the whole corpus; every case says
the exit status and what its one line of message must contain.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

from ..sim.simkit import write_course
from .harness import Case, Directory, Fifo, Generated, Link

# The valid files the cases start from ----------------------------------------------------------------

BEHAVIOUR = """@Actions
+ go : change_state
+ wait : add_timer
@Conditions
+ waited : check_timer
@States
+ start
@FSM
+ start
wait(name: t)
waited(name: t, time: 1) >> go(next: terminate)
"""

COURSE_BODY = """start: {x: 5.0, y: 10.0, heading: 90}
cones:
  - {name: bonus_1, x: 20.0, y: 10.0, bonus: 0.5}
  - {name: final, x: 38.0, y: 18.0, final: true}
"""


def _site(folder: Path) -> None:
    """A 40 x 20 m field with a wall at x 25-27 m, y 0-8 m; its course is ``site/courses/test/world.yaml``."""
    write_course(folder, COURSE_BODY, walls=((25.0, 0.0, 27.0, 8.0),))


SITE = {"site": Generated(_site)}
COURSE = "site/courses/test/world.yaml"
MAP = "site/map.yaml"
ROBOT = Path(__file__).resolve().parents[2] / "robomagellan" / "data" / "robots" / "bruce.yaml"
MAPS = Path(__file__).resolve().parents[2] / "maps"
FAST_RUN = ("--backend", "kinematic", "--quiet")

# Payloads every YAML reader must refuse, in one line naming the file and (where there is one) the line ---

_BOMB = "".join(f"{k}: &{k} [{', '.join([f'*{p}'] * 9) if p else ', '.join(['lol'] * 9)}]\n"
                for p, k in zip(["", *"abcdefgh"], "abcdefghi"))


def _big(path: Path) -> None:
    with open(path, "w", encoding="utf-8") as f:
        line = "# " + "x" * 1000 + "\n"
        for _ in range(4300):
            f.write(line)
        f.write("a: 1\n")


#: (id, content, what the message says, the line it names or None)
YAML_PAYLOADS: list[tuple[str, object, str, int | None]] = [
    ("alias-bomb", _BOMB, "once its aliases (*name) are expanded", 6),
    ("deep-lists", "a: " + "[" * 1000 + "]" * 1000 + "\n", "nested more than 64 levels", 1),
    ("deep-maps", "a: " + "{a: " * 500 + "1" + "}" * 500 + "\n", "nested more than 64 levels", 1),
    ("deep-block", "".join("  " * k + f"k{k}:\n" for k in range(80)) + "  " * 80 + "v: 1\n",
     "nested more than 64 levels", 65),
    ("int-400-digits", "a: 1\nb: " + "9" * 400 + "\n", "a number of 400 digits", 2),
    ("int-5000-digits", "a: 1\nb: " + "9" * 5000 + "\n", "a number of 5000 digits", 2),
    ("hex-int-huge", "a: 0x" + "f" * 40 + "\n", "a number of 40 digits", 1),
    ("int-too-large", "a: 9223372036854775808\n", "a number of 19 digits: more than any field takes", 1),
    ("duplicate-key", "a: 1\nb: 2\na: 3\n", "key 'a' is given twice, on lines 1 and 3", 3),
    ("duplicate-nested", "a:\n  x: 1\n  x: 2\n", "key 'x' is given twice, on lines 2 and 3", 3),
    ("duplicate-flow", "a: {x: 1, y: 2, x: 3}\n", "key 'x' is given twice", 1),
    ("tab-indent", "a:\n\tb: 1\n", "is not valid YAML: found character '\\t' that cannot start any token", 2),
    ("unclosed-flow", "a: [1, 2\nb: 3\n", "is not valid YAML", 2),
    ("bad-mapping", "a: 1\n b: 2\n", "is not valid YAML: mapping values are not allowed here", 2),
    ("not-utf8", b"a: 1\nb: \xff\xfe\n", "is not UTF-8 text", 2),
    ("utf16", "a: 1\n".encode("utf-16"), "is not UTF-8 text", 1),
    ("nul-byte", b"a: 1\x00\n", "is not valid YAML", 1),
    ("escape-char", "a: 1\nb: \x1b[2J\n", "U+001B", 2),
    ("empty", "", "must be a YAML mapping of keys to values, got nothing", None),
    ("only-comments", "# nothing here\n", "got nothing", None),
    ("top-list", "- 1\n- 2\n", "must be a YAML mapping of keys to values, got list", None),
    ("top-scalar", "hello\n", "got str", None),
    ("python-tag", "a: !!python/object/apply:os.system [echo pwned]\n", "could not determine a constructor", 1),
    ("unhashable-key", "? [1, 2]\n: 3\n", "found unhashable key", 1),
    ("undefined-alias", "a: *nowhere\n", "found undefined alias", 1),
    ("two-documents", "a: 1\n---\nb: 2\n", "expected a single document", 2),
    ("bad-date", "a: 2024-99-99\n", "is not valid YAML", None),
    ("bad-binary", "a: !!binary 'zzz'\n", "failed to decode base64 data", 1),
    ("bad-merge", "a: 1\n<<: 5\n", "is not valid YAML", 2),
    ("too-large", Generated(_big), "is too large", None),
]

#: special files where a file belongs
SPECIAL = [
    ("fifo", Fifo(), "is not a regular file (a named pipe (FIFO))"),
    ("directory", Directory(), "is a directory"),
    ("char-device", Link("/dev/zero"), "is not a regular file (a character device)"),
    ("loop", Link("loop.yaml"), "cannot be read: Too many levels of symbolic links"),
]


def yaml_roles() -> list[tuple[str, str, tuple[str, ...], str, dict]]:
    """(role, the file's name, a command reading it, the file's own line prefix, files beside it)."""
    return [
        ("params-run", "p.yaml", ("run", "ok.fsm", "--params", "p.yaml", *FAST_RUN), "p.yaml",
         {"ok.fsm": BEHAVIOUR}),
        ("params-sweep", "p.yaml", ("sweep", "ok.fsm", "--params", "p.yaml", "--course", COURSE), "p.yaml",
         {"ok.fsm": BEHAVIOUR, **SITE}),
        ("course", COURSE, ("course", COURSE), COURSE, dict(SITE)),
        ("course-run", COURSE, ("run", "ok.fsm", "--course", COURSE, "--quiet", "--no-camera"), COURSE,
         {"ok.fsm": BEHAVIOUR, **SITE}),
        ("map", MAP, ("plan", MAP, "--start", "1,1", "--goal", "3,3"), MAP, dict(SITE)),
        ("robot", "r.yaml", ("course", COURSE, "--robot", "r.yaml"), "r.yaml", dict(SITE)),
    ]


def _yaml_cases() -> list[Case]:
    cases = []
    for role, name, argv, shown, beside in yaml_roles():
        for pid, content, says, line in YAML_PAYLOADS:
            where = f"{shown}:{line}:" if line else f"{shown}:"
            cases.append(Case(f"yaml-{role}-{pid}", argv, {**beside, name: content}, says=(where, says)))
        for pid, content, says in SPECIAL:
            files = {**beside, name: content}
            if pid == "loop":
                files = {**beside, name: Link(Path(name).name)}  # a link to itself
            cases.append(Case(f"yaml-{role}-{pid}", argv, files, says=(f"{shown}:", says)))
        if role not in ("course", "course-run", "map"):  # those are found by their folder
            rest = {k: v for k, v in beside.items()}
            cases.append(Case(f"yaml-{role}-missing", argv, rest, says=(f"{shown}:", "not found")))
    return cases


# JSON: the planner's queries file -------------------------------------------------------------------

JSON_PAYLOADS: list[tuple[str, object, str, int | None]] = [
    ("deep", "[" * 1000 + "]" * 1000, "nested more than 64 levels", 1),
    ("int-5000-digits", '[{"start": [1, ' + "9" * 5000 + '], "goal": [2, 2]}]', "a number of 5000 digits", 1),
    ("int-400-digits", '[\n{"start": [1, ' + "9" * 400 + '], "goal": [2, 2]}]', "a number of 400 digits", 2),
    ("nan", '[{"start": [NaN, 1], "goal": [2, 2]}]', "NaN is not a JSON number", 1),
    ("infinity", '[{"start": [1, 1],\n "goal": [Infinity, 2]}]', "Infinity is not a JSON number", 2),
    ("duplicate-key", '[{"start": [1, 1],\n "start": [2, 2], "goal": [3, 3]}]',
     "key 'start' is given twice, on lines 1 and 2", 2),
    ("trailing-comma", '[{"start": [1, 1], "goal": [3, 3]},\n]', "is not valid JSON", 2),
    ("comment", '// the queries\n[]', "is not valid JSON", 1),
    ("single-quotes", "[{'start': [1, 1]}]", "is not valid JSON", 1),
    ("unclosed", '[{"start": [1, 1]', "is not valid JSON", 1),
    ("extra", '[]\n[]', "extra text after the JSON value", 2),
    ("control-in-string", '[{"st\x01art": [1, 1]}]', "is not valid JSON", 1),
    ("not-utf8", b'[{"start": [1, 1], "goal": [2, \xff]}]', "is not UTF-8 text", 1),
    ("empty", "", "the text ends where a value was expected", 1),
    ("object", '{"start": [1, 1], "goal": [2, 2]}', "must be a JSON list", None),
    ("too-large", Generated(lambda p: p.write_text("[" + "0, " * 1_500_000 + "0]")), "is too large", None),
]


def _json_cases() -> list[Case]:
    argv = ("plan", MAP, "--queries", "q.json")
    cases = []
    for pid, content, says, line in JSON_PAYLOADS:
        where = f"q.json:{line}:" if line else "q.json:"
        cases.append(Case(f"json-queries-{pid}", argv, {**SITE, "q.json": content}, says=(where, says)))
    for pid, content, says in SPECIAL:
        files = {**SITE, "q.json": Link("q.json") if pid == "loop" else content}
        cases.append(Case(f"json-queries-{pid}", argv, files, says=("q.json:", says)))
    cases.append(Case("json-queries-missing", argv, dict(SITE), says=("q.json:", "queries file not found")))
    return cases


# PNG bytes with any header, for images whose header lies ---------------------------------------------


def png_header(width: int, height: int, body: bytes = b"", *, depth: int = 8, colour: int = 0) -> bytes:
    """A PNG's signature and IHDR for ``width`` x ``height`` (then ``body``: more chunks, or nothing)."""
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk
            + struct.pack(">I", zlib.crc32(chunk)) + body)


def png(width: int, height: int, rows: bytes) -> bytes:
    """A whole grey PNG whose IDAT holds ``rows`` (filter bytes included)."""
    idat = zlib.compress(rows, 9)
    chunk = b"IDAT" + idat
    end = b"IEND"
    return png_header(width, height, struct.pack(">I", len(idat)) + chunk + struct.pack(">I", zlib.crc32(chunk))
                      + struct.pack(">I", 0) + end + struct.pack(">I", zlib.crc32(end)))


# Images: headers that lie, formats that are not images, special files -------------------------------

PGM_HUGE = b"P5\n# a comment\n30000 30000\n255\n" + b"\0" * 64


def _jpeg_header(width: int, height: int) -> bytes:
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, height, width, 1) + b"\x01\x11\x00"
    return b"\xff\xd8" + b"\xff\xe0" + struct.pack(">H", 16) + b"JFIF\x00" + b"\x00" * 9 + sof


def _bmp_header(width: int, height: int) -> bytes:
    return b"BM" + struct.pack("<IHHI", 54, 0, 0, 54) + struct.pack("<IiiHHIIiiII", 40, width, height, 1, 24,
                                                                        0, 0, 0, 0, 0, 0)


def _tiff_header(width: int, height: int) -> bytes:
    entries = [(256, 4, 1, width), (257, 4, 1, height)]
    ifd = struct.pack("<H", len(entries)) + b"".join(struct.pack("<HHII", *e) for e in entries) + b"\0" * 4
    return b"II*\x00" + struct.pack("<I", 8) + ifd


def _webp_header(width: int, height: int) -> bytes:
    body = b"VP8X" + struct.pack("<I", 10) + b"\0" * 4 + (width - 1).to_bytes(3, "little") + \
        (height - 1).to_bytes(3, "little")
    return b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WEBP" + body


#: (id, the map image's bytes, what the message says)
IMAGES: list[tuple[str, object, str]] = [
    ("png-20000-square", png_header(20000, 20000, b"\0" * 64), "is 20000 x 20000 pixels (PNG); the limit is"),
    ("png-million-by-two", png_header(1_000_000, 2), "is 1000000 x 2 pixels"),
    ("png-side-too-long", png_header(10_001, 10), "10001 x 10 pixels"),
    ("png-zero-size", png_header(0, 0), "declares 0 x 0 pixels"),
    ("png-truncated", png_header(50, 50), "cannot be decoded"),
    ("png-damaged", png(4, 4, b"\0" * 20)[:-20] + b"\x12" * 20, "cannot be decoded"),
    ("pgm-huge", PGM_HUGE, "is 30000 x 30000 pixels (PNM)"),
    ("pgm-truncated", b"P5\n100 100\n255\n" + b"\0" * 10, "is not a valid PGM: 10 bytes of pixels for 100 x 100"),
    ("jpeg-huge", _jpeg_header(60000, 60000), "is 60000 x 60000 pixels (JPEG)"),
    ("bmp-huge", _bmp_header(40000, -40000), "is 40000 x 40000 pixels (BMP)"),
    ("tiff-huge", _tiff_header(50000, 50000), "is 50000 x 50000 pixels (TIFF)"),
    ("webp-huge", _webp_header(16000, 16000), "is 16000 x 16000 pixels (WebP)"),
    ("gif", b"GIF89a\x10\x00\x10\x00" + b"\0" * 20, "cannot be read as an image"),
    ("exr", b"\x76\x2f\x31\x01" + b"\0" * 40, "cannot be read as an image"),
    ("text", "image: not really\n", "cannot be read as an image"),
    ("empty", b"", "cannot be read as an image"),
    ("fifo", Fifo(), "is not a regular file (a named pipe (FIFO))"),
    ("directory", Directory(), "is a directory"),
    ("char-device", Link("/dev/zero"), "is not a regular file (a character device)"),
]


def _image_cases() -> list[Case]:
    cases = []
    for iid, content, says in IMAGES:
        cases.append(Case(f"image-map-plan-{iid}", ("plan", MAP, "--start", "1,1", "--goal", "3,3"),
                          {**SITE, "site/map.png": content}, says=(f"{MAP}:1: field 'image'", says)))
    for iid, content, says in IMAGES[:8:3] + IMAGES[-3:]:
        cases.append(Case(f"image-map-course-{iid}", ("course", COURSE), {**SITE, "site/map.png": content},
                          says=(f"{MAP}:1: field 'image'", says)))
        for layer in ("colors", "heights"):
            cases.append(Case(f"image-{layer}-{iid}", ("course", COURSE), {**SITE, f"site/{layer}.png": content},
                              says=(f"site/{layer}.png: ", says)))
    cases.append(Case("image-layer-wrong-size", ("course", COURSE),
                      {**SITE, "site/colors.png": png(4, 4, b"\0" * 20)},
                      says=("site/colors.png: ", "is 4 x 4 px but the map image")))
    cases.append(Case("image-missing", ("plan", MAP, "--start", "1,1", "--goal", "3,3"),
                      {**SITE, "site/map.yaml": "image: nothere.png\nresolution: 0.2\norigin: [0, 0, 0]\nnegate: 0\n"
                                                "occupied_thresh: 0.65\nfree_thresh: 0.196\n"},
                      says=(f"{MAP}:1: field 'image'", "does not exist")))
    return cases


# Fields out of range, one file format at a time -------------------------------------------------------


def _course(body: str) -> dict:
    return {**SITE, COURSE: "coordinates: map\n" + body}


def _course_cases() -> list[Case]:
    start = "start: {x: 5.0, y: 10.0, heading: 90}\n"
    final = "  - {name: final, x: 38.0, y: 18.0, final: true}\n"
    cones = "cones:\n" + final
    rows = [
        ("start-in-wall", "start: {x: 26.0, y: 4.0, heading: 0}\n" + cones, 1, "start.x",
         "the start is inside an obstacle of the map"),
        ("start-off-map", "start: {x: 50.0, y: 4.0}\n" + cones, 1, "start.x", "the start is off the map"),
        ("heading-huge", "start: {x: 5.0, y: 10.0, heading: 1e9}\n" + cones, 1, "start.heading", "must be <= 360"),
        ("heading-nan", "start: {x: 5.0, y: 10.0, heading: .nan}\n" + cones, 1, "start.heading", "must be a number"),
        ("cone-in-wall", start + "cones:\n  - {name: final, x: 26.0, y: 4.0, final: true}\n", 3, "cones[0].x",
         "cone 'final' is inside an obstacle of the map"),
        ("cone-in-obstacle", start + cones + "obstacles:\n  - {name: crate, shape: box, x: 38.0, y: 18.0, "
         "size: [1, 1]}\n", 3, "cones[0].x", "cone 'final' is inside obstacle 'crate'"),
        ("cone-named-cone2", start + "cones:\n  - {name: cone2, x: 20.0, y: 10.0, bonus: 0.5}\n" + final, 3,
         "cones[0].name", "'cone2' is a name the course gives a cone by its number"),
        ("cone-named-final", start + "cones:\n  - {name: final, x: 20.0, y: 10.0, bonus: 0.5}\n"
         "  - {name: last, x: 38.0, y: 18.0, final: true}\n", 3, "cones[0].name", "'final' names the final cone"),
        ("cone-named-map", start + "cones:\n  - {name: map.bottom_left, x: 20.0, y: 10.0, bonus: 0.5}\n" + final, 3,
         "cones[0].name", "map.bottom_left"),
        ("cone-named-time-limit", start + "cones:\n  - {name: time_limit, x: 20.0, y: 10.0, bonus: 0.5}\n" + final,
         3, "cones[0].name", "time_limit"),
        ("two-cones-one-name", start + "cones:\n  - {name: a, x: 20.0, y: 10.0, bonus: 0.5}\n"
         "  - {name: a, x: 21.0, y: 10.0, bonus: 0.5}\n" + final, 4, "cones[1].name", "two cones are called 'a'"),
        ("two-finals", start + "cones:\n" + final + "  - {name: f2, x: 21.0, y: 10.0, final: true}\n", 2, "cones",
         "exactly one cone must be final"),
        ("no-cones", start + "cones: []\n", 2, "cones", "a course needs at least its final cone"),
        ("mover-through-wall", start + cones + "movers:\n  - {name: walker, path: [[20, 4], [32, 4]]}\n", 5,
         "movers[0].path", "walks through an obstacle of the map"),
        ("mover-zero-leg", start + cones + "movers:\n  - {name: walker, path: [[10, 4], [10, 4]]}\n", 5,
         "movers[0].path", "leg 1 has no length"),
        ("mover-speed", start + cones + "movers:\n  - {name: w, path: [[10, 4], [12, 4]], speed: 1e300}\n", 5,
         "movers[0].speed", "must be <= 10"),
        ("mover-radius", start + cones + "movers:\n  - {name: w, path: [[10, 4], [12, 4]], radius: 1e300}\n", 5,
         "movers[0].radius", "must be <="),
        ("banner-zero-length", start + cones + "banners:\n  - {name: s, from: [10, 4], to: [10, 4], top: 2}\n", 5,
         "banners[0]", "has no length"),
        ("banner-two-names", start + cones + "banners:\n  - {name: s, from: [10, 4], to: [11, 4], top: 2}\n"
         "  - {name: s, from: [12, 4], to: [13, 4], top: 2}\n", 6, "banners[1].name", "two banners are called 's'"),
        ("banner-top", start + cones + "banners:\n  - {name: s, from: [10, 4], to: [11, 4], top: 1e300}\n", 5,
         "banners[0].top", "must be <="),
        ("obstacle-huge", start + cones + "obstacles:\n  - {name: o, shape: box, x: 10, y: 4, size: [1e300, 1]}\n",
         5, "obstacles[0].size", "must be"),
        ("obstacle-height", start + cones + "obstacles:\n  - {name: o, shape: cylinder, x: 10, y: 4, radius: 0.3, "
         "height: 1e300}\n", 5, "obstacles[0].height", "must be <="),
        ("obstacle-radius", start + cones + "obstacles:\n  - {name: o, shape: cylinder, x: 10, y: 4, "
         "radius: 1e300}\n", 5, "obstacles[0].radius", "must be <="),
        ("obstacle-heading", start + cones + "obstacles:\n  - {name: o, shape: box, x: 10, y: 4, size: [1, 1], "
         "heading: -1e12}\n", 5, "obstacles[0].heading", "must be >= -360"),
        ("gps-cep", start + cones + "gps: {cep: 1e300}\n", 4, "gps.cep", "must be <="),
        ("gps-bias-time", start + cones + "gps: {bias_time: 1e300}\n", 4, "gps.bias_time", "must be <="),
        ("gps-outage-backwards", start + cones + "gps: {outages: [[10, 5]]}\n", 4, "gps.outages[0]",
         "0 <= from < until"),
        ("fault-until-before-from", start + cones + "sensors:\n  gps: {mode: off, from: 10, until: 5}\n", 5,
         "sensors.gps.until", "must be at least from (10"),
        ("fault-unknown-sensor", start + cones + "sensors:\n  lidar: {mode: off}\n", 5, "sensors.lidar",
         "unknown key"),
        ("light-azimuth", start + cones + "lighting: {sun_azimuth: 1e9}\n", 4, "lighting.sun_azimuth",
         "must be <= 360"),
        ("light-change-at", start + cones + "lighting:\n  changes:\n    - {at: 1e300, brightness: 0.5}\n", 6,
         "lighting.changes[0].at", "must be <="),
        ("time-limit-huge", start + cones + "time_limit: 1e300\n", 4, "time_limit", "must be <= 86400"),
        ("time-limit-zero", start + cones + "time_limit: 0\n", 4, "time_limit", "must be > 0"),
        ("button-at-huge", start + cones + "buttons:\n  - {at: 1e300, press: green}\n", 5, "buttons[0].at",
         "must be <="),
        ("button-duration", start + cones + "buttons:\n  - {at: 1, press: green, duration: 1e300}\n", 5,
         "buttons[0].duration", "must be <="),
        ("rf-at", start + cones + "rf:\n  - {at: -1, trigger: true}\n", 5, "rf[0].at", "must be >= 0"),
        ("unknown-key", start + cones + "hieght: 2\n", 4, "hieght", "unknown key"),
        ("coordinates-bad", None, 0, "coordinates", "must be one of gps, map"),
        ("map-key-missing", "map: nowhere.yaml\n" + start + cones, 1, "map", "does not exist"),
        ("map-key-fifo", "map: pipe.yaml\n" + start + cones, None, None, "is not a regular file"),
    ]
    cases = []
    for cid, body, line, field, says in rows:
        where = (f"{COURSE}:{line + 1}:" if line is not None else f"{COURSE}:") if cid != "map-key-fifo" else \
            "site/courses/test/pipe.yaml:"
        files = _course(body) if body is not None else {**SITE, COURSE: "coordinates: utm\n" + start + cones}
        if cid == "map-key-fifo":
            files["site/courses/test/pipe.yaml"] = Fifo()
        cases.append(Case(f"course-{cid}", ("course", COURSE), files,
                          says=(where, *((f"field '{field}'",) if field else ()), says)))
    return cases


def _map(body: str) -> dict:
    return {**SITE, MAP: body}


def _map_cases() -> list[Case]:
    base = "image: map.png\nresolution: 0.2\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n" \
           "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    rows = [
        ("resolution-zero", base.replace("resolution: 0.2", "resolution: 0"), 2, "resolution", "must be >"),
        ("resolution-tiny", base.replace("resolution: 0.2", "resolution: 1e-300"), 2, "resolution", "must be >="),
        ("resolution-huge", base.replace("resolution: 0.2", "resolution: 1e300"), 2, "resolution", "must be <="),
        ("resolution-text", base.replace("resolution: 0.2", "resolution: fine"), 2, "resolution", "must be a number"),
        ("origin-huge", base.replace("[0.0, 0.0, 0.0]", "[1e300, 0.0, 0.0]"), 3, "origin", "must be"),
        ("origin-yaw", base.replace("[0.0, 0.0, 0.0]", "[0.0, 0.0, 1e9]"), 3, "origin", "yaw"),
        ("origin-short", base.replace("[0.0, 0.0, 0.0]", "[0.0, 0.0]"), 3, "origin", "must be a list of 3 numbers"),
        ("thresholds-crossed", base.replace("free_thresh: 0.196", "free_thresh: 0.9"), 6, "free_thresh",
         "must be below occupied_thresh"),
        ("threshold-above-one", base.replace("occupied_thresh: 0.65", "occupied_thresh: 7"), 5, "occupied_thresh",
         "must be <= 1"),
        ("mode-bad", base + "mode: fancy\n", 7, "mode", "must be one of"),
        ("image-empty", base.replace("image: map.png", "image: ''"), 1, "image", "must be a non-empty text"),
        ("image-number", base.replace("image: map.png", "image: 5"), 1, "image", "must be a non-empty text"),
        ("geo-lat", base + "geo:\n  bottom_left: [91, 0]\n  bottom_right: [0, 1]\n  top_left: [1, 0]\n"
         "  top_right: [1, 1]\n", 8, "geo.bottom_left", "latitude"),
        ("geo-unknown-corner", base + "geo:\n  bottom_left: [1, 0]\n  bottom_right: [1, 0.1]\n  top_left: [1.1, 0]\n"
         "  top_right: [1.1, 0.1]\n  middle: [0, 1]\n", 12, "geo.middle", "unknown corner"),
        ("declination", Generated(lambda p: _with_declination(p, "1e300")), None, "geo.magnetic_declination",
         "must be <= 180"),
    ]
    cases = []
    for cid, body, line, field, says in rows:
        where = f"{MAP}:{line}:" if line else f"{MAP}:"
        cases.append(Case(f"map-{cid}", ("plan", MAP, "--start", "1,1", "--goal", "3,3"), _map(body),
                          says=(where, f"field '{field}'", says)))
    return cases


def _with_declination(path: Path, value: str) -> None:
    """The site's own map.yaml (written just before) with a magnetic declination of ``value``."""
    text = path.read_text() if path.exists() else ""
    path.write_text(text.replace("geo:\n", f"geo:\n  magnetic_declination: {value}\n"))


# Behaviour files ------------------------------------------------------------------------------------


def _with(line: str, value: str) -> str:
    """The valid behaviour with the ``waited`` line's time written as ``value``."""
    return BEHAVIOUR.replace("time: 1", f"time: {value}") if line == "time" else BEHAVIOUR.replace(line, value)


BEHAVIOURS: list[tuple[str, object, int, int | None, str]] = [
    # (id, content, exit status, the line named, what the diagnostic says)
    ("arabic-indic-digits", _with("time", "\u0661\u0662"), 2, 11, "write numbers with the digits 0-9"),
    ("fullwidth-digits", _with("time", "\uff11\uff12"), 2, 11, "write numbers with the digits 0-9"),
    ("underscore-number", _with("time", "1_000"), 2, 11, "write numbers with the digits 0-9"),
    ("inf", _with("time", "inf"), 2, 11, "must be a finite number"),
    ("nan", _with("time", "NaN"), 2, 11, "must be a finite number"),
    ("overflow", _with("time", "1e400"), 2, 11, "must be a finite number"),
    ("escape-in-name", _with("wait(name: t)", "wait(name: t\x1b[2J)"), 2, 10, "\\x1b"),
    ("bidi-in-name", _with("wait(name: t)", "wait(name: t\u202ex)"), 2, 10, "\\u202e"),
    ("bell-in-string", _with("wait(name: t)", 'wait(name: "t\x07")'), 2, 10, "expects a name"),
    ("newline-escape-in-name", _with("wait(name: t)", 'wait(name: "a\\nb")'), 2, 10, "expects a name"),
    ("nul-byte", BEHAVIOUR.encode() + b"\x00", 2, 12, "this is a binary file"),
    ("not-utf8", BEHAVIOUR.encode().replace(b"start\n", b"st\xe9rt\n", 1), 2, 7, "is not UTF-8 text"),
    ("utf16", BEHAVIOUR.encode("utf-16"), 2, 1, "binary file"),
    ("empty", "", 2, 1, "the file is empty"),
    ("only-comments", "# nothing\n# at all\n", 2, 2, "the file has no sections"),
    ("no-states", "@States\n@FSM\n", 2, 1, "the behaviour has no states"),
    ("no-states-actions-only", "@Actions\n+ go : change_state\n@States\n@FSM\n", 2, 3, "has no states"),
    ("too-large", Generated(lambda p: p.write_text("# " + "x" * 5_000_000 + "\n" + BEHAVIOUR)), 2, 1,
     "is too large for a behaviour file"),
    ("unclosed-parens", BEHAVIOUR.replace("wait(name: t)", "wait(" * 10_000), 2, 10, "missing ')'"),
    ("long-line", BEHAVIOUR.replace("wait(name: t)", "wiat(name: " + "t" * 200_000 + ")"), 2, 10,
     "'wiat' is not declared"),
    ("old-grammar", "@Declarations\nfunction_name: x\n", 2, 1, "older bruce_main grammar"),
    ("undeclared-body", BEHAVIOUR + "+ extra\ngo(next: start)\n", 2, 12, "body for undeclared state 'extra'"),
    ("change-to-body-not-declared", BEHAVIOUR.replace("go(next: terminate)", "go(next: extra)")
     + "+ extra\ngo(next: terminate)\n", 2, 11, "'extra' is not a declared state"),
    ("fifo", Fifo(), 2, 1, "is not a regular file (a named pipe (FIFO))"),
    ("directory", Directory(), 2, 1, "is a directory, not a behaviour file"),
    ("char-device", Link("/dev/zero"), 2, 1, "is not a regular file (a character device)"),
    ("missing", None, 2, 1, "behaviour file not found"),
]

#: a behaviour that checks, written with a combining cedilla (NFD) where its state is declared precomposed
NFD_BEHAVIOUR = BEHAVIOUR.replace("+ start\n@FSM\n+ start", "+ dan\u00e7ar\n@FSM\n+ danc\u0327ar")


def _behaviour_cases() -> list[Case]:
    cases = []
    for bid, content, status, line, says in BEHAVIOURS:
        files = {} if content is None else {"b.fsm": content}
        for command in (("check", "b.fsm"), ("graph", "b.fsm"), ("run", "b.fsm", *FAST_RUN)):
            if command[0] != "check" and bid not in ("arabic-indic-digits", "escape-in-name", "no-states", "fifo",
                                                     "nul-byte", "missing", "too-large"):
                continue
            cases.append(Case(f"behaviour-{command[0]}-{bid}", command, files, status=status,
                              says=(f"b.fsm:{line}:", says), form="diagnostics"))
    cases.append(Case("behaviour-sweep-no-states", ("sweep", "b.fsm", "--course", COURSE),
                      {**SITE, "b.fsm": "@States\n@FSM\n"}, says=("b.fsm:1:", "has no states"), form="diagnostics"))
    cases.append(Case("behaviour-check-nfd-is-nfc", ("check", "b.fsm"), {"b.fsm": NFD_BEHAVIOUR}, status=0,
                      form="any"))
    cases.append(Case("behaviour-run-nfd-is-nfc", ("run", "b.fsm", *FAST_RUN), {"b.fsm": NFD_BEHAVIOUR}, status=0,
                      form="any"))
    return cases


# Plugins --------------------------------------------------------------------------------------------

PLUGINS: list[tuple[str, object, int | None, str]] = [
    ("syntax-error", "def broken(:\n", 1, "cannot load plugin: SyntaxError"),
    ("raises", "x = 1\nraise RuntimeError('plugin broke')\n", 2, "cannot load plugin: RuntimeError: plugin broke"),
    ("system-exit", "import sys\nsys.exit(3)\n", 2, "cannot load plugin: SystemExit: 3"),
    ("str-raises", "class Bad(Exception):\n    def __str__(self):\n        raise RuntimeError('no')\n"
     "raise Bad()\n", 4, "str() raised"),
    ("message-with-escapes", "raise ValueError('\\x1b[2Jgone\\nsecond line')\n", 1, "\\x1b[2Jgone second line"),
    ("duplicate-action", "from robomagellan.declarations import action\n"
     "@action('change_state')\ndef mine(ctx, next):\n    pass\n", None, "'change_state' from"),
    ("null-byte", b"x = 1\x00\n", None, "cannot load plugin"),
    ("not-utf8", b"x = '\xff'\n", None, "cannot load plugin: SyntaxError"),
    ("fifo", Fifo(), None, "is not a regular file (a named pipe (FIFO))"),
    ("directory", Directory(), None, "is a directory"),
    ("char-device", Link("/dev/zero"), None, "is not a regular file (a character device)"),
    ("missing", None, None, "no such plugin file"),
]

#: plugins that load: hostile objects a plugin may hold without being broken
HARMLESS_PLUGINS = {
    "getattr-raises": "class Weird:\n    def __getattr__(self, name):\n        raise RuntimeError(name)\n"
                      "weird = Weird()\n",
    "getattr-answers-anything": "class Mock:\n    def __getattr__(self, name):\n        return self\n"
                                "    def __call__(self, *a, **k):\n        return self\nmock = Mock()\n",
    "metaclass-getattribute": "class Meta(type):\n    def __getattribute__(cls, name):\n"
                              "        raise RuntimeError(name)\nclass Odd(metaclass=Meta):\n    pass\n",
}


def _plugin_cases() -> list[Case]:
    cases = []
    for pid, content, line, says in PLUGINS:
        files = {"ok.fsm": BEHAVIOUR, **({} if content is None else {"p.py": content})}
        for command in (("check", "ok.fsm"), ("library",), ("run", "ok.fsm", *FAST_RUN)):
            if command[0] != "check" and pid not in ("raises", "str-raises", "fifo", "duplicate-action"):
                continue
            cases.append(Case(f"plugin-{command[0]}-{pid}", (*command, "--plugin", "p.py"), files,
                              says=(f"p.py:{line}:" if line else "p.py:", says)))
    for pid, text in HARMLESS_PLUGINS.items():
        cases.append(Case(f"plugin-check-{pid}", ("check", "ok.fsm", "--plugin", "p.py"),
                          {"ok.fsm": BEHAVIOUR, "p.py": text}, status=0, form="any"))
    cases.append(Case("plugin-module-init-raises", ("run", "ok.fsm", *FAST_RUN, "--plugin", "p.py"),
                      {"ok.fsm": BEHAVIOUR, "p.py": "from robomagellan.runtime import Module\n"
                       "class Beacon(Module):\n    name = 'beacon'\n    def __init__(self, *a, **k):\n"
                       "        raise RuntimeError('no beacon')\n"},
                      says=("p.py: cannot add module Beacon", "no beacon")))
    return cases


# The command line's own values ------------------------------------------------------------------------

RUN = ("run", "ok.fsm", *FAST_RUN)
PLAN = ("plan", MAP, "--start", "1,1", "--goal", "3,3")
SWEEP = ("sweep", "ok.fsm", "--course", COURSE)

ARGUMENTS: list[tuple[str, tuple[str, ...], str]] = [
    ("run-seed-text", (*RUN, "--seed", "abc"), "argument --seed"),
    ("run-seed-negative", (*RUN, "--seed", "-1"), "argument --seed: a seed is a whole number from 0 to 2^63 - 1"),
    ("run-seed-huge", (*RUN, "--seed", str(2**64)), "argument --seed: a seed is a whole number from 0 to 2^63 - 1"),
    ("run-rate-huge", (*RUN, "--rate", "1e9"), "argument --rate: must be at most 200 Hz"),
    ("run-time-limit-huge", (*RUN, "--time-limit", "1e300"), "argument --time-limit: must be at most 86400 s"),
    ("run-rerun-connect-bad-port", (*RUN, "--rerun", "connect:rerun+http://127.0.0.1:99999/proxy"),
     "--rerun connect:rerun+http://127.0.0.1:99999/proxy: Port out of range"),
    ("run-rerun-connect-not-a-port", (*RUN, "--rerun", "connect:rerun+http://127.0.0.1:port/proxy"),
     "--rerun connect:rerun+http://127.0.0.1:port/proxy: Port could not be cast"),
    ("run-rerun-save-fifo", (*RUN, "--rerun", "save:pipe.rrd"), "--rerun save:pipe.rrd: is a named pipe (FIFO)"),
    ("run-rerun-save-no-folder", (*RUN, "--rerun", "save:nowhere/r.rrd"), "--rerun save:nowhere/r.rrd: folder"),
    ("run-hardware-a-file", ("run", "ok.fsm", "--hardware", "ok.fsm", "--quiet"), "ok.fsm: is not a serial port"),
    ("run-hardware-fifo", ("run", "ok.fsm", "--hardware", "pipe.rrd", "--quiet"), "pipe.rrd: is not a serial port"),
    ("run-report-the-params", (*RUN, "--params", "p.yaml", "--report", "p.yaml"),
     "--report p.yaml: is one of the run's inputs"),
    ("plan-seed-negative", (*PLAN, "--seed", "-3"), "argument --seed: a seed is a whole number"),
    ("sweep-first-seed-negative", (*SWEEP, "--first-seed", "-5"), "argument --first-seed: a seed is a whole number"),
    ("sweep-last-seed-too-far", (*SWEEP, "--first-seed", str(2**63 - 2), "--seeds", "3"),
     "the last seed would pass 2^63 - 1"),
    ("sweep-course-all-and-nope", ("sweep", "ok.fsm", "--course", "all", "--course", "nope"),
     "course 'nope': is not a known course"),
    ("run-seed-fraction", (*RUN, "--seed", "1.5"), "argument --seed"),
    ("run-rate-zero", (*RUN, "--rate", "0"), "argument --rate: must be a positive number"),
    ("run-rate-nan", (*RUN, "--rate", "nan"), "argument --rate: must be a positive number"),
    ("run-rate-inf", (*RUN, "--rate", "inf"), "argument --rate: must be a positive number"),
    ("run-time-limit-negative", (*RUN, "--time-limit", "-5"), "argument --time-limit"),
    ("run-time-limit-text", (*RUN, "--time-limit", "soon"), "argument --time-limit: expected a number"),
    ("run-backend", (*RUN, "--backend", "warp"), "argument --backend: invalid choice"),
    ("run-rerun-bogus", (*RUN, "--rerun", "telepathy"), "--rerun"),
    ("run-rerun-trees-alone", (*RUN, "--rerun-trees"), "--rerun-trees draws the planner's trees"),
    ("run-gps-alone", (*RUN, "--gps", "/dev/ttyUSB0"), "--gps reads the robot's GPS receiver"),
    ("run-imu-alone", (*RUN, "--imu", "/dev/serial0"), "--imu reads the robot's BNO055"),
    ("run-camera-alone", (*RUN, "--camera", "0"), "--camera reads the robot's camera"),
    ("run-gps-baud", (*RUN, "--gps", "/dev/ttyUSB0:fast"), "expected PORT or PORT:BAUD"),
    ("run-imu-baud", (*RUN, "--imu", "/dev/serial0:1"), "expected PORT or PORT:BAUD"),
    ("run-hardware-missing", ("run", "ok.fsm", "--hardware", "/dev/ttyNOPE", "--quiet"), "/dev/ttyNOPE: serial port"),
    ("run-course-unknown", ("run", "ok.fsm", "--course", "atlantis", "--quiet"), "course 'atlantis': is not a known"),
    ("run-robot-unknown", ("run", "ok.fsm", "--robot", "r2d2", "--quiet"), "robot 'r2d2': is not a known robot"),
    ("run-no-file", ("run",), "the following arguments are required: FILE.fsm"),
    ("unknown-command", ("fly",), "argument COMMAND: invalid choice: 'fly'"),
    ("graph-format", ("graph", "ok.fsm", "--format", "svg"), "argument --format: invalid choice"),
    ("library-format", ("library", "--format", "pdf"), "argument --format: invalid choice"),
    ("plan-start-nan", ("plan", MAP, "--start", "nan,1", "--goal", "3,3"), "expected finite X,Y"),
    ("plan-start-one", ("plan", MAP, "--start", "1", "--goal", "3,3"), "expected X,Y in metres"),
    ("plan-start-words", ("plan", MAP, "--start", "a,b", "--goal", "3,3"), "expected X,Y in metres"),
    ("plan-no-goal", ("plan", MAP, "--start", "1,1"), "give --start X,Y and --goal X,Y"),
    ("plan-both", (*PLAN, "--queries", "q.json"), "give either --queries or --start and --goal"),
    ("plan-radius", (*PLAN, "--robot-radius", "-1"), "argument --robot-radius: expected a number >= 0"),
    ("plan-margin", (*PLAN, "--margin", "nan"), "argument --margin: expected a number >= 0"),
    ("plan-time-limit", (*PLAN, "--time-limit", "0"), "argument --time-limit"),
    ("plan-start-off-map", ("plan", MAP, "--start", "100,1", "--goal", "3,3"), "start (100, 1) is outside the map"),
    ("plan-start-in-wall", ("plan", MAP, "--start", "26,4", "--goal", "3,3"), "start (26, 4) is inside an obstacle"),
    ("sweep-seeds-zero", (*SWEEP, "--seeds", "0"), "argument --seeds: expected at least 1"),
    ("sweep-seeds-text", (*SWEEP, "--seeds", "many"), "argument --seeds: expected a whole number"),
    ("sweep-jobs-zero", (*SWEEP, "--jobs", "0"), "argument --jobs: expected at least 1"),
    ("sweep-course-unknown", ("sweep", "ok.fsm", "--course", "atlantis"), "course 'atlantis': is not a known"),
    ("sweep-baseline-itself", (*SWEEP, "--baseline", "ok.fsm"), "the baseline is the version swept itself"),
    ("sweep-time-limit", (*SWEEP, "--time-limit", "-1"), "argument --time-limit"),
    ("course-unknown", ("course", "atlantis"), "course 'atlantis': is not a known course"),
    ("course-robot-unknown", ("course", COURSE, "--robot", "r2d2"), "robot 'r2d2': is not a known robot"),
    ("course-png-alone", ("course", "--png", "c.png"), "--png draws one course"),
    ("course-folder", ("course", "site"), "is a folder without a world.yaml"),
]


def _argument_cases() -> list[Case]:
    files = {"ok.fsm": BEHAVIOUR, **SITE, "pipe.rrd": Fifo(), "p.yaml": "trajectory: {max_speed: 1.0}\n"}
    return [Case(f"args-{aid}", argv, files, says=(says,)) for aid, argv, says in ARGUMENTS]


# Output paths: refused before anything runs -------------------------------------------------------------

OUTPUTS: list[tuple[str, str, object, str]] = [
    ("directory", "out", Directory(), "is a directory"),
    ("fifo", "out", Fifo(), "is a named pipe (FIFO), not a file"),
    ("device", "out", Link("/dev/zero"), "is a character device, not a file"),
    ("no-folder", "nowhere/out", None, "does not exist"),
    ("the-behaviour", "ok.fsm", None, "is one of the run's inputs"),
]


def _output_cases() -> list[Case]:
    cases = []
    for oid, name, content, says in OUTPUTS:
        files = {"ok.fsm": BEHAVIOUR, **SITE, **({} if content is None else {name: content})}
        cases.append(Case(f"output-run-report-{oid}", (*RUN, "--report", name), files,
                          says=(f"--report {name}", says)))
        if oid != "the-behaviour":
            cases.append(Case(f"output-sweep-report-{oid}", (*SWEEP, "--report", name), files,
                              says=(f"--report {name}", says)))
            cases.append(Case(f"output-plan-png-{oid}", (*PLAN, "--png", name), files, says=(f"--png {name}", says)))
            cases.append(Case(f"output-course-png-{oid}", ("course", COURSE, "--png", name), files,
                              says=(f"--png {name}", says)))
    return cases


# Recordings (inspect) -----------------------------------------------------------------------------------

RECORDINGS: list[tuple[str, object, str]] = [
    ("empty", b"", "not a readable rerun recording"),
    ("text", "not a recording\n", "not a readable rerun recording"),
    ("json", '{"result": "finished"}', "not a readable rerun recording"),
    ("random", bytes(range(256)) * 40, "not a readable rerun recording"),
    ("fifo", Fifo(), "is not a regular file (a named pipe (FIFO))"),
    ("directory", Directory(), "is a directory"),
    ("char-device", Link("/dev/zero"), "is not a regular file (a character device)"),
    ("missing", None, "recording not found"),
]


def _recording_cases() -> list[Case]:
    return [Case(f"inspect-{rid}", ("inspect", "r.rrd"), {} if content is None else {"r.rrd": content},
                 says=("r.rrd:", says)) for rid, content, says in RECORDINGS]


# gps: a receiver's port or a log of its NMEA ----------------------------------------------------------

GPS_SOURCES: list[tuple[str, object, tuple[str, ...], int, str]] = [
    # (id, the file 'log' is, extra arguments, exit status, what the message says)
    ("fifo", Fifo(), (), 2, "log: is neither an NMEA log (a regular file) nor a serial port"),
    ("directory", Directory(), (), 2, "log: is a folder, not an NMEA log or a serial port"),
    ("missing", None, (), 2, "log: no such file"),
    ("bad-baud", "$GPGGA\r\n", ("--seconds", "1"), 2, "expected PORT or PORT:BAUD"),
]


def _gps_cases() -> list[Case]:
    cases = [Case(f"gps-{gid}", ("gps", "log" + (":fast" if gid == "bad-baud" else ""), *extra),
                  {} if content is None else {"log": content}, status=status, says=(says,))
             for gid, content, extra, status, says in GPS_SOURCES]
    cases += [Case("gps-port-missing", ("gps", "/dev/ttyNOPE:4800"), says=("/dev/ttyNOPE: serial port does not exist",)),
              Case("gps-seconds-zero", ("gps", "log", "--seconds", "0"), {"log": "x"},
                   says=("argument --seconds: must be a positive number",)),
              # a log of garbage is a log without a fix (exit 1, its summary), not bad input
              Case("gps-garbage-log", ("gps", "log"), {"log": bytes(range(256)) * 8 + b"$GPGGA,,*00\r\n" * 5},
                   status=1, form="any")]
    return cases


# tune: its search space, its study file and where it writes -------------------------------------------

SPACE = "trajectory: {max_speed: [0.8, 1.6]}\n"
TUNE = ("tune", "ok.fsm", "--space", "s.yaml", "--course", COURSE, "--trials", "1", "--seeds", "1")


def _tune_cases() -> list[Case]:
    files = {"ok.fsm": BEHAVIOUR, **SITE, "s.yaml": SPACE}
    rows: list[tuple[str, dict, tuple[str, ...], tuple[str, ...]]] = [
        ("space-alias-bomb", {"s.yaml": _BOMB}, (), ("s.yaml:6:", "once its aliases")),
        ("space-duplicate", {"s.yaml": SPACE + "trajectory: {max_speed: [1, 2]}\n"}, (),
         ("s.yaml:2:", "key 'trajectory' is given twice")),
        ("space-fifo", {"s.yaml": Fifo()}, (), ("s.yaml:", "is not a regular file (a named pipe (FIFO))")),
        ("space-unknown-parameter", {"s.yaml": "trajectory: {max_sped: [1, 2]}\n"}, (),
         ("s.yaml:1:", "field 'trajectory.max_sped'", "has no parameter 'max_sped'")),
        ("space-empty-range", {"s.yaml": "trajectory: {max_speed: [1.6, 0.8]}\n"}, (),
         ("s.yaml:1:", "the range is empty")),
        ("study-fifo", {"st.db": Fifo()}, ("--study", "st.db"), ("--study st.db:", "is not a regular file")),
        ("study-not-sqlite", {"st.db": "not a database\n"}, ("--study", "st.db"), ("--study st.db:", "not SQLite")),
        ("write-the-behaviour", {}, ("--write", "ok.fsm"), ("--write ok.fsm:", "is one of the run's inputs")),
        ("write-fifo", {"out.yaml": Fifo()}, ("--write", "out.yaml"), ("--write out.yaml:", "named pipe")),
        ("first-seed-negative", {}, ("--first-seed", "-1"), ("argument --first-seed",)),
    ]
    return [Case(f"tune-{tid}", (*TUNE, *extra), {**files, **more}, says=says) for tid, more, extra, says in rows]


# Robot profiles: numbers out of their physical range ------------------------------------------------


def _robot_with(section: str, key: str, value: str) -> tuple[str, int]:
    """Bruce's profile with ``section.key`` set to ``value``, and the line it is on."""
    lines = ROBOT.read_text().splitlines(keepends=True)
    at = next(k for k, line in enumerate(lines) if line.split("#")[0].strip() == f"{section}:")
    k = next(k for k in range(at + 1, len(lines)) if lines[k].lstrip().startswith(f"{key}:"))
    indent = lines[k][:len(lines[k]) - len(lines[k].lstrip())]
    lines[k] = f"{indent}{key}: {value}\n"
    return "".join(lines), k + 1


ROBOT_FIELDS: list[tuple[str, str, str, str, str]] = [
    # (id, section, key, value, what the message says)
    ("inertia-tiny", "body", "inertia", "1e-300", "must be within 10x of"),
    ("inertia-huge", "body", "inertia", "1e3", "must be within 10x of"),
    ("mass-huge", "body", "mass", "1e300", "must be <= 500"),
    ("length-zero", "body", "length", "0", "must be >= 0.05"),
    ("camera-huge", "camera", "width", "100000", "must be <= 4096"),
    ("camera-too-large-for-the-vision", "camera", "height_px", "6000", "must be <= 4096"),
    ("camera-fractional", "camera", "width", "16.5", "must be a whole number"),
    ("camera-rate", "camera", "rate", "1e9", "must be <= 120"),
    ("camera-height", "camera", "height", "1e300", "must be <= 5"),
    ("gps-cep", "gps", "cep", "1e300", "must be <= 50"),
    ("gps-rate", "gps", "rate", "1e9", "must be <= 50"),
    ("imu-yaw-noise", "imu", "yaw_noise", "1e300", "must be <= 45"),
    ("imu-rate", "imu", "rate", "1e9", "must be <= 1000"),
    ("sonar-rate", "sonars", "rate", "1e9", "must be <= 100"),
    ("sonar-mount", "mounts", "us6", "[1e6, 0, 0]", "within 5 m of base_link"),
    ("wheel-radius", "wheels", "radius", "1e-300", "must be >= 0.01"),
    ("max-speed", "wheels", "max_speed", "1e300", "must be <= 20"),
    ("time-constant", "motors", "time_constant", "0", "must be >= 0.001"),
    ("kp", "speed_controller", "kp", "1e300", "must be <= 1000"),
]


def _robot_cases() -> list[Case]:
    cases = []
    for rid, section, key, value, says in ROBOT_FIELDS:
        text, line = _robot_with(section, key, value)
        where = f"{section}.{key}" if section != "mounts" else f"sonars.mounts.{key}"
        cases.append(Case(f"robot-{rid}", ("course", COURSE, "--robot", "r.yaml"), {**SITE, "r.yaml": text},
                          says=(f"r.yaml:{line}:", f"field '{where}'", says)))
    return cases


# replay: bags and logs; run --record ----------------------------------------------------------------

BAGS: list[tuple[str, str, object, str]] = [
    # (id, the bag's name, what it is, what the message says)
    ("fifo", "run.mcap", Fifo(), "bag file is not a regular file (a named pipe (FIFO))"),
    ("empty", "run.mcap", b"", "is empty (0 bytes)"),
    ("text", "run.mcap", "hello\n", "cannot be read: not an MCAP file"),
    ("random-ros1", "run.bag", bytes(range(256)) * 12, "not a ROS 1 bag"),
    ("folder-without-bag", "run", Directory(), "not a bag folder"),
    ("missing", "run.mcap", None, "no such bag"),
    ("not-a-bag", "run.txt", "nothing\n", "not a bag"),
]


def _replay_cases() -> list[Case]:
    cases = [Case(f"replay-{bid}", ("replay", name, "--quiet"), {} if content is None else {name: content},
                  says=(f"{name}: ", says)) for bid, name, content, says in BAGS]
    cases.append(Case("record-existing-folder", (*FAST_RUN_OF_OK, "--record", "bags"),
                      {"ok.fsm": BEHAVIOUR, "bags": Directory()}, says=("--record bags:", "already exists")))
    return cases


FAST_RUN_OF_OK = ("run", "ok.fsm", *FAST_RUN)


# Module parameters (--params): every number of every module out of its range, and the cross-field rules ----


def _params_cases() -> list[Case]:
    from robomagellan.app import FUNCTIONAL_MODULES
    from robomagellan.runtime.params import ParamType

    files = {"ok.fsm": BEHAVIOUR}
    cases = []
    for module in FUNCTIONAL_MODULES:  # each number above and below its range, at its line, with its field
        for p in module.PARAMETERS:
            if p.type in (ParamType.NUMBER, ParamType.INTEGER):
                huge = "1e300" if p.type is ParamType.NUMBER else "1" + "0" * 18
                for side, value, says in (("above", huge, "must be <="), ("below", f"-{huge}", "must be >=")):
                    cases.append(Case(f"params-{module.name}-{p.name}-{side}", (*FAST_RUN_OF_OK, "--params", "p.yaml"),
                                      {**files, "p.yaml": f"{module.name}:\n  {p.name}: {value}\n"},
                                      says=("p.yaml:2:", f"field '{module.name}.{p.name}'", says)))
    rows = [
        ("nan", "localization:\n  gps_sigma: .nan\n", ("p.yaml:2:", "must be finite")),
        ("inf", "trajectory:\n  rate: .inf\n", ("p.yaml:2:", "must be finite")),
        ("rate-1e9", "trajectory:\n  rate: 1e9\n", ("p.yaml:2:", "field 'trajectory.rate'", "must be <= 200")),
        ("gps-sigma-1e300", "localization: {gps_sigma: 1e300}\n", ("p.yaml:1:", "must be <= 50")),
        ("speeds-crossed", "trajectory:\n  min_speed: 0.8\n  max_speed: 0.5\n",
         ("p.yaml:3:", "field 'trajectory.max_speed'",
          "parameter 'min_speed' (0.8) must be at most 'max_speed' (0.5)")),
        ("lookahead-crossed", "trajectory:\n  max_lookahead: 0.5\n  min_lookahead: 2\n",
         ("p.yaml:2:", "'min_lookahead' (2) must be at most 'max_lookahead' (0.5)")),
        ("approach-distances-crossed", "approach:\n  slow_distance: 0.3\n  touch_distance: 1.0\n",
         ("p.yaml:2:", "'touch_distance' (1) must be at most 'slow_distance' (0.3)")),
        ("approach-speeds-crossed", "approach: {touch_speed: 0.5, max_speed: 0.3}\n",
         ("p.yaml:1:", "'touch_speed' (0.5) must be at most 'max_speed' (0.3)")),
        # one of the pair given, the other the robot profile's or the default: refused when the module is made
        ("min-speed-over-the-default", "trajectory:\n  min_speed: 3\n",
         ("p.yaml: module trajectory:", "parameter 'min_speed' (3) must be at most 'max_speed'")),
        ("touch-distance-over-the-default", "approach:\n  touch_distance: 4\n",
         ("p.yaml: module approach:", "parameter 'touch_distance' (4) must be at most 'slow_distance'")),
        ("text-for-a-number", "trajectory:\n  max_speed: fast\n", ("p.yaml:2:", "expects a number, got 'fast'")),
        ("boolean-for-a-number", "trajectory:\n  max_speed: true\n", ("p.yaml:2:", "expects a number, got True")),
        ("list-for-a-number", "trajectory:\n  max_speed: [1, 2]\n", ("p.yaml:2:", "expects a number")),
        ("fraction-for-an-integer", "planner:\n  iterations: 10.5\n", ("p.yaml:2:", "expects an integer")),
        # the planner's map: checked before the run, not reported mid-run while the run goes on to its limit
        ("planner-map-etc-passwd", "planner:\n  map: /etc/passwd\n",
         ("p.yaml: field 'planner.map': /etc/passwd:", "must be a YAML mapping")),
        ("planner-map-missing", "planner:\n  map: nowhere/map.yaml\n",
         ("p.yaml: field 'planner.map': nowhere/map.yaml: map file not found",)),
        ("planner-map-fifo", "planner:\n  map: pipe.yaml\n", ("p.yaml: field 'planner.map': pipe.yaml:",
                                                              "is not a regular file (a named pipe (FIFO))")),
    ]
    cases += [Case(f"params-{pid}", (*FAST_RUN_OF_OK, "--params", "p.yaml"),
                   {**files, "p.yaml": text, **({"pipe.yaml": Fifo()} if "pipe.yaml" in text else {})}, says=says)
              for pid, text, says in rows]
    cases.append(Case("params-planner-map-of-another-site",
                      ("run", "ok.fsm", "--course", COURSE, "--quiet", "--no-camera", "--params", "p.yaml"),
                      {**files, **SITE, "p.yaml": f"planner:\n  map: {MAPS}/competition_field/map.yaml\n"},
                      says=("p.yaml: field 'planner.map':", "is a map of another site (300 x 300 m from (0, 0)) than "
                            "the course's", "leave planner.map out")))
    cases.append(Case("params-planner-map-of-the-same-site-runs", ("run", "ok.fsm", "--course", COURSE, "--quiet",
                                                                   "--no-camera", "--params", "p.yaml"),
                      {**files, **SITE, "p.yaml": "planner:\n  map: site/map.yaml\n"}, status=0, form="any"))
    return cases


CASES: list[Case] = [*_yaml_cases(), *_json_cases(), *_image_cases(), *_course_cases(), *_map_cases(),
                     *_behaviour_cases(), *_plugin_cases(), *_argument_cases(), *_output_cases(),
                     *_recording_cases(), *_gps_cases(), *_tune_cases(), *_robot_cases(),
                     *_replay_cases(), *_params_cases()]
