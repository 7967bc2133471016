"""Map loading with ROS/Nav2 map_server semantics, hand-computed cells, and bad input."""

import math

import cv2
import numpy as np
import pytest

from robomagellan.geo.costmap import LETHAL, UNKNOWN, MapError, load_map
from robomagellan.geo.geodesy import LocalFrame

#: the three keys Nav2 requires (and map_saver writes)
KEYS = "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"

# Row 0 is the image top. Values chosen around the thresholds 0.196 / 0.65.
PIXELS = np.array([[255, 0, 128], [200, 100, 254]], dtype=np.uint8)


def write_map(tmp_path, mode=None, negate=0, pixels=PIXELS, extra="", image="map.png"):
    cv2.imwrite(str(tmp_path / "map.png"), pixels)
    text = f"image: {image}\nresolution: 0.5\norigin: [10.0, -2.0, 0.0]\nnegate: {negate}\n"
    text += "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    if mode:
        text += f"mode: {mode}\n"
    (tmp_path / "map.yaml").write_text(text + extra)
    return tmp_path / "map.yaml"


def test_trinary_cells_by_hand(tmp_path):
    m = load_map(write_map(tmp_path))
    # occ = 1 - v/255: 255->0 free, 0->1 lethal, 128->0.498 unknown,
    # 200->0.216 unknown, 100->0.608 unknown, 254->0.004 free. Bottom row first.
    assert m.cost.tolist() == [[UNKNOWN, UNKNOWN, 0], [0, LETHAL, UNKNOWN]]


def test_scale_cells_by_hand(tmp_path):
    m = load_map(write_map(tmp_path, mode="scale"))
    # 128: occ 0.49804 -> rint((0.49804-0.196)/(0.65-0.196)*100) = 67; 200: 0.21569 -> 4; 100: 0.60784 -> 91
    assert m.cost.tolist() == [[4, 91, 0], [0, LETHAL, 67]]


def test_raw_cells_by_hand(tmp_path):
    m = load_map(write_map(tmp_path, mode="raw"))
    # raw: the pixel value itself if 0..100, else unknown
    assert m.cost.tolist() == [[UNKNOWN, 100, UNKNOWN], [UNKNOWN, 0, UNKNOWN]]


def test_negate_swaps_free_and_occupied(tmp_path):
    m = load_map(write_map(tmp_path, negate=1))
    # occ = v/255: bottom row 200, 100, 254 -> 0.784, 0.392, 0.996; top row 255, 0, 128 -> 1, 0, 0.502
    assert m.cost.tolist() == [[LETHAL, UNKNOWN, LETHAL], [LETHAL, 0, UNKNOWN]]


def test_cell_geometry_uses_origin_and_flipped_rows(tmp_path):
    m = load_map(write_map(tmp_path))
    assert m.cell_to_world(0, 0) == (10.25, -1.75)
    i, j = m.world_to_cell(10.6, -1.1)  # column 1, row 1 from the bottom = image top middle (black)
    assert (int(i), int(j)) == (1, 1)
    assert m.value_at(10.6, -1.1) == LETHAL
    assert m.value_at(0.0, 0.0) == LETHAL  # off the map counts as impassable by default


def test_geo_corners_fit_a_rigid_transform(tmp_path):
    frame = LocalFrame(-15.7654, -47.8726)
    # A 60 x 40 m image, rotated 10 degrees, bottom-left 5 m east of the origin.
    w, h, rot = 60.0, 40.0, math.radians(10)
    def corner(u, v):
        e = 5 + u * math.cos(rot) - v * math.sin(rot)
        n = u * math.sin(rot) + v * math.cos(rot)
        return frame.to_lat_lon(e, n)
    corners = {"bottom_left": corner(0, 0), "bottom_right": corner(w, 0), "top_left": corner(0, h), "top_right": corner(w, h)}
    geo = "geo:\n" + "".join(f"  {k}: [{lat!r}, {lon!r}]\n" for k, (lat, lon) in corners.items())
    pixels = np.full((80, 120), 255, np.uint8)
    cv2.imwrite(str(tmp_path / "map.png"), pixels)
    (tmp_path / "map.yaml").write_text("image: map.png\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: 0\n"
                                       "occupied_thresh: 0.65\nfree_thresh: 0.196\n" + geo)
    m = load_map(tmp_path / "map.yaml")
    t = m.local_transform(frame)
    assert t.theta == pytest.approx(rot, abs=1e-9)
    assert t.residual_m < 1e-3
    x, y = t.apply(60.0, 40.0)
    assert (float(x), float(y)) == pytest.approx(frame.to_xy(*corners["top_right"]), abs=1e-3)
    bx, by = t.inverse(*t.apply(12.0, 7.0))
    assert (float(bx), float(by)) == pytest.approx((12.0, 7.0))


