"""The vision module: ``/camera/image`` in, ``/cone`` out, one detection per frame.

It runs from the start (no action enables it) and works on demand: it
subscribes to the camera - and so the camera's frames are made - while the
controller has asked about the cone (``cone_found``, the sighting, the
cone variables) within the last ``idle_after`` seconds, or while anyone
listens to ``/cone`` (the approach controller while it drives, a viewer).
Asked again after a pause, it answers "not found" until its first frames are
in: a fraction of a second. Each frame is checked, handed to the
:class:`ConeDetector` off the event loop (in simulation the result comes
back a fixed ``latency`` later, as a slow camera pipeline would), and the
best detection is published with the frame's stamp, found or not. A frame
it cannot read (wrong size, shape or type) or a detector failure gives a
diagnostic and a "not found" - never a dead module.

For the controller it keeps the recent history of frames
(:meth:`cone_found`: level-based, reading it clears nothing) and places a
detection in the map frame (:meth:`insert_camera_reading`) from the
localization pose at the frame's time, so a behaviour can check that the
cone it sees is the one it expects (:meth:`cone_near`).
"""

from __future__ import annotations

import asyncio
import math
import traceback
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...executive import topics
from ...robot import RobotProfile
from ...runtime.messages import ConeDetection, Image, Level, Odometry, Pose2D
from ...runtime.module import Module
from ...runtime.params import STALE_LIMIT, Param, ParamType
from ..pose_history import PoseHistory
from .camera import CameraMount
from .detector import ConeDetector, ConeDetectorConfig, DetectionResult, FrameError
from .geometry import ConeModel

_CONE = ConeModel()  # the defaults
#: Bruce's camera (robot profile bruce.yaml: 0.2 m high and ahead of the centre, 5 degrees down);
#: a run on another robot configures its own
_MOUNT = CameraMount(height=0.2, pitch=math.radians(5.0), forward=0.2)
#: how many processed frames ``cone_found`` can look back on
HISTORY = 64
#: how much localization history is kept to place a detection at its frame's time (s)
POSE_HISTORY = 3.0
#: a frame's pose may be taken from the nearest estimate this far away in time (s)
POSE_TOLERANCE = 0.25
#: of the last MISPLACED_WINDOW frames, this share with cone shapes standing in the wrong place
#: (and no cone found) suggests a wrong camera mount
MISPLACED_WINDOW = 30
MISPLACED_SHARE = 0.6
#: how often an idle vision module checks whether someone listens to /cone (s)
DEMAND_POLL = 0.25
#: the same problem is reported again at most this often (s)
DIAGNOSTIC_INTERVAL = 5.0


@dataclass(frozen=True, slots=True)
class ConeSighting:
    """A detected cone placed in the map frame (local east-north, metres)."""

    x: float
    y: float
    #: the detection it came from, in the robot's body frame
    distance: float
    bearing: float
    confidence: float
    #: 1-sigma radius (m) of the position: the detection's distance error and the pose's
    sigma: float
    #: the camera frame's time
    stamp: float


@dataclass(frozen=True, slots=True)
class _Frame:
    stamp: float
    confidence: float  # 0 when nothing was found


