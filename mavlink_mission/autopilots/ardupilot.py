"""ArduPlane: how it stores, numbers and flies a mission (read from the firmware, cited by function).

Sources: ``libraries/AP_Mission/AP_Mission.cpp`` of a current ArduPilot (4.6/4.7-dev: the public index holds
no recent upstream copy; read from the CarbonixUAV/cxpilot-core fork at f8a8cd3f and checked against two
other current forks, whose ``sanity_check_params``, ``mavlink_int_to_mission_cmd`` and ``stored_in_location``
are identical) for ``sanity_check_params``, ``mavlink_int_to_mission_cmd``, ``mission_cmd_to_mavlink_int``,
``stored_in_location``; ``AP_Mission.h`` (the stored field types; andyp1per/ardupilot at 9fa99e61), ``libraries/GCS_MAVLink/MissionItemProtocol*.cpp``
(``append_item``: DO_JUMP checks; ``get_item``: seq 0 always readable, ``autocontinue`` read back 1),
``ArduPlane/commands_logic.cpp`` at 010714cb (``verify_nav_wp``, ``do_takeoff``/``verify_takeoff``,
``verify_loiter_*``, ``do_change_speed``) and ``libraries/AP_L1_Control`` (``turn_distance``).

Storage, per field (each one named normalization; the table below gives it per command):

- ``seq`` 0 is home: the vehicle keeps its own home there and a download returns that home, whatever was sent;
- positions of the commands ``stored_in_location``: lat/lon int32 degE7 as sent; altitude int32 centimetres,
  ``(int32)(z * 100.0f)`` (a float32 product truncated toward zero), read back as ``alt * 0.01f`` (5 cm reads
  back 0.049999997); the frame becomes a flag and reads back as MAV_FRAME_GLOBAL (0), GLOBAL_RELATIVE_ALT (3) or GLOBAL_TERRAIN_ALT (10),
  whatever ``_INT`` variant (or MAV_FRAME_MISSION: absolute) was sent;
- every other command keeps no position: x, y, z and the frame read back 0, but for the few that keep x, y or
  z as plain fields (``XYZ_TABLE``: DIGICAM_CONFIGURE/CONTROL, MOUNT_CONTROL, gimbal and script commands);
- params: what ``mavlink_int_to_mission_cmd`` keeps, in the C type it keeps it in; the rest reads back 0;
- ``autocontinue`` reads back 1, ``current`` 0 (1 on the item being flown);
- refused: NaN in any param but param4 of NAV_WAYPOINT/LOITER_UNLIM/LAND/TAKEOFF/VTOL_TAKEOFF (and param3 of
  VTOL_LAND) or any infinite param (INVALID_PARAMn; checked before the command); |lat| > 90 deg (INVALID_PARAM5_X), |lon| > 180 deg (INVALID_PARAM6_Y),
  NaN or |alt| >= 83 km (INVALID_PARAM7); a frame other than the above (UNSUPPORTED_FRAME); a command not in
  the table (UNSUPPORTED: SPLINE_WAYPOINT on a plane, DO_SET_MODE); a DO_JUMP to seq 0 or beyond the upload
  (MAV_MISSION_ERROR).

Flying (fixed wing):

- NAV_WAYPOINT param2 (an integer 0..255) is the acceptance radius; 0 means ``turn_distance(WP_RADIUS, turn)``:
  min(WP_RADIUS, L1 distance), scaled by turn / 90 deg for turns under 90 deg; param3 (0..255) is the pass-by
  distance: the vehicle aims that far beyond the waypoint along the leg and accepts it only at the finish line;
  any waypoint is also reached once the vehicle crosses the finish line through it.
- NAV_TAKEOFF climbs on the vehicle's heading, ignoring the item's lat/lon, until its altitude; the next leg then
  starts from where the takeoff ended.
- Loiters: radius 0 means WP_LOITER_RAD (60 m by default); LOITER_TIME always flies WP_LOITER_RAD (it has no
  room for a radius); negative radius = counter-clockwise. A finished loiter is left when the heading points at
  the next waypoint (``verify_loiter_heading``).
- DO_CHANGE_SPEED type 0 (airspeed) sets the airspeed target (ARSPD_FBW_MIN/MAX clamp it); type 1 (ground
  speed) sets a *minimum* ground speed (MIN_GNDSPD), not a target; speed -2 returns to the default.
- MISSION_CURRENT.total does not count home; MISSION_ITEM_REACHED names navigation items only.
- Capacity: ``num_commands_max`` = the mission storage area / 15 bytes a command; 724 on a 16 KiB-storage board
  (the Pixhawk/Cube class; ArduPilot's wiki: "up to 724 waypoints"), which is the default here.

The mission protocol (``libraries/GCS_MAVLink/MissionItemProtocol.cpp``/``.h``, ArduPilot/ardupilot at 018d33dc;
``MissionItemProtocol_Waypoints.cpp`` at 08b63b03; ``AP_Mission::clear``/``truncate``):

- ``update()``: the pending item is requested again once ``wp_recv_timeout_ms = 1000 + stream slowdown`` passed
  since the last request; ``upload_timeout_ms = 8000`` without a received item cancels the upload
  (MAV_MISSION_OPERATION_CANCELLED);
- ``handle_mission_count`` while ``receiving`` from other sysid/compid: MAV_MISSION_DENIED (the upload goes on);
- ``handle_mission_clear_all``: ``success = !receiving && clear_all_items()``, MAV_MISSION_ERROR otherwise, and
  ``AP_Mission::clear`` returns false while the mission is running ("do not allow clearing the mission while it
  is running"): a flown mission is not erased by MISSION_CLEAR_ALL;
- a MISSION_COUNT of 0 is accepted at any time: ``truncate(packet)`` (``AP_Mission::truncate``, no check of
  the mission state) then ``transfer_is_complete``. ``AP_Mission::update`` then returns at once
  (``_cmd_total == 0``), so the nav command being flown stays loaded and is never verified: the plane goes
  on flying it.
"""
from __future__ import annotations

