"""Geodesy: WGS-84 <-> local ENU round trips, known distances, heading <-> course angle."""
from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from scipy.integrate import quad

from mavlink_mission.geodesy import (
    enu_to_geodetic,
    EnuOrigin,
    geodetic_to_enu,
    heading_deg_to_psi,
    psi_to_heading_deg,
    wrap_angle,
)

ORIGINS = [EnuOrigin(-35.363262, 149.165237, 584.0), EnuOrigin(47.3977507, 8.5456075, 488.9), EnuOrigin(0.0, 0.0, 0.0),
           EnuOrigin(69.5, -140.2, 10.0)]

# WGS-84 defining constants, typed in here so the check below is independent of pymap3d.
A = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)


def meridian_arc_m(lat1_deg: float, lat2_deg: float) -> float:
    """Length of the WGS-84 meridian between two latitudes, by integrating the meridian radius of curvature."""
    def m(phi: float) -> float:
        return A * (1.0 - E2) / (1.0 - E2 * np.sin(phi) ** 2) ** 1.5
    value, _ = quad(m, np.radians(lat1_deg), np.radians(lat2_deg), epsabs=1e-9)
    return value


@pytest.mark.parametrize("origin", ORIGINS)
def test_round_trip_within_a_millimetre_over_10_km(origin: EnuOrigin) -> None:
    rng = np.random.default_rng(1)
    east = rng.uniform(-10_000, 10_000, 500)
    north = rng.uniform(-10_000, 10_000, 500)
    up = rng.uniform(-100, 500, 500)
    lat, lon, alt = enu_to_geodetic(east, north, up, origin)
    e2, n2, u2 = geodetic_to_enu(lat, lon, alt, origin)
    err = np.sqrt((e2 - east) ** 2 + (n2 - north) ** 2 + (u2 - up) ** 2)
    assert err.max() < 1e-3
    assert lat.shape == east.shape


@pytest.mark.parametrize("lat0", [0.0, 35.0, 47.4, 70.0])
def test_one_arc_minute_north_matches_the_meridian_arc(lat0: float) -> None:
    origin = EnuOrigin(lat0, 8.5, 0.0)
    east, north, up = geodetic_to_enu(lat0 + 1.0 / 60.0, 8.5, 0.0, origin)
    arc = meridian_arc_m(lat0, lat0 + 1.0 / 60.0)
    # The tangent-plane north of a 1.85 km arc is shorter than the arc by ~s^3/(8 R^2) ~ 2e-5 m.
    assert north == pytest.approx(arc, abs=1e-3)
    assert 1842.0 < north < 1862.0  # one nautical mile is 1852 m
    assert abs(east) < 1e-6
    assert up < 0  # the earth curves away from the tangent plane: not a flat-earth formula


def test_agrees_with_an_explicit_ecef_rotation() -> None:
    origin = EnuOrigin(-35.363262, 149.165237, 584.0)
    lat = np.array([-35.359918, -35.369122, -35.40])
    lon = np.array([149.164862, 149.155595, 149.10])
    alt = np.array([684.0, 684.0, 600.0])
    x, y, z = pymap3d.geodetic2ecef(lat, lon, alt)
    x0, y0, z0 = pymap3d.geodetic2ecef(origin.lat_deg, origin.lon_deg, origin.alt_m)
    phi, lam = np.radians(origin.lat_deg), np.radians(origin.lon_deg)
    rot = np.array([
        [-np.sin(lam), np.cos(lam), 0.0],
        [-np.sin(phi) * np.cos(lam), -np.sin(phi) * np.sin(lam), np.cos(phi)],
        [np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)],
    ])
    expected = rot @ np.vstack([x - x0, y - y0, z - z0])
    got = np.vstack(geodetic_to_enu(lat, lon, alt, origin))
    np.testing.assert_allclose(got, expected, atol=1e-6)


def test_origin_maps_to_zero_and_east_is_positive_x() -> None:
    origin = EnuOrigin(47.0, 8.0, 400.0)
    assert np.allclose(geodetic_to_enu(47.0, 8.0, 400.0, origin), 0.0, atol=1e-9)
    east, north, _ = geodetic_to_enu(47.0, 8.01, 400.0, origin)
    assert east > 700 and abs(north) < 1.0


@pytest.mark.parametrize(
    ("heading", "psi"),
    [(0.0, np.pi / 2), (90.0, 0.0), (180.0, -np.pi / 2), (270.0, np.pi), (45.0, np.pi / 4), (360.0, np.pi / 2),
     (-90.0, np.pi)],
)
def test_heading_to_psi_known_values(heading: float, psi: float) -> None:
    assert float(heading_deg_to_psi(heading)) == pytest.approx(psi, abs=1e-12)


@pytest.mark.parametrize(("psi", "heading"), [(0.0, 90.0), (np.pi / 2, 0.0), (np.pi, 270.0), (-np.pi / 2, 180.0),
                                              (np.pi / 4, 45.0), (3 * np.pi / 4, 315.0), (-1e-17, 90.0)])
def test_psi_to_heading_known_values(psi: float, heading: float) -> None:
    assert float(psi_to_heading_deg(psi)) == pytest.approx(heading, abs=1e-9)


def test_heading_conversions_round_trip_vectorized() -> None:
    headings = np.linspace(0.0, 359.9, 3600)
    psi = heading_deg_to_psi(headings)
    assert psi.shape == headings.shape
    assert np.all(psi > -np.pi) and np.all(psi <= np.pi)
    back = psi_to_heading_deg(psi)
    assert np.all(back >= 0.0) and np.all(back < 360.0)
    np.testing.assert_allclose(back, headings, atol=1e-9)


