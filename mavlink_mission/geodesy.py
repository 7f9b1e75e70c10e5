"""WGS-84 geodetic coordinates <-> a local East-North-Up frame, compass headings <-> course angles, winds.

The one geodesy of the project: the ground station and the simulated vehicle convert through the same
:class:`EnuOrigin`. Units: latitude/longitude in degrees and altitude in metres at the edge (files, MAVLink);
metres and radians inside. The local frame is x east, y north, z up, origin at the mission's home. The course
angle ``psi`` is measured from +x (east) counter-clockwise, in radians, wrapped to (-pi, pi]; a MAVLink/compass
heading is measured from north clockwise, in degrees, in [0, 360).

The conversions are exact and ellipsoidal (geodetic -> ECEF -> rotation into the tangent plane), not a
flat-earth approximation. Geodetic arrays go to the plane through pymap3d. A single point (the vehicle
converts one per telemetry message) goes through the same formulas written with ``math`` on the origin's
precomputed ECEF position and rotation: pymap3d costs about 90 us a scalar call, this about 2 us, and the two
agree to 1e-9 degrees and a micrometre (tests). Arrays from the plane go through those formulas written with
numpy (pymap3d's ``ecef2geodetic`` is the same closed form, three times slower on a mission's points).
Altitudes are used as heights above the WGS-84 ellipsoid: a mission's AMSL altitudes differ from those by the
geoid separation, a constant offset over a mission area whose effect on horizontal positions is a scale error
of about (separation / earth radius) ~ 1e-5.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pymap3d

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
"""The WGS-84 reference ellipsoid used by every conversion here."""
_A = WGS84.semimajor_axis
_B = WGS84.semiminor_axis
_E2 = 1.0 - (_B / _A) ** 2
_E_LINEAR = math.sqrt(_A * _A - _B * _B)


def _geodetic_to_ecef(lat_rad: float, lon_rad: float, alt_m: float) -> tuple[float, float, float]:
    sin_lat = math.sin(lat_rad)
    n = _A / math.sqrt(1.0 - _E2 * sin_lat * sin_lat)
    cos_lat = math.cos(lat_rad)
    return ((n + alt_m) * cos_lat * math.cos(lon_rad), (n + alt_m) * cos_lat * math.sin(lon_rad),
            (n * (1.0 - _E2) + alt_m) * sin_lat)


def _ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ECEF (m) -> (lat rad, lon rad, alt m): You (2000), the closed form pymap3d uses, for one point."""
    r2 = x * x + y * y + z * z
    e2 = _E_LINEAR * _E_LINEAR
    u = math.sqrt(0.5 * (r2 - e2) + 0.5 * math.hypot(r2 - e2, 2.0 * _E_LINEAR * z))
    hxy = math.hypot(x, y)
    hue = math.hypot(u, _E_LINEAR)
    if u > 0.0 and hxy > 0.0:
        beta = math.atan(hue / u * z / hxy)
        beta += (_B * u - _A * hue + e2) * math.sin(beta) / (_A * hue / math.cos(beta) - e2 * math.cos(beta))
    else:
        beta = 0.0 if z == 0.0 else math.copysign(math.pi / 2.0, z)
    lat = math.atan(_A / _B * math.tan(beta))
    lon = math.atan2(y, x)
    alt = math.hypot(z - _B * math.sin(beta), hxy - _A * math.cos(beta))
    if r2 < (_A * math.cos(beta)) ** 2 + (_B * math.sin(beta)) ** 2:
        alt = -alt
    return lat, lon, alt