import functools
import math
import struct
from typing import Callable

import numpy as np

from mavlink_mission.autopilots.model import (
    Autopilot,
    FenceRules,
    FlightMode,
    ItemRefused,
    R,
    SpeedRequest,
    c_bool,
    c_signed,
    c_unsigned,
    f32,
    zeroed,
)
from mavlink_mission.frames import AMSL_FRAMES, RELATIVE_ALT_FRAMES, TERRAIN_FRAMES
from mavlink_mission.item import MissionItem, position_problem

WP_RADIUS_M = 90.0
"""ArduPlane's WP_RADIUS default (m)."""
WP_LOITER_RAD_M = 60.0
"""ArduPlane's WP_LOITER_RAD default (m)."""
LOCATION_ALT_MAX_M = 83000.0
"""AP_Common's LOCATION_ALT_MAX_M: altitudes at or beyond this are refused (m)."""
LOITER_HEADING_TOLERANCE_DEG = 10.0
"""A finished loiter is left once the heading is within this of the bearing to the next waypoint (deg)."""

Codec = Callable[[float], float]


def _zero(_value: float) -> float:
    return 0.0


def _float(value: float) -> float:
    return f32(value)


def _u8(value: float) -> float:
    return float(c_unsigned(value, 8))


def _u16(value: float) -> float:
    return float(c_unsigned(value, 16))


def _i8(value: float) -> float:
    return float(c_signed(value, 8))


def _i16(value: float) -> float:
    return float(c_signed(value, 16))


def _byte_of_u16(value: float) -> float:
    """``MIN(0xFF, (uint16_t)param)``: NAV_WAYPOINT's acceptance and pass-by distances (one byte each)."""
    return float(min(c_unsigned(value, 16), 0xFF))


def _minus_one_or_one(value: float) -> float:
    """A sign kept as a flag (``is_negative``), read back -1 or 1."""
    return -1.0 if f32(value) < 0.0 else 1.0


def _signed_radius(value: float) -> float:
    """A loiter radius kept as ``(uint16_t)fabsf(param)`` plus a counter-clockwise flag (``param < 0``)."""
    radius = float(c_unsigned(abs(f32(value)), 16))
    return -radius if f32(value) < 0.0 else radius


def _times_100_u16_times_001(value: float) -> float:
    """``p1 = param*100`` (float32 product -> uint16) read back ``p1*0.01f`` (DO_ENGINE_CONTROL height_delay_cm;
    NAV_PAYLOAD_PLACE from 4.6 on, which 4.5 read back ``p1/100.0f``)."""
    return f32(f32(c_unsigned(f32(f32(value) * f32(100.0)), 16)) * f32(0.01))


FLT_EPSILON = 1.1920928955078125e-07
"""C's FLT_EPSILON (2**-23)."""


def _minus_one_if_is_negative(value: float) -> float:
    """NAV_LAND param4: ``if (!isnan(p4)) loiter_ccw = is_negative(p4)`` (``(float)p4 <= -1.0*FLT_EPSILON``), read
    back ``loiter_ccw ? -1 : 1``: a NaN or a negative above -FLT_EPSILON reads back 1."""
    v = f32(value)
    return -1.0 if (not math.isnan(v) and v <= -FLT_EPSILON) else 1.0