def test_wrap_angle_interval() -> None:
    wrapped = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 2 * np.pi + 0.1, -0.1]))
    np.testing.assert_allclose(wrapped, [np.pi, np.pi, np.pi, 0.1, -0.1], atol=1e-12)


def test_one_angle_wrap_for_the_ground_station_the_vehicle_and_the_solver_kernels():
    from mavlink_mission.geodesy import wrap_angle
    from solver.model import wrap_angle as kernel_wrap

    angles = np.concatenate([np.linspace(-20.0, 20.0, 4001), [np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0]])
    arrays = wrap_angle(angles)
    for a, wrapped in zip(angles, arrays):
        scalar = wrap_angle(float(a))
        kernel = kernel_wrap(float(a))
        assert -np.pi < scalar <= np.pi and -np.pi < wrapped <= np.pi and -np.pi < kernel <= np.pi
        # the same angle (at +-pi the last bit of rounding may pick either end of the interval)
        assert abs(np.angle(np.exp(1j * (scalar - wrapped)))) < 1e-12
        assert abs(np.angle(np.exp(1j * (kernel - scalar)))) < 1e-12
        assert np.cos(scalar) == pytest.approx(np.cos(a), abs=1e-9) and np.sin(scalar) == pytest.approx(np.sin(a), abs=1e-9)


def test_single_point_conversions_match_pymap3d():
    import pymap3d

    from mavlink_mission.geodesy import EnuOrigin

    rng = np.random.default_rng(4)
    for _ in range(200):
        origin = EnuOrigin(rng.uniform(-80, 80), rng.uniform(-180, 180), rng.uniform(-100, 3000))
        e, n, u = rng.uniform(-20000, 20000), rng.uniform(-20000, 20000), rng.uniform(-200, 2000)
        lat, lon, alt = origin.point_to_geodetic(e, n, u)
        ref = pymap3d.enu2geodetic(e, n, u, origin.lat_deg, origin.lon_deg, origin.alt_m)
        assert (lat, lon, alt) == (pytest.approx(float(ref[0]), abs=1e-9), pytest.approx(float(ref[1]), abs=1e-9),
                                   pytest.approx(float(ref[2]), abs=1e-5))
        back = origin.point_to_enu(lat, lon, alt)
        assert back == (pytest.approx(e, abs=1e-5), pytest.approx(n, abs=1e-5), pytest.approx(u, abs=1e-5))


@pytest.mark.parametrize("origin", ORIGINS)
def test_the_height_surfaces_drop_below_the_tangent_plane_matches_pymap3d(origin: EnuOrigin) -> None:
    """``surface_drop_m``: the up component (negated) of the point at the origin's height straight below each
    tangent-plane point, which pymap3d finds by converting there and back; to 0.2 mm at 10 km, 0.1 m at 50 km
    (the drop is 7.8 m and 196 m there)."""
    rng = np.random.default_rng(2)
    for reach_m, tolerance_m in ((10_000.0, 2e-4), (50_000.0, 0.1)):
        east, north = rng.uniform(-reach_m, reach_m, (2, 300))
        lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
        for _ in range(3):  # down to the origin's height along the local vertical, until it stays put
            _, _, up = pymap3d.geodetic2enu(lat, lon, origin.alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
            lat, lon, _ = pymap3d.enu2geodetic(east, north, up, origin.lat_deg, origin.lon_deg, origin.alt_m)
        assert np.max(np.abs(origin.surface_drop_m(east, north) + up)) < tolerance_m


def test_array_conversions_to_geodetic_match_pymap3d_and_the_single_point_path():
    """``EnuOrigin.to_geodetic`` (the closed form on arrays) against pymap3d's ``enu2geodetic`` and against
    ``point_to_geodetic`` point by point, over origins from pole to pole and 50 km around; then points on the
    polar axis, where the closed form divides by zero, as pymap3d gives them."""
    rng = np.random.default_rng(8)
    for _ in range(40):
        origin = EnuOrigin(rng.uniform(-90, 90), rng.uniform(-180, 180), rng.uniform(-100, 3000))
        e, n, u = rng.uniform(-50_000, 50_000, 50), rng.uniform(-50_000, 50_000, 50), rng.uniform(-200, 5000, 50)
        lat, lon, alt = origin.to_geodetic(e, n, u)
        ref = pymap3d.enu2geodetic(e, n, u, origin.lat_deg, origin.lon_deg, origin.alt_m)
        assert np.max(np.abs(lat - ref[0])) < 1e-11 and np.max(np.abs(alt - ref[2])) < 1e-6
        assert np.max(np.abs((lon - ref[1] + 180.0) % 360.0 - 180.0)) < 1e-11
        one = np.array([origin.point_to_geodetic(*p) for p in zip(e, n, u)])
        assert np.max(np.abs(one[:, 0] - lat)) < 1e-12 and np.max(np.abs(one[:, 2] - alt)) < 1e-6
        assert np.max(np.abs((one[:, 1] - lon + 180.0) % 360.0 - 180.0)) < 1e-12
    north_pole = EnuOrigin(90.0, 0.0, 0.0)
    up = np.array([100.0, 0.0, -1000.0])
    lat, lon, alt = north_pole.to_geodetic(np.zeros(3), np.zeros(3), up)
    ref = pymap3d.enu2geodetic(np.zeros(3), np.zeros(3), up, 90.0, 0.0, 0.0)
    np.testing.assert_allclose(lat, ref[0], atol=1e-9)
    np.testing.assert_allclose(alt, ref[2], atol=1e-6)
    assert lat[0] == 90.0 and alt[0] == pytest.approx(100.0, abs=1e-6)
    scalar = EnuOrigin(-35.36, 149.16, 584.0).to_geodetic(1.0, 2.0, 3.0)
    assert all(np.ndim(value) == 0 for value in scalar)