class VisionModule(Module):
    """Detects the cone in every camera frame and answers the controller's questions about it."""

    name = "vision"
    description = "orange cone detection on /camera/image, published on /cone"
    enabled_at_start = True
    PARAMETERS = (
        Param("camera_height", ParamType.NUMBER, _MOUNT.height, "camera height above the ground, m", minimum=0.01,
              maximum=5.0),
        Param("camera_pitch", ParamType.NUMBER, math.degrees(_MOUNT.pitch), "camera pitch, degrees down",
              minimum=-45.0, maximum=45.0),
        Param("camera_forward", ParamType.NUMBER, _MOUNT.forward, "camera position ahead of the robot's centre, m",
              minimum=-5.0, maximum=5.0),
        Param("cone_height", ParamType.NUMBER, _CONE.height, "height of the cone, m", minimum=0.05, maximum=5.0),
        Param("cone_base_radius", ParamType.NUMBER, _CONE.base_radius,
              "half the width of the cone's base (axis to the nearest silhouette point on the ground), m",
              minimum=0.0, maximum=5.0),
        Param("found_confidence", ParamType.NUMBER, 0.5,
              "confidence from which a frame's detection is published as found", minimum=0.0, maximum=1.0),
        Param("max_frame_age", ParamType.NUMBER, 0.5,
              "cone_found is false when the newest processed frame is older than this, s", minimum=0.01,
              maximum=STALE_LIMIT),
        Param("latency", ParamType.NUMBER, 0.05,
              "processing time charged per frame in simulation (the camera pipeline's delay), s", minimum=0.0,
              maximum=10.0),
        Param("idle_after", ParamType.NUMBER, 1.0,
              "frames are processed until this long after the last question about the cone (unless /cone has "
              "listeners), s", minimum=0.0, maximum=600.0),
    )

    @staticmethod
    def parameters_for(robot: RobotProfile) -> dict[str, Any]:
        """Module parameters for a robot: its camera's mount (height, pitch, position ahead of the centre)."""
        camera = robot.camera
        return {"camera_height": camera.height, "camera_pitch": math.degrees(camera.pitch),
                "camera_forward": camera.mount.x}

    def __init__(self, runtime: Any, **params: Any) -> None:
        super().__init__(runtime, **params)
        self.detector = self._make_detector()
        self.frames: deque[_Frame] = deque(maxlen=HISTORY)
        self.last_detection: ConeDetection | None = None
        self._distance_sigma = 0.0  # of the last detection published as found
        self.last_sighting: ConeSighting | None = None
        #: why the last ``insert_camera_reading`` placed nothing (None after a success)
        self.last_insert_failure: str | None = None
        self.frames_processed = 0
        self.frames_rejected = 0
        self._poses = PoseHistory(POSE_HISTORY, POSE_TOLERANCE)
        self._pose_sigma = 0.0
        self._last_diagnostic: dict[str, float] = {}
        self._misplaced: deque[bool] = deque(maxlen=MISPLACED_WINDOW)
        self._cone_pub = self.bus.advertise(topics.CONE, ConeDetection)
        self.listen(topics.ODOM_FILTERED, Odometry, self._on_pose)
        self._asked_until = -math.inf
        self._asked = asyncio.Event()

    def _make_detector(self) -> ConeDetector:
        p = self.params
        mount = CameraMount(height=p["camera_height"], pitch=math.radians(p["camera_pitch"]),
                            forward=p["camera_forward"])
        config = ConeDetectorConfig(cone=ConeModel(height=p["cone_height"], base_radius=p["cone_base_radius"]))
        return ConeDetector(mount, config)

    def on_configure(self, changed: Mapping[str, Any]) -> None:
        if changed.keys() & {"camera_height", "camera_pitch", "camera_forward", "cone_height", "cone_base_radius"}:
            self.detector = self._make_detector()

    # The frame loop ------------------------------------------------------------

    def want_frames(self) -> None:
        """Someone asked about the cone: process frames for the next ``idle_after`` seconds."""
        try:
            now = self.clock.now()
        except RuntimeError:  # asked outside a run (no loop): there is no camera to look with
            return
        self._asked_until = now + self.params["idle_after"]
        self._asked.set()

    @property
    def wanted(self) -> bool:
        """Frames are worth processing: enabled, and asked about recently or someone listens to /cone."""
        return self.enabled and (self.clock.now() <= self._asked_until or self.bus.has_subscribers(topics.CONE))

    async def run(self) -> None:
        while True:
            if not self.wanted:
                self._asked.clear()
                while not self.wanted:  # a listener on /cone is checked at the period, a question at once
                    try:
                        await asyncio.wait_for(self._asked.wait(), DEMAND_POLL)
                    except asyncio.TimeoutError:
                        pass
            frames = self.bus.subscribe(topics.CAMERA_IMAGE, Image, maxlen=1)
            try:
                while self.wanted:
                    image = await frames.get()
                    if self.enabled:
                        await self._process(image)
            finally:
                frames.close()

    async def _process(self, image: Image) -> None:
        stamp = image.stamp if math.isfinite(image.stamp) else self.clock.now()
        result: DetectionResult | None = None
        try:
            result = await self.clock.offload(self.detector.detect, image.data, image.horizontal_fov,
                                              latency=self.params["latency"])
        except FrameError as exc:
            self.frames_rejected += 1
            self._diagnose(Level.WARN, f"camera frame rejected: {exc}")
        except Exception as exc:  # a detector bug must not blind the robot for the rest of the run
            self.frames_rejected += 1
            self._diagnose(Level.ERROR, f"cone detection failed: {type(exc).__name__}: {exc}", traceback.format_exc())
        self.frames_processed += 1
        best = result.best if result is not None else None
        if best is not None and best.confidence >= self.params["found_confidence"]:
            detection = ConeDetection(found=True, bearing=best.bearing, distance=best.distance,
                                      confidence=best.confidence, box=tuple(int(v) for v in best.box), stamp=stamp)
            self._distance_sigma = best.distance_sigma
            self.frames.append(_Frame(stamp, best.confidence))
        else:
            detection = ConeDetection(found=False, confidence=best.confidence if best else 0.0, stamp=stamp)
            self.frames.append(_Frame(stamp, 0.0))
        self.last_detection = detection
        self._cone_pub.publish(detection)
        self._check_mount(result, detection.found)

    def _check_mount(self, result: DetectionResult | None, found: bool) -> None:
        """Warn when cone-shaped blobs keep failing the ground test: the mount is probably wrong."""
        misplaced = self._misplaced
        misplaced.append(result is not None and result.misplaced > 0 and not found)
        if len(misplaced) == misplaced.maxlen and sum(misplaced) >= MISPLACED_SHARE * misplaced.maxlen:
            p = self.params
            self._diagnose(Level.WARN, "cone-shaped blobs keep failing the ground test: is the camera mount right? "
                           f"(camera_height {p['camera_height']:.2f} m, camera_pitch {p['camera_pitch']:.1f} deg)")

    def _diagnose(self, level: Level, message: str, detail: str = "") -> None:
        key = message.split(":")[0]
        now = self.clock.now()
        if now - self._last_diagnostic.get(key, -math.inf) >= DIAGNOSTIC_INTERVAL:
            self._last_diagnostic[key] = now
            self.runtime.diagnose(self.name, level, message, detail)

    # The controller's questions -------------------------------------------------

    def cone_found(self, min_confidence: float = 0.5, min_frames: int = 1) -> bool:
        """True when the last ``min_frames`` processed frames all saw a cone with at least ``min_confidence``.

        Level-based: asking does not change the answer. False when the
        newest frame is older than ``max_frame_age`` (the camera stopped).
        """
        self.want_frames()
        frames = self.frames
        if min_frames < 1 or len(frames) < min_frames:
            return False
        if self.clock.now() - frames[-1].stamp > self.params["max_frame_age"]:
            return False
        return all(frames[-k].confidence >= min_confidence and frames[-k].confidence > 0.0
                   for k in range(1, min_frames + 1))

    def insert_camera_reading(self) -> ConeSighting | None:
        """Place the latest confident detection in the map frame; None (and ``last_insert_failure``) if it cannot.

        The robot's pose is the localization estimate at the frame's time.
        The sighting is kept as ``last_sighting`` and reported.
        """
        self.want_frames()
        detection = self.last_detection
        failure = None
        pose = None
        if detection is None or not detection.found:
            failure = "no cone in the latest camera frame"
        elif self.clock.now() - detection.stamp > self.params["max_frame_age"]:
            failure = f"the latest cone detection is {self.clock.now() - detection.stamp:.2f} s old"
        else:
            pose = self.pose_at(detection.stamp)
            if pose is None:
                failure = f"no localization estimate ({topics.ODOM_FILTERED}) near the frame's time"
        self.last_insert_failure = failure
        if failure is not None:
            return None
        assert detection is not None and pose is not None
        forward = self.params["camera_forward"]
        cam_x = pose.x + forward * math.cos(pose.theta)
        cam_y = pose.y + forward * math.sin(pose.theta)
        heading = pose.theta + detection.bearing
        sighting = ConeSighting(
            x=cam_x + detection.distance * math.cos(heading),
            y=cam_y + detection.distance * math.sin(heading),
            distance=detection.distance,
            bearing=detection.bearing,
            confidence=detection.confidence,
            sigma=math.hypot(self._distance_sigma, self._pose_sigma),
            stamp=detection.stamp,
        )
        self.last_sighting = sighting
        self.report(cone_x=sighting.x, cone_y=sighting.y, cone_sigma=sighting.sigma, cone_stamp=sighting.stamp)
        return sighting

    def cone_near(self, x: float, y: float, distance: float) -> bool:
        """True when the last sighting placed in the map is within ``distance`` m of (x, y)."""
        s = self.last_sighting
        return s is not None and math.hypot(s.x - x, s.y - y) <= distance

    # Localization history ---------------------------------------------------------

    def _on_pose(self, odom: Odometry) -> None:
        self._poses.add(odom.stamp, odom.pose)
        self._pose_sigma = odom.position_sigma

    def pose_at(self, stamp: float) -> Pose2D | None:
        """The localization pose at ``stamp``, interpolated; None if no estimate is close enough in time."""
        return self._poses.at(stamp)