def _engine_options(value: float) -> float:
    """DO_ENGINE_CONTROL param4: ``(((uint32_t)param4) & ENGINE_CONTROL_OPTIONS_ALLOW_START_WHILE_DISARMED) != 0``,
    read back 1 (ENGINE_CONTROL_OPTIONS_ALLOW_START_WHILE_DISARMED) or 0."""
    return float(c_unsigned(value, 32) & 1)


def _float16(value: float) -> float:
    """``Float16_t::set(param)`` then ``get()`` (AP_Common/float16.cpp, libcanard's algorithm): NAV_SCRIPT_TIME
    arg1/arg2. Ties round away from zero (2049 -> 2050, not IEEE's 2048); |value| >= 65520 reads back +-inf."""
    u = _f32_bits(value)
    sign = u & 0x80000000
    u ^= sign
    u &= 0xFFFFF000                                                  # round_mask (value is finite: sanity check)
    u = (_f32_bits(f32(_bits_f32(u)) * f32(_bits_f32(15 << 23))) + 0x1000) & 0xFFFFFFFF   # *= magic; -= round_mask
    v16 = (min(u, 31 << 23) >> 13) | (sign >> 16)
    out = _f32_bits(f32(_bits_f32((v16 & 0x7FFF) << 13)) * f32(_bits_f32((254 - 15) << 23)))
    if _bits_f32(out) >= _bits_f32((127 + 16) << 23):
        out |= 255 << 23
    return _bits_f32(out | ((v16 & 0x8000) << 16))


def _f32_bits(value: float) -> int:
    return struct.unpack("<I", struct.pack("<f", f32(value)))[0]


def _bits_f32(bits: int) -> float:
    return struct.unpack("<f", struct.pack("<I", bits & 0xFFFFFFFF))[0]


def _u16_clamped(value: float) -> float:
    """NAV_ATTITUDE_TIME time_sec: ``constrain_float(param1, 0, UINT16_MAX)`` into a uint16."""
    return float(c_unsigned(min(max(f32(value), 0.0), 65535.0), 16))


def _within(low: float, high: float, bits: int) -> Codec:
    """NAV_ATTITUDE_TIME angles: ``(low <= param && param <= high) ? param : 0`` into an int``bits``_t."""
    def codec(value: float) -> float:
        v = f32(value)
        return float(c_signed(v, bits)) if low <= v <= high else 0.0
    return codec


XCodec = Callable[[int], int]
ZCodec = Callable[[float], float]


def _x_zero(_value: int) -> int:
    return 0


def _x_u8(value: int) -> int:
    """An int32 x/y kept in a uint8_t (``uint8_t f = packet.x``): modulo 256."""
    return value & 0xFF


def _x_i16(value: int) -> int:
    """An int32 x/y kept in an int16_t (``int16_t(packet.x)``): two's complement, modulo 2**16."""
    return ((value + 0x8000) & 0xFFFF) - 0x8000


def _z_u8(value: float) -> float:
    """A float z kept in a uint8_t (``gimbal_id = packet.z``)."""
    return float(c_unsigned(value, 8))


def _z_mount_mode(_value: float) -> float:
    """DO_MOUNT_CONTROL read back ``packet.z = MAV_MOUNT_MODE_MAVLINK_TARGETING`` (2), whatever was sent."""
    return float(R.MAV_MOUNT_MODE_MAVLINK_TARGETING)


_P = tuple[Codec, Codec, Codec, Codec]
Z, F = _zero, _float

