"""Orange traffic-cone detection in one camera frame (pure: no I/O, no state but buffers).

The pipeline, in the order it runs:

1. **Lighting.** Per-channel gains from the medians of the ground (grey
   world, below the horizon, on a sparse grid of pixels: a blue sky would
   tint the ground orange) undo a colour cast and normalise exposure, so
   the colour thresholds mean the same thing at dusk, at noon and under a
   warm or a cold light. The gains are clamped: a frame filled by the cone
   itself must not be "corrected" into grey.
2. **Colour.** HSV thresholds on hue, saturation and value. Orange sits next
   to red, where the hue circle wraps (OpenCV's 179/0); converting with red
   and blue swapped reflects the circle and puts the whole band, given in
   degrees from -20 (340) to 40, in one range away from the wrap.
3. **Morphology and contours.** A small opening drops the isolated pixels
   of sensor noise, a one-pixel growth into paler orange recovers a far
   cone's thin tip, a small closing joins a cone split by noise; the
   external contours are the blobs.
4. **Shape.** A cone's silhouette is taller than wide, narrow at the top and
   wide at the base, its width grows down the body, and it overlaps an ideal
   trapezoid drawn in its box; its base slab is the jump at the bottom of the
   width profile. Each property gives a score in [0, 1], and a blob of few
   rows is trusted less (at that size a ball looks like a cone).
5. **Geometry.** Three distance estimates from the blob's top and bottom
   rows: the blob's height against the cone's known height (independent of
   the camera's height, hardly affected by pitch), the base row where it
   meets the ground (needs the camera's height and pitch), and the tip row
   (needs both, used when the base is out of the frame). They are combined
   by their variances, and their *agreement* is the ground-plausibility
   test: an orange triangle on a pole or a big sign far away is the wrong
   size for where it stands. A cone too close to fit the frame gets the
   bound the frame's edges give.
6. **A white collar** cuts a cone in two; two pieces stacked like a tip over
   a body are judged as one blob too.

The confidence is the product of the scores. ``detect`` returns every
candidate above ``min_confidence``, best first, and an optional trace that
says why each blob was kept or rejected.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from ...robot.profile import CAMERA_MAX_SIDE, CAMERA_MIN_SIDE
from .camera import CameraMount, PinholeCamera


class FrameError(ValueError):
    """A frame the detector cannot read: wrong shape, type or field of view."""


@dataclass(frozen=True, slots=True)
class ConeModel:
    """The target's size: an 18-inch (0.457 m) RoboMagellan traffic cone."""

    height: float = 0.457
    #: horizontal distance from the cone's axis to the nearest point of its
    #: silhouette on the ground (half the base's width)
    base_radius: float = 0.14


@dataclass(frozen=True)
class ConeDetectorConfig:
    """Thresholds of the pipeline; the defaults suit an orange cone outdoors."""

    #: hue band of the cone, degrees on the 0..360 circle; a negative lower
    #: bound wraps through red (-20 means 340)
    hue_min_deg: float = -20.0
    hue_max_deg: float = 40.0
    #: saturation and value thresholds (0..255) after the lighting correction
    min_saturation: int = 110
    min_value: int = 40
    #: pixels around a blob join it if they pass these weaker thresholds,
    #: up to ``grow_steps`` pixels away (0: no growth)
    grow_saturation: int = 80
    grow_value: int = 30
    grow_steps: int = 1
    #: undo colour casts and normalise exposure from the ground's medians
    correct_lighting: bool = True
    #: the grey level (0..255) the median of the frame is brought to
    target_grey: float = 110.0
    #: the largest gain applied to the whole frame, and between two channels
    max_exposure_gain: float = 3.0
    max_white_balance_gain: float = 2.0
    #: blobs smaller than this (pixels, rows) are not examined
    min_area: int = 10
    min_height: int = 5
    #: a blob's shape says less the fewer rows it has: its confidence grows from
    #: 0 at ``min_height`` to full at this height (a cone 10 m away is 12 rows tall at 320x240)
    confident_height: int = 14
    #: the largest blobs examined per frame (bounds the work on cluttered frames)
    max_candidates: int = 8
    #: candidates below this confidence are dropped
    min_confidence: float = 0.2
    max_distance: float = 30.0
    #: 1-sigma error of a blob edge (pixels) and of the camera's pitch
    #: (radians: the robot rocks on rough ground)
    edge_sigma_px: float = 1.0
    pitch_sigma: float = math.radians(1.5)
    cone: ConeModel = field(default_factory=ConeModel)

    def __post_init__(self) -> None:
        if not (-90.0 <= self.hue_min_deg < self.hue_max_deg <= 90.0):
            raise ValueError(
                f"cone hue band must satisfy -90 <= hue_min_deg < hue_max_deg <= 90 degrees, "
                f"got {self.hue_min_deg}..{self.hue_max_deg}"
            )
        if not (0 <= self.min_saturation <= 255 and 0 <= self.min_value <= 255):
            raise ValueError("min_saturation and min_value are 0..255")