def _ecef_to_geodetic_arrays(x: FloatArray, y: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``_ecef_to_geodetic`` on arrays (M,) of ECEF metres: (lat rad, lon rad, alt m), each (M,).

    The same closed form as pymap3d's ``ecef2geodetic``, without its masked assignments: 46 us against pymap3d's
    153 us for the 70 points of a 10-waypoint survey's timed mission (``to_geodetic``: 67 us against
    ``pymap3d.enu2geodetic``'s 175 us, a fourteenth of that conversion), equal to it within 1e-11 degrees and a
    micrometre (tests)."""
    r2 = x * x + y * y + z * z
    e2 = _E_LINEAR * _E_LINEAR
    u = np.sqrt(0.5 * (r2 - e2) + 0.5 * np.hypot(r2 - e2, 2.0 * _E_LINEAR * z))
    hxy = np.hypot(x, y)
    hue = np.hypot(u, _E_LINEAR)
    regular = (u > 0.0) & (hxy > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.arctan(hue / u * z / hxy)
        beta = beta + (_B * u - _A * hue + e2) * np.sin(beta) / (_A * hue / np.cos(beta) - e2 * np.cos(beta))
    if not regular.all():  # on the axis or at the centre
        beta = np.where(regular, beta, np.where(z == 0.0, 0.0, np.copysign(math.pi / 2.0, z)))
    lat = np.arctan(_A / _B * np.tan(beta))
    lon = np.arctan2(y, x)
    cos_beta, sin_beta = np.cos(beta), np.sin(beta)
    alt = np.hypot(z - _B * sin_beta, hxy - _A * cos_beta)
    alt = np.where(r2 < (_A * cos_beta) ** 2 + (_B * sin_beta) ** 2, -alt, alt)
    return lat, lon, alt


@dataclass(frozen=True)
class EnuOrigin:
    """Origin of a local ENU frame: geodetic latitude/longitude (degrees) and height (metres).

    Converts whole arrays (``to_enu`` / ``to_geodetic`` accept scalars or arrays) and single points
    (``point_to_enu`` / ``point_to_geodetic``, floats in and out, no numpy: the per-message path).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    _ecef: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _rotation: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        object.__setattr__(self, "_ecef", _geodetic_to_ecef(lat, lon, self.alt_m))
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        # rows: east, north, up unit vectors in ECEF
        object.__setattr__(self, "_rotation", (-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl))

    def to_enu(self, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Geodetic (degrees, degrees, metres) -> (east, north, up) metres; arrays broadcast together."""
        e, n, u = pymap3d.geodetic2enu(np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float),
                                       np.asarray(alt_m, dtype=float), self.lat_deg, self.lon_deg, self.alt_m,
                                       ell=WGS84, deg=True)
        return np.asarray(e, dtype=float), np.asarray(n, dtype=float), np.asarray(u, dtype=float)

    def to_geodetic(self, east_m: ArrayLike, north_m: ArrayLike, up_m: ArrayLike
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(east, north, up) metres -> geodetic (lat degrees, lon degrees, alt metres); arrays broadcast.

        ``point_to_geodetic`` on arrays: the origin's ECEF position and rotation, then ``_ecef_to_geodetic_arrays``."""
        e, n, u = np.broadcast_arrays(np.asarray(east_m, dtype=float), np.asarray(north_m, dtype=float),
                                      np.asarray(up_m, dtype=float))
        r = self._rotation
        lat, lon, alt = _ecef_to_geodetic_arrays(self._ecef[0] + r[0] * e + r[3] * n + r[6] * u,
                                                 self._ecef[1] + r[1] * e + r[4] * n + r[7] * u,
                                                 self._ecef[2] + r[2] * e + r[5] * n + r[8] * u)
        return np.asarray(np.degrees(lat)), np.asarray(np.degrees(lon)), alt

    def surface_drop_m(self, east_m: ArrayLike, north_m: ArrayLike) -> FloatArray:
        """How far (m) the surface at the origin's height lies below the tangent plane at (east, north) metres.

        ``(e^2 / (N + h) + n^2 / (M + h)) / 2``: Euler's normal curvature of the surface from the prime-vertical
        and meridian radii N and M at the origin, h its height; the next term is of order e^2 d^3 / R^2 (0.2 mm
        at 10 km).
        """
        sin_lat = math.sin(math.radians(self.lat_deg))
        w = math.sqrt(1.0 - _E2 * sin_lat * sin_lat)
        prime_vertical, meridian = _A / w + self.alt_m, _A * (1.0 - _E2) / w ** 3 + self.alt_m
        east, north = np.asarray(east_m, dtype=float), np.asarray(north_m, dtype=float)
        return 0.5 * (east * east / prime_vertical + north * north / meridian)

    def point_to_enu(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """One geodetic point (degrees, degrees, metres) -> (east, north, up) metres, as floats."""
        x, y, z = _geodetic_to_ecef(math.radians(lat_deg), math.radians(lon_deg), alt_m)
        dx, dy, dz = x - self._ecef[0], y - self._ecef[1], z - self._ecef[2]
        r = self._rotation
        return (r[0] * dx + r[1] * dy + r[2] * dz, r[3] * dx + r[4] * dy + r[5] * dz,
                r[6] * dx + r[7] * dy + r[8] * dz)

    def point_to_geodetic(self, east_m: float, north_m: float, up_m: float) -> tuple[float, float, float]:
        """One local point (east, north, up metres) -> (lat degrees, lon degrees, alt metres), as floats."""
        r = self._rotation
        x = self._ecef[0] + r[0] * east_m + r[3] * north_m + r[6] * up_m
        y = self._ecef[1] + r[1] * east_m + r[4] * north_m + r[7] * up_m
        z = self._ecef[2] + r[2] * east_m + r[5] * north_m + r[8] * up_m
        lat, lon, alt = _ecef_to_geodetic(x, y, z)
        return math.degrees(lat), math.degrees(lon), alt


def geodetic_to_enu(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, origin: EnuOrigin
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Geodetic (degrees, degrees, metres) -> local (east, north, up) metres about ``origin``."""
    return origin.to_enu(lat_deg, lon_deg, alt_m)


def enu_to_geodetic(east_m: ArrayLike, north_m: ArrayLike, up_m: ArrayLike, origin: EnuOrigin
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local (east, north, up) metres about ``origin`` -> geodetic (lat degrees, lon degrees, alt metres)."""
    return origin.to_geodetic(east_m, north_m, up_m)


def wrap_angle(angle_rad):
    """An angle in radians wrapped into (-pi, pi]: a float for a float, an array for an array.

    The one wrap of the ground station and the vehicle; the solver's numba kernels use the same interval.
    """
    if isinstance(angle_rad, (float, int)):
        wrapped = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
        wrapped = wrapped + math.pi if wrapped <= 0.0 else wrapped - math.pi
        return wrapped
    a = np.asarray(angle_rad, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    # mod maps +pi to -pi; keep +pi so that the interval is (-pi, pi].
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def heading_deg_to_psi(heading_deg):
    """Compass heading (degrees, clockwise from north) -> course angle psi (radians, CCW from east), (-pi, pi]."""
    if isinstance(heading_deg, (float, int)):
        return wrap_angle(math.pi / 2.0 - math.radians(heading_deg))
    return wrap_angle(np.pi / 2.0 - np.radians(np.asarray(heading_deg, dtype=float)))


def psi_to_heading_deg(psi_rad):
    """Course angle psi (radians, CCW from east) -> compass heading (degrees, clockwise from north), [0, 360)."""
    if isinstance(psi_rad, (float, int)):
        heading = (90.0 - math.degrees(psi_rad)) % 360.0
        return 0.0 if heading >= 360.0 else heading
    heading = np.mod(90.0 - np.degrees(np.asarray(psi_rad, dtype=float)), 360.0)
    # np.mod of a tiny negative number can round to exactly 360.0.
    return np.where(heading >= 360.0, 0.0, heading)
