"""WGS-84 geodetic coordinates <-> local East-North-Up metres, and compass heading <-> course angle.

Units: latitude/longitude in degrees and altitude in metres at the edge (files, MAVLink); everything returned
towards the solver is in metres and radians. The local frame is the project's frame: x east, y north, z up,
origin at the mission's home. The course angle ``psi`` is measured from +x (east) counter-clockwise, in
radians; a MAVLink/compass heading is measured from north clockwise, in degrees.

The conversions are pymap3d's exact ellipsoidal ones (geodetic -> ECEF -> rotation into the tangent plane),
not a flat-earth approximation. Altitudes are used as heights above the WGS-84 ellipsoid: a mission's
AMSL altitudes differ from those by the geoid separation, a constant offset over a mission area whose effect
on horizontal positions is a scale error of about (separation / earth radius) ~ 1e-5.

All functions accept scalars or numpy arrays (broadcast together) and return numpy float64 arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pymap3d

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
"""The WGS-84 reference ellipsoid used by every conversion here."""


@dataclass(frozen=True)
class EnuOrigin:
    """Origin of the local ENU frame: geodetic latitude/longitude (degrees) and height (metres)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


def geodetic_to_enu(
    lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, origin: EnuOrigin
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Geodetic (degrees, degrees, metres) -> local (east, north, up) in metres relative to ``origin``."""
    e, n, u = pymap3d.geodetic2enu(
        np.asarray(lat_deg, dtype=float),
        np.asarray(lon_deg, dtype=float),
        np.asarray(alt_m, dtype=float),
        origin.lat_deg,
        origin.lon_deg,
        origin.alt_m,
        ell=WGS84,
        deg=True,
    )
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float), np.asarray(u, dtype=float)


def enu_to_geodetic(
    east_m: ArrayLike, north_m: ArrayLike, up_m: ArrayLike, origin: EnuOrigin
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local (east, north, up) metres relative to ``origin`` -> geodetic (lat degrees, lon degrees, alt metres)."""
    lat, lon, alt = pymap3d.enu2geodetic(
        np.asarray(east_m, dtype=float),
        np.asarray(north_m, dtype=float),
        np.asarray(up_m, dtype=float),
        origin.lat_deg,
        origin.lon_deg,
        origin.alt_m,
        ell=WGS84,
        deg=True,
    )
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float), np.asarray(alt, dtype=float)


def wrap_angle(angle_rad: ArrayLike) -> FloatArray:
    """Wrap an angle in radians into (-pi, pi]."""
    a = np.asarray(angle_rad, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    # mod maps +pi to -pi; keep +pi so that the interval is (-pi, pi].
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def heading_deg_to_psi(heading_deg: ArrayLike) -> FloatArray:
    """Compass heading (degrees, clockwise from north) -> course angle psi (radians, CCW from east), in (-pi, pi]."""
    return wrap_angle(np.pi / 2.0 - np.radians(np.asarray(heading_deg, dtype=float)))


def psi_to_heading_deg(psi_rad: ArrayLike) -> FloatArray:
    """Course angle psi (radians, CCW from east) -> compass heading (degrees, clockwise from north) in [0, 360)."""
    heading = np.mod(90.0 - np.degrees(np.asarray(psi_rad, dtype=float)), 360.0)
    # np.mod of a tiny negative number can round to exactly 360.0.
    return np.where(heading >= 360.0, 0.0, heading)
