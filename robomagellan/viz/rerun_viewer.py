"""Streaming a run to rerun: the map, the robot, its route, sensors, state and events.

One viewer module subscribes to the bus and logs what it sees on the
``sim_time`` timeline (the runtime clock). Every callback sets the time and
logs in one synchronous stretch, so the time stays right although every task
shares the event loop's thread (rerun's "current time" is per thread).
Algorithms never log: the planner's trees come from the module's last trace.

The map view is the cost map image: its space is map pixels (x right, y
down, one pixel = the map's resolution), and everything drawn on it is
converted there from map metres, GPS, or the robot's local frame.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..executive import topics
from ..geo.costmap import CostMap, load_map
from ..geo.geodesy import LocalFrame
from ..runtime.messages import (
    Bool,
    ConeDetection,
    Diagnostic,
    Image,
    Level,
    NavSatFix,
    Odometry,
    Path as PathMsg,
    Range,
    Transition,
    Twist,
    WheelSpeeds,
)
from ..runtime.module import Module

TIMELINE = "sim_time"


class ViewerTargetError(ValueError):
    """A ``--rerun`` value that is not off, spawn, save:FILE or connect:URL."""


@dataclass(frozen=True)
class ViewerTarget:
    """Where the recording goes: ``off``, ``spawn``, ``save:FILE.rrd`` or ``connect[:URL]``."""

    kind: str
    where: str = ""

    @classmethod
    def parse(cls, text: str) -> "ViewerTarget":
        text = text.strip()
        if text in ("", "off"):
            return cls("off")
        if text == "spawn":
            return cls("spawn")
        if text == "connect":
            return cls("connect")
        kind, sep, where = text.partition(":")
        if sep and kind == "save" and where:
            if not where.endswith(".rrd"):
                raise ViewerTargetError(f"--rerun save:{where}: a recording file must end in .rrd")
            return cls("save", where)
        if sep and kind == "connect" and where:
            return cls("connect", where)
        raise ViewerTargetError(
            f"--rerun {text!r}: expected off, spawn, save:FILE.rrd or connect:URL "
            "(e.g. connect:rerun+http://127.0.0.1:9876/proxy)")

    @property
    def enabled(self) -> bool:
        return self.kind != "off"


def open_recording(target: ViewerTarget, recording_id: str, blueprint: Any = None):
    """A rerun RecordingStream with its sink; None for ``off``."""
    if not target.enabled:
        return None
    import rerun as rr

    rec = rr.RecordingStream("robomagellan", recording_id=recording_id)
    if target.kind == "save":
        rec.save(target.where, default_blueprint=blueprint)
    elif target.kind == "spawn":
        rec.spawn(default_blueprint=blueprint)
    else:
        rec.connect_grpc(target.where or None, default_blueprint=blueprint)
    return rec


def blueprint():
    """Map on the left; camera, state timeline, speeds and events on the right."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="world", name="Map"),
            rrb.Vertical(
                rrb.Spatial2DView(origin="camera", name="Camera"),
                rrb.StateTimelineView(origin="fsm", name="State"),
                rrb.TimeSeriesView(origin="plots", name="Speeds"),
                rrb.TextLogView(origin="events", name="Events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class MapProjection:
    """Map metres, GPS and the robot's local frame -> map-image pixels."""

    def __init__(self, costmap: CostMap) -> None:
        self.costmap = costmap
        self._geo_frame = LocalFrame(*costmap.geo.bottom_left) if costmap.geo else None
        self._geo_fit = costmap.local_transform(self._geo_frame) if self._geo_frame else None
        self.origin: LocalFrame | None = None

    def pixels(self, x, y) -> np.ndarray:
        """Map-frame metres -> (N, 2) pixel coordinates (column, row from the image top)."""
        gx, gy = self.costmap.world_to_grid(x, y)
        return np.column_stack([np.atleast_1d(gx), self.costmap.height - np.atleast_1d(gy)])

    def gps_pixels(self, lat, lon) -> np.ndarray | None:
        if self._geo_frame is None:
            return None
        e, n = self._geo_frame.to_xy(lat, lon)
        return self.pixels(*self._geo_fit.inverse(e, n))  # type: ignore[union-attr]

    def local_pixels(self, x, y) -> np.ndarray | None:
        """The robot's local east-north frame (at its origin) -> pixels."""
        if self.origin is None or self._geo_frame is None:
            return None
        lat, lon = self.origin.to_lat_lon(np.asarray(x, float), np.asarray(y, float))
        return self.gps_pixels(lat, lon)

    def local_heading(self, theta: float) -> float:
        """A heading in the local east-north frame -> radians in pixel space (y down)."""
        map_theta = self._geo_fit.inverse_heading(theta) if self._geo_fit else theta
        return -(map_theta - self.costmap.origin[2])

    def map_heading(self, theta: float) -> float:
        return -(theta - self.costmap.origin[2])

    @property
    def metres_per_pixel(self) -> float:
        return self.costmap.resolution


def costmap_image(costmap: CostMap) -> np.ndarray:
    """Cells -> a grey image for display (free white, lethal black, unknown mid grey)."""
    cost = costmap.cost[::-1].astype(np.int16)
    img = np.where(cost < 0, 160, 255 - (cost * 255) // 100).astype(np.uint8)
    return np.repeat(img[:, :, None], 3, axis=2)


def outline(cx: float, cy: float, heading: float, length: float, width: float) -> np.ndarray:
    """A rectangle's closed outline with a nose mark, in the same units as the centre."""
    c, s = math.cos(heading), math.sin(heading)
    hl, hw = 0.5 * length, 0.5 * width
    pts = [(hl, 0.0), (hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw), (hl, 0.0), (0.0, 0.0)]
    return np.array([(cx + c * u - s * v, cy + s * u + c * v) for u, v in pts])


class RerunViewer(Module):
    """Logs the run to rerun (``--rerun``); costs nothing when not installed."""

    name = "viewer"
    description = "streams the run to rerun"
    enabled_at_start = True

    #: how often the ground truth and the trails are logged (Hz of runtime time)
    TRUTH_RATE = 5.0

    def __init__(self, runtime, *, recording=None, costmap: CostMap | None = None,
                 robot_size: tuple[float, float] = (0.43, 0.30), camera_rate: float = 2.0,
                 sonar_mounts: tuple[tuple[str, float, float, float], ...] = ()) -> None:
        super().__init__(runtime)
        self.rec = recording
        self.projection = MapProjection(costmap) if costmap is not None else None
        self.robot_size = robot_size
        self.camera_period = 1.0 / camera_rate if camera_rate > 0 else math.inf
        self._last_camera = -math.inf
        self._estimate_trail: list[np.ndarray] = []
        self._truth_trail: list[np.ndarray] = []
        self._gps: list[np.ndarray] = []
        self._estimate: Odometry | None = None
        self._cone: ConeDetection | None = None
        self._sonar_mounts = {name: (x, y, yaw) for name, x, y, yaw in sonar_mounts}
        self._sonar: dict[str, float] = {}
        self._events_seen = 0
        self.logged = 0
        self._unsubscribe: list[Callable[[], None]] = []
        if self.rec is not None:
            self._subscribe()

    # Logging helpers -----------------------------------------------------------

    def _log(self, entity: str, archetype: Any, stamp: float | None = None, static: bool = False) -> None:
        # set_time and log in one synchronous stretch: rerun's current time is per thread
        if self.rec is None:
            return
        if not static:
            self.rec.set_time(TIMELINE, duration=self.clock.now() if stamp is None else stamp)
        self.rec.log(entity, archetype, static=static)
        self.logged += 1

    def event(self, text: str, level: str = "INFO", stamp: float | None = None) -> None:
        """A line on the events log (replans, collisions, cone touches, diagnostics)."""
        import rerun as rr

        self._log("events", rr.TextLog(text, level=level), stamp)

    # Setup -----------------------------------------------------------------------

    def _subscribe(self) -> None:
        import rerun as rr

        if self.projection is not None:
            self._log("world/map", rr.Image(costmap_image(self.projection.costmap)), static=True)
        self._log("plots/speed/commanded", rr.SeriesLines(names="commanded", colors=[[230, 120, 30]]), static=True)
        self._log("plots/speed/measured", rr.SeriesLines(names="measured", colors=[[40, 120, 220]]), static=True)
        bus = self.bus
        listen = self._unsubscribe.append
        listen(bus.listen(topics.ODOM_FILTERED, Odometry, self._on_estimate))
        listen(bus.listen(topics.ORIGIN, NavSatFix, self._on_origin))
        listen(bus.listen(topics.GPS_FIX, NavSatFix, self._on_gps))
        listen(bus.listen(topics.ROUTE, PathMsg, self._on_route))
        listen(bus.listen(topics.CAMERA_IMAGE, Image, self._on_image))
        listen(bus.listen(topics.CONE, ConeDetection, self._on_cone))
        listen(bus.listen(topics.FSM_TRANSITION, Transition, self._on_transition))
        listen(bus.listen(topics.CMD_VEL, Twist, self._on_cmd_vel))
        listen(bus.listen(topics.WHEELS_MEASURED, WheelSpeeds, self._on_wheels))
        listen(bus.listen(topics.BUMPER, Bool, self._on_bumper))
        listen(bus.listen(topics.DIAGNOSTICS, Diagnostic, self._on_diagnostic))
        for name in topics.SONAR_NAMES:
            listen(bus.listen(topics.sonar_topic(name), Range, self._on_sonar))

    async def run(self) -> None:
        if self.rec is None:
            return
        truth = self.runtime.services.get("ground_truth")
        async for _ in self.clock.rate(self.TRUTH_RATE):
            self._log_truth(truth)
            self._log_estimate_trail()

    def on_stop(self) -> None:
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self._unsubscribe.clear()

    def finish(self, summary: dict[str, Any]) -> None:
        """Store the run's summary in the recording (``inspect`` reads it back) and flush."""
        import rerun as rr

        if self.rec is None:
            return
        self._log("run/summary", rr.TextDocument(json.dumps(summary, ensure_ascii=False), media_type="text/plain"),
                  static=True)
        self.rec.flush()

    # Callbacks ---------------------------------------------------------------------

    def _robot_outline(self, px: np.ndarray, heading: float, colour: list[int], entity: str, stamp: float) -> None:
        import rerun as rr

        mpp = self.projection.metres_per_pixel  # type: ignore[union-attr]
        shape = outline(px[0, 0], px[0, 1], heading, self.robot_size[0] / mpp, self.robot_size[1] / mpp)
        self._log(entity, rr.LineStrips2D([shape], colors=[colour], radii=[0.6]), stamp)

    def _on_estimate(self, msg: Odometry) -> None:
        import rerun as rr

        self._estimate = msg
        if self.projection is None:
            return
        px = self.projection.local_pixels(msg.pose.x, msg.pose.y)
        if px is None:
            return
        heading = self.projection.local_heading(msg.pose.theta)
        self._robot_outline(px, heading, [40, 120, 220], "world/robot/estimate", msg.stamp)
        var_x, var_y = msg.covariance[0], msg.covariance[4]
        if math.isfinite(var_x) and math.isfinite(var_y) and var_x + var_y > 0:
            # 2-sigma, axis-aligned: the sites' maps are north-aligned to within a degree
            scale = 2.0 / self.projection.metres_per_pixel
            half = [[math.sqrt(max(var_x, 0.0)) * scale, math.sqrt(max(var_y, 0.0)) * scale]]
            self._log("world/robot/uncertainty",
                      rr.Ellipses2D(centers=px, half_sizes=half, colors=[[40, 120, 220, 90]], line_radii=[0.4]),
                      msg.stamp)
        self._estimate_trail.append(px[0])

    def _on_origin(self, msg: NavSatFix) -> None:
        if self.projection is not None and math.isfinite(msg.latitude) and math.isfinite(msg.longitude):
            self.projection.origin = LocalFrame(msg.latitude, msg.longitude)
            self.event(f"origin set at {msg.latitude:.7f}, {msg.longitude:.7f}", stamp=msg.stamp)

    def _on_gps(self, msg: NavSatFix) -> None:
        import rerun as rr

        if self.projection is None or not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            return
        px = self.projection.gps_pixels(msg.latitude, msg.longitude)
        if px is not None:
            self._log("world/gps", rr.Points2D(px, colors=[[250, 190, 40]], radii=[1.0]), msg.stamp)

    def _on_route(self, msg: PathMsg) -> None:
        import rerun as rr

        if self.projection is None or not msg.poses:
            return
        pts = msg.points
        px = self.projection.local_pixels(pts[:, 0], pts[:, 1])
        if px is not None:
            self._log("world/route", rr.LineStrips2D([px], colors=[[30, 170, 60]], radii=[0.8]), msg.stamp)
            self.event(f"route: {len(pts)} waypoints, {float(np.sum(np.hypot(*np.diff(pts, axis=0).T))):.1f} m",
                       stamp=msg.stamp)
        trace = getattr(self.runtime.modules.get("planner"), "last_trace", None)
        trees = getattr(trace, "trees", None) if trace is not None else None
        if trees:
            strips = []
            for tree in trees:
                nodes, parents = np.asarray(tree[0]), np.asarray(tree[1])
                for k in range(1, len(nodes)):
                    if parents[k] >= 0:
                        strips.append(np.vstack([nodes[parents[k]], nodes[k]]))
            if strips:
                all_pts = np.vstack(strips)
                px = self.projection.local_pixels(all_pts[:, 0], all_pts[:, 1])
                if px is not None:
                    self._log("world/rrt", rr.LineStrips2D(px.reshape(-1, 2, 2), colors=[[150, 150, 220]],
                                                           radii=[0.2]), msg.stamp)

    def _on_image(self, msg: Image) -> None:
        import cv2
        import rerun as rr

        if msg.stamp - self._last_camera < self.camera_period - 1e-9:
            return
        self._last_camera = msg.stamp
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(msg.data, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 70])
        if ok:
            self._log("camera/image", rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"), msg.stamp)
        cone = self._cone
        if cone is not None and cone.found and abs(cone.stamp - msg.stamp) < 0.2:
            half = math.tan(0.5 * msg.horizontal_fov)
            u = msg.width * 0.5 * (1.0 - math.tan(cone.bearing) / half)
            self._log("camera/detection", rr.LineStrips2D([[[u, 0], [u, msg.height]]], colors=[[255, 60, 60]],
                                                         labels=[f"{cone.distance:.1f} m"]), msg.stamp)
        else:
            self._log("camera/detection", rr.Clear(recursive=False), msg.stamp)

    def _on_cone(self, msg: ConeDetection) -> None:
        import rerun as rr

        self._cone = msg
        if msg.found:
            self._log("plots/cone/distance", rr.Scalars([msg.distance]), msg.stamp)

    def _on_transition(self, msg: Transition) -> None:
        import rerun as rr

        self._log("fsm/state", rr.StateChange(state=msg.target), msg.stamp)
        self.event(f"{msg.source} -> {msg.target} (line {msg.line})", stamp=msg.stamp)

    def _on_cmd_vel(self, msg: Twist) -> None:
        import rerun as rr

        self._log("plots/speed/commanded", rr.Scalars([msg.linear]), msg.stamp)

    def _on_wheels(self, msg: WheelSpeeds) -> None:
        import rerun as rr

        self._log("plots/speed/measured", rr.Scalars([0.5 * (msg.left + msg.right)]), msg.stamp)

    def _on_bumper(self, msg: Bool) -> None:
        if msg.data:
            self.event("bumper pressed", stamp=msg.stamp)

    def _on_diagnostic(self, msg: Diagnostic) -> None:
        level = {Level.OK: "INFO", Level.WARN: "WARN", Level.ERROR: "ERROR", Level.STALE: "WARN"}[msg.level]
        self.event(f"{msg.name}: {msg.message}", level=level, stamp=msg.stamp)

    def _on_sonar(self, msg: Range) -> None:
        import rerun as rr

        self._sonar[msg.frame_id] = msg.range
        est = self._estimate
        mount = self._sonar_mounts.get(msg.frame_id)
        if self.projection is None or est is None or mount is None:
            return
        mx, my, yaw = mount
        c, s = math.cos(est.pose.theta), math.sin(est.pose.theta)
        x0 = est.pose.x + c * mx - s * my
        y0 = est.pose.y + s * mx + c * my
        reach = msg.range if math.isfinite(msg.range) else msg.max_range
        x1 = x0 + reach * math.cos(est.pose.theta + yaw)
        y1 = y0 + reach * math.sin(est.pose.theta + yaw)
        px = self.projection.local_pixels([x0, x1], [y0, y1])
        if px is not None:
            colour = [230, 60, 60] if math.isfinite(msg.range) else [120, 120, 120, 80]
            self._log(f"world/robot/sonar/{msg.frame_id}", rr.LineStrips2D([px], colors=[colour], radii=[0.3]),
                      msg.stamp)

    # Periodic ------------------------------------------------------------------------

    def _log_truth(self, truth: Any) -> None:
        import rerun as rr

        if truth is None or self.projection is None:
            return
        pose = truth.pose()
        px = self.projection.pixels(pose.x, pose.y)
        now = self.clock.now()
        self._robot_outline(px, self.projection.map_heading(pose.theta), [20, 20, 20], "world/robot/truth", now)
        self._truth_trail.append(px[0])
        if len(self._truth_trail) > 1:
            self._log("world/trail/truth", rr.LineStrips2D([np.array(self._truth_trail)], colors=[[60, 60, 60]],
                                                         radii=[0.3]), now)
        contacts = truth.contacts
        for contact in contacts[self._events_seen:]:
            cpx = self.projection.pixels(contact.x, contact.y)
            if contact.is_collision:
                self.event(f"COLLISION with {contact.what} at ({contact.x:.1f}, {contact.y:.1f})", "ERROR",
                           contact.time)
                self._log("world/collisions", rr.Points2D(cpx, colors=[[255, 0, 0]], radii=[3.0]), contact.time)
            else:
                self.event(f"touched {contact.what}", "INFO", contact.time)
        self._events_seen = len(contacts)

    def _log_estimate_trail(self) -> None:
        import rerun as rr

        if len(self._estimate_trail) > 1:
            self._log("world/trail/estimate", rr.LineStrips2D([np.array(self._estimate_trail[::5])],
                                                            colors=[[40, 120, 220]], radii=[0.3]))


def load_costmap(map_path: str | Path | None) -> CostMap | None:
    return None if map_path is None else load_map(map_path)
