"""Draws this folder's test site: ``python tests/functional/planner/data/walled_field/draw.py``.

40 x 30 m at 0.2 m per cell (200 x 150 px), north-aligned, black walls on white:

* a 0.4 m wall along x = 20 m, open only between y = 22 and 25 m (a 3 m gap);
* a closed 6 x 6 m pen at x 28..34 m, y 3..9 m (0.4 m walls): its inside is unreachable.

``map.yaml`` places it by its four GPS corners (computed here on the local plane
of the bottom-left corner); ``map_no_geo.yaml`` is the same image without them,
as the original robot's maps were (georeferenced by the behaviour's
``publish_map_bottom_left_corner``).
"""

from pathlib import Path

import cv2
import numpy as np

from robomagellan.geo.geodesy import LocalFrame

HERE = Path(__file__).resolve().parent
BOTTOM_LEFT = (-15.7654, -47.8726)
RES = 0.2
W, H = 200, 150


def px(m: float) -> int:
    return int(round(m / RES))


def main() -> None:
    grid = np.zeros((H, W), np.uint8)  # row 0 = bottom here; flipped when written
    grid[:, px(19.8):px(20.2)] = 1
    grid[px(22.0):px(25.0), px(19.8):px(20.2)] = 0
    x0, y0, x1, y1 = px(28.0), px(3.0), px(34.0), px(9.0)
    grid[y0:y1, x0:x1] = 1
    grid[y0 + 2:y1 - 2, x0 + 2:x1 - 2] = 0
    image = np.where(grid[::-1], 0, 254).astype(np.uint8)
    cv2.imwrite(str(HERE / "map.png"), image)
    frame = LocalFrame(*BOTTOM_LEFT)
    corners = {"bottom_left": (0.0, 0.0), "bottom_right": (W * RES, 0.0), "top_left": (0.0, H * RES),
               "top_right": (W * RES, H * RES)}
    common = "image: map.png\nresolution: 0.2\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n" \
             "free_thresh: 0.196\nmode: trinary\n"
    (HERE / "map_no_geo.yaml").write_text("# drawn by draw.py: the walled field without its GPS corners\n" + common)
    geo = "geo:\n" + "".join(f"  {name}: [{lat:.9f}, {lon:.9f}]\n"
                             for name, (lat, lon) in ((n, frame.to_lat_lon(*xy)) for n, xy in corners.items()))
    (HERE / "map.yaml").write_text("# drawn by draw.py: a wall with one 3 m gap and a closed pen\n" + common + geo)


if __name__ == "__main__":
    main()
