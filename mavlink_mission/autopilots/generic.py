"""Any other autopilot: what the MAVLink mission protocol itself promises, and nothing more.

For a vehicle whose HEARTBEAT names neither ArduPilot nor PX4 (MAVSDK's MissionRawServer, for one), the ground
station assumes what common.xml guarantees: no home row; every field of MISSION_ITEM_INT kept as sent (params
and z as the float32 they travel as); ``current`` read back 0. It is never a vehicle personality: the
simulated vehicle is always ArduPlane or PX4.
"""
from __future__ import annotations

from mavlink_mission.autopilots.model import Autopilot, FlightMode, R, f32, zeroed
from mavlink_mission.item import MissionItem


class GenericAutopilot(Autopilot):
    """Items kept as sent; the protocol's base-mode AUTO for mission mode."""

    name = "generic"
    label = "a MAVLink autopilot"
    mav_autopilot = R.MAV_AUTOPILOT_GENERIC
    home_at_seq0 = False
    mission_capacity = 2000

    def store(self, item: MissionItem, count: int) -> MissionItem:
        return zeroed(item, param1=f32(item.param1), param2=f32(item.param2), param3=f32(item.param3),
                      param4=f32(item.param4), x=item.x, y=item.y, z=f32(item.z), frame=item.frame,
                      autocontinue=item.autocontinue)

    def set_mode_params(self, mode: FlightMode) -> tuple[float, float, float]:
        return float(R.MAV_MODE_FLAG_AUTO_ENABLED), 0.0, 0.0


GENERIC = GenericAutopilot()