# command -> (param1..4 codecs, stored in location). The commands ``mavlink_int_to_mission_cmd`` knows (ArduPlane
# build: NAV_SPLINE_WAYPOINT is refused UNSUPPORTED; DO_SET_MODE is no longer a case, so UNSUPPORTED too).
TABLE: dict[int, tuple[_P, bool]] = {
    R.MAV_CMD_NAV_WAYPOINT: ((Z, _byte_of_u16, _byte_of_u16, Z), True),
    R.MAV_CMD_NAV_LOITER_UNLIM: ((Z, Z, _signed_radius, Z), True),
    R.MAV_CMD_NAV_LOITER_TURNS: ((Z, Z, Z, Z), True),  # packed: see _store_loiter_turns
    R.MAV_CMD_NAV_LOITER_TIME: ((_u16, Z, _minus_one_or_one, c_bool), True),
    R.MAV_CMD_NAV_RETURN_TO_LAUNCH: ((Z, Z, Z, Z), False),
    R.MAV_CMD_NAV_LAND: ((_u16, Z, Z, _minus_one_if_is_negative), True),
    R.MAV_CMD_NAV_TAKEOFF: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_NAV_LOITER_TO_ALT: ((Z, _signed_radius, Z, c_bool), True),
    R.MAV_CMD_NAV_GUIDED_ENABLE: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_NAV_DELAY: ((F, _i8, _i8, _i8), False),
    R.MAV_CMD_CONDITION_DELAY: ((F, Z, Z, Z), False),
    R.MAV_CMD_CONDITION_DISTANCE: ((F, Z, Z, Z), False),
    R.MAV_CMD_CONDITION_YAW: ((F, F, _i8, _u8), False),
    R.MAV_CMD_DO_JUMP: ((_u16, _i16, Z, Z), False),
    R.MAV_CMD_DO_JUMP_TAG: ((_u16, _i16, Z, Z), False),
    R.MAV_CMD_JUMP_TAG: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_CHANGE_SPEED: ((_u8, F, F, Z), False),
    R.MAV_CMD_DO_SET_HOME: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_DO_SET_RELAY: ((_u8, _u8, Z, Z), False),
    R.MAV_CMD_DO_REPEAT_RELAY: ((_u8, _i16, F, Z), False),
    R.MAV_CMD_DO_SET_SERVO: ((_u8, _u16, Z, Z), False),
    R.MAV_CMD_DO_REPEAT_SERVO: ((_u8, _u16, _i16, F), False),
    R.MAV_CMD_DO_RETURN_PATH_START: ((Z, Z, Z, Z), True),
    R.MAV_CMD_DO_LAND_START: ((Z, Z, Z, Z), True),
    R.MAV_CMD_DO_GO_AROUND: ((Z, Z, Z, Z), True),
    R.MAV_CMD_DO_PAUSE_CONTINUE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_SET_ROI_LOCATION: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_DO_SET_ROI_NONE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_SET_ROI: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_DO_DIGICAM_CONFIGURE: ((_u8, _u16, _u8, _u16), False),  # + x, y, z: XYZ_TABLE
    R.MAV_CMD_DO_DIGICAM_CONTROL: ((_u8, _u8, _i8, _u8), False),  # + x, y: XYZ_TABLE
    R.MAV_CMD_DO_MOUNT_CONTROL: ((F, F, F, Z), False),  # z reads back 2: XYZ_TABLE
    R.MAV_CMD_DO_SET_CAM_TRIGG_DIST: ((F, Z, _u8, Z), False),
    R.MAV_CMD_DO_FENCE_ENABLE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_PARACHUTE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_INVERTED_FLIGHT: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_GRIPPER: ((_u8, _u8, Z, Z), False),  # #if AP_GRIPPER_ENABLED
    R.MAV_CMD_DO_SPRAYER: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_SEND_SCRIPT_MESSAGE: ((_u16, F, F, F), False),
    R.MAV_CMD_DO_AUX_FUNCTION: ((_u16, _u8, Z, Z), False),
    R.MAV_CMD_DO_GUIDED_LIMITS: ((_u16, F, F, F), False),
    R.MAV_CMD_DO_AUTOTUNE_ENABLE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_NAV_ALTITUDE_WAIT: ((F, F, _u8, Z), False),
    R.MAV_CMD_NAV_VTOL_TAKEOFF: ((Z, Z, Z, Z), True),
    R.MAV_CMD_NAV_VTOL_LAND: ((_u16, Z, Z, Z), True),
    R.MAV_CMD_DO_VTOL_TRANSITION: ((_u8, Z, Z, Z), False),
    R.MAV_CMD_DO_SET_REVERSE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_DO_ENGINE_CONTROL: ((c_bool, c_bool, _times_100_u16_times_001, _engine_options), False),
    R.MAV_CMD_NAV_PAYLOAD_PLACE: ((_times_100_u16_times_001, Z, Z, Z), True),  # #if ..._NAV_PAYLOAD_PLACE_ENABLED
    R.MAV_CMD_NAV_SET_YAW_SPEED: ((F, F, _u8, Z), False),
    R.MAV_CMD_DO_WINCH: ((_u8, _u8, F, F), False),
    R.MAV_CMD_DO_SET_RESUME_REPEAT_DIST: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_NAV_SCRIPT_TIME: ((_u8, _u8, _float16, _float16), False),  # #if AP_SCRIPTING_ENABLED; + x, y
    R.MAV_CMD_NAV_ATTITUDE_TIME: ((_u16_clamped, _within(-180.0, 180.0, 16), _within(-90.0, 90.0, 8),
                                   _within(-180.0, 360.0, 16)), False),  # + x
    R.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: ((_i8, _i16, _i8, _i8), False),  # + x, z
    R.MAV_CMD_IMAGE_START_CAPTURE: ((_u8, F, _u16, _u16), False),
    R.MAV_CMD_IMAGE_STOP_CAPTURE: ((_u16, Z, Z, Z), False),
    R.MAV_CMD_SET_CAMERA_ZOOM: ((_u8, F, Z, Z), False),
    R.MAV_CMD_SET_CAMERA_FOCUS: ((_u8, F, Z, Z), False),
    R.MAV_CMD_SET_CAMERA_SOURCE: ((_u8, _u8, _u8, Z), False),
    R.MAV_CMD_VIDEO_START_CAPTURE: ((_u8, Z, Z, Z), False),
    R.MAV_CMD_VIDEO_STOP_CAPTURE: ((_u8, Z, Z, Z), False),
}

