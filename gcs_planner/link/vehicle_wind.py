"""The wind the vehicle says it is flying in: ArduPilot's WIND (#168) or MAVLink's WIND_COV (#231).

WIND (ardupilotmega.xml) gives ``direction``, the compass direction the wind is coming *from* (degrees), and its
``speed`` (m/s). WIND_COV (common.xml) gives the wind velocity in NED: ``wind_x`` north, ``wind_y`` east
(m/s, NaN if unknown): the direction the air moves toward. Either becomes a ``mavlink_mission.wind.Wind``.
ArduPilot sends both; PX4 only WIND_COV. This is the vehicle's *estimate*, which is what a pilot plans with.
"""
from __future__ import annotations

import math
import time
from typing import Any

from mavlink_mission.wind import Wind

WIND_MESSAGES = ("WIND", "WIND_COV")


def wind_of_message(msg: Any) -> Wind | None:
    """The wind a WIND or WIND_COV message reports, None if it reports none (NaN components)."""
    if msg.get_type() == "WIND":
        speed, direction = float(msg.speed), float(msg.direction)
        if not (math.isfinite(speed) and math.isfinite(direction)) or speed < 0.0:
            return None
        return Wind(speed, direction % 360.0)
    north, east = float(msg.wind_x), float(msg.wind_y)
    if not (math.isfinite(north) and math.isfinite(east)):
        return None
    return Wind.from_east_north(east, north)


def read_vehicle_wind(connection: Any, system_id: int, timeout_s: float) -> Wind | None:
    """The first wind ``system_id`` reports (WIND or WIND_COV) within ``timeout_s``, None if none came.

    ``connection`` is a pymavlink connection not otherwise read meanwhile."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        wait = max(min(deadline - time.monotonic(), 0.2), 0.001)
        msg = connection.recv_match(type=list(WIND_MESSAGES), blocking=True, timeout=wait)
        if msg is None or msg.get_srcSystem() != system_id:
            continue
        wind = wind_of_message(msg)
        if wind is not None:
            return wind
    return None
