"""The vehicle's own copy of a mission item: the fields of MISSION_ITEM_INT, and the edge conversions.

Items are stored exactly as received over MAVLink (latitude/longitude as degE7 integers for global frames,
metres * 1e4 for local frames), so a download returns what was uploaded. A legacy float MISSION_ITEM is
converted once, on arrival.
"""
from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

# frames whose x/y are latitude/longitude (the float ones carry degrees in MISSION_ITEM)
GLOBAL_FRAMES = frozenset({
    mavlink2.MAV_FRAME_GLOBAL,
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink2.MAV_FRAME_GLOBAL_INT,
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
# global frames whose altitude is relative to home (terrain frames are treated as relative: no terrain model)
RELATIVE_ALT_FRAMES = frozenset({
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
LOCAL_FRAMES = frozenset({mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_ENU})


@dataclass(frozen=True)
class VehicleMissionItem:
    """One stored item, field for field as MISSION_ITEM_INT (common.xml), without the target ids.

    ``x``/``y``: latitude/longitude in degE7 for global frames, metres * 1e4 for local frames; ``z``: metres
    in the item's frame; ``mission_type``: a MAV_MISSION_TYPE value.
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = 0


def item_from_message(msg: mavlink2.MAVLink_message) -> VehicleMissionItem:
    """A stored item from a received MISSION_ITEM_INT, or from a legacy float MISSION_ITEM.

    Legacy global items carry degrees; they are rounded to degE7 (local ones: metres, scaled by 1e4).
    """
    if msg.get_type() == "MISSION_ITEM":
        x = int(round(msg.x * 1e7)) if msg.frame in GLOBAL_FRAMES else int(round(msg.x * 1e4))
        y = int(round(msg.y * 1e7)) if msg.frame in GLOBAL_FRAMES else int(round(msg.y * 1e4))
    else:
        x, y = int(msg.x), int(msg.y)
    return VehicleMissionItem(
        seq=int(msg.seq), frame=int(msg.frame), command=int(msg.command), current=int(msg.current),
        autocontinue=int(msg.autocontinue), param1=float(msg.param1), param2=float(msg.param2),
        param3=float(msg.param3), param4=float(msg.param4), x=x, y=y, z=float(msg.z),
        mission_type=int(getattr(msg, "mission_type", 0) or 0),
    )


def item_to_message(item: VehicleMissionItem, target_system: int, target_component: int
                    ) -> mavlink2.MAVLink_mission_item_int_message:
    """The MISSION_ITEM_INT that sends ``item`` to (target_system, target_component)."""
    return mavlink2.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, item.current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z, item.mission_type,
    )
