"""PX4 fixed wing: how it stores, numbers and flies a mission (read from the firmware, cited by function).

Sources (PX4/PX4-Autopilot): ``src/modules/mavlink/mavlink_mission.cpp`` at 002f10c5
(``parse_mavlink_mission_item``, ``format_mavlink_mission_item``), ``src/modules/navigator/mission_block.cpp``
at 0033384b (``is_mission_item_reached``) and the navigator's parameters (NAV_ACC_RAD 10 m, NAV_LOITER_RAD 80 m).

Storage, per field:

- no home row: seq 0 is the first item;
- global-frame items (frames GLOBAL, GLOBAL_RELATIVE_ALT and their ``_INT`` variants) keep lat/lon (degE7, as a
  double: exact), the altitude as a float32 and the frame as "relative or not": a MISSION_REQUEST_INT download
  returns GLOBAL_INT (5) or GLOBAL_RELATIVE_ALT_INT (6). Each command keeps the fields ``mission_item_s`` has for
  it (float32), the rest reads back 0; a yaw is kept as ``wrap_2pi(radians(param4))`` and read back in
  degrees, so NaN stays NaN and -90 reads back 270;
- MAV_FRAME_MISSION items keep their seven params as sent (float32; x/y rounded), DO_JUMP's target and repeat
  count in uint16 fields (a repeat of -1, "forever", does not survive: it reads back 0);
- refused: any other frame (terrain frames too: UNSUPPORTED_FRAME) and any command the parser does not know
  (UNSUPPORTED), among them LOITER_TURNS and SPLINE_WAYPOINT, and RTL in a global frame.

Flying (fixed wing): a waypoint is reached within max(NAV_ACC_RAD, the path controller's switch distance, i.e.
the L1 distance) or once past it; the item's own acceptance radius is ignored (``is_mission_item_reached``
uses it for rotary wings only). Loiters fly their radius, NAV_LOITER_RAD when 0. NAV_TAKEOFF climbs toward
the item's position. DO_CHANGE_SPEED sets the airspeed (type 0) or ground speed (type 1) target. MISSION_CURRENT
counts every item. Capacity: the dataman's mission area (DM_KEY_WAYPOINTS_OFFBOARD, 2000 items by default).

The mission protocol (``mavlink_mission.cpp`` at 002f10c5, ``mavlink_mission.h``):

- ``send()``: in GETLIST the pending item is requested again after ``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``
  (250 ms) since the last message sent; ``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT`` (5 s) without a received
  message ends the transfer ("Operation timeout");
- ``handle_mission_count`` in GETLIST from another partner: MAV_MISSION_ERROR ("Request from another partner
  while receiveing. Ignore"), the upload goes on; from the partner with nothing received yet: the request is
  sent again ("looks like our MISSION_REQUEST was lost");
- ``handle_mission_item_both``: an item for another seq is ignored; after the transfer, a repeat of the last
  item is acknowledged ACCEPTED again;
- ``handle_mission_clear_all`` while idle clears whatever is flown (``update_active_mission(..., 0, 0, 0)``);
  while busy it is ignored ("IGN CLEAR CMD: Busy"); a MISSION_COUNT of 0 clears the same way. With an empty
  mission a flying vehicle loiters (PX4 user guide, ``flight_modes/mission.md``: "If no mission is stored, or
  if PX4 has finished executing all mission commands ... If flying the vehicle will loiter").
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mavlink_mission.autopilots.model import (
    Autopilot,
    FenceRules,
    FlightMode,
    ItemRefused,
    R,
    SpeedRequest,
    c_bool,
    c_unsigned,
    f32,
    zeroed,
)
from mavlink_mission.frames import AMSL_FRAMES, RELATIVE_ALT_FRAMES
from mavlink_mission.item import MissionItem

NAV_ACC_RAD_M = 10.0
"""PX4's NAV_ACC_RAD default (m)."""
NAV_LOITER_RAD_M = 80.0
"""PX4's NAV_LOITER_RAD default (m)."""
NAV_FW_ALT_RAD_M = 10.0
"""PX4's NAV_FW_ALT_RAD default (m): a fixed wing's altitude acceptance radius (``get_altitude_acceptance_radius``)."""