def _corners_of_pixels() -> str:
    """A ``geo:`` block's corners that fit PIXELS at 0.5 m."""
    frame = LocalFrame(10.0, 10.0)
    h, w = PIXELS.shape[:2]
    c = {"bottom_left": (0, 0), "bottom_right": (w * 0.5, 0), "top_left": (0, h * 0.5), "top_right": (w * 0.5, h * 0.5)}
    return "".join(f"  {k}: [{frame.to_lat_lon(*v)[0]!r}, {frame.to_lat_lon(*v)[1]!r}]\n" for k, v in c.items())


GEO_CORNERS = _corners_of_pixels()


def test_the_geo_block_may_give_the_sites_magnetic_declination(tmp_path):
    cv2.imwrite(str(tmp_path / "map.png"), PIXELS)
    head = "image: map.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS + "geo:\n" + GEO_CORNERS
    (tmp_path / "map.yaml").write_text(head + "  magnetic_declination: -22.4\n")
    assert load_map(tmp_path / "map.yaml").geo.magnetic_declination == -22.4
    (tmp_path / "map.yaml").write_text(head)
    assert load_map(tmp_path / "map.yaml").geo.magnetic_declination is None


@pytest.mark.parametrize(
    "yaml_text, field, message",
    [
        ("resolution: 0.5\norigin: [0,0,0]\n", "image", "is missing"),
        ("image: map.png\norigin: [0,0,0]\n" + KEYS, "resolution", "is missing"),
        ("image: map.png\nresolution: fine\norigin: [0,0,0]\n", "resolution", "must be a number"),
        ("image: map.png\nresolution: -1\norigin: [0,0,0]\n", "resolution", "must be > 0"),
        ("image: map.png\nresolution: 0.5\norigin: [0,0]\n", "origin", "list of 3 numbers"),
        ("image: map.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS + "mode: fancy\n", "mode", "must be one of"),
        ("image: map.png\nresolution: 0.5\norigin: [0,0,0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.9\n",
         "free_thresh", "below occupied_thresh"),
        ("image: nothere.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS, "image", "does not exist"),
        ("image: map.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS + "geo:\n  bottom_left: [1, 2]\n", "geo.bottom_right", "is missing"),
        ("image: map.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS + "geo:\n  bottom_left: [100, 2]\n  bottom_right: [0, 0]\n"
         "  top_left: [0, 0]\n  top_right: [0, 0]\n", "geo.bottom_left", "outside [-90, 90]"),
        (f"image: map.png\nresolution: 0.5\norigin: [0,0,0]\n{KEYS}geo:\n{GEO_CORNERS}  magnetic_declination: east\n",
         "geo.magnetic_declination", "must be a number"),
        (f"image: map.png\nresolution: 0.5\norigin: [0,0,0]\n{KEYS}geo:\n{GEO_CORNERS}  magnetic_declination: 200\n",
         "geo.magnetic_declination", "must be <= 180"),
        (f"image: map.png\nresolution: 0.5\norigin: [0,0,0]\n{KEYS}geo:\n{GEO_CORNERS}  declination: 12\n",
         "geo.declination", "optionally magnetic_declination"),
    ],
)
def test_bad_map_files_name_the_file_and_field(tmp_path, yaml_text, field, message):
    cv2.imwrite(str(tmp_path / "map.png"), PIXELS)
    (tmp_path / "map.yaml").write_text(yaml_text)
    with pytest.raises(MapError) as info:
        load_map(tmp_path / "map.yaml")
    text = str(info.value)
    assert text.startswith(str(tmp_path / "map.yaml"))
    assert f"field '{field}'" in text and message in text


def test_corners_that_are_not_the_image_rectangle_are_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "map.png"), np.full((100, 100), 255, np.uint8))
    frame = LocalFrame(10.0, 10.0)
    c = {"bottom_left": (0, 0), "bottom_right": (50, 0), "top_left": (0, 50), "top_right": (90, 80)}
    geo = "geo:\n" + "".join(f"  {k}: [{frame.to_lat_lon(*v)[0]!r}, {frame.to_lat_lon(*v)[1]!r}]\n" for k, v in c.items())
    (tmp_path / "map.yaml").write_text("image: map.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS + geo)
    with pytest.raises(MapError, match="do not form the image's rectangle"):
        load_map(tmp_path / "map.yaml")


def test_unreadable_image_and_bad_yaml(tmp_path):
    (tmp_path / "map.png").write_bytes(b"not an image at all")
    (tmp_path / "map.yaml").write_text("image: map.png\nresolution: 0.5\norigin: [0,0,0]\n" + KEYS)
    with pytest.raises(MapError, match="cannot be read"):
        load_map(tmp_path / "map.yaml")
    (tmp_path / "map.yaml").write_text("image: [unclosed\n")
    with pytest.raises(MapError, match="not valid YAML"):
        load_map(tmp_path / "map.yaml")
    with pytest.raises(MapError, match="not found"):
        load_map(tmp_path / "missing.yaml")


# Nav2 conformance ------------------------------------------------------------------
#
# Nav2's own unit test (nav2_map_server/test/unit/test_map_io.cpp) loads its 10 x 10 test
# map as PNG, PGM and BMP with testmap.yaml (resolution 0.1, origin [2.0, 3.0, 1.0],
# negate 0, occupied_thresh 0.65, free_thresh 0.196, trinary) and compares the grid with
# this array (test_constants.cpp, g_valid_image_content: row-major, the lower-left cell
# first). Its image is black and white; it is drawn here from the array (black where
# Nav2 expects 100) and written by three encoders.
NAV2_EXPECTED = [
    0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    100, 100, 100, 100, 0, 0, 100, 100, 100, 0,
    100, 100, 100, 100, 0, 0, 100, 100, 100, 0,
    100, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    100, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 0, 0, 0, 0,
]
NAV2_YAML = "resolution: 0.1\norigin: [2.0, 3.0, 1.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def _nav2_testmap() -> np.ndarray:
    grid = np.array(NAV2_EXPECTED, np.uint8).reshape(10, 10)[::-1]  # image rows: the top first
    return np.where(grid == 100, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("suffix", ["png", "pgm", "bmp"])
def test_nav2s_test_map_gives_nav2s_expected_grid(tmp_path, suffix):
    pixels = _nav2_testmap()
    if suffix == "pgm":  # written by hand, as map_saver writes it
        (tmp_path / "testmap.pgm").write_bytes(b"P5\n# CREATOR: map_saver.cpp 0.100 m/pix\n10 10\n255\n"
                                               + pixels.tobytes())
    else:
        cv2.imwrite(str(tmp_path / f"testmap.{suffix}"), pixels)
    (tmp_path / "testmap.yaml").write_text(f"image: testmap.{suffix}\n" + NAV2_YAML)
    m = load_map(tmp_path / "testmap.yaml")
    assert (m.width, m.height, m.resolution, m.origin) == (10, 10, 0.1, (2.0, 3.0, 1.0))
    assert m.cost.ravel().tolist() == NAV2_EXPECTED


def _one_row_map(tmp_path, pixels, mode="trinary", free=0.196, occupied=0.65, negate=0):
    cv2.imwrite(str(tmp_path / "map.png"), np.asarray(pixels, np.uint8))
    (tmp_path / "map.yaml").write_text(f"image: map.png\nresolution: 1\norigin: [0, 0, 0]\nnegate: {negate}\n"
                                       f"occupied_thresh: {occupied}\nfree_thresh: {free}\nmode: {mode}\n")
    return load_map(tmp_path / "map.yaml").cost[0].tolist()


def test_colour_is_read_by_luminance_not_by_the_channel_mean(tmp_path):
    # BGR: green (luma 150: occ 0.41, unknown; the mean 85 would be occupied), yellow (luma 226: free; the mean
    # 170 would be unknown), blue (luma 29: occupied), red (luma 76: occupied), white, black
    pixels = [[[0, 255, 0], [0, 255, 255], [255, 0, 0], [0, 0, 255], [255, 255, 255], [0, 0, 0]]]
    assert _one_row_map(tmp_path, pixels) == [UNKNOWN, 0, LETHAL, LETHAL, 0, LETHAL]
    # raw mode reads the same grey: 150, 226, 29, 76, 255, 0
    assert _one_row_map(tmp_path, pixels, mode="raw") == [UNKNOWN, UNKNOWN, 29, 76, UNKNOWN, 0]


def test_an_rgba_map_any_alpha_below_255_is_unknown_in_trinary_and_scale(tmp_path):
    # BGRA: opaque white, white at alpha 254, opaque black, black at alpha 0, opaque mid grey, grey at alpha 128
    pixels = [[[255, 255, 255, 255], [255, 255, 255, 254], [0, 0, 0, 255], [0, 0, 0, 0], [128, 128, 128, 255],
               [40, 40, 40, 128]]]
    assert _one_row_map(tmp_path, pixels) == [0, UNKNOWN, LETHAL, UNKNOWN, UNKNOWN, UNKNOWN]
    # scale: 128 is occ 0.498 -> (0.498 - 0.196) / (0.65 - 0.196) x 100 = 66.5 -> 67
    assert _one_row_map(tmp_path, pixels, mode="scale") == [0, UNKNOWN, LETHAL, UNKNOWN, 67, UNKNOWN]
    # raw mode reads the grey alone, whatever the alpha
    assert _one_row_map(tmp_path, pixels, mode="raw") == [UNKNOWN, UNKNOWN, 0, 0, UNKNOWN, 40]


def test_thresholds_are_inclusive_a_grey_exactly_on_one_takes_its_side(tmp_path):
    # free_thresh 0.2 is grey 204 exactly ((255 - 204) / 255), occupied_thresh 0.6 grey 102
    assert _one_row_map(tmp_path, [[204, 205, 103, 102]], free=0.2, occupied=0.6) == [0, 0, UNKNOWN, LETHAL]
    # negated: occ = g / 255, so 51 is 0.2 (free) and 153 is 0.6 (occupied)
    assert _one_row_map(tmp_path, [[51, 52, 152, 153]], free=0.2, occupied=0.6, negate=1) == [0, UNKNOWN, UNKNOWN,
                                                                                               LETHAL]
    # scale: the ends inclusive too, between them rounded half up
    assert _one_row_map(tmp_path, [[204, 153, 102]], mode="scale", free=0.2, occupied=0.6) == [0, 50, LETHAL]


def test_map_savers_unknown_grey_205_stays_unknown_with_the_usual_thresholds(tmp_path):
    # map_saver writes free 254, occupied 0, unknown 205; free_thresh 0.196 is below 205's 0.19608
    assert _one_row_map(tmp_path, [[254, 206, 205, 90, 89, 0]]) == [0, 0, UNKNOWN, UNKNOWN, LETHAL, LETHAL]


@pytest.mark.parametrize("missing", ["negate", "occupied_thresh", "free_thresh"])
def test_each_key_nav2_requires_is_an_error_when_missing(tmp_path, missing):
    cv2.imwrite(str(tmp_path / "map.png"), PIXELS)
    keys = {"negate": "0", "occupied_thresh": "0.65", "free_thresh": "0.196"}
    del keys[missing]
    text = "image: map.png\nresolution: 0.5\norigin: [0, 0, 0]\n" + "".join(f"{k}: {v}\n" for k, v in keys.items())
    (tmp_path / "map.yaml").write_text(text)
    with pytest.raises(MapError) as info:
        load_map(tmp_path / "map.yaml")
    assert str(info.value) == f"{tmp_path / 'map.yaml'}: field '{missing}': is missing"


@pytest.mark.parametrize("mode", ["Trinary", "SCALE", "Raw"])
def test_the_mode_is_read_in_any_case(tmp_path, mode):
    assert load_map(write_map(tmp_path, mode=mode)).mode == mode.lower()


@pytest.mark.parametrize(("negate", "expected"), [("0", False), ("1", True), ("2", True), ("-1", True),
                                                  ("true", True), ("false", False)])
def test_any_non_zero_negate_is_true(tmp_path, negate, expected):
    assert load_map(write_map(tmp_path, negate=negate)).negate is expected


@pytest.mark.parametrize("negate", ["0.5", "yes please", "[1]"])
def test_a_negate_that_is_not_a_whole_number_or_a_boolean_is_an_error(tmp_path, negate):
    with pytest.raises(MapError, match="field 'negate': must be 0 or 1"):
        load_map(write_map(tmp_path, negate=negate))


@pytest.mark.parametrize("magic", [b"P5", b"P2"])
def test_a_pgm_whose_maxval_is_below_255_is_rescaled(tmp_path, magic):
    values = [0, 5, 10, 15]  # maxval 15: 0, 85, 170, 255
    body = bytes(values) if magic == b"P5" else " ".join(map(str, values)).encode()
    (tmp_path / "map.pgm").write_bytes(magic + b"\n4 1\n15\n" + body)
    (tmp_path / "map.yaml").write_text("image: map.pgm\n" + NAV2_YAML + "mode: raw\n")
    assert load_map(tmp_path / "map.yaml").cost[0].tolist() == [0, 85, UNKNOWN, UNKNOWN]
    (tmp_path / "map.yaml").write_text("image: map.pgm\n" + NAV2_YAML)
    assert load_map(tmp_path / "map.yaml").cost[0].tolist() == [LETHAL, LETHAL, UNKNOWN, 0]


def test_a_16_bit_pgm_is_rescaled_to_8_bits(tmp_path):
    (tmp_path / "map.pgm").write_bytes(b"P5\n3 1\n1000\n" + np.array([0, 500, 1000], ">u2").tobytes())
    (tmp_path / "map.yaml").write_text("image: map.pgm\n" + NAV2_YAML + "mode: raw\n")
    assert load_map(tmp_path / "map.yaml").cost[0].tolist() == [0, UNKNOWN, UNKNOWN]  # 0, 128, 255


@pytest.mark.parametrize(("data", "problem"), [
    (b"P5\n4 1\n", "its header is cut short"),
    (b"P5\n4 x\n255\n", "its width, height and maxval must be whole numbers"),
    (b"P5\n4 1\n255\n\x00\x01", "2 bytes of pixels for 4 x 1"),
    (b"P2\n2 1\n15\n3 16\n", "a pixel is 16, above its maxval 15"),
    (b"P5\n0 1\n255\n", "width 0, height 1, maxval 255 (1 to 65535)"),
], ids=["short_header", "not_numbers", "short_body", "above_maxval", "empty"])
def test_a_broken_pgm_is_one_clear_error(tmp_path, data, problem):
    (tmp_path / "map.pgm").write_bytes(data)
    (tmp_path / "map.yaml").write_text("image: map.pgm\n" + NAV2_YAML)
    with pytest.raises(MapError) as info:
        load_map(tmp_path / "map.yaml")
    assert str(info.value).endswith(f"field 'image': image {str(tmp_path / 'map.pgm')!r} is not a valid PGM: {problem}")
