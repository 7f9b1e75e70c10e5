"""Where the vehicle is, from its telemetry: position and course (GLOBAL_POSITION_INT) and home (HOME_POSITION).

Used to plan from a vehicle's live state (``upload-optimized-mission --from-vehicle``). Degrees at the edge
(latitude/longitude), course angle in radians CCW from east inside, as everywhere in the project.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.geodesy import heading_deg_to_psi
from mavlink_mission.item import MissionItem

MIN_GROUND_SPEED_M_S = 1.0
"""Below this ground speed the course is taken from the reported heading instead of the velocity."""
UNKNOWN_HEADING = 65535


@dataclass(frozen=True)
class VehicleState:
    """The vehicle's live state.

    Attributes:
        lat_deg, lon_deg: position (degrees); alt_m: altitude AMSL (m).
        course_rad: course over ground (rad, CCW from east), None if unknown.
        home: the vehicle's home as a mission home item (MAV_FRAME_GLOBAL, AMSL), None if not reported.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    course_rad: float | None
    home: MissionItem | None


def course_from_global_position(vx_cm_s: float, vy_cm_s: float, hdg_cdeg: int) -> float | None:
    """Course (rad, CCW from east) from GLOBAL_POSITION_INT's NED velocity (cm/s) or, when slow, its heading (cdeg)."""
    north, east = vx_cm_s / 100.0, vy_cm_s / 100.0
    if math.hypot(north, east) >= MIN_GROUND_SPEED_M_S:
        return math.atan2(north, east)
    if hdg_cdeg != UNKNOWN_HEADING:
        return float(heading_deg_to_psi(hdg_cdeg / 100.0))
    return None


def home_item(lat_e7: int, lon_e7: int, alt_mm: int) -> MissionItem:
    """HOME_POSITION fields (degE7, degE7, mm AMSL) as a mission home item."""
    return MissionItem(seq=0, frame=mavlink2.MAV_FRAME_GLOBAL, command=mavlink2.MAV_CMD_NAV_WAYPOINT,
                       x=int(lat_e7), y=int(lon_e7), z=alt_mm / 1000.0)


def read_vehicle_state(connection: Any, system_id: int, component_id: int, timeout_s: float) -> VehicleState | None:
    """Wait up to ``timeout_s`` for GLOBAL_POSITION_INT (and, briefly after, HOME_POSITION) from ``system_id``.

    Asks for HOME_POSITION once with MAV_CMD_REQUEST_MESSAGE (its COMMAND_ACK is not awaited: a vehicle that
    does not support it still streams HOME_POSITION or goes without). ``connection`` is a pymavlink connection
    not otherwise in use. Returns None if no position arrived.
    """
    connection.mav.command_long_send(system_id, component_id, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                     mavlink2.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
    deadline = time.monotonic() + timeout_s
    position = None
    home = None
    while time.monotonic() < deadline and (position is None or home is None):
        wait = max(min(deadline - time.monotonic(), 0.2), 0.001)
        msg = connection.recv_match(type=["GLOBAL_POSITION_INT", "HOME_POSITION"], blocking=True, timeout=wait)
        if msg is None or msg.get_srcSystem() != system_id:
            continue
        if msg.get_type() == "GLOBAL_POSITION_INT":
            if position is None:
                # give HOME_POSITION (sent far less often) a little more time, not the whole timeout
                deadline = min(deadline, time.monotonic() + 2.0)
            position = msg
        else:
            home = home_item(msg.latitude, msg.longitude, msg.altitude)
    if position is None:
        return None
    return VehicleState(lat_deg=position.lat / 1e7, lon_deg=position.lon / 1e7, alt_m=position.alt / 1000.0,
                        course_rad=course_from_global_position(position.vx, position.vy, position.hdg), home=home)
