"""Opening a MAVLink 2 connection that owns its codec: the ground station and the simulated vehicle alike.

pymavlink's ``mavlink_connection`` builds its codec from a process-wide dialect module, which it switches to
MAVLink 2 by setting the ``MAVLINK20`` environment variable when it first sees a MAVLink 2 frame. A
connection opened here gets its own MAVLink 2 ``ardupilotmega`` codec (which includes ``common``) at once and
never touches that global state, so importing or using this project leaves other pymavlink users alone.
"""
from __future__ import annotations

from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2


def open_connection(url: str, *, system_id: int, component_id: int, baud: int = 57600) -> Any:
    """A pymavlink connection for ``url`` (udpin:, udpout:, tcp:, tcpin:, a serial device at ``baud``)
    speaking MAVLink 2 as (``system_id``, ``component_id``), with a codec of its own.

    Raises what pymavlink raises for a connection that cannot be opened (OSError, ValueError, ImportError
    for a serial device without pyserial).
    """
    conn = mavutil.mavlink_connection(url, baud=baud, source_system=system_id, source_component=component_id)
    conn.mav = mavlink2.MAVLink(conn, srcSystem=system_id, srcComponent=component_id)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False  # never let pymavlink's auto-detection switch the global dialect
    return conn


def local_port(conn: Any) -> int:
    """The local port a UDP or TCP connection is bound to (e.g. after opening ``udpin:127.0.0.1:0``)."""
    return int(conn.port.getsockname()[1])
