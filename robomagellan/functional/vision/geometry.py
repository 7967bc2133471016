"""Where a cone-shaped box stands, from the camera's mount and intrinsics: its distance and the ground test.

From the box's rows and the pinhole camera (:class:`.camera.PinholeCamera`):

- the **base row**, where the cone meets the ground, gives its distance
  (needs the camera's height and pitch, not the cone's size);
- the **top row** at that distance gives the height the cone must have -
  the **ground test**: a real traffic cone is 0.3 to 0.9 m tall (12 to 36
  inches), so an orange triangle on a pole, a cone painted on a sign, a big
  cone-shaped patch far away or a toy near, are the wrong size for where
  they stand (within the errors of the box's edges and of the pitch, as the
  robot rocks);
- when that height is the target's own (the profile's cone), two more
  estimates join the base row's, weighed by their variances: the box's
  height against the cone's, and the tip row; when the base is out of the
  frame the tip row alone gives the distance, and a cone too close to fit
  the frame gets the bound the frame's edges give.

Without a camera model (frames of unknown geometry) none of this is known,
and the detector says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .camera import PinholeCamera


@dataclass(frozen=True, slots=True)
class ConeModel:
    """The target's size - an 18-inch (0.457 m) RoboMagellan traffic cone - and the cones the ground test
    accepts (any traffic cone: the target need not be the only cone the robot sees)."""

    height: float = 0.457
    #: horizontal distance from the cone's axis to the nearest point of its
    #: silhouette on the ground (half the base's width)
    base_radius: float = 0.14
    #: the heights a traffic cone may have (m): 12 to 36 inches
    tallest: float = 0.95
    shortest: float = 0.28

    def __post_init__(self) -> None:
        if not (self.height > 0.0 and self.base_radius >= 0.0 and 0.0 < self.shortest <= self.tallest):
            raise ValueError(f"a cone needs height > 0, base radius >= 0 and 0 < shortest <= tallest, got "
                             f"{self}")

    @property
    def heights(self) -> tuple[float, float]:
        """The accepted heights: the traffic cones', and the target's own whatever it is."""
        return min(self.shortest, self.height), max(self.tallest, self.height)


@dataclass(frozen=True)
class GroundTest:
    """The errors a box's rows are weighed by, and how far outside the accepted heights it may be."""

    #: 1-sigma error of a box edge (pixels: a real photo's edges are soft) and of the camera's pitch
    #: (radians: the robot rocks on rough ground)
    edge_sigma_px: float = 1.5
    pitch_sigma: float = math.radians(2.0)
    #: how far (in sigmas) outside the accepted heights a box still passes fully, and from where it fails
    pass_below: float = 2.5
    fail_above: float = 4.0


@dataclass(frozen=True, slots=True)
class Estimate:
    distance: float
    sigma: float


@dataclass(frozen=True, slots=True)
class Placement:
    """Where a box stands: its distance (m, along the ground from the camera to the cone's axis), its
    1-sigma, how well the estimates agree (0 = not at all, 1 = fully) and how far apart they were."""

    distance: float
    sigma: float
    ground_score: float
    disagreement: float


def ramp(x: float, zero_at: float, one_at: float) -> float:
    """0 at ``zero_at``, 1 at ``one_at``, linear between (either direction), clamped."""
    t = (x - zero_at) / (one_at - zero_at)
    return 0.0 if t <= 0.0 else 1.0 if t >= 1.0 else t


