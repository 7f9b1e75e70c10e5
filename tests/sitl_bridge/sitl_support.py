"""Helpers for sitl_bridge tests: free loopback ports, a minimal ground-station client, mission items."""
import time

from pymavlink.dialects.v20 import common as m2

from mavlink_mission.geodesy import enu_to_geodetic, EnuOrigin
from loopback import free_port  # noqa: F401 - re-exported for the vehicle tests

HOME = EnuOrigin(47.397742, 8.545594, 488.0)


def mission_items(points, alt=50.0, target=(1, 1), home_row=True, acceptance_m=0.0):
    """MISSION_ITEM_INT waypoints at ENU ``points`` (m) around HOME, relative altitude ``alt``, acceptance
    radius (param2) ``acceptance_m``; with ``home_row`` (ArduPilot numbering) a home item comes first, at seq 0."""
    items = []
    if home_row:
        items.append(m2.MAVLink_mission_item_int_message(
            target[0], target[1], 0, m2.MAV_FRAME_GLOBAL, m2.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
            round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), HOME.alt_m, 0))
    for e, n in points:
        lat, lon, _ = enu_to_geodetic(e, n, alt, HOME)
        items.append(m2.MAVLink_mission_item_int_message(
            target[0], target[1], len(items), m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m2.MAV_CMD_NAV_WAYPOINT, 0, 1,
            0.0, acceptance_m, 0.0, 0.0, round(float(lat) * 1e7), round(float(lon) * 1e7), alt, 0))
    return items


def recv(conn, types, timeout=5.0, condition=None):
    """The next message of one of ``types`` (matching ``condition``) within ``timeout`` s, else None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=types, blocking=True, timeout=min(0.2, max(deadline - time.monotonic(), 0.01)))
        if msg is not None and (condition is None or condition(msg)):
            return msg
    return None


def upload(conn, items, timeout=5.0):
    """Upload ``items`` as a GCS would; returns the final MISSION_ACK (or None on silence)."""
    conn.mav.send(m2.MAVLink_mission_count_message(1, 1, len(items), 0))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = recv(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout=1.0)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg
        conn.mav.send(items[msg.seq])
    return None


def download(conn, timeout=5.0):
    """Download the mission; list of MISSION_ITEM_INT (or None on failure)."""
    conn.mav.send(m2.MAVLink_mission_request_list_message(1, 1, 0))
    cnt = recv(conn, ["MISSION_COUNT"], timeout)
    if cnt is None:
        return None
    got = []
    for seq in range(cnt.count):
        conn.mav.send(m2.MAVLink_mission_request_int_message(1, 1, seq, 0))
        item = recv(conn, ["MISSION_ITEM_INT"], timeout, condition=lambda m, s=seq: m.seq == s)
        if item is None:
            return None
        got.append(item)
    conn.mav.send(m2.MAVLink_mission_ack_message(1, 1, 0, 0))
    return got


def command(conn, cmd, *params, timeout=5.0):
    """Send COMMAND_LONG ``cmd``; returns its COMMAND_ACK result (or None)."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.send(m2.MAVLink_command_long_message(1, 1, cmd, 0, *p))
    ack = recv(conn, ["COMMAND_ACK"], timeout, condition=lambda m: m.command == cmd)
    return None if ack is None else ack.result
