"""Reading YAML: libyaml's fast parser and the pure-Python one give the same documents; mistakes get the
pure-Python parser's message, with the line."""

from pathlib import Path

import pytest
import yaml

from robomagellan import fileio
from robomagellan.fileio import yaml_reader

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted([*ROOT.glob("maps/**/*.yaml"), *ROOT.glob("robomagellan/data/**/*.yaml")])


def test_there_are_shipped_files_to_compare():
    assert len(SHIPPED) >= 8 and issubclass(yaml_reader._FastLoader, yaml.CSafeLoader)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_fast_parser_reads_every_shipped_file_as_the_pure_python_one(path, monkeypatch):
    fast = fileio.read_yaml(path)
    monkeypatch.setattr(yaml_reader, "_LOADER", yaml_reader._PureLoader)
    slow = fileio.read_yaml(path)
    assert fast.data == slow.data and fast.lines == slow.lines and fast.lines


@pytest.mark.parametrize("text, line, says", [
    ("a: 1\n b: 2\n", 2, "mapping values are not allowed here"),
    ("a: [1, 2\n", 2, "expected ',' or ']', but got '<stream end>'"),
    ("\t a: 1\n", 1, "found character '\\t' that cannot start any token"),
])
def test_a_yaml_mistake_says_what_and_where(tmp_path, text, line, says):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(fileio.ConfigError) as caught:
        fileio.read_yaml(path)
    assert caught.value.line == line and says in str(caught.value)


# The one safe reader: its bounds, exactly at their edges --------------------------------------------------


def _chain(levels: int, width: int) -> str:
    """An alias chain: level k holds ``width`` aliases of level k-1, so the whole expands to width**levels."""
    lines = [f"l0: &l0 [{', '.join(['x'] * width)}]"]
    lines += [f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]" for k in range(1, levels)]
    return "\n".join(lines) + "\n"


def _expanded(text: str) -> int:
    """Values of the document as its aliases expand it - its mapping, keys and values - counted by walking
    what PyYAML builds."""
    def count(value) -> int:
        if isinstance(value, dict):
            return 1 + sum(1 + count(v) for v in value.values())
        if isinstance(value, list):
            return 1 + sum(count(v) for v in value)
        return 1
    return count(yaml.safe_load(text))


def test_aliases_may_expand_up_to_the_budget_and_not_one_value_more(monkeypatch):
    text = _chain(3, 9)
    monkeypatch.setattr(yaml_reader, "MAX_NODES", _expanded(text))
    assert fileio.parse_yaml(text).data["l2"][0][0] == ["x"] * 9
    monkeypatch.setattr(yaml_reader, "MAX_NODES", _expanded(text) - 1)
    with pytest.raises(fileio.ConfigError, match=r":3: holds more than \d+ values once its aliases"):
        fileio.parse_yaml(text)


def test_an_alias_bomb_is_refused_at_once():
    with pytest.raises(fileio.ConfigError, match="once its aliases"):
        fileio.parse_yaml(_chain(12, 9))  # 9**12 values: a traversal would never end


@pytest.mark.parametrize("reader, open_, close", [
    (fileio.parse_yaml, "[", "]"), (fileio.parse_yaml, "{a: ", "}"), (fileio.parse_json, "[", "]"),
    (fileio.parse_json, '{"a": ', "}")])
def test_nesting_is_allowed_to_the_limit_and_refused_beyond(reader, open_, close):
    deepest = open_ * fileio.MAX_DEPTH + "1" + close * fileio.MAX_DEPTH
    doc = reader(deepest)
    for _ in range(fileio.MAX_DEPTH - 1):
        doc.data = doc.data[0] if isinstance(doc.data, list) else doc.data["a"]
    assert doc.data in ([1], {"a": 1})
    with pytest.raises(fileio.ConfigError, match=f"nested more than {fileio.MAX_DEPTH} levels"):
        reader(open_ + deepest + close)


@pytest.mark.parametrize("reader, text", [(fileio.parse_yaml, "v: {}"), (fileio.parse_json, '{"v": {}}')])
def test_integers_up_to_2_to_the_63_are_read_and_larger_ones_refused(reader, text):
    largest = 2**63 - 1
    assert reader(text.replace("{}", str(largest))).data["v"] == largest
    assert reader(text.replace("{}", str(-largest))).data["v"] == -largest
    with pytest.raises(fileio.ConfigError, match="a number of 19 digits: more than any field takes"):
        reader(text.replace("{}", str(largest + 1)))


@pytest.mark.parametrize("reader, text, lines", [
    (fileio.parse_yaml, "a: 1\nb:\n  c: 2\n  c: 3\n", (3, 4)),
    (fileio.parse_yaml, "a: 1\n'a': 2\n", (1, 2)),  # the same key however it is quoted
    (fileio.parse_json, '{"a": 1,\n "b": {"c": 2,\n\n "c": 3}}', (2, 4)),
])
def test_a_key_given_twice_is_an_error_naming_both_lines(reader, text, lines):
    with pytest.raises(fileio.ConfigError) as caught:
        reader(text)
    assert caught.value.line == lines[1] and f"on lines {lines[0]} and {lines[1]}" in str(caught.value)


