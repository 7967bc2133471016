"""The recording's colours, chosen once so that each means one thing, and the legend that says which.

Colours are packed as rerun takes them fastest (0xRRGGBBAA). The cones are
orange as the real ones are; nothing else on the map is orange or near it
(the GPS fixes are purple). The states of the behaviour get colours from a
qualitative palette (Paul Tol's), one per state in the order they are first
entered, so no two of the first twelve share one.
"""

from __future__ import annotations

import numpy as np


def rgba(r: int, g: int, b: int, a: int = 255) -> int:
    """A colour packed as rerun takes it fastest (0xRRGGBBAA)."""
    return (r << 24) | (g << 16) | (b << 8) | a


def colours(*packed: int) -> np.ndarray:
    """Packed colours as the uint32 array rerun reads without guessing."""
    return np.array(packed, np.uint32)


TRUTH = rgba(20, 20, 20)
TRUTH_TRAIL = rgba(70, 70, 70)
ESTIMATE = rgba(30, 100, 230)
ESTIMATE_TRAIL = rgba(110, 160, 245)
UNCERTAINTY = rgba(30, 100, 230, 150)
GPS = rgba(150, 60, 200)
ROUTE = rgba(30, 160, 60)
TREES = (rgba(150, 150, 230), rgba(230, 150, 200))
ECHO = rgba(230, 40, 40)
NO_ECHO = rgba(150, 150, 150, 110)
CONE = rgba(255, 120, 0)
TOUCHED_CONE = rgba(120, 120, 120)
COLLISION = rgba(255, 0, 0)
DETECTION = rgba(255, 40, 200)
CAMERA = rgba(255, 40, 200)
GRID = rgba(110, 110, 110, 110)

#: the plots: entity under ``plots/`` -> (legend, colour) of each of its lines
SERIES = {
    "speed/commanded": (("commanded forward (m/s)", rgba(230, 120, 30)),
                        ("commanded turn (rad/s)", rgba(200, 60, 160))),
    "speed/measured": (("measured forward (m/s)", ESTIMATE), ("measured turn (rad/s)", rgba(60, 170, 170))),
    "cone/distance": (("cone seen at (m)", CONE),),
}

#: Paul Tol's "bright" and "muted" qualitative colours, the states' colours in the order they are entered
STATE_COLOURS = tuple(rgba(*c) for c in (
    (68, 119, 170), (238, 102, 119), (34, 136, 51), (204, 187, 68), (102, 204, 238), (170, 51, 119),
    (187, 187, 187), (238, 119, 51), (0, 153, 136), (51, 34, 136), (153, 153, 51), (136, 34, 85)))

#: the legend of the map views (a text panel: rerun's spatial views have none of their own)
LEGEND = """\
**Map** - metres, x east, y north (right-handed, z up); grid lines every 10 m
(the whole site: every 50 m). The map follows the robot; scroll to zoom,
drag to pan, double-click to frame everything again.

| drawn | what it is |
|---|---|
| black outline, grey trail | the robot where it is (simulator: the truth; robot: its estimate) |
| blue outline, light blue trail | where it believes it is (localization) |
| blue ring | the estimate's 2-sigma position uncertainty |
| purple dots | GPS fixes, as received |
| green line | the planned route |
| orange dots, named | cones to touch (grey once touched) |
| red lines, red dots | sonar beams to an echo, and the echoes |
| grey lines | sonar beams that heard nothing (full range) |
| magenta frustum | the camera, where it looks |
| red ring | a collision |
| black / white / grey-teal cells | obstacle / free / unknown on the map |

**Camera** shows a frame only while the vision looks (blank otherwise),
with the cone detection's box. **Cone distance** is drawn only while a
cone is seen.
"""
