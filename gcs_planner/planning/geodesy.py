"""The planner's plane: positions of mission items as (east, north) metres about the mission's origin.

The solver plans in a plane; the plane is the ENU tangent plane at the origin's height (home's), and these
are the conversions between it and the latitude/longitude a mission item carries. Built on
:mod:`mavlink_mission.geodesy` (exact, ellipsoidal). Arrays in, arrays out, so that a whole mission converts
in one call.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem


def geodetic_to_xy(lat_deg: float, lon_deg: float, origin: EnuOrigin) -> tuple[float, float]:
    """Latitude/longitude (degrees) at the origin's height -> local (east, north) metres."""
    e, n, _ = origin.point_to_enu(float(lat_deg), float(lon_deg), origin.alt_m)
    return e, n


def item_xy(item: MissionItem, origin: EnuOrigin) -> tuple[float, float]:
    """ENU (east, north) metres of a global-frame item."""
    return geodetic_to_xy(item.x / 1e7, item.y / 1e7, origin)


def items_xy(items: Sequence[MissionItem], origin: EnuOrigin) -> np.ndarray:
    """ENU (east, north) metres of global-frame items, shape (len(items), 2): one array conversion."""
    if not items:
        return np.zeros((0, 2))
    lat = np.array([item.x for item in items], dtype=float) / 1e7
    lon = np.array([item.y for item in items], dtype=float) / 1e7
    east, north, _ = origin.to_enu(lat, lon, np.full_like(lat, origin.alt_m))
    return np.column_stack([east, north])


def xy_to_geodetic(east_m: np.ndarray, north_m: np.ndarray, origin: EnuOrigin) -> tuple[np.ndarray, np.ndarray]:
    """Local (east, north) metres, shape (M,) -> (lat_deg, lon_deg) (M,) at the origin's height.

    The inverse of ``geodetic_to_xy``: the tangent plane's point lowered by the origin's height surface's drop
    below it (``EnuOrigin.surface_drop_m``), converted in one call: back through ``geodetic_to_xy`` within
    0.2 um at 10 km and 0.2 mm at 50 km (tests), against the degE7 rounding's centimetre. (Finding the drop by
    converting forward and back cost 2.2x as much for a 10-waypoint mission's 80 points.)
    """
    east = np.asarray(east_m, dtype=float)
    north = np.asarray(north_m, dtype=float)
    lat, lon, _ = origin.to_geodetic(east, north, -origin.surface_drop_m(east, north))
    return lat, lon
