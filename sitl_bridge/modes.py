"""Flight modes and their MAVLink encoding (HEARTBEAT custom_mode, MAV_CMD_DO_SET_MODE).

Two encodings, chosen by the autopilot type the vehicle reports: ArduPlane's mode numbers for
MAV_AUTOPILOT_ARDUPILOTMEGA, PX4's main/sub modes for anything else (GENERIC, PX4) -- that is how ground
stations such as MAVSDK and QGroundControl read a non-ArduPilot custom_mode.
"""
from __future__ import annotations

import enum

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


class Mode(enum.Enum):
    """What the vehicle is doing when flying: hold wings level, fly the mission, circle here, return home."""

    MANUAL = "MANUAL"
    AUTO = "AUTO"
    LOITER = "LOITER"
    RTL = "RTL"


_ARDUPLANE = {Mode.MANUAL: 0, Mode.AUTO: 10, Mode.RTL: 11, Mode.LOITER: 12}
# PX4: custom_mode = main_mode << 16 | sub_mode << 24; AUTO main mode is 4
_PX4_MAIN_MANUAL, _PX4_MAIN_AUTO = 1, 4
_PX4_AUTO_SUB = {Mode.LOITER: 3, Mode.AUTO: 4, Mode.RTL: 5}


def _is_ardupilot(autopilot: int) -> bool:
    return autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA


def custom_mode(mode: Mode, autopilot: int) -> int:
    """HEARTBEAT custom_mode of ``mode`` for a vehicle reporting ``autopilot`` (MAV_AUTOPILOT)."""
    if _is_ardupilot(autopilot):
        return _ARDUPLANE[mode]
    if mode == Mode.MANUAL:
        return _PX4_MAIN_MANUAL << 16
    return (_PX4_MAIN_AUTO << 16) | (_PX4_AUTO_SUB[mode] << 24)


def base_mode(mode: Mode, armed: bool) -> int:
    """HEARTBEAT base_mode flags of ``mode`` (custom mode always enabled)."""
    flags = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode == Mode.MANUAL:
        flags |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    else:
        flags |= (mavlink2.MAV_MODE_FLAG_AUTO_ENABLED | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
                  | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED)
    if armed:
        flags |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def mode_from_set_mode(param1: float, param2: float, param3: float, autopilot: int) -> Mode | None:
    """The mode a MAV_CMD_DO_SET_MODE (param1 base mode, param2 custom/main mode, param3 sub mode) asks for.

    None if it names no mode this vehicle has. Without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, the AUTO flag in
    the base mode means AUTO.
    """
    base = int(param1)
    if not base & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return Mode.AUTO if base & mavlink2.MAV_MODE_FLAG_AUTO_ENABLED else None
    if _is_ardupilot(autopilot):
        for mode, number in _ARDUPLANE.items():
            if int(param2) == number:
                return mode
        return None
    main, sub = int(param2), int(param3)
    if main == _PX4_MAIN_MANUAL:
        return Mode.MANUAL
    if main == _PX4_MAIN_AUTO:
        for mode, number in _PX4_AUTO_SUB.items():
            if sub == number:
                return mode
    return None