# commands not stored in a location that keep x, y, z in fields of their own (mission_cmd_to_mavlink_int returns
# them; the frame reads back 0); every other non-location command reads x, y, z back 0
XYZ_TABLE: dict[int, tuple[XCodec, XCodec, ZCodec]] = {
    R.MAV_CMD_DO_DIGICAM_CONFIGURE: (_x_u8, _x_u8, F),  # exposure_type, cmd_id (uint8_t); engine_cutoff_time (float)
    R.MAV_CMD_DO_DIGICAM_CONTROL: (_x_u8, _x_u8, Z),  # shooting_cmd, cmd_id (uint8_t)
    R.MAV_CMD_DO_MOUNT_CONTROL: (_x_zero, _x_zero, _z_mount_mode),
    R.MAV_CMD_NAV_SCRIPT_TIME: (_x_i16, _x_i16, Z),  # arg3, arg4 (int16_t)
    R.MAV_CMD_NAV_ATTITUDE_TIME: (_x_i16, _x_zero, Z),  # climb_rate (int16_t)
    R.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: (_x_u8, _x_zero, _z_u8),  # flags (uint8_t); gimbal_id (uint8_t)
}

# sanity_check_params: which params may be NaN (1-based), per command; every other NaN is refused
_NAN_ALLOWED = {R.MAV_CMD_NAV_WAYPOINT: {4}, R.MAV_CMD_NAV_LOITER_UNLIM: {4}, R.MAV_CMD_NAV_LAND: {4},
                R.MAV_CMD_NAV_TAKEOFF: {4}, R.MAV_CMD_NAV_VTOL_TAKEOFF: {4}, R.MAV_CMD_NAV_VTOL_LAND: {3, 4}}
_INVALID_PARAM = (R.MAV_MISSION_INVALID_PARAM1, R.MAV_MISSION_INVALID_PARAM2, R.MAV_MISSION_INVALID_PARAM3,
                  R.MAV_MISSION_INVALID_PARAM4)
_LOITERS = frozenset({R.MAV_CMD_NAV_LOITER_UNLIM, R.MAV_CMD_NAV_LOITER_TURNS, R.MAV_CMD_NAV_LOITER_TIME,
                      R.MAV_CMD_NAV_LOITER_TO_ALT})
# ArduPlane's mode numbers (ArduPlane/mode.h: MANUAL 0, AUTO 10, RTL 11, LOITER 12)
_MODES = {FlightMode.MANUAL: 0, FlightMode.AUTO: 10, FlightMode.RTL: 11, FlightMode.LOITER: 12}


def stored_altitude_m(z: float) -> float:
    """An altitude as AP_Mission keeps it: ``(int32)(z * 100.0f)`` centimetres, read back ``alt * 0.01f``."""
    centimetres = c_signed(f32(f32(z) * f32(100.0)), 32)
    return f32(f32(centimetres) * f32(0.01))


def storable_altitude_m(z: float) -> float:
    """The float32 altitude nearest ``z`` that AP_Mission stores and returns unchanged (a fixed point of
    ``stored_altitude_m``): the centimetre of ``z``, else the next one up or down that has such a float32."""
    centimetres = round(f32(z) * 100.0)
    for c in (centimetres, centimetres + 1, centimetres - 1, centimetres + 2, centimetres - 2):
        candidate = f32(f32(c) / f32(100.0))
        if stored_altitude_m(candidate) == candidate:
            return candidate
    return stored_altitude_m(z)


def _settled(z: float) -> float:
    """``stored_altitude_m`` repeated until it no longer changes, as ``Autopilot.storable`` repeats a store."""
    stored = stored_altitude_m(z)
    for _ in range(4):
        again = stored_altitude_m(stored)
        if again == stored:
            break
        stored = again
    return stored