_F = np.float32


def _yaw_deg(param4: float) -> float:
    """``math::degrees(wrap_2pi(math::radians(param4)))`` in float32."""
    v = _F(param4)
    if np.isnan(v):
        return math.nan
    rad = v * _F(math.pi / 180.0)
    two_pi = _F(2.0 * math.pi)
    rad = _F(rad - two_pi * _F(np.floor(rad / two_pi)))
    return float(_F(rad * _F(180.0 / math.pi)))


def _zero(_v: float) -> float:
    return 0.0


def _float(value: float) -> float:
    return f32(value)


# global-frame commands: param1..4 read back (parse_mavlink_mission_item -> format_mavlink_mission_item)
GLOBAL_TABLE = {
    R.MAV_CMD_NAV_WAYPOINT: (_float, _float, _zero, _yaw_deg),
    R.MAV_CMD_NAV_LOITER_UNLIM: (_zero, _zero, _float, _yaw_deg),
    R.MAV_CMD_NAV_LOITER_TIME: (_float, c_bool, _float, c_bool),
    R.MAV_CMD_NAV_LAND: (_zero, _float, _zero, _yaw_deg),
    R.MAV_CMD_NAV_TAKEOFF: (_zero, _zero, _zero, _yaw_deg),
    R.MAV_CMD_NAV_LOITER_TO_ALT: (c_bool, _float, _zero, c_bool),
    R.MAV_CMD_NAV_VTOL_TAKEOFF: (_zero, _zero, _zero, _yaw_deg),
    R.MAV_CMD_NAV_VTOL_LAND: (_zero, _zero, _zero, _yaw_deg),
}
# MAV_FRAME_MISSION commands PX4 parses (params kept as sent)
MISSION_FRAME_COMMANDS = frozenset({
    R.MAV_CMD_DO_JUMP, R.MAV_CMD_DO_CHANGE_SPEED, R.MAV_CMD_DO_SET_HOME, R.MAV_CMD_DO_LAND_START,
    R.MAV_CMD_DO_TRIGGER_CONTROL, R.MAV_CMD_DO_DIGICAM_CONTROL, R.MAV_CMD_DO_MOUNT_CONFIGURE,
    R.MAV_CMD_DO_MOUNT_CONTROL, R.MAV_CMD_IMAGE_START_CAPTURE, R.MAV_CMD_IMAGE_STOP_CAPTURE,
    R.MAV_CMD_VIDEO_START_CAPTURE, R.MAV_CMD_VIDEO_STOP_CAPTURE, R.MAV_CMD_DO_CONTROL_VIDEO,
    R.MAV_CMD_DO_SET_CAM_TRIGG_DIST, R.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL, R.MAV_CMD_SET_CAMERA_MODE,
    R.MAV_CMD_DO_VTOL_TRANSITION, R.MAV_CMD_NAV_DELAY, R.MAV_CMD_NAV_RETURN_TO_LAUNCH, R.MAV_CMD_CONDITION_DELAY,
    R.MAV_CMD_CONDITION_DISTANCE, R.MAV_CMD_DO_WINCH, R.MAV_CMD_DO_GRIPPER,
})
# PX4 custom_mode = main_mode << 16 | sub_mode << 24 (px4_custom_mode.h): MANUAL 1, AUTO 4 with sub modes
_MAIN_MANUAL, _MAIN_AUTO = 1, 4
_AUTO_SUB = {FlightMode.LOITER: 3, FlightMode.AUTO: 4, FlightMode.RTL: 5}
_LOITERS = frozenset({R.MAV_CMD_NAV_LOITER_UNLIM, R.MAV_CMD_NAV_LOITER_TIME, R.MAV_CMD_NAV_LOITER_TO_ALT})


