"""The default layout a recording opens with: the robot followed on the map, the whole site, its sensors, its state.

Left, the map around the robot, top-down with north up, following it at a
zoom where the body and its sonar beams are seen (about 35 m across), a
10 m grid. Right, the whole site framed with a 50 m grid (the true trail, the
cones, the robot as a dot) beside the camera, then the speeds (and, in a tab, the distance to the cone the
camera sees), then the legend, the events and the summary. The state
machine's lanes run under both, the full width, so their names fit. The
side panels are collapsed and the time panel shows its controls only,
following the latest time: a recording opens at its end, a live run
shows now.
"""

from __future__ import annotations

from typing import Any

import rerun.blueprint as rrb

from ..geo.costmap import CostMap
from . import palette, recording

#: how high above the robot the map view's eye sits (m): ~1.1x that is seen across the view's height
FOLLOW_HEIGHT = 32.0


def _history(timeline: str) -> rrb.VisibleTimeRanges:
    """Every row from the start up to the time cursor: a trail, the GPS fixes, the collisions so far."""
    return rrb.VisibleTimeRanges(rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.infinite(),
                                                      end=rrb.TimeRangeBoundary.cursor_relative()))


def _map_view(name: str, timeline: str, eye: rrb.EyeControls3D, spacing: float, contents: list[str]) -> rrb.View:
    return rrb.Spatial3DView(
        origin=recording.WORLD, name=name, contents=contents, eye_controls=eye,
        line_grid=rrb.LineGrid3D(visible=True, spacing=spacing, color=palette.GRID, stroke_width=1.0),
        overrides={f"/{entity}": _history(timeline) for entity in recording.GROWING})


def blueprint(timeline: str = recording.SIM_TIMELINE, costmap: CostMap | None = None, camera: bool = True) -> Any:
    """The default blueprint for a run on ``timeline`` over ``costmap`` (None: no map; framed on the robot)."""
    follow = rrb.EyeControls3D(position=[0.0, -0.01, FOLLOW_HEIGHT], look_target=[0.0, 0.0, 0.0],
                               eye_up=[0.0, 1.0, 0.0], tracking_entity=f"/{recording.ROBOT_BODY}")
    near = _map_view("Map (follows the robot)", timeline, follow, 10.0,
                     ["+ $origin/**", f"- /{recording.ROBOT_MARKER}", f"- /{recording.CAMERA_IMAGE}",
                      f"- /{recording.DETECTION}"])
    site_views = []
    if costmap is not None:
        (x0, y0), (x1, y1) = costmap.image_corners_map()["bottom_left"], costmap.image_corners_map()["top_right"]
        cx, cy, size = 0.5 * (x0 + x1), 0.5 * (y0 + y1), max(costmap.size_m)
        whole = rrb.EyeControls3D(position=[cx, cy - 0.01, 1.05 * size], look_target=[cx, cy, 0.0],
                                  eye_up=[0.0, 1.0, 0.0])
        site_views.append(_map_view("Site", timeline, whole, 50.0,
                                    ["+ $origin/**", f"- /{recording.ROBOT_BODY}", f"- /{recording.SONAR}",
                                     f"- /{recording.CAMERA}/**", f"- /{recording.ESTIMATE}/**",
                                     f"- /{recording.UNCERTAINTY}", f"- /{recording.ESTIMATE_TRAIL}",
                                     f"- /{recording.GPS}"]))
    if camera:
        site_views.append(rrb.Spatial2DView(origin=recording.CAMERA, name="Camera"))
    right = [
        rrb.Tabs(rrb.TimeSeriesView(origin="plots/speed", name="Speeds"),
                 rrb.TimeSeriesView(origin="plots/cone", name="Cone distance")),
        rrb.Tabs(rrb.TextDocumentView(origin=recording.LEGEND_ENTITY, name="Legend"),
                 rrb.TextLogView(origin="events", name="Events"),
                 rrb.TextDocumentView(origin=recording.TABLE_ENTITY, name="Summary")),
    ]
    if site_views:
        right.insert(0, rrb.Horizontal(*site_views))
    top = rrb.Horizontal(near, rrb.Vertical(*right, row_shares=[4, 3, 3][-len(right):]), column_shares=[3, 2])
    return rrb.Blueprint(
        rrb.Vertical(top, rrb.StateTimelineView(origin="fsm", name="State"), row_shares=[5, 1]),
        rrb.TimePanel(state="collapsed", timeline=timeline, play_state="following"),
        collapse_panels=True,
    )
