"""How real autopilots store, number, accept and fly mission items: one table per autopilot.

The simulated vehicle (``sitl_bridge``) stores and flies items through these tables, and the ground station
(``gcs_planner``) predicts through the same tables what a vehicle will hold and fly, so that it can emit items
that survive storage unchanged and verify a read-back field by field. The tables are read from the firmware
sources, cited in each module: ArduPlane (``ardupilot``) and PX4 fixed-wing (``px4``).

    autopilot = autopilot_named("ardupilot")
    stored = autopilot.store(item)          # the item exactly as the vehicle will send it back, or ItemRefused
    autopilot.waypoint_acceptance_m(stored, turn_deg=60.0, l1_distance_m=50.0)

Both ends of the link agree on this knowledge; the tables themselves are checked in the tests against values
worked out by hand from the firmware's C code (a float32 product truncated to centimetres, a radius truncated
to a byte, ...), not against themselves.
"""
from __future__ import annotations

from mavlink_mission.autopilots.model import (
    Autopilot,
    FenceRules,
    FlightMode,
    ItemRefused,
    SpeedRequest,
)
from mavlink_mission.autopilots.ardupilot import ARDUPLANE
from mavlink_mission.autopilots.px4 import PX4_FIXED_WING
from mavlink_mission.autopilots.generic import GENERIC

AUTOPILOTS = {ARDUPLANE.name: ARDUPLANE, PX4_FIXED_WING.name: PX4_FIXED_WING}
"""Every autopilot personality by name (``--autopilot ardupilot|px4``)."""
AUTOPILOT_NAMES = tuple(AUTOPILOTS)


def autopilot_named(name: str) -> Autopilot:
    """The autopilot called ``name`` (``ardupilot`` or ``px4``); ValueError naming the choices otherwise."""
    try:
        return AUTOPILOTS[name]
    except KeyError:
        raise ValueError(f"unknown autopilot {name!r}; choose one of {', '.join(AUTOPILOT_NAMES)}") from None


def autopilot_of_heartbeat(mav_autopilot: int) -> Autopilot:
    """The autopilot whose HEARTBEAT reports ``mav_autopilot`` (MAV_AUTOPILOT); GENERIC for any other."""
    for autopilot in AUTOPILOTS.values():
        if autopilot.mav_autopilot == mav_autopilot:
            return autopilot
    return GENERIC


__all__ = ["AUTOPILOTS", "AUTOPILOT_NAMES", "ARDUPLANE", "GENERIC", "PX4_FIXED_WING", "Autopilot", "FenceRules",
           "FlightMode", "ItemRefused", "SpeedRequest", "autopilot_named", "autopilot_of_heartbeat"]
