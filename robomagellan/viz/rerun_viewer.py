"""Streaming a run to rerun: the map, the robot, its route, sensors, state and events.

One viewer module listens to the bus and logs what it hears on the
``sim_time`` timeline (the runtime clock, simulated or not). Every callback
sets the time and logs in one synchronous stretch, so the time stays right
although every task shares the event loop's thread (rerun's "current time"
is per thread). The viewer only reads: a run with a recording is the same
run as one without. Algorithms never log; the planner's trees come from the
planner module's ``last_trace``.

The map view is the cost-map image: its space is map pixels (x right, y
down, one pixel = the map's resolution), and everything drawn on it is
converted there from the map's own metres (ground truth, the planner's
trees), from GPS, or from the robot's local east-north frame (its estimate
and route, through ``/localization/origin`` and the map's ``geo:`` corners).

What costs time is kept low (``benchmarks/viewer_overhead.py`` measures
it): poses sampled at 10 Hz and sonar at 5 Hz, buffered and sent as columns
every 2 simulated seconds together with the speeds; trails and GPS fixes
kept in short pieces, so an update re-logs only the current piece; the
camera as JPEG at 2 Hz. Ground truth (true pose, contacts, cones) is drawn
when the backend has it.

:func:`RerunViewer.finish` stores the run's report in the recording
(``run/summary``, JSON) so ``python -m robomagellan inspect FILE.rrd``
reprints the summary table.
"""

from __future__ import annotations

import json
import math
import os
import socket
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from ..executive import topics
from ..executive.backend import GroundTruth
from ..functional.planner.module import PlannerModule
from ..geo.costmap import CostMap, Transform2D
from ..geo.geodesy import GeodesyError, LocalFrame
from ..geo.planar import body_to_world
from ..functional.planner.routes import RouteCounter
from ..robot import RobotProfile, default_robot, sonar_echo
from ..runtime.messages import (
    Bool,
    ConeDetection,
    Diagnostic,
    Image,
    Level,
    NavSatFix,
    Odometry,
    Transition,
    Twist,
)
from ..runtime.messages import Path as PathMsg
from ..runtime.module import Module

TIMELINE = "sim_time"
APPLICATION_ID = "robomagellan"
#: the entity holding the run's report as JSON (what ``inspect`` reads)
SUMMARY_ENTITY = "run/summary"
#: the same summary as the table ``run`` prints, for reading in the viewer
TABLE_ENTITY = "run/table"
#: the state machine's current state (StateChange), and the event streams: ``inspect`` counts
#: their rows to cross-check the summary (cone touches go to ``events/cone/<cone name>``)
STATE_ENTITY = "fsm/state"
EVENT_TRANSITION = "events/fsm"
EVENT_ROUTE = "events/route"  # a route to a new goal (INFO), or no route (WARN)
EVENT_REPLAN = "events/replan"  # a new route to the same goal
EVENT_CONE = "events/cone"
EVENT_COLLISION = "events/collision"
EVENT_DIAGNOSTIC = "events/diagnostics"
EVENT_BUMPER = "events/bumper"
DEFAULT_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
_URL_SCHEMES = ("rerun", "rerun+http", "rerun+https")



def rgba(r: int, g: int, b: int, a: int = 255) -> int:
    """A colour packed as rerun takes it fastest (0xRRGGBBAA)."""
    return (r << 24) | (g << 16) | (b << 8) | a


def colours(*packed: int) -> np.ndarray:
    """Packed colours as the uint32 array rerun reads without guessing."""
    return np.array(packed, np.uint32)


def sizes(*values: float) -> np.ndarray:
    return np.array(values, np.float32)


# Colours of the map view.
TRUTH_COLOUR = rgba(20, 20, 20)
ESTIMATE_COLOUR = rgba(40, 120, 220)
UNCERTAINTY_COLOUR = rgba(40, 120, 220, 140)
GPS_COLOUR = rgba(240, 170, 20)
ROUTE_COLOUR = rgba(30, 170, 60)
TREE_COLOURS = (rgba(150, 150, 230), rgba(230, 150, 200))
ECHO_COLOUR = rgba(230, 60, 60)
NO_ECHO_COLOUR = rgba(150, 150, 150, 90)
CONE_COLOUR = rgba(255, 120, 0)
TOUCHED_CONE_COLOUR = rgba(40, 170, 40)
COLLISION_COLOUR = rgba(255, 0, 0)
DETECTION_COLOUR = rgba(255, 40, 200)


class ViewerTargetError(ValueError):
    """A ``--rerun`` value that is not off, spawn, save:FILE.rrd or connect[:URL]; ``str()`` is one line."""


