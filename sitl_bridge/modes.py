"""HEARTBEAT base_mode flags of the simulated vehicle; the custom modes are the autopilot's
(``mavlink_mission.autopilots``: ArduPlane's mode numbers, PX4's main/sub modes)."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.autopilots import FlightMode


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT base_mode flags of ``mode`` (custom mode always enabled)."""
    flags = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode == FlightMode.MANUAL:
        flags |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    else:
        flags |= (mavlink2.MAV_MODE_FLAG_AUTO_ENABLED | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
                  | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED)
    if armed:
        flags |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    return flags
