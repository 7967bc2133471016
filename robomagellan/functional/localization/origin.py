"""The local frame's origin: the robot's GPS position averaged over a few fixes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...geo.geodesy import LocalFrame


@dataclass(frozen=True, slots=True)
class OriginFix:
    """A fix collected for the origin, with where the filter thought it was then."""

    latitude: float
    longitude: float
    altitude: float
    #: the filter's position (its current frame) at the fix's stamp
    filter_east: float
    filter_north: float
    variance: float


@dataclass(frozen=True, slots=True)
class Origin:
    """An averaged origin and how to carry the filter's frame onto it."""

    frame: LocalFrame
    #: add to the filter's position to express it in ``frame``
    shift: tuple[float, float]
    #: the fixes' mean variance (m^2 per axis)
    variance: float
    fixes: int


@dataclass
class OriginAverager:
    """Collects ``count`` fixes, then gives the robust mean as the origin.

    Fixes farther than ``reject_radius`` metres from the median are left out
    of the mean (a multipath jump during setup does not move the origin).
    """

    count: int
    reject_radius: float = 5.0
    fixes: list[OriginFix] = field(default_factory=list)

    @property
    def done(self) -> bool:
        return len(self.fixes) >= self.count

    def add(self, fix: OriginFix) -> Origin | None:
        """Add a fix; returns the origin once ``count`` fixes are in."""
        self.fixes.append(fix)
        return self.origin() if self.done else None

    def origin(self) -> Origin:
        lat = np.array([f.latitude for f in self.fixes])
        lon = np.array([f.longitude for f in self.fixes])
        median = LocalFrame(float(np.median(lat)), float(np.median(lon)))
        e, n = median.to_xy(lat, lon)
        keep = np.hypot(e, n) <= self.reject_radius
        if not np.any(keep):
            keep[:] = True
        kept = [f for f, k in zip(self.fixes, keep) if k]
        alt = float(np.mean([f.altitude for f in kept]))
        lat0, lon0 = median.to_lat_lon(float(np.mean(np.asarray(e)[keep])), float(np.mean(np.asarray(n)[keep])))
        frame = LocalFrame(float(lat0), float(lon0), alt)
        # The robot sat (on average) at the origin while the fixes came in:
        # translate the filter so its mean position then maps to the fixes' mean.
        fe, fn = frame.to_xy(np.array([f.latitude for f in kept]), np.array([f.longitude for f in kept]))
        shift = (float(np.mean(fe)) - float(np.mean([f.filter_east for f in kept])),
                 float(np.mean(fn)) - float(np.mean([f.filter_north for f in kept])))
        variance = float(np.mean([f.variance for f in kept]))
        return Origin(frame=frame, shift=shift, variance=variance, fixes=len(kept))
