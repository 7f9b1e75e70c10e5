"""Telemetry messages built from the vehicle's state: the one place SI/ENU turns into MAVLink units.

Pure functions: state in, pymavlink message out. MAVLink conventions: degE7 positions, millimetres of
altitude, NED velocities in cm/s, compass headings (centi)degrees, roll positive right wing down.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.geodesy import EnuOrigin, psi_to_heading_deg, wrap_angle
from sitl_bridge.flight_model import FlightParams, FlightState, bank_angle, ground_velocity

CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
_SENSORS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink2.MAV_SYS_STATUS_SENSOR_GPS)


@dataclass(frozen=True)
class Snapshot:
    """What telemetry reports: flight state, parameters (for the wind), home, whether airborne."""

    state: FlightState
    params: FlightParams
    home: EnuOrigin
    flying: bool


def time_boot_ms(sim_time: float) -> int:
    """Simulated time since boot (s) as MAVLink's uint32 milliseconds."""
    return int(round(sim_time * 1000.0)) & 0xFFFFFFFF


def _ground_vel(snap: Snapshot) -> tuple[float, float]:
    return ground_velocity(snap.state, snap.params) if snap.flying else (0.0, 0.0)


def global_position_int(snap: Snapshot, sim_time: float) -> mavlink2.MAVLink_global_position_int_message:
    """GLOBAL_POSITION_INT: position (degE7, mm AMSL and above home), NED velocity (cm/s), heading (cdeg)."""
    s = snap.state
    lat, lon, alt = snap.home.point_to_geodetic(s.x, s.y, s.z)
    ve, vn = _ground_vel(snap)
    vz = s.climb_rate if snap.flying else 0.0
    return mavlink2.MAVLink_global_position_int_message(
        time_boot_ms(sim_time), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0)),
        int(round(s.z * 1000.0)), int(round(vn * 100.0)), int(round(ve * 100.0)), int(round(-vz * 100.0)),
        int(round(psi_to_heading_deg(s.psi) * 100.0)) % 36000)


def attitude(snap: Snapshot, sim_time: float) -> mavlink2.MAVLink_attitude_message:
    """ATTITUDE (rad, rad/s, NED body convention): roll = -bank of a CCW turn, yaw = compass heading."""
    s = snap.state
    accel = s.lateral_accel if snap.flying else 0.0
    roll = -bank_angle(accel)
    pitch = math.atan2(s.climb_rate, max(s.airspeed, 1e-3)) if snap.flying else 0.0
    yaw = wrap_angle(math.pi / 2.0 - s.psi)
    yaw_rate = -accel / max(s.airspeed, 1e-3) if snap.flying else 0.0
    return mavlink2.MAVLink_attitude_message(time_boot_ms(sim_time), roll, pitch, yaw, 0.0, 0.0, yaw_rate)


def vfr_hud(snap: Snapshot) -> mavlink2.MAVLink_vfr_hud_message:
    """VFR_HUD: airspeed and ground speed (m/s), heading (deg), throttle (%), altitude AMSL (m), climb (m/s)."""
    s = snap.state
    ve, vn = _ground_vel(snap)
    return mavlink2.MAVLink_vfr_hud_message(
        s.airspeed if snap.flying else 0.0, math.hypot(ve, vn), int(round(psi_to_heading_deg(s.psi))) % 360,
        50 if snap.flying else 0, snap.home.alt_m + s.z, s.climb_rate if snap.flying else 0.0)


def home_position(home: EnuOrigin, sim_time: float) -> mavlink2.MAVLink_home_position_message:
    """HOME_POSITION of ``home`` (degE7, mm); local position 0 (home is the local origin)."""
    return mavlink2.MAVLink_home_position_message(
        int(round(home.lat_deg * 1e7)), int(round(home.lon_deg * 1e7)), int(round(home.alt_m * 1000.0)),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(sim_time * 1e6))


def wind(east_m_s: float, north_m_s: float) -> mavlink2.MAVLink_wind_message:
    """ArduPilot's WIND (#168) of an air velocity (east, north) m/s: the direction it blows *from* in degrees
    (-180..180, as ArduPilot's ``send_wind`` computes ``degrees(atan2(-wind.y, -wind.x))`` in NED) and speed."""
    direction = math.degrees(math.atan2(-east_m_s, -north_m_s))
    return mavlink2.MAVLink_wind_message(direction, math.hypot(east_m_s, north_m_s), 0.0)


def wind_cov(east_m_s: float, north_m_s: float, sim_time: float, speed_sigma_m_s: float
             ) -> mavlink2.MAVLink_wind_cov_message:
    """WIND_COV (#231): the air velocity in NED (wind_x north, wind_y east, wind_z down; m/s), the horizontal
    variance and accuracy from the estimate's error, altitude unknown (NaN)."""
    return mavlink2.MAVLink_wind_cov_message(int(sim_time * 1e6), north_m_s, east_m_s, 0.0,
                                             speed_sigma_m_s**2, 0.0, math.nan, speed_sigma_m_s, 0.0)


def sys_status(geofence_present: bool = False, geofence_enabled: bool = False,
               geofence_healthy: bool = False) -> mavlink2.MAVLink_sys_status_message:
    """SYS_STATUS: sensors present and healthy, a full simulated battery, and the MAV_SYS_STATUS_GEOFENCE bits as
    ArduPilot sets them (``AC_Fence::sys_status_present/enabled/failed``): present with a fence, enabled unless
    its action is report-only, healthy while none is breached, a fence or not
    (``Autopilot.geofence_healthy_unless_breached``)."""
    fence = mavlink2.MAV_SYS_STATUS_GEOFENCE
    present = _SENSORS | (fence if geofence_present else 0)
    enabled = _SENSORS | (fence if geofence_enabled else 0)
    health = _SENSORS | (fence if geofence_healthy else 0)
    return mavlink2.MAVLink_sys_status_message(present, enabled, health, 100, 12600, -1, 100, 0, 0, 0, 0, 0, 0)


def autopilot_version(uid: int) -> mavlink2.MAVLink_autopilot_version_message:
    """AUTOPILOT_VERSION with MISSION_INT, MAVLINK2, COMMAND_INT, fence and rally capabilities."""
    return mavlink2.MAVLink_autopilot_version_message(
        CAPABILITIES, 0x01000000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid & 0xFFFFFFFFFFFFFFFF, [0] * 18)


def heartbeat(mav_type: int, autopilot: int, base_mode: int, custom_mode: int, armed: bool
              ) -> mavlink2.MAVLink_heartbeat_message:
    """HEARTBEAT of the vehicle (system status ACTIVE when armed, STANDBY otherwise)."""
    status = mavlink2.MAV_STATE_ACTIVE if armed else mavlink2.MAV_STATE_STANDBY
    return mavlink2.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode, status, 3)
