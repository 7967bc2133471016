"""WGS84 latitude/longitude <-> a local east-north-up frame, in double precision.

One geodesy for the whole project: the planner, the localization and the
simulator all convert through :class:`LocalFrame`, so they agree to the
millimetre. (The original robot hand-wrote ECEF->NED in single precision and
lost about half a metre.) The conversion is exact 3-D geometry: geodetic ->
ECEF -> rotation into the tangent plane at the origin; the inverse uses
Bowring's iteration, converged to well under a millimetre.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
_EP2 = WGS84_E2 / (1.0 - WGS84_E2)


def geodetic_to_ecef(lat_deg, lon_deg, alt=0.0):
    """Geodetic degrees and metres (scalars or arrays) -> ECEF metres."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    alt = np.asarray(alt, dtype=float)
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    x = (n + alt) * cl * np.cos(lon)
    y = (n + alt) * cl * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + alt) * sl
    return x, y, z


def _bowring_latitude(z, p, atan2, sin, cos):
    """Geodetic latitude (rad) from ECEF ``z`` and the distance ``p`` from the axis: Bowring's initial
    parametric latitude, then a few Newton-like refinements. ``atan2, sin, cos`` are numpy's for arrays,
    ``math``'s for one point."""
    beta = atan2(z * WGS84_A, p * WGS84_B)
    lat = atan2(z + _EP2 * WGS84_B * sin(beta) ** 3, p - WGS84_E2 * WGS84_A * cos(beta) ** 3)
    for _ in range(3):
        beta = atan2((1.0 - WGS84_F) * sin(lat), cos(lat))
        lat = atan2(z + _EP2 * WGS84_B * sin(beta) ** 3, p - WGS84_E2 * WGS84_A * cos(beta) ** 3)
    return lat


