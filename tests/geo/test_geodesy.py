"""Geodesy: checked against pymap3d (an independent implementation) and known distances."""

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomagellan.geo.geodesy import GeodesyError, LocalFrame, geodesic_distance


@settings(max_examples=200, deadline=None)
@given(lat0=st.floats(-80, 80), lon0=st.floats(-179, 179), de=st.floats(-3000, 3000), dn=st.floats(-3000, 3000))
def test_round_trip_is_exact_to_the_millimetre_over_kilometres(lat0, lon0, de, dn):
    frame = LocalFrame(lat0, lon0)
    lat, lon = frame.to_lat_lon(de, dn)
    e, n = frame.to_xy(lat, lon)
    assert abs(e - de) < 1e-3 and abs(n - dn) < 1e-3


def test_enu_matches_pymap3d_to_a_micrometre():
    rng = np.random.default_rng(4)
    frame = LocalFrame(-15.7654, -47.8726, 1100.0)
    lat = -15.7654 + rng.uniform(-0.02, 0.02, 500)
    lon = -47.8726 + rng.uniform(-0.02, 0.02, 500)
    alt = rng.uniform(1000, 1200, 500)
    e, n, u = frame.to_enu(lat, lon, alt)
    e2, n2, u2 = pymap3d.geodetic2enu(lat, lon, alt, -15.7654, -47.8726, 1100.0)
    assert np.abs(e - e2).max() < 1e-6 and np.abs(n - n2).max() < 1e-6 and np.abs(u - u2).max() < 1e-6


def test_one_point_at_a_time_matches_pymap3d_both_ways():
    # a single fix takes the plain-float path, not the arrays': check it on its own
    rng = np.random.default_rng(5)
    frame = LocalFrame(37.6594, -121.8866, 150.0)
    for _ in range(200):
        lat, lon, alt = 37.6594 + rng.uniform(-0.03, 0.03), -121.8866 + rng.uniform(-0.03, 0.03), rng.uniform(100, 200)
        e, n, u = frame.to_enu(lat, lon, alt)
        assert all(isinstance(v, float) for v in (e, n, u))
        e2, n2, u2 = pymap3d.geodetic2enu(lat, lon, alt, 37.6594, -121.8866, 150.0)
        assert abs(e - e2) < 1e-6 and abs(n - n2) < 1e-6 and abs(u - u2) < 1e-6
        lat3, lon3, alt3 = frame.to_geodetic(float(e2), float(n2), float(u2))
        lat4, lon4, alt4 = pymap3d.enu2geodetic(e2, n2, u2, 37.6594, -121.8866, 150.0)
        assert abs(lat3 - lat4) * 111e3 < 1e-6 and abs(lon3 - lon4) * 88e3 < 1e-6 and abs(alt3 - alt4) < 1e-6


def test_known_distances():
    # One degree of latitude at the equator: 110 574.389 m on WGS84.
    assert geodesic_distance(0.0, 0.0, 1.0, 0.0) == pytest.approx(110574.389, abs=0.01)
    # One degree of longitude at the equator: a * pi / 180.
    assert geodesic_distance(0.0, 0.0, 0.0, 1.0) == pytest.approx(6378137.0 * math.pi / 180, abs=0.01)
    # A 300 m course: the plane distance agrees with the ellipsoid to a centimetre.
    frame = LocalFrame(37.6592, -121.8901)
    lat, lon = frame.to_lat_lon(240.0, 180.0)
    assert geodesic_distance(37.6592, -121.8901, lat, lon) == pytest.approx(300.0, abs=0.01)


def test_the_single_precision_error_of_the_original_is_gone():
    frame = LocalFrame(37.659290, -121.890104)
    lat, lon = frame.to_lat_lon(288.0, 50.0)
    e32, n32 = frame.to_xy(float(np.float32(lat)), float(np.float32(lon)))
    e64, n64 = frame.to_xy(lat, lon)
    assert math.hypot(e64 - 288.0, n64 - 50.0) < 1e-6
    assert math.hypot(e32 - 288.0, n32 - 50.0) > 0.05  # float32 lat/lon alone loses decimetres


@pytest.mark.parametrize("lat, lon", [(91.0, 0.0), (0.0, 181.0), (float("nan"), 0.0), ("x", 0.0)])
def test_bad_origins_are_refused_with_a_clear_message(lat, lon):
    with pytest.raises(GeodesyError, match="local frame origin"):
        LocalFrame(lat, lon)


def test_frames_at_one_origin_share_its_constants_and_convert_exactly_as_a_fresh_computation():
    # a behaviour condition builds a frame at the origin on every tick: the tangent plane is remembered
    from robomagellan.geo import geodesy

    a, b = LocalFrame(37.6594, -121.8866, 150.0), LocalFrame(37.6594, -121.8866, 150.0)
    assert a._rot is b._rot and a._origin_ecef is b._origin_ecef
    assert not a._rot.flags.writeable and not a._origin_ecef.flags.writeable
    rot, origin, rows, xyz = geodesy._tangent_plane.__wrapped__(37.6594, -121.8866, 150.0)
    assert np.array_equal(a._rot, rot) and np.array_equal(a._origin_ecef, origin)
    assert rows == tuple(map(tuple, rot.tolist())) and xyz == tuple(origin.tolist())
    # the one-point conversions (floats) and the array ones (numpy) agree
    e, n, u = a.to_enu(37.6601, -121.8850, 151.0)
    ea, na, ua = a.to_enu(np.array([37.6601]), np.array([-121.8850]), np.array([151.0]))
    assert abs(e - ea[0]) < 1e-6 and abs(n - na[0]) < 1e-6 and abs(u - ua[0]) < 1e-6
    assert LocalFrame(37.6594, -121.8866, 0.0)._origin_ecef is not a._origin_ecef  # another origin, its own plane