@functools.lru_cache(maxsize=1 << 16)
def storable_location_altitude_m(z: float) -> float:
    """The z that ``ArduPlane.storable`` gives a location command at altitude ``z`` (m): the stored altitude,
    moved to ``storable_altitude_m`` (the centimetre that reads back as itself) unless it is 0."""
    stored = _settled(z)
    if stored != 0.0:
        centimetre = storable_altitude_m(z)
        if centimetre != stored:
            stored = _settled(centimetre)
    return stored


def _check_params(item: MissionItem) -> None:
    allowed = _NAN_ALLOWED.get(item.command, set())
    for k, value in enumerate((item.param1, item.param2, item.param3, item.param4), start=1):
        if math.isinf(value) or (math.isnan(value) and k not in allowed):
            raise ItemRefused(_INVALID_PARAM[k - 1], f"param{k} = {value!r} is not a number ArduPilot stores")


def _check_position(item: MissionItem) -> None:
    """ItemRefused for a location ``mavlink_int_to_mission_cmd`` refuses: latitude, longitude (check_lat,
    check_lng), then an altitude that is not a number or beyond LOCATION_ALT_MAX_M."""
    problem = position_problem(item, location=True)  # the shared table: latitude, longitude, NaN altitude
    if problem is not None:
        raise ItemRefused(problem.result, problem.reason)
    _check_altitude_limit(item.z)


def _check_altitude_limit(z: float) -> None:
    """ItemRefused for an altitude (m) at or beyond LOCATION_ALT_MAX_M, as a float32."""
    if abs(f32(z)) >= LOCATION_ALT_MAX_M:
        raise ItemRefused(R.MAV_MISSION_INVALID_PARAM7, f"altitude {z!r} m is not one ArduPilot stores")


def _stored_location(item: MissionItem) -> tuple[int, int, float, int]:
    """(x, y, z, frame) as ``mavlink_int_to_mission_cmd`` keeps a location and ``mission_cmd_to_mavlink_int``
    returns it; ItemRefused for what it refuses."""
    _check_position(item)
    if item.frame in AMSL_FRAMES or item.frame == R.MAV_FRAME_MISSION:
        frame = R.MAV_FRAME_GLOBAL
    elif item.frame in RELATIVE_ALT_FRAMES:
        frame = R.MAV_FRAME_GLOBAL_RELATIVE_ALT
    elif item.frame in TERRAIN_FRAMES:
        frame = R.MAV_FRAME_GLOBAL_TERRAIN_ALT
    else:
        raise ItemRefused(R.MAV_MISSION_UNSUPPORTED_FRAME, f"{item.frame_name} is not a frame ArduPilot stores")
    return item.x, item.y, stored_altitude_m(item.z), frame


def _store_loiter_turns(item: MissionItem, stored: MissionItem) -> MissionItem:
    """LOITER_TURNS packs turns (low byte) and radius (high byte) into one uint16, with two type-specific bits:
    0 < turns < 1 is kept * 256 (bit 1, read back / 256.0); radius > 255 m is kept * 0.1 (bit 0, read back * 10)."""
    turns = f32(item.param1)
    fractional = 0.0 < turns < 1.0
    if fractional:
        turns = f32(turns * 256.0)
    low = c_unsigned(min(255.0, turns), 16)                    # cmd.p1 = MIN(255, param1_stored)
    abs_radius = abs(f32(item.param3))
    tenths = abs_radius > 255.0
    radius = int(min(255.0, abs_radius * 0.1)) if tenths else int(abs_radius)   # abs_radius * 0.1 is a double
    param1 = f32(low / 256.0) if fractional else float(low)
    param3 = float(radius)
    if f32(item.param3) < 0.0:
        param3 = -param3
    if tenths:
        param3 = f32(param3 * 10)
    return zeroed(stored, param1=param1, param3=param3, param4=c_bool(item.param4), x=stored.x, y=stored.y,
                  z=stored.z, frame=stored.frame)