def place(camera: PinholeCamera, cone: ConeModel, test: GroundTest, axis_x: float, top: float, bottom: float,
          truncated_top: bool, truncated_bottom: bool) -> Placement | None:
    """The box's placement, or None when it stands on nothing (its base above the horizon)."""
    ground_score, disagreement = 1.0, 0.0
    if not truncated_bottom:
        base = base_estimate(camera, cone, test, axis_x, bottom)
        if base is None:
            return None
        implied, implied_sigma = implied_height(camera, test, axis_x, top, base)
        shortest, tallest = cone.heights
        # cut off at the top of the frame, the box shows a lower bound of the height only
        outside = max(0.0 if truncated_top else shortest - implied, implied - tallest, 0.0)
        disagreement = outside / implied_sigma
        ground_score = ramp(disagreement, test.fail_above, test.pass_below)
        if not truncated_top and abs(implied - cone.height) > test.pass_below * implied_sigma:
            # another cone than the target: the base row alone knows where it stands
            return Placement(base.distance, base.sigma, ground_score, disagreement)
    estimates = distance_estimates(camera, cone, test, axis_x, top, bottom, truncated_top, truncated_bottom)
    if not estimates:
        return None
    weights = [1.0 / (e.sigma * e.sigma) for e in estimates]
    distance = sum(w * e.distance for w, e in zip(weights, estimates)) / sum(weights)
    sigma = 1.0 / math.sqrt(sum(weights))
    return Placement(distance, sigma, ground_score, disagreement)


def base_estimate(camera: PinholeCamera, cone: ConeModel, test: GroundTest, axis_x: float,
                  bottom: float) -> Estimate | None:
    """The distance from the base row (None: the row is at or above the horizon)."""
    k_bottom = camera.slope(axis_x, bottom)
    if k_bottom > -1e-4:
        return None
    cam_h = camera.mount.height
    sk = test.edge_sigma_px / camera.focal
    return Estimate(cone.base_radius - cam_h / k_bottom, cam_h / (k_bottom * k_bottom) * math.hypot(sk, test.pitch_sigma))


def implied_height(camera: PinholeCamera, test: GroundTest, axis_x: float, top: float,
                   base: Estimate) -> tuple[float, float]:
    """The height (m) and its 1-sigma a cone standing where ``base`` says must have for its top at ``top``."""
    k_top = camera.slope(axis_x, top)
    sk = test.edge_sigma_px / camera.focal
    height = camera.mount.height + k_top * base.distance
    sigma = math.hypot(abs(k_top) * base.sigma, base.distance * math.hypot(sk, test.pitch_sigma))
    return height, max(sigma, 1e-3)


def distance_estimates(camera: PinholeCamera, cone: ConeModel, test: GroundTest, axis_x: float, top: float,
                       bottom: float, truncated_top: bool, truncated_bottom: bool) -> list[Estimate]:
    """Distance estimates from the top row, the bottom row, or both.

    Empty when the box's bottom is in the frame but not on the ground.
    """
    cone_h, radius = cone.height, cone.base_radius
    cam_h = camera.mount.height
    sk = test.edge_sigma_px / camera.focal  # slope error of one edge
    sp = test.pitch_sigma
    k_top = camera.slope(axis_x, top)
    k_bottom = camera.slope(axis_x, bottom)
    estimates: list[Estimate] = []
    if not truncated_bottom and k_bottom > -1e-4:
        return estimates  # the box stands on nothing: a sign on a pole, a vest, a roof
    if not truncated_bottom:
        # the base's near point is on the ground, under the camera's height
        d = radius - cam_h / k_bottom
        estimates.append(Estimate(d, cam_h / (k_bottom * k_bottom) * math.hypot(sk, sp)))
        if not truncated_top and k_top - k_bottom > 1e-4:
            # tip at (d, H - h) and base at (d - R, -h): the camera's height cancels
            span = k_top - k_bottom
            d = (cone_h - radius * k_bottom) / span
            sigma = math.hypot(sk / span * math.hypot(d, d - radius), radius / span * sp)
            estimates.append(Estimate(d, sigma))
    rise = cone_h - cam_h
    if not truncated_top and abs(k_top) > 1e-4 and rise * k_top > 0 and abs(rise) >= 0.05:
        d = rise / k_top
        estimates.append(Estimate(d, abs(rise) / (k_top * k_top) * math.hypot(sk, sp)))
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
        estimates.append(Estimate(bound, 0.5 * max(bound - radius, 0.05)))
    return estimates