def ecef_to_geodetic(x, y, z):
    """ECEF metres -> geodetic degrees and metres (Bowring, iterated)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = _bowring_latitude(z, p, np.arctan2, np.sin, np.cos)
    sl = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    cos_lat = np.cos(lat)
    # Altitude, robust near the poles.
    alt = np.where(
        np.abs(cos_lat) > 1e-9,
        p / np.where(np.abs(cos_lat) > 1e-9, cos_lat, 1.0) - n,
        np.abs(z) - WGS84_B,
    )
    return np.degrees(lat), np.degrees(lon), alt


class GeodesyError(ValueError):
    """A latitude or longitude out of range (or not a number)."""


def check_lat_lon(lat: float, lon: float, where: str = "") -> None:
    """Raise :class:`GeodesyError` unless ``lat``, ``lon`` are valid WGS84 degrees."""
    prefix = f"{where}: " if where else ""
    if (not (isinstance(lat, (int, float)) and isinstance(lon, (int, float)))
            or isinstance(lat, bool) or isinstance(lon, bool)):
        raise GeodesyError(f"{prefix}latitude and longitude must be numbers, got {lat!r}, {lon!r}")
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise GeodesyError(f"{prefix}latitude {lat!r} is outside [-90, 90] degrees")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise GeodesyError(f"{prefix}longitude {lon!r} is outside [-180, 180] degrees")


@functools.lru_cache(maxsize=64)
def _tangent_plane(latitude: float, longitude: float, altitude: float) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """The rotation ECEF -> east-north-up at an origin and the origin in ECEF: read-only arrays, then as floats.

    Remembered for the last few origins: behaviour conditions that compare a
    fix with the origin build a frame on every tick, always at the same point.
    """
    lat, lon = math.radians(latitude), math.radians(longitude)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    # Rows: east, north, up unit vectors expressed in ECEF.
    rot = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])
    origin_ecef = np.array(geodetic_to_ecef(latitude, longitude, altitude))
    rot.flags.writeable = False
    origin_ecef.flags.writeable = False
    return rot, origin_ecef, tuple(map(tuple, rot.tolist())), tuple(origin_ecef.tolist())


@dataclass(frozen=True)
class LocalFrame:
    """A local tangent plane: x east, y north, z up, in metres, at an origin."""

    latitude: float
    longitude: float
    altitude: float = 0.0

    def __post_init__(self) -> None:
        check_lat_lon(self.latitude, self.longitude, "local frame origin")
        rot, origin_ecef, rot_rows, origin_xyz = _tangent_plane(self.latitude, self.longitude, self.altitude)
        object.__setattr__(self, "_rot", rot)
        object.__setattr__(self, "_origin_ecef", origin_ecef)
        # the same numbers as floats, for the one-point conversions
        object.__setattr__(self, "_rot_rows", rot_rows)
        object.__setattr__(self, "_origin_xyz", origin_xyz)

    def to_enu(self, lat, lon, alt=0.0):
        """Geodetic (scalars or arrays) -> (east, north, up) metres."""
        if isinstance(lat, (float, int)) and isinstance(lon, (float, int)) and isinstance(alt, (float, int)):
            return self._to_enu_scalar(float(lat), float(lon), float(alt))
        x, y, z = geodetic_to_ecef(lat, lon, alt)
        o = self._origin_ecef  # type: ignore[attr-defined]
        d = np.stack(np.broadcast_arrays(x - o[0], y - o[1], z - o[2]))
        e, n, u = np.tensordot(self._rot, d, axes=1)  # type: ignore[attr-defined]
        if np.ndim(e) == 0:
            return float(e), float(n), float(u)
        return e, n, u

    # One point at a time (a GPS fix, a waypoint check) in plain floats: the same
    # equations as the array versions, without numpy's per-call cost (~100 us -> ~3 us).

    def _to_enu_scalar(self, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
        la, lo = math.radians(lat), math.radians(lon)
        sl, cl = math.sin(la), math.cos(la)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        ox, oy, oz = self._origin_xyz  # type: ignore[attr-defined]
        dx = (n + alt) * cl * math.cos(lo) - ox
        dy = (n + alt) * cl * math.sin(lo) - oy
        dz = (n * (1.0 - WGS84_E2) + alt) * sl - oz
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot_rows  # type: ignore[attr-defined]
        return r00 * dx + r01 * dy + r02 * dz, r10 * dx + r11 * dy + r12 * dz, r20 * dx + r21 * dy + r22 * dz

    def _to_geodetic_scalar(self, east: float, north: float, up: float) -> tuple[float, float, float]:
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot_rows  # type: ignore[attr-defined]
        ox, oy, oz = self._origin_xyz  # type: ignore[attr-defined]
        x = r00 * east + r10 * north + r20 * up + ox
        y = r01 * east + r11 * north + r21 * up + oy
        z = r02 * east + r12 * north + r22 * up + oz
        lon = math.atan2(y, x)
        p = math.hypot(x, y)
        lat = _bowring_latitude(z, p, math.atan2, math.sin, math.cos)
        sl, cos_lat = math.sin(lat), math.cos(lat)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        alt = p / cos_lat - n if abs(cos_lat) > 1e-9 else abs(z) - WGS84_B
        return math.degrees(lat), math.degrees(lon), alt

    def to_xy(self, lat, lon):
        """Geodetic -> (east, north) metres on the local plane."""
        e, n, _ = self.to_enu(lat, lon, self.altitude)
        return e, n

    def to_geodetic(self, east, north, up=0.0):
        """(east, north, up) metres -> (latitude, longitude, altitude)."""
        if isinstance(east, (float, int)) and isinstance(north, (float, int)) and isinstance(up, (float, int)):
            return self._to_geodetic_scalar(float(east), float(north), float(up))
        d = np.stack(np.broadcast_arrays(np.asarray(east, float), np.asarray(north, float), np.asarray(up, float)))
        x, y, z = np.tensordot(self._rot.T, d, axes=1) + self._origin_ecef.reshape(3, *([1] * (d.ndim - 1)))  # type: ignore[attr-defined]
        lat, lon, alt = ecef_to_geodetic(x, y, z)
        if np.ndim(lat) == 0:
            return float(lat), float(lon), float(alt)
        return lat, lon, alt

    def to_lat_lon(self, east, north):
        """(east, north) on the local plane (at the origin's altitude) -> (lat, lon)."""
        lat, lon, _ = self.to_geodetic(east, north, 0.0)
        return lat, lon


def geodesic_distance(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Distance in metres along the WGS84 ellipsoid (Vincenty's inverse formula)."""
    if lat1 == lat2 and lon1 == lon2:
        return 0.0
    a, b, f = WGS84_A, WGS84_B, WGS84_F
    u1 = math.atan((1 - f) * math.tan(math.radians(lat1)))
    u2 = math.atan((1 - f) * math.tan(math.radians(lat2)))
    lam0 = lam = math.radians(lon2 - lon1)
    su1, cu1, su2, cu2 = math.sin(u1), math.cos(u1), math.sin(u2), math.cos(u2)
    for _ in range(200):
        sl, cl = math.sin(lam), math.cos(lam)
        ss = math.hypot(cu2 * sl, cu1 * su2 - su1 * cu2 * cl)
        if ss == 0.0:
            return 0.0
        cs = su1 * su2 + cu1 * cu2 * cl
        sigma = math.atan2(ss, cs)
        sa = cu1 * cu2 * sl / ss
        c2a = 1 - sa * sa
        c2sm = cs - 2 * su1 * su2 / c2a if c2a != 0 else 0.0
        c = f / 16 * c2a * (4 + f * (4 - 3 * c2a))
        prev, lam = lam, lam0 + (1 - c) * f * sa * (sigma + c * ss * (c2sm + c * cs * (-1 + 2 * c2sm * c2sm)))
        if abs(lam - prev) < 1e-13:
            break
    u_sq = c2a * (a * a - b * b) / (b * b)
    k1 = (math.sqrt(1 + u_sq) - 1) / (math.sqrt(1 + u_sq) + 1)
    big_a = (1 + k1 * k1 / 4) / (1 - k1)
    big_b = k1 * (1 - 3 / 8 * k1 * k1)
    ds = big_b * ss * (c2sm + big_b / 4 * (cs * (-1 + 2 * c2sm * c2sm)
                                           - big_b / 6 * c2sm * (-3 + 4 * ss * ss) * (-3 + 4 * c2sm * c2sm)))
    return b * big_a * (sigma - ds)