@dataclass(frozen=True, slots=True)
class Detection:
    """One cone seen in a frame, in the body frame of the camera."""

    #: radians, positive to the left of the optical axis
    bearing: float
    #: metres along the ground from the camera to the cone's axis
    distance: float
    #: 1-sigma of ``distance`` (m) from the edge and pitch errors
    distance_sigma: float
    confidence: float
    #: the blob's box in pixels: x, y, width, height
    box: tuple[int, int, int, int]
    #: the blob touches an edge of the frame (part of the cone is outside)
    truncated: bool


@dataclass(slots=True)
class CandidateTrace:
    """Why one blob was kept or rejected (for viewing and tuning)."""

    box: tuple[int, int, int, int]
    area: int
    features: dict[str, float]
    scores: dict[str, float]
    confidence: float
    verdict: str


@dataclass(slots=True)
class DetectionTrace:
    gains: tuple[float, float, float]
    #: the colour mask after morphology (a copy)
    mask: np.ndarray
    candidates: list[CandidateTrace]


@dataclass(frozen=True, slots=True)
class DetectionResult:
    #: cones found, best first
    detections: tuple[Detection, ...]
    #: blobs shaped like a cone but rejected for where they stand: signs on poles -
    #: or, frame after frame, a camera whose height or pitch is not what it is said to be
    misplaced: int = 0
    trace: DetectionTrace | None = None

    @property
    def best(self) -> Detection | None:
        return self.detections[0] if self.detections else None


def ramp(x: float, zero_at: float, one_at: float) -> float:
    """0 at ``zero_at``, 1 at ``one_at``, linear between (either direction), clamped."""
    t = (x - zero_at) / (one_at - zero_at)
    return 0.0 if t <= 0.0 else 1.0 if t >= 1.0 else t


@dataclass(frozen=True, slots=True)
class _Estimate:
    distance: float
    sigma: float


_MIN_FRAME, _MAX_FRAME = CAMERA_MIN_SIDE, CAMERA_MAX_SIDE  # one limit for the robot's camera and the detector
_OPEN_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (2, 2))
_CLOSE_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
#: empty pixels kept around the seeds' box beyond their growth: the closing's dilation reaches one
#: pixel out, its erosion reads one more, and one is findContours' own border
_BOX_MARGIN = 3