def test_a_merge_key_is_no_duplicate_and_the_keys_beside_it_win():
    doc = fileio.parse_yaml("base: &b {x: 1, y: 2}\nmine:\n  <<: *b\n  y: 3\n")
    assert doc.data["mine"] == {"x": 1, "y": 3}


def test_numbers_with_an_exponent_are_numbers_as_in_yaml_1_2():
    assert fileio.parse_yaml("a: 1e-3\nb: 2E6\nc: -1.5e+2\nd: e5\n").data == {"a": 0.001, "b": 2e6, "c": -150.0,
                                                                            "d": "e5"}


def test_json_is_strict_json_and_knows_the_line_of_every_key():
    doc = fileio.parse_json('[\n {"start": [1, 2],\n  "goal": [3, 4]},\n 7\n]')
    assert doc.data == [{"start": [1, 2], "goal": [3, 4]}, 7]
    assert (doc.line_of("[0]"), doc.line_of("[0].goal"), doc.line_of("[1]")) == (2, 3, 4)
    for bad in ("[NaN]", "[Infinity]", "[-Infinity]", "[1,]", "{'a': 1}", "[1] [2]", '{"a" 1}'):
        with pytest.raises(fileio.ConfigError, match="is not valid JSON"):
            fileio.parse_json(bad)


# Regular files only, checked on the open file --------------------------------------------------------------


def test_a_file_swapped_for_a_fifo_after_the_name_was_checked_is_still_refused(tmp_path, monkeypatch):
    import os

    pipe = tmp_path / "behaviour.fsm"
    os.mkfifo(pipe)
    monkeypatch.setattr(fileio.files, "check_regular_file", lambda path, what: path)  # the check "passed" earlier
    with pytest.raises(fileio.ConfigError, match=r"is not a regular file \(a named pipe \(FIFO\)\)"):
        fileio.read_bytes(pipe, "behaviour file")  # would block for ever on a FIFO opened without O_NONBLOCK


def test_a_file_larger_than_its_limit_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_bytes(b"a" * 101)
    assert fileio.read_bytes(path, "x", limit=101) == b"a" * 101
    with pytest.raises(fileio.ConfigError, match="is too large for a x .101 bytes; the limit is 100 bytes"):
        fileio.read_bytes(path, "x", limit=100)


def test_messages_escape_control_characters_so_a_name_cannot_rewrite_the_terminal():
    error = fileio.ConfigError("a\x1b[2Jb\nc.yaml", "bad \u202e value\x07", line=3)
    assert str(error) == "a\\x1b[2Jb\\nc.yaml:3: bad \\u202e value\\x07"
    assert fileio.printable("dançar ok") == "dançar ok"


def test_a_whole_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "report.json"
    target.write_text("old")

    def fail(f):
        f.write(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        fileio.write_whole(target, fail)
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
    fileio.write_text_whole(target, "new")
    assert target.read_text() == "new" and oct(target.stat().st_mode & 0o777) != "0o600"


# Images: the header's size, checked before decoding --------------------------------------------------------


def test_every_format_s_header_gives_its_size_without_decoding():
    import cv2
    import numpy as np

    image = np.zeros((7, 13, 3), np.uint8)
    for suffix in (".png", ".bmp", ".jpg", ".tiff", ".webp", ".ppm", ".pgm"):
        picture = image[:, :, 0] if suffix == ".pgm" else image
        ok, data = cv2.imencode(suffix, picture)
        assert ok
        header = fileio.image_header(data.tobytes())
        assert header is not None and (header.width, header.height) == (13, 7), suffix


def test_an_image_too_large_is_refused_before_opencv_decodes_a_pixel(tmp_path, monkeypatch):
    import cv2
    import numpy as np

    ok, data = cv2.imencode(".png", np.zeros((30, 40), np.uint8))
    path = tmp_path / "map.png"
    path.write_bytes(data.tobytes())
    assert fileio.read_image(path, "map", max_side=40, max_pixels=1200, why="w").shape == (30, 40)
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("decoded although too large"))
    for side, pixels in ((39, 10_000), (100, 1199)):
        with pytest.raises(fileio.ConfigError, match="is 40 x 30 pixels .PNG.; the limit is .*: because"):
            fileio.read_image(path, "map", max_side=side, max_pixels=pixels, why="because")


def test_opencv_and_libpng_say_nothing_on_stderr_while_an_image_is_read(tmp_path, capfd):
    import struct
    import zlib

    # a PNG whose IHDR checksum is wrong: libpng complains on stderr, OpenCV warns
    ihdr = b"IHDR" + struct.pack(">IIBBBBB", 4, 4, 8, 0, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + ihdr + struct.pack(">I", zlib.crc32(ihdr) ^ 1)
    path = tmp_path / "bad.png"
    path.write_bytes(data)
    with pytest.raises(fileio.ConfigError, match="cannot be decoded"):
        fileio.read_image(path, "map", max_side=10, max_pixels=100, why="")
    out, err = capfd.readouterr()
    assert out == "" and err == ""
