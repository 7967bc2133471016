"""The viewer module: listens to the bus (and the simulator's truth) and logs the run to rerun, in metres.

One module, subscribed passively, logs what it hears on the run's timeline
(:mod:`.recording`). Every callback sets the time and logs in one
synchronous stretch, so the time stays right although every task shares
the event loop's thread (rerun's "current time" is per thread). The viewer
only reads: a run with a recording is the same run as one without.
Algorithms never log; the planner's trees come from the planner module's
``last_trace``.

What costs time is kept low (``benchmarks/viewer_overhead.py`` measures
it): poses sampled at 10 Hz and sonar at 5 Hz, buffered (:mod:`.columns`)
and sent as columns every 2 runtime seconds together with the speeds, the
trails and the GPS fixes; a trail or the fixes grow by one row per sample
(the blueprint shows the rows up to the cursor), so nothing is sent twice;
the camera as JPEG at 2 Hz. Ground truth (true pose, contacts, cones) is
drawn when the backend has it.

:meth:`RerunViewer.finish` stores the run's report in the recording
(``run/summary``, JSON) so ``python -m robomagellan inspect FILE.rrd``
reprints the summary table.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import cv2
import numpy as np
import rerun as rr

from ..executive import topics
from ..executive.backend import GroundTruth
from ..functional.planner.module import PlannerModule
from ..functional.planner.routes import RouteCounter
from ..geo.costmap import CostMap, Transform2D
from ..geo.geodesy import GeodesyError, LocalFrame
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
from . import palette, scene
from . import recording as rrd
from .columns import Points, Poses, Series, Strips
from .geometry import GeoPlacement, covariance_ellipse
from .palette import colours
from .recording import Timeline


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
    #: Hz of camera frames shown (JPEG)
    CAMERA_RATE = 2.0
    #: s without a camera frame after which the camera panel is cleared: the vision has stopped looking
    CAMERA_STALE = 1.5

    def __init__(self, runtime, *, recording: Any, costmap: CostMap | None = None,
                 robot: RobotProfile | None = None, truth: GroundTruth | None = None, trees: bool = False,
                 batch: float = 2.0) -> None:
        """``robot``: the robot drawn (default the default robot); ``truth``: the backend's ground truth, if any."""
        super().__init__(runtime)
        self.rec = recording
        self.costmap = costmap
        self.geo = GeoPlacement(costmap) if costmap is not None else None
        #: the robot drawn: its body, where its sonars and camera look from
        self.robot = default_robot() if robot is None else robot
        self.trees = trees
        self.batch = batch
        self._timeline: Timeline | None = None
        self.truth = truth
        self._local: Transform2D | None = None  # map -> the robot's local frame, once its origin is set
        self._origin: tuple[float, float, float] | None = None
        self._poses = {name: Poses(name) for name in (rrd.ROBOT, rrd.ESTIMATE)}
        self._strips = {name: Strips(name, z) for name, z in ((rrd.SONAR, scene.Z_BODY),
                                                               (rrd.UNCERTAINTY, scene.Z_BODY),
                                                               (rrd.TRAIL, scene.Z_TRAIL),
                                                               (rrd.ESTIMATE_TRAIL, scene.Z_TRAIL))}
        self._trail_ends: dict[str, tuple[float, float]] = {}
        self._gps = Points(rrd.GPS, scene.Z_TRAIL)
        self._series = {name: Series(f"plots/{name}") for name in palette.SERIES}
        self._next_send = 0.0
        self._pending_route: PathMsg | None = None
        self._routes = RouteCounter()
        self._tree_request = 0
        self._next_camera = -math.inf
        self._shown_frame: Image | None = None
        self._last_frame = -math.inf
        self._cone_seen = False
        self._states: list[str] = []
        self._bumper = False
        self._contacts_seen = 0
        self._cones_drawn: tuple | None = None
        self._ticks = 0
        #: rerun calls made, and rows sent in them
        self.calls = 0
        self.rows = 0
        self._unsubscribe: list[Callable[[], None]] = []
        scene.log_world(self.rec, costmap, self.robot, runtime.simulated)
        scene.log_styles(self.rec)
        self._subscribe()

    # Logging helpers -----------------------------------------------------------

    @property
    def timeline(self) -> Timeline:
        """The run's timeline, fixed at the first row (on the wall clock, its zero is known once the loop runs)."""
        if self._timeline is None:
            if self.runtime.simulated:
                self._timeline = Timeline.for_run(True, 0.0)
            else:
                # The runtime clock is the loop's monotonic clock there: its zero as a Unix time labels the
                # wall-clock timeline (a label only: nothing the run decides depends on it).
                self._timeline = Timeline.for_run(False, time.time() - self.clock.now())
                self.rec.log(rrd.CLOCK_ENTITY, rr.AnyValues(wall_clock_origin=self._timeline.origin), static=True)
        return self._timeline

    def _log(self, entity: str, *archetypes: Any, stamp: float | None = None) -> None:
        """Set the time and log, in one synchronous stretch (rerun's current time is per thread)."""
        self.timeline.set(self.rec, self.clock.now() if stamp is None else stamp)
        self.rec.log(entity, *archetypes)
        self.calls += 1
        self.rows += 1

    def _event(self, entity: str, text: str, level: str = "INFO", stamp: float | None = None) -> None:
        """A line of the events log (transitions, routes, contacts, diagnostics)."""
        self._log(entity, rr.TextLog(text, level=level), stamp=stamp)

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
        self._log_contacts()
        self._log_cones(float(report["sim_time_s"]))
        self._send()
        self.rec.log(rrd.SUMMARY_ENTITY, rr.TextDocument(json.dumps(report, ensure_ascii=False),
                                                                media_type="text/plain"), static=True)
        self.rec.log(rrd.TABLE_ENTITY, rr.TextDocument(f"```\n{table}```\n", media_type="text/markdown"),
                     static=True)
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
        latest = self.bus.latest(topics.ODOM_FILTERED)
        estimate = None if latest is None else latest.message
        if estimate is not None and (estimate.frame_id != "map" or self._local is None):
            estimate = None  # not yet in the local frame, or the frame is not on the map yet
        self._sample_robot(now, estimate, trail)
        self._sample_estimate(estimate, trail)
        if self._ticks % 2 == 1:
            self._sample_sonar(now)
        if now - self._last_frame > self.CAMERA_STALE and self._shown_frame is not None:
            self._camera_stopped(self._last_frame + self.CAMERA_STALE)
        self._log_contacts()
        if trail:
            self._log_cones(now)

    def _send(self) -> None:
        """Everything buffered to rerun: poses, beams, trails, GPS fixes, speeds."""
        for buffer in (*self._poses.values(), *self._strips.values(), self._gps, *self._series.values()):
            rows = buffer.send(self.rec, self.timeline)
            if rows:
                self.calls += 1
                self.rows += rows

    def _extend_trail(self, entity: str, stamp: float, x: float, y: float) -> None:
        """One segment more of a trail: from its last point to this one (the first point starts it)."""
        last = self._trail_ends.get(entity, (x, y))
        self._strips[entity].add(stamp, [np.array([last, (x, y)])])
        self._trail_ends[entity] = (x, y)

    def _sample_robot(self, now: float, estimate: Odometry | None, trail: bool) -> None:
        """Where the robot is, on the map: the truth when the backend has it, else the estimate."""
        if self.truth is not None:
            pose = self.truth.pose()
            x, y, theta = pose.x, pose.y, pose.theta
        elif estimate is not None and self._local is not None:
            mx, my = self._local.inverse(estimate.pose.x, estimate.pose.y)
            x, y, theta = float(mx), float(my), self._local.inverse_heading(estimate.pose.theta)
            now = estimate.stamp
        else:
            return
        self._poses[rrd.ROBOT].add(now, x, y, theta)
        if trail:
            self._extend_trail(rrd.TRAIL, now, x, y)

    def _sample_estimate(self, msg: Odometry | None, trail: bool) -> None:
        """The estimated pose in the local frame and, apart, its 2-sigma position ellipse."""
        if msg is None:
            return
        self._poses[rrd.ESTIMATE].add(msg.stamp, msg.pose.x, msg.pose.y, msg.pose.theta)
        cov = np.array(msg.covariance, float).reshape(3, 3)[:2, :2]
        if np.all(np.isfinite(cov)):
            self._strips[rrd.UNCERTAINTY].add(msg.stamp, [covariance_ellipse((msg.pose.x, msg.pose.y), cov)])
        if trail:
            self._extend_trail(rrd.ESTIMATE_TRAIL, msg.stamp, msg.pose.x, msg.pose.y)

    def _sample_sonar(self, now: float) -> None:
        """Each sonar's beam in the robot's frame, to its echo (red) or its full range (grey: no echo).

        A blind sonar (no fresh reading: ``sonar_echo``, the one meaning of a reading) is not drawn.
        """
        starts, ends, shades, echoes = [], [], [], []
        for sonar in self.robot.sonars:
            echo = sonar_echo(self.bus.latest(topics.sonar_topic(sonar.name)), sonar.timeout)
            if echo.blind:
                continue
            reach = echo.range if echo.echo else sonar.max_range
            end = (sonar.x + reach * math.cos(sonar.yaw), sonar.y + reach * math.sin(sonar.yaw))
            starts.append((sonar.x, sonar.y))
            ends.append(end)
            shades.append(palette.ECHO if echo.echo else palette.NO_ECHO)
            if echo.echo:
                echoes.append(end)
        if starts:
            beams = list(np.stack([np.array(starts), np.array(ends)], axis=1))
            self._strips[rrd.SONAR].add(now, beams, shades, np.array(echoes).reshape(-1, 2))

    def _log_contacts(self) -> None:
        """New contacts of the true robot: cone touches and collisions, at the time they happened."""
        if self.truth is None:
            return
        contacts = self.truth.contacts
        for contact in contacts[self._contacts_seen:]:
            where = f"({contact.x:.1f}, {contact.y:.1f})"
            if contact.is_collision:
                self._event(rrd.EVENT_COLLISION, f"collision with {contact.what} at {where}, "
                            f"{contact.speed:.2f} m/s ({contact.part})", "ERROR", contact.time)
                self._log(rrd.COLLISIONS, rr.Points3D([[contact.x, contact.y, scene.Z_MARK]],
                                                             colors=colours(palette.COLLISION), radii=-7.0,
                                                             labels=[f"collision: {contact.what}"]),
                          stamp=contact.time)
            else:
                cone = contact.what.partition(":")[2]
                self._event(f"{rrd.EVENT_CONE}/{rr.escape_entity_path_part(cone)}",
                            f"touched {cone} at {where} ({contact.part})", stamp=contact.time)
        self._contacts_seen = len(contacts)

    def _log_cones(self, stamp: float) -> None:
        """The course's cones where they really are, when they move or are touched."""
        if self.truth is None:
            return
        cones = self.truth.cone_states()
        drawn = tuple((c["name"], round(c["x"], 2), round(c["y"], 2), c["touched_at"] is not None,
                       c["knocked_over"]) for c in cones)
        if not cones or drawn == self._cones_drawn:
            return
        self._cones_drawn = drawn
        positions = [[c["x"], c["y"], scene.Z_MARK] for c in cones]
        labels = [(c["name"] if c["final"] else f"{c['name']} x{c['bonus']}") + (" (down)" if c["knocked_over"] else "")
                  for c in cones]
        shade = colours(*(palette.TOUCHED_CONE if c["touched_at"] is not None else palette.CONE for c in cones))
        self._log(rrd.CONES, rr.Points3D(positions, colors=shade, radii=-6.0, labels=labels), stamp=stamp)

    # Callbacks ---------------------------------------------------------------------

    def _on_origin(self, msg: NavSatFix) -> None:
        """The local frame's origin: place the local frame on the map (a transform from the map's corners)."""
        if self.geo is None or not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            return
        origin = (msg.latitude, msg.longitude, msg.altitude)
        if origin == self._origin:
            return
        try:
            local = self.geo.local_transform(LocalFrame(*origin))
        except GeodesyError:
            return
        if local is None:
            return
        self._origin, self._local = origin, local
        self._log(rrd.LOCAL, rr.Transform3D(translation=[local.tx, local.ty, 0.0],
                                                   rotation_axis_angle=rr.RotationAxisAngle([0, 0, 1],
                                                                                            radians=local.theta),
                                                   relation=rr.TransformRelation.ChildFromParent), stamp=msg.stamp)
        self._event(rrd.EVENT_DIAGNOSTIC, f"local frame origin at {msg.latitude:.7f}, {msg.longitude:.7f}",
                    stamp=msg.stamp)
        if self._pending_route is not None:
            self._draw_route(self._pending_route)

    def _on_gps(self, msg: NavSatFix) -> None:
        if self.geo is None or not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            return
        place = self.geo.to_map(msg.latitude, msg.longitude)
        if place is not None:
            self._gps.add(msg.stamp, *place)

    def _on_route(self, msg: PathMsg) -> None:
        """A route to a new goal, a replan (counted as the report counts them), or no route."""
        if not msg.poses:
            self._event(rrd.EVENT_ROUTE, "no route: the follower stops", "WARN", msg.stamp)
        else:
            new_goal = self._routes(msg)
            pts = msg.points
            length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
            what = f"route {self._routes.routes}{'' if new_goal else ' (replan)'}: {len(pts)} waypoints, {length:.1f} m"
            self._event(rrd.EVENT_ROUTE if new_goal else rrd.EVENT_REPLAN, what, stamp=msg.stamp)
        self._draw_route(msg)
        if self.trees:
            self._draw_trees(msg.stamp)

    def _draw_route(self, msg: PathMsg) -> None:
        """The route in the local frame it is planned in (drawn once that frame is on the map)."""
        if not msg.poses:
            self._log(rrd.ROUTE, rr.Clear(recursive=False), stamp=msg.stamp)
            return
        if self._local is None:
            self._pending_route = msg
            return
        self._pending_route = None
        pts = np.column_stack([msg.points, np.full(len(msg.points), scene.Z_ROUTE)])
        self._log(rrd.ROUTE, rr.LineStrips3D.from_fields(strips=[pts]), rr.Points3D.from_fields(positions=pts),
                  stamp=msg.stamp)

    def _draw_trees(self, stamp: float) -> None:
        """The planner's last search trees (its trace, in the map's own frame) and the obstacles it saw."""
        if not self.runtime.has_module(PlannerModule):
            return
        trace = self.runtime.module(PlannerModule).last_trace
        if trace is None or trace.request == self._tree_request:
            return
        self._tree_request = trace.request
        for k, tree in enumerate(trace.result.trees or ()):
            nodes, parents = np.asarray(tree.nodes, float), np.asarray(tree.parents)
            child = np.flatnonzero(parents >= 0)
            if len(child) == 0:
                self._log(f"{rrd.TREES}/{k}", rr.Clear(recursive=False), stamp=stamp)
                continue
            segments = np.stack([nodes[parents[child]], nodes[child]], axis=1)
            segments = np.concatenate([segments, np.full((*segments.shape[:2], 1), scene.Z_TRAIL)], axis=2)
            self._log(f"{rrd.TREES}/{k}", rr.LineStrips3D(segments, colors=colours(palette.TREES[k % 2]),
                                                                 radii=-1.0), stamp=stamp)
        discs = [(centre, radius) for centres, radius in trace.obstacles for centre in np.asarray(centres)]
        if discs:
            centres = np.array([[c[0], c[1], scene.Z_TRAIL] for c, _ in discs])
            self._log(f"{rrd.TREES}/obstacles",
                      rr.Ellipsoids3D(centers=centres, half_sizes=[[r, r, 0.01] for _, r in discs],
                                      colors=colours(palette.ECHO), fill_mode="MajorWireframe"), stamp=stamp)
        else:
            self._log(f"{rrd.TREES}/obstacles", rr.Clear(recursive=False), stamp=stamp)

    def _on_image(self, msg: Image) -> None:
        self._last_frame = msg.stamp
        if msg.stamp < self._next_camera:
            return
        self._next_camera = msg.stamp + 1.0 / self.CAMERA_RATE - 1e-9
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(msg.data, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 75])
        if ok:
            self._shown_frame = msg
            self._log(rrd.CAMERA_IMAGE, rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"),
                      stamp=msg.stamp)

    def _camera_stopped(self, stamp: float) -> None:
        """No frame for a while: the vision stopped looking. The panel goes blank rather than look live."""
        self._shown_frame = None
        self._log(rrd.CAMERA_IMAGE, rr.Clear(recursive=False), stamp=stamp)
        self._log(rrd.DETECTION, rr.Clear(recursive=False), stamp=stamp)
        self._cone_lost(stamp)

    def _cone_lost(self, stamp: float) -> None:
        """The cone-distance line stops here: a Clear breaks a plot's line, so no ramp joins two sightings."""
        if self._cone_seen:
            self._cone_seen = False
            self._log("plots/cone/distance", rr.Clear(recursive=False), stamp=stamp)

    def _on_cone(self, msg: ConeDetection) -> None:
        """The detection of a frame on show, drawn on it (it comes after the frame: detection takes time)."""
        if msg.found:
            self._cone_seen = True
            self._series["cone/distance"].add(msg.stamp, msg.distance)
        else:
            self._cone_lost(msg.stamp)
        frame = self._shown_frame
        if frame is None or abs(msg.stamp - frame.stamp) > 1e-9:
            return
        if not msg.found:
            self._log(rrd.DETECTION, rr.Clear(recursive=False), stamp=msg.stamp)
            return
        label = f"cone {msg.distance:.1f} m, {math.degrees(msg.bearing):+.0f} deg ({msg.confidence:.2f})"
        if msg.box is not None:
            x, y, w, h = msg.box
            shape = rr.Boxes2D(mins=[[x, y]], sizes=[[w, h]], colors=colours(palette.DETECTION), labels=[label])
        else:  # no box: a line at the bearing (pinhole, ignoring the camera's pitch)
            u = frame.width * 0.5 * (1.0 - math.tan(msg.bearing) / math.tan(0.5 * frame.horizontal_fov))
            shape = rr.LineStrips2D([[[u, 0], [u, frame.height]]], colors=colours(palette.DETECTION), labels=[label])
        self._log(rrd.DETECTION, shape, stamp=msg.stamp)

    def _on_state(self, msg: Transition) -> None:
        if msg.target not in self._states:  # a colour of its own for each state, in the order they come
            self._states.append(msg.target)
            shades = [palette.STATE_COLOURS[k % len(palette.STATE_COLOURS)] for k in range(len(self._states))]
            self.rec.log(rrd.STATE_ENTITY, rr.StateConfiguration(values=self._states, labels=self._states,
                                                                        colors=colours(*shades)), static=True)
        self._log(rrd.STATE_ENTITY, rr.StateChange(state=msg.target), stamp=msg.stamp)
        if msg.source:  # not the initial state
            self._event(rrd.EVENT_TRANSITION, f"{msg.source} -> {msg.target} (line {msg.line})",
                        stamp=msg.stamp)

    def _on_cmd_vel(self, msg: Twist) -> None:
        self._series["speed/commanded"].add(msg.stamp, msg.linear, msg.angular)

    def _on_odom(self, msg: Odometry) -> None:
        self._series["speed/measured"].add(msg.stamp, msg.linear, msg.angular)

    def _on_bumper(self, msg: Bool) -> None:
        if msg.data and not self._bumper:
            self._event(rrd.EVENT_BUMPER, "bumper pressed", "WARN", msg.stamp)
        self._bumper = msg.data

    def _on_diagnostic(self, msg: Diagnostic) -> None:
        level = {Level.OK: "INFO", Level.WARN: "WARN", Level.ERROR: "ERROR", Level.STALE: "WARN"}[msg.level]
        text = msg.message if msg.name == "print" else f"{msg.name}: {msg.message}"
        self._event(rrd.EVENT_DIAGNOSTIC, text, level, msg.stamp)

