"""The vehicle's local ENU frame, origin at home, and conversions to and from geodetic positions (pymap3d).

Geodetic positions are WGS-84 latitude/longitude in degrees and altitude in metres (treated as the
ellipsoidal height of pymap3d; home's altitude is the frame's z = 0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import pymap3d
from pymavlink.dialects.v20 import common as mavlink2

from sitl_bridge.mission_item import GLOBAL_FRAMES, LOCAL_FRAMES, RELATIVE_ALT_FRAMES, VehicleMissionItem


@dataclass(frozen=True)
class Home:
    """Home: latitude/longitude (deg) and altitude (m, AMSL as MAVLink reports it)."""

    lat: float
    lon: float
    alt: float


def geodetic_to_enu(lat: float, lon: float, alt: float, home: Home) -> tuple[float, float, float]:
    """(east, north, up) in metres of a geodetic point (deg, deg, m) relative to ``home``."""
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, home.lat, home.lon, home.alt)
    return float(e), float(n), float(u)


def enu_to_geodetic(x: float, y: float, z: float, home: Home) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m) of the local point (x east, y north, z up; metres) relative to ``home``."""
    lat, lon, alt = pymap3d.enu2geodetic(x, y, z, home.lat, home.lon, home.alt)
    return float(lat), float(lon), float(alt)


def item_position_enu(item: VehicleMissionItem, home: Home) -> tuple[float, float, float] | None:
    """Local ENU position (m) of a navigation item, or None if it has no usable position.

    Global frames: x/y degE7, altitude absolute or relative to home by frame. Local frames (LOCAL_ENU,
    LOCAL_NED): x/y metres * 1e4 from home. Global items at lat = lon = 0 mean "here" (None).
    """
    if item.frame in GLOBAL_FRAMES:
        if item.x == 0 and item.y == 0:
            return None
        alt = home.alt + item.z if item.frame in RELATIVE_ALT_FRAMES else item.z
        return geodetic_to_enu(item.x * 1e-7, item.y * 1e-7, alt, home)
    if item.frame == mavlink2.MAV_FRAME_LOCAL_NED:
        return item.y * 1e-4, item.x * 1e-4, -item.z
    if item.frame in LOCAL_FRAMES:
        return item.x * 1e-4, item.y * 1e-4, item.z
    return None


def item_altitude_enu(item: VehicleMissionItem, home: Home) -> float:
    """Local z (m above home) of an item's altitude, whatever its position (used when lat = lon = 0)."""
    if item.frame in RELATIVE_ALT_FRAMES:
        return float(item.z)
    if item.frame in GLOBAL_FRAMES:
        return float(item.z) - home.alt
    if item.frame == mavlink2.MAV_FRAME_LOCAL_NED:
        return -float(item.z)
    return float(item.z)


def compass_deg(psi: float) -> float:
    """Compass heading in degrees [0, 360) (clockwise from north) of an ENU angle ``psi`` (rad, CCW from east)."""
    return (90.0 - math.degrees(psi)) % 360.0