class ConeDetector:
    """Finds orange cones in RGB frames. Not thread-safe: it reuses its buffers.

    ``mount`` says where the camera is (height, pitch); the frame's size and
    field of view come with each call, so one detector serves any resolution.
    """

    def __init__(self, mount: CameraMount | None = None, config: ConeDetectorConfig | None = None) -> None:
        self.mount = mount or CameraMount()
        self.config = config or ConeDetectorConfig()
        c = self.config
        self._strong_range = _reflected_hsv_range(c.hue_min_deg, c.hue_max_deg, c.min_saturation, c.min_value)
        self._weak_range = _reflected_hsv_range(c.hue_min_deg, c.hue_max_deg, c.grow_saturation, c.grow_value)
        self._shape: tuple[int, int] | None = None
        self._camera: PinholeCamera | None = None

    # Buffers -----------------------------------------------------------------

    def _buffers_for(self, height: int, width: int) -> None:
        if self._shape == (height, width):
            return
        self._shape = (height, width)
        self._balanced = np.empty((height, width, 3), np.uint8)
        self._hsv = np.empty((height, width, 3), np.uint8)
        self._strong = np.empty((height, width), np.uint8)
        self._weak = np.empty((height, width), np.uint8)
        self._seeds = np.empty((height, width), np.uint8)
        self._scratch = np.empty((height, width), np.uint8)
        self._closed = np.empty((height, width), np.uint8)
        self._gain_matrix = np.zeros((3, 3), np.float32)

    def camera_for(self, width: int, height: int, horizontal_fov: float) -> PinholeCamera:
        cam = self._camera
        if cam is None or (cam.width, cam.height, cam.horizontal_fov) != (width, height, horizontal_fov):
            cam = self._camera = PinholeCamera(width, height, horizontal_fov, self.mount)
        return cam

    # The pipeline --------------------------------------------------------------

    def detect(self, frame: np.ndarray, horizontal_fov: float, *, trace: bool = False) -> DetectionResult:
        """Cones in ``frame`` (H x W x 3 uint8 RGB), best first.

        Raises ``FrameError`` for a frame it cannot read.
        """
        check_frame(frame, horizontal_fov)
        if not frame.flags.c_contiguous:
            frame = np.ascontiguousarray(frame)
        height, width = frame.shape[:2]
        self._buffers_for(height, width)
        camera = self.camera_for(width, height, float(horizontal_fov))
        c = self.config

        image = frame
        gains = self._lighting_gains(image, camera) if c.correct_lighting else (1.0, 1.0, 1.0)
        if max(abs(g - 1.0) for g in gains) > 0.02:
            m = self._gain_matrix
            m[0, 0], m[1, 1], m[2, 2] = gains
            image = cv2.transform(image, m, dst=self._balanced)
        # Read as BGR on purpose: swapping red and blue reflects the hue circle
        # (h -> 240 - h degrees), which moves orange and red from the wrap at
        # 0/180 to the middle (about 220 degrees): one range, no wrap.
        cv2.cvtColor(image, cv2.COLOR_BGR2HSV, dst=self._hsv)
        strong = self._strong
        cv2.inRange(self._hsv, *self._strong_range, dst=strong)
        # sensor noise, amplified in a dark frame, makes grey pixels look
        # saturated one by one: an opening by 2x2 drops them (and keeps any
        # part of a cone two pixels wide) ...
        # (by hand: OpenCV opens with one anchor for both steps, which shifts the
        # mask a pixel down and right with an even kernel - a biased base row)
        cv2.erode(strong, _OPEN_KERNEL, dst=self._scratch, anchor=(0, 0))
        cv2.dilate(self._scratch, _OPEN_KERNEL, dst=self._seeds, anchor=(1, 1))
        # What follows only spreads the seeds a few pixels: it is done in their box and a margin (where
        # the masks' edges are empty, as in the whole frame), the rest of the closed mask left empty.
        closed = self._closed
        closed.fill(0)
        sx, sy, sw, sh = cv2.boundingRect(self._seeds)
        contours: Sequence[np.ndarray] = ()
        if sw:
            margin = c.grow_steps + _BOX_MARGIN
            box = (slice(max(sy - margin, 0), min(sy + sh + margin, height)),
                   slice(max(sx - margin, 0), min(sx + sw + margin, width)))
            grown, scratch = self._seeds[box], self._scratch[box]
            if c.grow_steps:
                # ... then the blobs grow into the faintly orange pixels around
                # them (hysteresis): the thin tip of a far cone, blurred against
                # the sky, is pale orange rather than orange
                weak = cv2.inRange(self._hsv[box], *self._weak_range, dst=self._weak[box])
                for _ in range(c.grow_steps):
                    cv2.dilate(grown, _CLOSE_KERNEL, dst=scratch)
                    cv2.bitwise_and(scratch, weak, dst=grown)
            cv2.morphologyEx(grown, cv2.MORPH_CLOSE, _CLOSE_KERNEL, dst=closed[box])
            contours, _ = cv2.findContours(closed[box], cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                           offset=(box[1].start, box[0].start))

        candidates: list[CandidateTrace] | None = [] if trace else None
        detections: list[Detection] = []
        self._misplaced = 0
        pieces = [(cv2.boundingRect(contour), contour) for contour in contours]
        pieces = [(box, contour) for box, contour in pieces if box[2] * box[3] >= _MIN_PIECE_AREA]
        blobs = [(box, contour, (contour,)) for box, contour in pieces
                 if box[3] >= c.min_height and box[2] * box[3] >= c.min_area]
        # a collared cone's pieces are among the largest (bounds the pairing work on cluttered frames)
        pieces.sort(key=lambda item: -item[0][2] * item[0][3])
        blobs += _stacked(pieces[: 2 * c.max_candidates])
        blobs.sort(key=lambda item: -item[0][2] * item[0][3])
        for box, contour, parts in blobs[: c.max_candidates]:
            found = self._examine(contour, box, camera, candidates, parts)
            if found is not None:
                detections.append(found)
        detections.sort(key=lambda d: -d.confidence)
        result_trace = None
        if trace:
            result_trace = DetectionTrace(gains, self._closed.copy(), candidates or [])
        return DetectionResult(tuple(detections), misplaced=self._misplaced, trace=result_trace)

    def _lighting_gains(self, frame: np.ndarray, camera: PinholeCamera) -> tuple[float, float, float]:
        """Per-channel gains that bring the ground's median colour to a neutral grey.

        Measured on the ground (below the horizon) when enough of it is in
        view: a blue sky would otherwise tint the ground orange.
        """
        c = self.config
        step = max(1, min(frame.shape[0], frame.shape[1]) // 30)
        first_ground_row = int(math.ceil(camera.horizon_row())) + 2
        if first_ground_row < 0.75 * frame.shape[0]:
            frame = frame[max(0, first_ground_row):]
        medians = [max(m, 1.0) for m in _channel_medians(frame[::step, ::step].reshape(-1, 3)).tolist()]
        # medians of bytes are whole or half numbers: their sum is exact, whatever the order
        grey = (medians[0] + medians[1] + medians[2]) / 3
        exposure = min(c.max_exposure_gain, max(1.0 / c.max_exposure_gain, c.target_grey / grey))
        limit = c.max_white_balance_gain
        r, g, b = (min(limit, max(1.0 / limit, grey / m)) * exposure for m in medians)
        return r, g, b

    def _examine(self, contour: np.ndarray, box: tuple[int, int, int, int], camera: PinholeCamera,
                 candidates: list[CandidateTrace] | None, parts: tuple[np.ndarray, ...]) -> Detection | None:
        """Score one blob; ``parts`` are the pieces it is made of (two for a cone cut by a white collar)."""
        c = self.config
        x, y, w, h = box
        roi = np.zeros((h, w), np.uint8)
        cv2.drawContours(roi, list(parts), -1, 255, thickness=cv2.FILLED, offset=(-x, -y))
        outline = int(np.count_nonzero(roi))  # what should be orange: the pieces, holes filled
        if len(parts) > 1:
            cv2.drawContours(roi, [contour], -1, 255, thickness=cv2.FILLED, offset=(-x, -y))
        area = int(np.count_nonzero(cv2.bitwise_and(roi, self._closed[y:y + h, x:x + w])))
        if area < c.min_area:
            return None
        roi = roi.astype(bool)
        first = roi.argmax(axis=1)
        last = w - 1 - roi[:, ::-1].argmax(axis=1)
        extent = (last - first + 1).astype(np.float64)

        truncated_top = y <= 0
        truncated_bottom = y + h >= camera.height
        quarter = max(1, h // 4)
        # (sums over counts: the means of whole numbers, exactly, without numpy's per-call overhead)
        top_width = float(extent[:quarter].sum()) / quarter
        bottom_width = float(extent[-quarter:].sum()) / quarter
        # the body (above the base) sets the axis and the shape tests
        body = _body_rows(extent)
        mids = x + 0.5 * (first[:body] + last[:body] + 1.0)
        axis_x = float(mids.sum()) / body
        axis_y = y + (body - 1) / 2 + 0.5  # the mean row of the body
        body_width = float(extent[:body].max())
        top_ratio = extent[0] / body_width if truncated_top else _CONE_TOP_RATIO
        template = _template_overlap(first[:body] + x, last[:body] + x + 1.0, axis_x, body_width, top_ratio)

        # down the body the width grows (a pole on an orange patch is narrow, then wide)
        growth = _median(extent[(3 * body) // 4:body]) / max(1.0, _median(extent[:max(1, body // 4)]))
        features = {
            "aspect": h / w,
            "growth": growth,
            "template": template,
            "solidity": area / float(outline),
            "taper": top_width / bottom_width,
        }
        scores = {
            "size": ramp(h, c.min_height, c.confident_height),
            "aspect": ramp(features["aspect"], 0.6, 0.9) * ramp(features["aspect"], 3.0, 2.2),
            "template": ramp(template, 0.62, 0.78),
            "solidity": ramp(features["solidity"], 0.75, 0.9),
            "taper": ramp(features["taper"], 0.85, 0.6),
            "growth": ramp(growth, 1.1, 1.3),
        }

        truncated = truncated_top or truncated_bottom or x <= 0 or x + w >= camera.width
        estimates = self._distance_estimates(camera, axis_x, float(y), float(y + h), truncated_top, truncated_bottom)
        verdict = "cone"
        detection = None
        if not estimates:
            scores["ground"] = 0.0
            verdict = "no distance: the blob's base is not on the ground"
        else:
            weights = [1.0 / (e.sigma * e.sigma) for e in estimates]
            distance = sum(wt * e.distance for wt, e in zip(weights, estimates)) / sum(weights)
            sigma = 1.0 / math.sqrt(sum(weights))
            disagreement = max(
                (abs(a.distance - b.distance) / math.hypot(a.sigma, b.sigma)
                 for i, a in enumerate(estimates) for b in estimates[i + 1:]),
                default=0.0,
            )
            features["distance"] = distance
            features["disagreement"] = disagreement
            scores["ground"] = ramp(disagreement, 4.0, 2.5)
            confidence = math.prod(scores.values())
            if distance > c.max_distance:
                verdict = f"too far ({distance:.1f} m)"
            elif confidence < c.min_confidence:
                verdict = "low confidence"
            else:
                bearing = camera.azimuth(axis_x, axis_y)
                detection = Detection(bearing, distance, sigma, confidence, box, truncated)
        confidence = math.prod(scores.values())
        if detection is None and scores["ground"] < 0.2 and \
                math.prod(v for k, v in scores.items() if k != "ground") >= 0.8:
            self._misplaced += 1
        if candidates is not None:
            candidates.append(CandidateTrace(box, area, features, scores, confidence, verdict))
        return detection

    def _distance_estimates(self, camera: PinholeCamera, axis_x: float, top: float, bottom: float,
                            truncated_top: bool, truncated_bottom: bool) -> list[_Estimate]:
        """Distance estimates from the top row, the bottom row, or both.

        Empty when the blob's bottom is in the frame but not on the ground.
        """
        c = self.config
        cone_h, radius = c.cone.height, c.cone.base_radius
        cam_h = camera.mount.height
        sk = c.edge_sigma_px / camera.focal  # slope error of one edge
        sp = c.pitch_sigma
        k_top = camera.slope(axis_x, top)
        k_bottom = camera.slope(axis_x, bottom)
        estimates: list[_Estimate] = []
        if not truncated_bottom and k_bottom > -1e-4:
            return estimates  # the blob stands on nothing: a sign on a pole, a vest, a roof
        if not truncated_bottom:
            # the base's near point is on the ground, under the camera's height
            d = radius - cam_h / k_bottom
            estimates.append(_Estimate(d, cam_h / (k_bottom * k_bottom) * math.hypot(sk, sp)))
            if not truncated_top and k_top - k_bottom > 1e-4:
                # tip at (d, H - h) and base at (d - R, -h): the camera's height cancels
                span = k_top - k_bottom
                d = (cone_h - radius * k_bottom) / span
                sigma = math.hypot(sk / span * math.hypot(d, d - radius), radius / span * sp)
                estimates.append(_Estimate(d, sigma))
        rise = cone_h - cam_h
        if not truncated_top and abs(k_top) > 1e-4 and rise * k_top > 0 and abs(rise) >= 0.05:
            d = rise / k_top
            estimates.append(_Estimate(d, abs(rise) / (k_top * k_top) * math.hypot(sk, sp)))
        estimates = [e for e in estimates if e.distance > 0.0 and math.isfinite(e.distance)]
        if estimates or not (truncated_top or truncated_bottom):
            return estimates
        # The cone overflows the frame: it is closer than where the frame's
        # edges would cut a cone standing there. Report that bound.
        bounds = []
        k_frame_bottom = camera.slope(axis_x, float(camera.height))
        if truncated_bottom and k_frame_bottom < -1e-4:
            bounds.append(radius - cam_h / k_frame_bottom)
        k_frame_top = camera.slope(axis_x, 0.0)
        if truncated_top and rise * k_frame_top > 0 and abs(k_frame_top) > 1e-4:
            bounds.append(rise / k_frame_top)
        if bounds:
            bound = min(bounds)
            estimates.append(_Estimate(bound, 0.5 * max(bound - radius, 0.05)))
        return estimates


def _reflected_hsv_range(hue_min_deg: float, hue_max_deg: float, saturation: int, value: int):
    """``inRange`` bounds for a hue band, in the red/blue-swapped HSV image (hue -> 240 - hue)."""
    lo, hi = (240.0 - hue_max_deg) / 2.0, (240.0 - hue_min_deg) / 2.0  # OpenCV's hue is degrees / 2
    return (math.ceil(lo), int(saturation), int(value)), (math.floor(hi), 255, 255)


#: pieces smaller than this (pixels of box) are noise, even as the tip of a collared cone
_MIN_PIECE_AREA = 6


def _stacked(pieces: list[tuple[tuple[int, int, int, int], np.ndarray]]):
    """Blobs made of two pieces one above the other: a cone cut by a white reflective collar.

    The upper piece (the tip) narrows upward and is centred over the lower
    one (the body and base), which is at least as wide where they face each
    other and widens down too; between them a gap (the collar) of at least
    a row and no taller than the pieces. Each pair becomes one blob (the convex hull of both);
    the shape and ground tests then judge it like any other.
    """
    stacked = []
    widths = {}
    for (ub, upper) in pieces:
        ux, uy, uw, uh = ub
        if uh < 2:
            continue
        top, bottom = _piece_widths(widths, ub, upper)
        if top > 0.75 * bottom:  # not a tip: a pole, a bar, a ball's upper half (or too few pixels to tell)
            continue
        centre = ux + 0.5 * uw
        for (lb, lower) in pieces:
            lx, ly, lw, lh = lb
            gap = ly - (uy + uh)
            if lb is ub or not (1 <= gap <= max(2, uh, 0.6 * lh)) or uw >= lw or not (lx < centre < lx + lw):
                continue
            lower_top, lower_bottom = _piece_widths(widths, lb, lower)
            if lower_top + 1.0 < bottom or lower_top > 0.85 * lower_bottom:
                continue  # narrower below the gap than above it, or not widening down: not one cone
            hull = cv2.convexHull(np.vstack([upper, lower]))
            stacked.append((cv2.boundingRect(hull), hull, (upper, lower)))
    return stacked


def _piece_widths(cache: dict, box: tuple[int, int, int, int], contour: np.ndarray) -> tuple[float, float]:
    """Mean width (pixels) of a piece's top third and of its bottom third."""
    key = id(contour)
    if key not in cache:
        x, y, w, h = box
        roi = np.zeros((h, w), np.uint8)
        cv2.drawContours(roi, [contour], -1, 1, thickness=cv2.FILLED, offset=(-x, -y))
        rows = roi.sum(axis=1)
        third = max(1, h // 3)
        cache[key] = (float(rows[:third].sum()) / third, float(rows[-third:].sum()) / third)
    return cache[key]


def _median(values: np.ndarray) -> float:
    """``np.median`` of a small 1-D array, without its per-call overhead (the same float: the middle
    value, or the mean of the two middle ones)."""
    n = values.shape[0]
    s = np.sort(values)
    return float(s[n // 2]) if n % 2 else (float(s[n // 2 - 1]) + float(s[n // 2])) / 2


def _channel_medians(pixels: np.ndarray) -> np.ndarray:
    """``np.median(pixels, axis=0)`` of N x 3 uint8 pixels (float64), by one partition."""
    n = pixels.shape[0]
    k = n // 2
    if n % 2:
        return np.partition(pixels, k, axis=0)[k].astype(np.float64)
    part = np.partition(pixels, (k - 1, k), axis=0)
    return (part[k - 1].astype(np.float64) + part[k]) / 2


def _body_rows(extent: np.ndarray) -> int:
    """How many rows from the top belong to the cone's body, above its base.

    A cone's base is a wider square slab: the width profile grows linearly
    down the body, then jumps. The line is fitted on the upper 60% of the
    rows and the body ends at the first row well above it (the whole blob if
    none is).
    """
    h = extent.shape[0]
    fit = max(2, int(0.6 * h))
    if h < 5:
        return h
    # The least-squares line, as np.mean and np.var compute it: the rows' mean, (fit - 1) / 2, and their
    # variance, (fit^2 - 1) / 12, are exact in floating point, so they are written out.
    row_mean = (fit - 1) / 2
    y = extent[:fit]
    y_mean = float(y.sum()) / fit
    covariance = float(np.add.reduce((np.arange(fit, dtype=np.float64) - row_mean) * (y - y_mean))) / fit
    slope = covariance / (fit * (fit * fit - 1) / 12 / fit)
    intercept = y_mean - slope * row_mean
    below = np.arange(fit, h, dtype=np.float64)
    jumps = np.flatnonzero(extent[fit:] > 1.15 * (intercept + slope * below) + 1.5)
    return fit + int(jumps[0]) if jumps.size else h


#: a cone's silhouette narrows to about this fraction of its base width at the top
_CONE_TOP_RATIO = 0.12


def _template_overlap(left: np.ndarray, right: np.ndarray, axis: float, base_width: float, top_ratio: float) -> float:
    """Intersection over union of a blob with the ideal cone in its box, row by row.

    The ideal is a trapezoid on the blob's axis, ``top_ratio * base_width``
    wide at the top row and ``base_width`` at the bottom. A cone scores about
    0.9; a disc, a box or a pole about 0.6; an upside-down cone about 0.3.
    """
    h = left.shape[0]
    half = 0.5 * base_width * (top_ratio + (1.0 - top_ratio) * (np.arange(h) + 0.5) / h)
    # on pixel boundaries, as the blob's own edges are: a small cone must not
    # lose to quantisation what a disc loses to its shape
    t_left, t_right = np.round(axis - half), np.round(axis + half)
    overlap = np.clip(np.minimum(right, t_right) - np.maximum(left, t_left), 0.0, None)
    union = (right - left) + (t_right - t_left) - overlap
    return float(overlap.sum() / union.sum())


def check_frame(frame: object, horizontal_fov: float) -> None:
    """Raise ``FrameError`` unless ``frame`` is an H x W x 3 uint8 array with a sane field of view."""
    if not isinstance(frame, np.ndarray):
        raise FrameError(f"camera frame is a {type(frame).__name__}, expected a numpy array")
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise FrameError(f"camera frame has shape {frame.shape}, expected height x width x 3 (RGB)")
    if frame.dtype != np.uint8:
        raise FrameError(f"camera frame has dtype {frame.dtype}, expected uint8 RGB")
    h, w = frame.shape[:2]
    if not (_MIN_FRAME <= h <= _MAX_FRAME and _MIN_FRAME <= w <= _MAX_FRAME):
        raise FrameError(f"camera frame is {w}x{h} pixels, expected {_MIN_FRAME}..{_MAX_FRAME} each way")
    if not (isinstance(horizontal_fov, (int, float)) and math.isfinite(horizontal_fov)
            and 0.0 < horizontal_fov < math.radians(170.0)):
        raise FrameError(f"camera horizontal field of view is {horizontal_fov!r} rad, expected 0..170 degrees")