class ArduPlane(Autopilot):
    """ArduPlane's AP_Mission storage and fixed-wing flight rules (see the module docstring)."""

    name = "ardupilot"
    label = "ArduPlane"
    mav_autopilot = R.MAV_AUTOPILOT_ARDUPILOTMEGA
    home_at_seq0 = True
    mission_capacity = 724
    fence_capacity = 84  # AC_PolyFence_loader on a 16 KiB board: 1 kB / 12 bytes a point
    rally_capacity = 50
    loiter_radius_m = WP_LOITER_RAD_M
    takeoff_uses_position = False
    uses_item_acceptance = True
    loiter_altitude_tolerance_m = 5.0  # verify_loiter_to_alt: labs(target alt - current alt) < 500 cm
    mission_current_counts_home = False
    sends_wind = True
    # GCS_Common.cpp send_sys_status: ``if (!fence->sys_status_failed()) control_sensors_health |=
    # MAV_SYS_STATUS_GEOFENCE``, and AC_Fence::sys_status_failed is false while no fence is present ("not failed
    # if not present") or none is breached; present and enabled are set only with a fence enabled.
    geofence_healthy_unless_breached = True
    # Plane::fence_checks_async checks at 3 Hz (333 ms); AC_PolyFence_loader::breached: outside any inclusion
    # zone (FENCE_OPTIONS without INCLUSION_UNION) or inside any exclusion zone; AC_Fence::record_breach sends
    # MSG_FENCE_STATUS on a new breach, GCS_MAVLINK::send_fence_status streams it while the fence is enabled;
    # AC_Fence::print_fence_message("breached", AC_FENCE_TYPE_POLYGON) is "Polygon fence breached" (NOTICE;
    # mission-type circles are part of the polygon fence) and Plane::fence_check sends "Fence breach cleared".
    fence_rules = FenceRules(check_interval_s=1.0 / 3.0, inclusion_union=False, sends_fence_status=True,
                             breach_text="Polygon fence breached", breach_severity=R.MAV_SEVERITY_NOTICE,
                             cleared_text="Fence breach cleared")
    wp_radius_m = WP_RADIUS_M
    mission_rerequest_s = 1.0
    mission_upload_timeout_s = 8.0
    busy_result = R.MAV_MISSION_DENIED
    clear_during_upload_result = R.MAV_MISSION_ERROR
    clear_while_running = False
    empty_upload_keeps_flying = True
    # GCS_MAVLINK_Plane::handle_command_DO_CHANGE_SPEED: MAV_RESULT_FAILED unless the mode is a guided one or AUTO,
    # then plane.do_change_speed(param1, param2, param3) (the mission item's own handler): FAILED when it changes
    # nothing
    speed_command_modes = frozenset({FlightMode.AUTO})
    refuses_idle_speed_command = True

    def store(self, item: MissionItem, count: int) -> MissionItem:
        if item.mission_type != R.MAV_MISSION_TYPE_MISSION:
            return _store_plain(item)  # fence and rally points: kept as sent (AC_PolyFence_loader, AP_Rally)
        _check_params(item)  # sanity_check_params runs before the command switch: NaN/inf first, then UNSUPPORTED
        entry = TABLE.get(item.command)
        if entry is None:
            raise ItemRefused(R.MAV_MISSION_UNSUPPORTED, f"{item.command_name} is not a command ArduPilot stores")
        codecs, in_location = entry
        if item.command == R.MAV_CMD_DO_JUMP:
            target = c_unsigned(item.param1, 16)
            if target == 0 or target >= count:
                raise ItemRefused(R.MAV_MISSION_ERROR, f"DO_JUMP to seq {target} (the upload has {count} items)")
        x = y = 0
        z = 0.0
        frame = R.MAV_FRAME_GLOBAL
        if in_location:
            x, y, z, frame = _stored_location(item)
        elif item.command in XYZ_TABLE:
            x_codec, y_codec, z_codec = XYZ_TABLE[item.command]
            x, y, z = x_codec(item.x), y_codec(item.y), z_codec(item.z)
        p = [codec(value) for codec, value in zip(codecs, (item.param1, item.param2, item.param3, item.param4))]
        stored = zeroed(item, param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=x, y=y, z=z, frame=frame)
        if item.command == R.MAV_CMD_NAV_LOITER_TURNS:
            stored = _store_loiter_turns(item, stored)
        return stored

    def storable(self, item: MissionItem, count: int) -> MissionItem:
        stored = super().storable(item, count)
        if stored.z != 0.0 and TABLE.get(item.command, ((), False))[1]:
            z = storable_altitude_m(item.z)
            if z == stored.z:  # already the centimetre nearest item.z that reads back as itself
                return stored
            return super().storable(stored.with_fields(z=z), count)
        return stored

    def keeps_position(self, item: MissionItem) -> bool:
        """A command stored with its location (``TABLE``: ``mavlink_int_to_mission_cmd`` copies x and y into
        ``cmd.content.location`` after ``check_lat``/``check_lng``, and z into its centimetres, after the
        params' ``sanity_check_params``); DO_JUMP, whose target depends on the count, never is one."""
        return item.mission_type == R.MAV_MISSION_TYPE_MISSION and TABLE.get(item.command, ((), False))[1]

    def storable_position(self, item: MissionItem) -> tuple[int, int, float]:
        _check_position(item)  # the frame is the shape's, already stored
        z = storable_location_altitude_m(item.z)
        if z != item.z:  # ``storable`` stores that centimetre again, and the limit may refuse it (82999.99 m)
            _check_altitude_limit(z)  # all _check_position adds for the same x, y and a z that is a number
        return item.x, item.y, z

    def storable_positions(self, x_e7: np.ndarray, y_e7: np.ndarray, z_m: np.ndarray) -> np.ndarray | None:
        """``storable_position``'s checks as arrays (``_check_position``: check_lat, check_lng, an altitude that is
        a number and, as a float32, within LOCATION_ALT_MAX_M), then each altitude moved to its centimetre
        (``storable_location_altitude_m``), whose limit is checked where it moved."""
        with np.errstate(over="ignore", invalid="ignore"):
            refused = ((x_e7 > 90 * 10**7) | (x_e7 < -90 * 10**7) | (y_e7 > 180 * 10**7) | (y_e7 < -180 * 10**7)
                       | np.isnan(z_m) | (np.abs(z_m.astype(np.float32)) >= LOCATION_ALT_MAX_M))
            if refused.any():
                return None
            stored = np.array([storable_location_altitude_m(z) for z in z_m.tolist()], dtype=float)
            moved = stored != z_m
            if (np.abs(stored[moved].astype(np.float32)) >= LOCATION_ALT_MAX_M).any():
                return None
        return stored

    def home_row(self, lat_e7: int, lon_e7: int, alt_m: float) -> MissionItem:
        """``write_home_to_storage``: a NAV_WAYPOINT at home, absolute altitude, in AP_Mission's centimetres."""
        return MissionItem(seq=0, frame=R.MAV_FRAME_GLOBAL, command=R.MAV_CMD_NAV_WAYPOINT, x=int(lat_e7),
                           y=int(lon_e7), z=stored_altitude_m(alt_m))

    def waypoint_acceptance_m(self, stored: MissionItem, turn_deg: float, l1_distance_m: float) -> float:
        if stored.param2 > 0.0:
            return stored.param2
        if stored.param3 > 0.0:
            return 0.0  # a pass-by waypoint is accepted at its (moved) finish line only
        distance = min(self.wp_radius_m, l1_distance_m)
        turn = abs(turn_deg)
        return distance * turn / 90.0 if turn < 90.0 else distance

    def waypoint_pass_by_m(self, stored: MissionItem) -> float:
        return stored.param3 if stored.command == R.MAV_CMD_NAV_WAYPOINT else 0.0

    def loiter_circle(self, stored: MissionItem) -> tuple[float, int]:
        if stored.command == R.MAV_CMD_NAV_LOITER_TIME:  # "mission radius is always aparm.loiter_radius"
            signed = self.loiter_radius_m * (-1.0 if stored.param3 < 0.0 else 1.0)
        elif stored.command == R.MAV_CMD_NAV_LOITER_TO_ALT:
            signed = stored.param2
        else:
            signed = stored.param3
        radius = abs(signed) if abs(signed) >= 1.0 else self.loiter_radius_m
        return radius, (1 if signed < 0.0 else -1)

    def loiter_exit_on_heading(self, stored: MissionItem) -> bool:
        return stored.command in _LOITERS and stored.command != R.MAV_CMD_NAV_LOITER_UNLIM

    def speed_request(self, stored: MissionItem) -> SpeedRequest | None:
        if stored.command != R.MAV_CMD_DO_CHANGE_SPEED:
            return None
        speed_type, speed = int(stored.param1), stored.param2
        if speed == -2.0:
            return SpeedRequest(to_default=True)
        if speed <= 0.0:
            return None
        if speed_type == 0:
            return SpeedRequest(airspeed_m_s=speed)
        if speed_type == 1:
            return SpeedRequest(min_groundspeed_m_s=speed)
        return None

    def custom_mode(self, mode: FlightMode) -> int:
        return _MODES[mode]

    def set_mode_params(self, mode: FlightMode) -> tuple[float, float, float]:
        return float(R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(_MODES[mode]), 0.0

    def mode_of(self, base_mode: float, custom: float, sub: float) -> FlightMode | None:
        if not int(base_mode) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return FlightMode.AUTO if int(base_mode) & R.MAV_MODE_FLAG_AUTO_ENABLED else None
        return next((mode for mode, number in _MODES.items() if number == int(custom)), None)


def _store_plain(item: MissionItem) -> MissionItem:
    """A fence or rally item as a float32 round trip keeps it (``current`` 0)."""
    return zeroed(item, param1=f32(item.param1), param2=f32(item.param2), param3=f32(item.param3),
                  param4=f32(item.param4), x=item.x, y=item.y, z=f32(item.z), frame=item.frame,
                  autocontinue=item.autocontinue)


ARDUPLANE = ArduPlane()