class Px4FixedWing(Autopilot):
    """PX4's mission storage and fixed-wing flight rules (see the module docstring)."""

    name = "px4"
    label = "PX4"
    mav_autopilot = R.MAV_AUTOPILOT_PX4
    home_at_seq0 = False
    mission_capacity = 2000
    fence_capacity = 64
    rally_capacity = 8
    loiter_radius_m = NAV_LOITER_RAD_M
    loiter_altitude_tolerance_m = NAV_FW_ALT_RAD_M
    takeoff_uses_position = True
    takeoff_min_distance_m = 10.0  # FixedWingModeManager::control_auto_takeoff: distance_to_takeoff_wp > 10.f
    mission_current_counts_home = False
    sends_wind = False
    # src/modules/mavlink/streams/SYS_STATUS.hpp fills its bits from the health report, one fillOutComponent per
    # component, and has none for MAV_SYS_STATUS_GEOFENCE: the bit is never set.
    geofence_healthy_unless_breached = False
    # Geofence::isInsidePolygonOrCircle: inside the union of the inclusion zones and outside every exclusion zone;
    # Navigator::geofence_breach_check sends mavlink_log_critical "Geofence violation" once per violation (reset
    # when back inside) and no message when it ends; PX4 has no FENCE_STATUS stream (src/modules/mavlink/streams).
    # The navigator checks on its position updates; 0.1 s here (the simulated position rate).
    fence_rules = FenceRules(check_interval_s=0.1, inclusion_union=True, sends_fence_status=False,
                             breach_text="Geofence violation", breach_severity=R.MAV_SEVERITY_CRITICAL,
                             cleared_text=None)
    mission_rerequest_s = 0.25
    mission_upload_timeout_s = 5.0
    busy_result = R.MAV_MISSION_ERROR
    clear_during_upload_result = None
    clear_while_running = True
    empty_upload_keeps_flying = False
    # Navigator::run, VEHICLE_CMD_DO_CHANGE_SPEED: param2 > FLT_EPSILON sets the cruising speed (else it resets it
    # and the throttle), in any mode, and the command is always acknowledged VEHICLE_CMD_RESULT_ACCEPTED
    speed_command_modes = frozenset(FlightMode)
    refuses_idle_speed_command = False

    def store(self, item: MissionItem, count: int) -> MissionItem:
        if item.mission_type != R.MAV_MISSION_TYPE_MISSION:
            return zeroed(item, param1=f32(item.param1), param2=f32(item.param2), param3=f32(item.param3),
                          param4=f32(item.param4), x=item.x, y=item.y, z=f32(item.z), frame=item.frame,
                          autocontinue=item.autocontinue)
        if item.frame in AMSL_FRAMES or item.frame in RELATIVE_ALT_FRAMES:
            codecs = GLOBAL_TABLE.get(item.command)
            if codecs is None:
                raise ItemRefused(R.MAV_MISSION_UNSUPPORTED,
                                  f"{item.command_name} in a global frame is not a command PX4's mission parser knows")
            frame = R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if item.frame in RELATIVE_ALT_FRAMES else R.MAV_FRAME_GLOBAL_INT
            p = [c(v) for c, v in zip(codecs, (item.param1, item.param2, item.param3, item.param4))]
            return zeroed(item, param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=item.x, y=item.y,
                          z=f32(item.z), frame=frame, autocontinue=item.autocontinue)
        if item.frame == R.MAV_FRAME_MISSION:
            if item.command not in MISSION_FRAME_COMMANDS:
                raise ItemRefused(R.MAV_MISSION_UNSUPPORTED,
                                  f"{item.command_name} is not a command PX4's mission parser knows")
            p = [f32(item.param1), f32(item.param2), f32(item.param3), f32(item.param4)]
            if item.command == R.MAV_CMD_DO_JUMP:
                p[0], p[1] = float(c_unsigned(item.param1, 16)), float(c_unsigned(item.param2, 16))
            return zeroed(item, param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=item.x, y=item.y,
                          z=f32(item.z), frame=R.MAV_FRAME_MISSION, autocontinue=item.autocontinue)
        raise ItemRefused(R.MAV_MISSION_UNSUPPORTED_FRAME, f"{item.frame_name} is not a frame PX4 stores")

    def keeps_position(self, item: MissionItem) -> bool:
        """A global-frame command of ``GLOBAL_TABLE``: ``parse_mavlink_mission_item`` copies x and y (degE7)
        into ``mission_item.lat/lon`` as they come, whatever they are, and z into the float altitude."""
        return (item.mission_type == R.MAV_MISSION_TYPE_MISSION and item.command in GLOBAL_TABLE
                and (item.frame in AMSL_FRAMES or item.frame in RELATIVE_ALT_FRAMES))

    def storable_position(self, item: MissionItem) -> tuple[int, int, float]:
        return item.x, item.y, f32(item.z)  # lat/lon as sent, altitude the float32 it came as

    def storable_positions(self, x_e7: np.ndarray, y_e7: np.ndarray, z_m: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore"):  # beyond float32: the infinity ``f32`` gives
            return z_m.astype(np.float32).astype(float)

    def home_row(self, lat_e7: int, lon_e7: int, alt_m: float) -> MissionItem:
        raise ValueError("PX4 keeps no home row in the mission")

    def in_own_frame(self, item: MissionItem) -> MissionItem:
        """A command PX4 parses only in MAV_FRAME_MISSION (RTL, DO_CHANGE_SPEED, DO_JUMP, DO_LAND_START, camera
        and gimbal commands) but written in a global frame, as ArduPilot tools write it, is moved to
        MAV_FRAME_MISSION with x = y = z = 0, as QGroundControl writes it for PX4: none of them has a position
        PX4 reads (``parse_mavlink_mission_item``; DO_LAND_START is a marker)."""
        if (item.mission_type == R.MAV_MISSION_TYPE_MISSION and item.command in MISSION_FRAME_COMMANDS
                and item.command not in GLOBAL_TABLE and item.frame != R.MAV_FRAME_MISSION):
            return replace(item, frame=R.MAV_FRAME_MISSION, x=0, y=0, z=0.0)
        return item

    def waypoint_acceptance_m(self, stored: MissionItem, turn_deg: float, l1_distance_m: float) -> float:
        return max(NAV_ACC_RAD_M, l1_distance_m)

    def loiter_circle(self, stored: MissionItem) -> tuple[float, int]:
        signed = stored.param2 if stored.command == R.MAV_CMD_NAV_LOITER_TO_ALT else stored.param3
        if not math.isfinite(signed):
            signed = 0.0
        radius = abs(signed) if abs(signed) >= 1.0 else self.loiter_radius_m
        return radius, (1 if signed < 0.0 else -1)

    def loiter_exit_on_heading(self, stored: MissionItem) -> bool:
        # exit heading enforced only with force_heading (LOITER_TIME param2, LOITER_TO_ALT param1)
        if stored.command == R.MAV_CMD_NAV_LOITER_TIME:
            return stored.param2 > 0.0
        if stored.command == R.MAV_CMD_NAV_LOITER_TO_ALT:
            return stored.param1 > 0.0
        return False

    def speed_request(self, stored: MissionItem) -> SpeedRequest | None:
        if stored.command != R.MAV_CMD_DO_CHANGE_SPEED or not (math.isfinite(stored.param1)
                                                              and math.isfinite(stored.param2)):  # NaN: no case
            return None
        if stored.param2 == -2.0:
            return SpeedRequest(to_default=True)
        if stored.param2 <= 0.0 or int(stored.param1) not in (0, 1):
            return None
        return SpeedRequest(airspeed_m_s=stored.param2)  # a fixed wing flies a ground-speed target as airspeed

    def custom_mode(self, mode: FlightMode) -> int:
        if mode == FlightMode.MANUAL:
            return _MAIN_MANUAL << 16
        return (_MAIN_AUTO << 16) | (_AUTO_SUB[mode] << 24)

    def set_mode_params(self, mode: FlightMode) -> tuple[float, float, float]:
        if mode == FlightMode.MANUAL:
            return float(R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(_MAIN_MANUAL), 0.0
        return float(R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(_MAIN_AUTO), float(_AUTO_SUB[mode])

    def mode_of(self, base_mode: float, custom: float, sub: float) -> FlightMode | None:
        if not int(base_mode) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return FlightMode.AUTO if int(base_mode) & R.MAV_MODE_FLAG_AUTO_ENABLED else None
        if int(custom) == _MAIN_MANUAL:
            return FlightMode.MANUAL
        if int(custom) == _MAIN_AUTO:
            return next((mode for mode, number in _AUTO_SUB.items() if number == int(sub)), None)
        return None


PX4_FIXED_WING = Px4FixedWing()
