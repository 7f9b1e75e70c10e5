"""The MAVLink vocabulary the ground station and the simulated vehicle share, and nothing of either.

- :mod:`mavlink_mission.item`: the mission item (exactly MISSION_ITEM_INT's fields), its validity and its
  conversions to and from MAVLink messages;
- :mod:`mavlink_mission.frames`: MAV_FRAME families and what their altitude is measured from;
- :mod:`mavlink_mission.geodesy`: WGS-84 <-> local ENU about an origin, compass headings <-> course angles;
- :mod:`mavlink_mission.wind`: a steady wind in MAVLink's convention and in ENU;
- :mod:`mavlink_mission.fence`: fence items (mission_type FENCE) as zones, and their plane geometry;
- :mod:`mavlink_mission.connection`: a MAVLink 2 connection with a codec of its own;
- :mod:`mavlink_mission.signing`: MAVLink 2 signing keys.
"""
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import InvalidItemError, MissionItem, validate_item

__all__ = ["EnuOrigin", "InvalidItemError", "MissionItem", "validate_item"]