@dataclass(frozen=True)
class ViewerTarget:
    """Where the recording goes: ``off``, ``spawn``, ``save:FILE.rrd`` or ``connect[:URL]``."""

    kind: str
    where: str = ""

    @classmethod
    def parse(cls, text: str) -> ViewerTarget:
        """Read a ``--rerun`` value; raises :class:`ViewerTargetError` saying what is expected."""
        text = text.strip()
        if text == "off":
            return cls("off")
        if text == "spawn":
            return cls("spawn")
        if text == "connect":
            return cls("connect", DEFAULT_CONNECT_URL)
        kind, sep, where = text.partition(":")
        if sep and kind == "save":
            if not where.endswith(".rrd") or where == ".rrd":
                raise ViewerTargetError(f"--rerun save:{where}: a recording is a file ending in .rrd, "
                                        "e.g. save:run.rrd")
            return cls("save", where)
        if sep and kind == "connect":
            scheme = urlsplit(where).scheme
            if scheme not in _URL_SCHEMES or not urlsplit(where).hostname:
                raise ViewerTargetError(f"--rerun connect:{where}: expected a viewer's URL such as "
                                        f"{DEFAULT_CONNECT_URL}")
            return cls("connect", where)
        raise ViewerTargetError(f"--rerun {text!r}: expected off, spawn, save:FILE.rrd or connect[:URL] "
                                f"(e.g. connect:{DEFAULT_CONNECT_URL})")

    @property
    def enabled(self) -> bool:
        return self.kind != "off"

    def check(self) -> None:
        """Raise :class:`ViewerTargetError` now if the recording cannot go where asked."""
        if self.kind == "save":
            path = Path(self.where)
            if path.is_dir():
                raise ViewerTargetError(f"--rerun save:{self.where}: is a directory; give a file such as run.rrd")
            folder = path.absolute().parent
            if not folder.is_dir():
                raise ViewerTargetError(f"--rerun save:{self.where}: folder {folder} does not exist")
            if not _writable(path):
                raise ViewerTargetError(f"--rerun save:{self.where}: not writable")
        elif self.kind == "spawn":
            if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or
                                                         os.environ.get("WAYLAND_DISPLAY")):
                raise ViewerTargetError("--rerun spawn: no display to open a viewer on (DISPLAY is not set); "
                                        "record with --rerun save:run.rrd and open it with: rerun run.rrd")
        elif self.kind == "connect":
            url = urlsplit(self.where)
            port = url.port or (443 if url.scheme == "rerun+https" else 9876)
            try:
                socket.create_connection((url.hostname, port), timeout=2.0).close()
            except OSError as exc:
                raise ViewerTargetError(f"--rerun connect:{self.where}: no rerun viewer answers there "
                                        f"({exc.strerror or exc}); start one with: rerun") from None


def _writable(path: Path) -> bool:
    if path.exists():
        return os.access(path, os.W_OK)
    return os.access(path.absolute().parent, os.W_OK)


def open_recording(target: ViewerTarget, name: str, default_blueprint: Any = None):
    """A rerun RecordingStream going to ``target``, named ``name``; None for ``off``.

    Only the ``sim_time`` timeline is kept (rerun's wall-clock ``log_time``
    and its call counter would offer timelines that mean nothing here).
    """
    if not target.enabled:
        return None
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID)
    rr.set_log_time_enabled(False, recording=rec)
    rr.set_log_tick_enabled(False, recording=rec)
    try:
        if target.kind == "save":
            rec.save(target.where, default_blueprint=default_blueprint)
        elif target.kind == "spawn":
            rec.spawn(default_blueprint=default_blueprint)
        else:
            rec.connect_grpc(target.where, default_blueprint=default_blueprint)
    except (RuntimeError, OSError) as exc:
        raise ViewerTargetError(f"--rerun {target.kind}: {exc}") from None
    rec.send_recording_name(name)
    return rec


def blueprint(camera: bool = True):
    """Map on the left; camera, state timeline, speeds, and events/summary on the right."""
    import rerun.blueprint as rrb

    right = [
        rrb.StateTimelineView(origin="fsm", name="State"),
        rrb.Tabs(rrb.TimeSeriesView(origin="plots/speed", name="Speeds"),
                 rrb.TimeSeriesView(origin="plots/cone", name="Cone distance")),
        rrb.Tabs(rrb.TextLogView(origin="events", name="Events"),
                 rrb.TextDocumentView(origin=TABLE_ENTITY, name="Summary")),
    ]
    if camera:
        right.insert(0, rrb.Spatial2DView(origin="camera", name="Camera"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial2DView(origin="world", name="Map"), rrb.Vertical(*right), column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


@dataclass(frozen=True)
class Affine2D:
    """``(u, v) = M (x, y) + t``: a planar affine map (frames -> the map image's pixels)."""

    m: tuple[float, float, float, float]  # row-major 2x2
    t: tuple[float, float]

    def __call__(self, x, y) -> np.ndarray:
        """Points (scalars or arrays) -> an (N, 2) array."""
        a, b, c, d = self.m
        x, y = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
        return np.column_stack([a * x + b * y + self.t[0], c * x + d * y + self.t[1]])

    def point(self, x: float, y: float) -> tuple[float, float]:
        a, b, c, d = self.m
        return a * x + b * y + self.t[0], c * x + d * y + self.t[1]

    def heading(self, theta: float) -> float:
        """The angle, after the map, of the direction ``theta``."""
        a, b, c, d = self.m
        ct, st = math.cos(theta), math.sin(theta)
        return math.atan2(c * ct + d * st, a * ct + b * st)

    @property
    def linear(self) -> np.ndarray:
        return np.array(self.m, float).reshape(2, 2)

    def after(self, transform: Transform2D, inverse: bool = False) -> Affine2D:
        """This map applied after ``transform`` (or after its inverse)."""
        c, s = math.cos(transform.theta), math.sin(transform.theta)
        r = np.array([[c, -s], [s, c]])
        t = np.array([transform.tx, transform.ty])
        if inverse:  # p = R^T (q - t)
            r, t = r.T, -(r.T @ t)
        m = self.linear @ r
        offset = self.linear @ t + np.array(self.t)
        return Affine2D(tuple(float(v) for v in m.ravel()), (float(offset[0]), float(offset[1])))


class MapProjection:
    """The map's own metres, GPS, and the robot's local east-north frame -> map-image pixels.

    Pixels: column right, row down from the image's top; the image is the
    cost map as :func:`costmap_image` draws it.
    """

    def __init__(self, costmap: CostMap) -> None:
        self.costmap = costmap
        ox, oy, yaw = costmap.origin
        r, c, s = costmap.resolution, math.cos(yaw), math.sin(yaw)
        # grid = R(-yaw) (p - origin) / r; pixel row = height - grid row
        m = (c / r, s / r, s / r, -c / r)
        self.map = Affine2D(m, (-(m[0] * ox + m[1] * oy), costmap.height - (m[2] * ox + m[3] * oy)))
        self._geo_frame = LocalFrame(*costmap.geo.bottom_left) if costmap.geo else None
        self._geo = self.map.after(costmap.local_transform(self._geo_frame), inverse=True) \
            if self._geo_frame else None
        #: the robot's local frame (at ``/localization/origin``) -> pixels, once the origin is known
        self.local: Affine2D | None = None
        self._origin: tuple[float, float, float] | None = None

    def set_origin(self, latitude: float, longitude: float, altitude: float = 0.0) -> bool:
        """Fit the local frame at this origin; False if it is unchanged or cannot be placed."""
        origin = (latitude, longitude, altitude)
        if origin == self._origin or self.costmap.geo is None:
            return False
        try:
            frame = LocalFrame(latitude, longitude, altitude)
        except GeodesyError:
            return False
        self._origin = origin
        self.local = self.map.after(self.costmap.local_transform(frame), inverse=True)
        return True

    def gps(self, lat: float, lon: float) -> tuple[float, float] | None:
        if self._geo is None:
            return None
        return self._geo.point(*self._geo_frame.to_xy(lat, lon))  # type: ignore[union-attr]

    @property
    def metres_per_pixel(self) -> float:
        return self.costmap.resolution


def costmap_image(costmap: CostMap) -> np.ndarray:
    """Cells -> a grey RGB image, top row first (free white, lethal black, unknown blue-grey)."""
    cost = costmap.cost[::-1].astype(np.int16)
    grey = (255 - (np.clip(cost, 0, 100) * 255) // 100).astype(np.uint8)
    img = np.repeat(grey[:, :, None], 3, axis=2)
    img[cost < 0] = (170, 175, 190)
    return img


def outline(cx: float, cy: float, heading: float, length: float, width: float) -> np.ndarray:
    """A rectangle's closed outline with a line from the centre to the nose, around (cx, cy)."""
    c, s = math.cos(heading), math.sin(heading)
    hl, hw = 0.5 * length, 0.5 * width
    pts = ((0.0, 0.0), (hl, 0.0), (hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw), (hl, 0.0))
    return np.array([(cx + c * u - s * v, cy + s * u + c * v) for u, v in pts])


_CIRCLE = np.stack([np.cos(np.linspace(0.0, 2.0 * math.pi, 33)), np.sin(np.linspace(0.0, 2.0 * math.pi, 33))])


def covariance_ellipse(centre: tuple[float, float], cov: np.ndarray, sigmas: float = 2.0) -> np.ndarray:
    """The closed ``sigmas``-sigma ellipse (33 points) of a 2x2 covariance around ``centre``."""
    a, b, d = float(cov[0, 0]), 0.5 * float(cov[0, 1] + cov[1, 0]), float(cov[1, 1])
    mean, half = 0.5 * (a + d), math.hypot(0.5 * (a - d), b)
    angle = 0.5 * math.atan2(2.0 * b, a - d)
    r1, r2 = sigmas * math.sqrt(max(mean + half, 0.0)), sigmas * math.sqrt(max(mean - half, 0.0))
    c, s = math.cos(angle), math.sin(angle)
    u, v = _CIRCLE[0] * r1, _CIRCLE[1] * r2
    return np.column_stack([centre[0] + c * u - s * v, centre[1] + s * u + c * v])


class _Pieces:
    """A growing trail kept in pieces of ``size`` points, so that an update re-logs one piece only.

    Each piece is its own entity (``<entity>/<k>``) and starts at the last
    point of the previous one, so the line has no gaps; finished pieces are
    never logged again.
    """

    def __init__(self, entity: str, size: int) -> None:
        self.entity = entity
        self.size = size
        self.pieces: list[list[tuple[float, float]]] = [[]]
        self.stamp = 0.0
        self._dirty: set[int] = set()
        self._shown = 0  # pieces logged at least once

    def add(self, stamp: float, x: float, y: float) -> None:
        if len(self.pieces[-1]) >= self.size:
            self.pieces.append(self.pieces[-1][-1:])
        self.pieces[-1].append((float(x), float(y)))
        self._dirty.add(len(self.pieces) - 1)
        self.stamp = stamp

    def changed(self) -> list[tuple[str, np.ndarray, bool]]:
        """(entity, points, logged for the first time) of each piece changed since the last call."""
        out = [(f"{self.entity}/{k:04d}", np.array(self.pieces[k]), k >= self._shown) for k in sorted(self._dirty)]
        self._shown = max([self._shown, *(k + 1 for k in self._dirty)])
        self._dirty.clear()
        return out


def time_column(stamps: list[float]):
    """Runtime-clock seconds as rerun's ``sim_time`` column (rounded to the nanosecond, as ``set_time`` does)."""
    import rerun as rr

    return rr.TimeColumn(TIMELINE, duration=np.round(np.array(stamps) * 1e9).astype("timedelta64[ns]"))


class _Rows:
    """One entity's line strips (and points), one row per time, sent as columns in one rerun call.

    A row's strips of one length go to rerun as one array (its fast path);
    ``colours`` (one per strip) and ``points`` are optional per entity.
    """

    def __init__(self, entity: str) -> None:
        self.entity = entity
        self.times: list[float] = []
        self.strips: list[list[np.ndarray]] = []
        self.colours: list[list[int]] = []
        self.points: list[np.ndarray] = []

    def add(self, stamp: float, strips: list[np.ndarray], colours: list[int] | None = None,
            points: np.ndarray | None = None) -> None:
        self.times.append(stamp)
        self.strips.append(strips)
        if colours is not None:
            self.colours.append(colours)
        if points is not None:
            self.points.append(points)

    def send(self, rec) -> int:
        """Send the buffered rows; returns how many."""
        import rerun as rr

        rows = len(self.times)
        if not rows:
            return 0
        flat = [strip for row in self.strips for strip in row]
        lengths = {len(strip) for strip in flat}
        strips = np.stack(flat) if len(lengths) == 1 else flat
        fields: dict[str, Any] = {"strips": strips}
        if self.colours:
            fields["colors"] = np.array([c for row in self.colours for c in row], np.uint32)
        columns = list(rr.LineStrips2D.columns(**fields).partition([len(row) for row in self.strips]))
        if self.points:
            columns += rr.Points2D.columns(positions=np.concatenate(self.points)).partition(
                [len(p) for p in self.points])
        rr.send_columns(self.entity, indexes=[time_column(self.times)], columns=columns, recording=rec)
        self.times, self.strips, self.colours, self.points = [], [], [], []
        return rows


class _Series:
    """Samples of one or more scalars (one plot line each) buffered and sent to rerun as columns."""

    def __init__(self, entity: str) -> None:
        self.entity = entity
        self.times: list[float] = []
        self.values: list[tuple[float, ...]] = []

    def add(self, stamp: float, *values: float) -> None:
        self.times.append(stamp)
        self.values.append(values)

    def send(self, rec) -> int:
        import rerun as rr

        rows = len(self.times)
        if rows:
            values = np.array(self.values, float)
            columns = rr.Scalars.columns(scalars=values.ravel()).partition([values.shape[1]] * rows)
            rr.send_columns(self.entity, indexes=[time_column(self.times)], columns=columns, recording=rec)
            self.times, self.values = [], []
        return rows


#: the plots: entity under plots/ -> (legend, colour) of each of its lines
SERIES = {
    "speed/commanded": (("commanded forward (m/s)", rgba(230, 120, 30)),
                        ("commanded turn (rad/s)", rgba(200, 60, 160))),
    "speed/measured": (("measured forward (m/s)", ESTIMATE_COLOUR), ("measured turn (rad/s)", rgba(60, 170, 170))),
    "cone/distance": (("cone distance (m)", CONE_COLOUR),),
}


class RerunViewer(Module):
    """Logs the run to rerun (``run --rerun``); a run without ``--rerun`` never creates it.

    Poses, sonar and trails are sampled at :attr:`POSE_RATE` and sent, with
    the speeds, in batches of ``batch`` seconds of runtime time (2 s by
    default: each rerun call costs a fraction of a millisecond, so a dozen
    every 2 s; 0 sends every sample at once, for watching a run paced to
    the wall clock). Events are logged as they come.
    """

    name = "viewer"
    description = "streams the run to rerun (--rerun)"
    enabled_at_start = True

    #: Hz of runtime time at which poses, and half as often sonar, are sampled
    POSE_RATE = 10.0
    #: poses between two trail points
    TRAIL_EVERY = 5
    #: points per piece of a trail
    TRAIL_PIECE = 50
    #: Hz of camera frames shown (JPEG)
    CAMERA_RATE = 2.0

    def __init__(self, runtime, *, recording, costmap: CostMap | None = None, robot: RobotProfile | None = None,
                 truth: GroundTruth | None = None, trees: bool = False, batch: float = 2.0) -> None:
        """``robot``: the robot drawn (default the default robot); ``truth``: the backend's ground truth, if any."""
        super().__init__(runtime)
        self.rec = recording
        self.projection = MapProjection(costmap) if costmap is not None else None
        #: the robot drawn: its body and where its sonars look from
        self.robot = default_robot() if robot is None else robot
        self.trees = trees
        self.batch = batch
        self.truth = truth
        self._rows = {name: _Rows(f"world/robot/{name}") for name in ("truth", "estimate", "uncertainty", "sonar")}
        self._trails = {"truth": _Pieces("world/trail/truth", self.TRAIL_PIECE),
                        "estimate": _Pieces("world/trail/estimate", self.TRAIL_PIECE)}
        self._gps = _Pieces("world/gps", self.TRAIL_PIECE)
        self._series = {name: _Series(f"plots/{name}") for name in SERIES}
        self._next_send = 0.0
        self._pending_route: PathMsg | None = None
        self._routes = RouteCounter()
        self._tree_request = 0
        self._next_camera = -math.inf
        self._shown_frame: Image | None = None
        self._bumper = False
        self._contacts_seen = 0
        self._cones_drawn: tuple | None = None
        self._ticks = 0
        #: rerun calls made, and rows sent in them
        self.calls = 0
        self.rows = 0
        self._unsubscribe: list[Callable[[], None]] = []
        self._log_static()
        self._subscribe()

    # Logging helpers -----------------------------------------------------------

    def _log(self, entity: str, *archetypes: Any, stamp: float | None = None) -> None:
        """Set the time and log, in one synchronous stretch (rerun's current time is per thread)."""
        self.rec.set_time(TIMELINE, duration=self.clock.now() if stamp is None else stamp)
        self.rec.log(entity, *archetypes)
        self.calls += 1
        self.rows += 1

    def _style(self, entity: str, *archetypes: Any) -> None:
        """What does not change (colours, sizes), logged once as static: later logs carry only geometry."""
        self.rec.log(entity, *archetypes, static=True)

    def _event(self, entity: str, text: str, level: str = "INFO", stamp: float | None = None) -> None:
        """A line of the events log (transitions, routes, contacts, diagnostics)."""
        import rerun as rr

        self._log(entity, rr.TextLog(text, level=level), stamp=stamp)

    # Setup -----------------------------------------------------------------------

    def _log_static(self) -> None:
        import rerun as rr

        if self.projection is not None:
            self._style("world/map", rr.Image(costmap_image(self.projection.costmap)))
        for name, lines in SERIES.items():
            self._style(f"plots/{name}", rr.SeriesLines(names=[label for label, _ in lines],
                                                        colors=colours(*(colour for _, colour in lines))))
        body = sizes(0.4)
        self._style("world/robot/truth", rr.LineStrips2D.from_fields(colors=colours(TRUTH_COLOUR), radii=body))
        self._style("world/robot/estimate", rr.LineStrips2D.from_fields(colors=colours(ESTIMATE_COLOUR), radii=body))
        self._style("world/robot/uncertainty", rr.LineStrips2D.from_fields(colors=colours(UNCERTAINTY_COLOUR),
                                                                           radii=sizes(0.3)))
        self._style("world/robot/sonar", rr.LineStrips2D.from_fields(radii=sizes(0.2)),
                    rr.Points2D.from_fields(colors=colours(ECHO_COLOUR), radii=sizes(0.8)))
        self._style("world/route", rr.LineStrips2D.from_fields(colors=colours(ROUTE_COLOUR), radii=sizes(0.6)),
                    rr.Points2D.from_fields(colors=colours(ROUTE_COLOUR), radii=sizes(1.0)))

    def _subscribe(self) -> None:
        # Passive listeners: the viewer takes what the run makes (camera frames only while the
        # vision looks, for one) and never asks for more, so a watched run is the same run.
        bus = self.bus
        keep = self._unsubscribe.append
        for name, type_, callback in ((topics.ORIGIN, NavSatFix, self._on_origin),
                                      (topics.GPS_FIX, NavSatFix, self._on_gps),
                                      (topics.ROUTE, PathMsg, self._on_route),
                                      (topics.CAMERA_IMAGE, Image, self._on_image),
                                      (topics.CONE, ConeDetection, self._on_cone),
                                      (topics.FSM_STATE, Transition, self._on_state),
                                      (topics.CMD_VEL, Twist, self._on_cmd_vel),
                                      (topics.ODOM, Odometry, self._on_odom),
                                      (topics.BUMPER, Bool, self._on_bumper),
                                      (topics.DIAGNOSTICS, Diagnostic, self._on_diagnostic)):
            keep(bus.listen(name, type_, callback, passive=True))

    async def run(self) -> None:
        """Sample poses and sonar at a fixed rate of runtime time (reading only), send them in batches."""
        async for now in self.clock.rate(self.POSE_RATE):
            self._sample(now)
            if now >= self._next_send - 1e-9:
                self._send()
                self._next_send = now + self.batch

    def on_stop(self) -> None:
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self._unsubscribe.clear()

    def finish(self, report: Mapping[str, Any], table: str) -> str:
        """Log what the run's last moments left, store the report (``inspect`` reads it back), flush.

        Called once the run is over (its loop closed), so everything here
        carries its own stamp or the report's end time. Returns why the
        recording may be incomplete ('' when all went out): a viewer that
        went away must not lose the run's summary.
        """
        import rerun as rr

        self._log_contacts()
        self._log_cones(float(report["sim_time_s"]))
        self._send()
        self._style(SUMMARY_ENTITY, rr.TextDocument(json.dumps(report, ensure_ascii=False), media_type="text/plain"))
        self._style(TABLE_ENTITY, rr.TextDocument(f"```\n{table}```\n", media_type="text/markdown"))
        try:
            self.rec.flush(timeout_sec=10.0)
            return ""
        except RuntimeError as exc:
            return f"rerun: the recording may be incomplete: {str(exc).strip().splitlines()[0]}"
        finally:
            self.rec.disconnect()

    # Periodic ----------------------------------------------------------------------

    def _sample(self, now: float) -> None:
        self._ticks += 1
        trail = self._ticks % self.TRAIL_EVERY == 1
        truth_pose = self._sample_truth(now, trail)
        latest = self.bus.latest(topics.ODOM_FILTERED)
        estimate = None if latest is None else latest.message
        self._sample_estimate(estimate, trail)
        if self._ticks % 2 == 1:
            self._sample_sonar(now, truth_pose, estimate)
        self._log_contacts()
        if trail:
            self._log_cones(now)

    def _send(self) -> None:
        """Everything buffered to rerun: pose rows, the trails' changed pieces, GPS fixes, speeds."""
        import rerun as rr

        for rows in self._rows.values():
            self._count(rows.send(self.rec))
        for pieces, colour, drawing in ((self._trails["truth"], TRUTH_COLOUR, "strip"),
                                        (self._trails["estimate"], ESTIMATE_COLOUR, "strip"),
                                        (self._gps, GPS_COLOUR, "points")):
            for entity, points, first in pieces.changed():
                if drawing == "strip":
                    if first:
                        self._style(entity, rr.LineStrips2D.from_fields(colors=colours(colour), radii=sizes(0.25)))
                    self._log(entity, rr.LineStrips2D.from_fields(strips=points[None]), stamp=pieces.stamp)
                else:
                    if first:
                        self._style(entity, rr.Points2D.from_fields(colors=colours(colour), radii=sizes(0.7)))
                    self._log(entity, rr.Points2D.from_fields(positions=points), stamp=pieces.stamp)
        for series in self._series.values():
            self._count(series.send(self.rec))

    def _count(self, rows: int) -> None:
        if rows:
            self.calls += 1
            self.rows += rows

    def _sample_truth(self, now: float, trail: bool) -> tuple[float, float, float] | None:
        """The true pose in the map's own frame (None without ground truth)."""
        if self.truth is None or self.projection is None:
            return None
        pose = self.truth.pose()
        to_pixels = self.projection.map
        px = to_pixels.point(pose.x, pose.y)
        self._rows["truth"].add(now, [self._body(px, to_pixels.heading(pose.theta))])
        if trail:
            self._trails["truth"].add(now, *px)
        return pose.x, pose.y, pose.theta

    def _sample_estimate(self, msg: Odometry | None, trail: bool) -> None:
        """The estimated pose and, apart, its 2-sigma position ellipse (once there is a local frame)."""
        p = self.projection
        if msg is None or msg.frame_id != "map" or p is None or p.local is None:
            return
        px = p.local.point(msg.pose.x, msg.pose.y)
        self._rows["estimate"].add(msg.stamp, [self._body(px, p.local.heading(msg.pose.theta))])
        cov = np.array(msg.covariance, float).reshape(3, 3)[:2, :2]
        if np.all(np.isfinite(cov)):
            m = p.local.linear
            self._rows["uncertainty"].add(msg.stamp, [covariance_ellipse(px, m @ cov @ m.T)])
        if trail:
            self._trails["estimate"].add(msg.stamp, *px)

    def _body(self, px: tuple[float, float], heading: float) -> np.ndarray:
        mpp = self.projection.metres_per_pixel  # type: ignore[union-attr]
        return outline(px[0], px[1], heading, self.robot.length / mpp, self.robot.width / mpp)

    def _sample_sonar(self, now: float, truth_pose: tuple[float, float, float] | None,
                      estimate: Odometry | None) -> None:
        """Each sonar's beam, to its echo (red) or its full range (grey: no echo), from the true pose if known.

        A blind sonar (no fresh reading: ``sonar_echo``) is not drawn. Drawn
        from the true pose, an echo lands on what really returned it; without
        ground truth (the real robot) from the estimated pose.
        """
        p = self.projection
        if p is None:
            return
        if truth_pose is not None:
            x, y, theta = truth_pose
            to_pixels = p.map
        elif estimate is not None and estimate.frame_id == "map" and p.local is not None:
            x, y, theta = estimate.pose.x, estimate.pose.y, estimate.pose.theta
            to_pixels = p.local
        else:
            return
        c, s = math.cos(theta), math.sin(theta)
        starts, ends, shades, hits = [], [], [], []
        for sonar in self.robot.sonars:
            echo = sonar_echo(self.bus.latest(topics.sonar_topic(sonar.name)), sonar.timeout)
            if echo.blind:
                continue
            x0, y0 = body_to_world(x, y, c, s, sonar.x, sonar.y)
            reach = echo.range if echo.echo else sonar.max_range
            starts.append((x0, y0))
            ends.append((x0 + reach * math.cos(theta + sonar.yaw), y0 + reach * math.sin(theta + sonar.yaw)))
            shades.append(ECHO_COLOUR if echo.echo else NO_ECHO_COLOUR)
            if echo.echo:
                hits.append(len(ends) - 1)
        if starts:
            a, b = to_pixels(*np.array(starts).T), to_pixels(*np.array(ends).T)
            self._rows["sonar"].add(now, list(np.stack([a, b], axis=1)), shades, b[hits])

    def _log_contacts(self) -> None:
        """New contacts of the true robot: cone touches and collisions, at the time they happened."""
        import rerun as rr

        if self.truth is None:
            return
        contacts = self.truth.contacts
        for k, contact in enumerate(contacts[self._contacts_seen:], start=self._contacts_seen):
            where = f"({contact.x:.1f}, {contact.y:.1f})"
            if contact.is_collision:
                self._event(EVENT_COLLISION, f"collision with {contact.what} at {where}, {contact.speed:.2f} m/s "
                            f"({contact.part})", "ERROR", contact.time)
                if self.projection is not None:
                    self._log(f"world/collisions/{k:04d}", rr.Points2D(
                        self.projection.map(contact.x, contact.y), colors=colours(COLLISION_COLOUR),
                        radii=sizes(2.5)), stamp=contact.time)
            else:
                cone = contact.what.partition(":")[2]
                self._event(f"{EVENT_CONE}/{rr.escape_entity_path_part(cone)}",
                            f"touched {cone} at {where} ({contact.part})", stamp=contact.time)
        self._contacts_seen = len(contacts)

    def _log_cones(self, stamp: float) -> None:
        """The course's cones where they really are, when they move or are touched."""
        import rerun as rr

        if self.truth is None or self.projection is None:
            return
        cones = self.truth.cone_states()
        drawn = tuple((c["name"], round(c["x"], 2), round(c["y"], 2), c["touched_at"] is not None,
                       c["knocked_over"]) for c in cones)
        if not cones or drawn == self._cones_drawn:
            return
        self._cones_drawn = drawn
        px = self.projection.map([c["x"] for c in cones], [c["y"] for c in cones])
        labels = [("final" if c["final"] else f"{c['name']} x{c['bonus']}") + (" (down)" if c["knocked_over"] else "")
                  for c in cones]
        shade = colours(*(TOUCHED_CONE_COLOUR if c["touched_at"] is not None else CONE_COLOUR for c in cones))
        self._log("world/cones", rr.Points2D(px, colors=shade, radii=sizes(2.0), labels=labels), stamp=stamp)

    # Callbacks ---------------------------------------------------------------------

    def _on_origin(self, msg: NavSatFix) -> None:
        if self.projection is None or not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            return
        if self.projection.set_origin(msg.latitude, msg.longitude, msg.altitude):
            self._event(EVENT_DIAGNOSTIC, f"local frame origin at {msg.latitude:.7f}, {msg.longitude:.7f}",
                        stamp=msg.stamp)
            if self._pending_route is not None:
                self._draw_route(self._pending_route)

    def _on_gps(self, msg: NavSatFix) -> None:
        if self.projection is None or not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            return
        px = self.projection.gps(msg.latitude, msg.longitude)
        if px is not None:
            self._gps.add(msg.stamp, *px)

    def _on_route(self, msg: PathMsg) -> None:
        """A route to a new goal, a replan (counted as the report counts them), or no route."""
        if not msg.poses:
            self._event(EVENT_ROUTE, "no route: the follower stops", "WARN", msg.stamp)
        else:
            new_goal = self._routes(msg)
            pts = msg.points
            length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
            what = f"route {self._routes.routes}{'' if new_goal else ' (replan)'}: {len(pts)} waypoints, {length:.1f} m"
            self._event(EVENT_ROUTE if new_goal else EVENT_REPLAN, what, stamp=msg.stamp)
        self._draw_route(msg)
        if self.trees:
            self._draw_trees(msg.stamp)

    def _draw_route(self, msg: PathMsg) -> None:
        import rerun as rr

        if self.projection is None:
            return
        if not msg.poses:
            self._log("world/route", rr.Clear(recursive=False), stamp=msg.stamp)
            return
        if self.projection.local is None:  # no local frame yet: drawn when it comes
            self._pending_route = msg
            return
        self._pending_route = None
        pts = msg.points
        px = self.projection.local(pts[:, 0], pts[:, 1])
        self._log("world/route", rr.LineStrips2D.from_fields(strips=px[None]), rr.Points2D.from_fields(positions=px),
                  stamp=msg.stamp)

    def _draw_trees(self, stamp: float) -> None:
        """The planner's last search trees (its trace, in the map's own frame) and the obstacles it saw."""
        import rerun as rr

        if self.projection is None or not self.runtime.has_module(PlannerModule):
            return
        trace = self.runtime.module(PlannerModule).last_trace
        if trace is None or trace.request == self._tree_request:
            return
        self._tree_request = trace.request
        for k, tree in enumerate(trace.result.trees or ()):
            nodes, parents = np.asarray(tree.nodes, float), np.asarray(tree.parents)
            child = np.flatnonzero(parents >= 0)
            if len(child) == 0:
                self._log(f"world/rrt/{k}", rr.Clear(recursive=False), stamp=stamp)
                continue
            a = self.projection.map(*nodes[parents[child]].T)
            b = self.projection.map(*nodes[child].T)
            self._log(f"world/rrt/{k}", rr.LineStrips2D(np.stack([a, b], axis=1), colors=colours(TREE_COLOURS[k % 2]),
                                                        radii=sizes(0.15)), stamp=stamp)
        discs = [(centre, radius) for centres, radius in trace.obstacles for centre in np.asarray(centres)]
        if discs:
            centres = self.projection.map(*np.array([c for c, _ in discs]).T)
            half = [[r / self.projection.metres_per_pixel] * 2 for _, r in discs]
            self._log("world/rrt/obstacles", rr.Ellipses2D(centers=centres, half_sizes=half,
                                                           colors=colours(ECHO_COLOUR)), stamp=stamp)
        else:
            self._log("world/rrt/obstacles", rr.Clear(recursive=False), stamp=stamp)

    def _on_image(self, msg: Image) -> None:
        import cv2
        import rerun as rr

        if msg.stamp < self._next_camera:
            return
        self._next_camera = msg.stamp + 1.0 / self.CAMERA_RATE - 1e-9
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(msg.data, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 75])
        if ok:
            self._shown_frame = msg
            self._log("camera/image", rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"),
                      stamp=msg.stamp)

    def _on_cone(self, msg: ConeDetection) -> None:
        """The detection of a frame on show, drawn on it (it comes after the frame: detection takes time)."""
        import rerun as rr

        if msg.found:
            self._series["cone/distance"].add(msg.stamp, msg.distance)
        frame = self._shown_frame
        if frame is None or abs(msg.stamp - frame.stamp) > 1e-9:
            return
        if not msg.found:
            self._log("camera/detection", rr.Clear(recursive=False), stamp=msg.stamp)
            return
        label = f"cone {msg.distance:.1f} m, {math.degrees(msg.bearing):+.0f} deg ({msg.confidence:.2f})"
        if msg.box is not None:
            x, y, w, h = msg.box
            shape = rr.Boxes2D(mins=[[x, y]], sizes=[[w, h]], colors=colours(DETECTION_COLOUR), labels=[label])
        else:  # no box: a line at the bearing (pinhole, ignoring the camera's pitch)
            u = frame.width * 0.5 * (1.0 - math.tan(msg.bearing) / math.tan(0.5 * frame.horizontal_fov))
            shape = rr.LineStrips2D([[[u, 0], [u, frame.height]]], colors=colours(DETECTION_COLOUR), labels=[label])
        self._log("camera/detection", shape, stamp=msg.stamp)

    def _on_state(self, msg: Transition) -> None:
        import rerun as rr

        self._log(STATE_ENTITY, rr.StateChange(state=msg.target), stamp=msg.stamp)
        if msg.source:  # not the initial state
            self._event(EVENT_TRANSITION, f"{msg.source} -> {msg.target} (line {msg.line})", stamp=msg.stamp)

    def _on_cmd_vel(self, msg: Twist) -> None:
        self._series["speed/commanded"].add(msg.stamp, msg.linear, msg.angular)

    def _on_odom(self, msg: Odometry) -> None:
        self._series["speed/measured"].add(msg.stamp, msg.linear, msg.angular)

    def _on_bumper(self, msg: Bool) -> None:
        if msg.data and not self._bumper:
            self._event(EVENT_BUMPER, "bumper pressed", "WARN", msg.stamp)
        self._bumper = msg.data

    def _on_diagnostic(self, msg: Diagnostic) -> None:
        level = {Level.OK: "INFO", Level.WARN: "WARN", Level.ERROR: "ERROR", Level.STALE: "WARN"}[msg.level]
        text = msg.message if msg.name == "print" else f"{msg.name}: {msg.message}"
        self._event(EVENT_DIAGNOSTIC, text, level, msg.stamp)
