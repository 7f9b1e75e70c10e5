"""Verification by read-back: what the vehicle should hold, as its autopilot stores it, field by field.

A read-back never equals what was sent on a real autopilot (ArduPlane keeps no hold time or yaw on a
waypoint, truncates radii to a byte and altitudes to a centimetre, and reads frames back in its own words;
PX4 reads frames back as their ``_INT`` variants and yaws modulo 360). So the ground station predicts the
stored form with the autopilot's table (``mavlink_mission.autopilots``) and compares the read-back with that,
one named rule per field (``FIELD_RULES``). The rules are exactly as strict as the storage: a vehicle that
holds any field one storage unit off (a centimetre, a degE7, a metre of radius, a float32 ulp) fails.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavlink_mission.autopilots import Autopilot
from mavlink_mission.item import MissionItem, float32

FIELD_RULES = {
    "seq": "equals its index",
    "command": "exact",
    "frame": "exact, as the autopilot reads it back (ArduPilot: GLOBAL / GLOBAL_RELATIVE_ALT / GLOBAL_TERRAIN_ALT "
             "for locations, 0 for the rest; PX4: GLOBAL_INT / GLOBAL_RELATIVE_ALT_INT, MISSION)",
    "x": "exact integer (degE7 for global frames)",
    "y": "exact integer (degE7 for global frames)",
    "z": "the same float32 (ArduPilot: the same whole centimetre, z * 100 rounded)",
    "param1": "the same float32 after the autopilot's storage (integer fields are integers; NaN equals NaN)",
    "param2": "as param1",
    "param3": "as param1",
    "param4": "as param1",
    "autocontinue": "exact",
    "mission_type": "exact",
    "current": "not compared: the vehicle marks the item it flies",
}
"""How each MISSION_ITEM_INT field of a read-back is compared with the predicted stored item."""
_COMPARED = ("command", "frame", "autocontinue", "x", "y", "z", "param1", "param2", "param3", "param4",
             "mission_type")


@dataclass(frozen=True)
class ItemDifference:
    """The first place where the read-back differs from what the vehicle should hold."""

    seq: int | None
    field: str
    expected: object
    received: object

    def describe(self) -> str:
        """One line, e.g. ``item 3 field z: expected 50.0, vehicle holds 55.0``."""
        if self.seq is None:
            return f"{self.field}: expected {self.expected}, vehicle holds {self.received}"
        return f"item {self.seq} field {self.field}: expected {self.expected!r}, vehicle holds {self.received!r}"


def _same(name: str, expected, received, centimetre_altitude: bool) -> bool:
    if name in ("x", "y", "command", "frame", "autocontinue", "mission_type"):
        return int(expected) == int(received)
    a, b = float(expected), float(received)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if name == "z" and centimetre_altitude:
        return round(a * 100.0) == round(b * 100.0)
    return float32(a) == float32(b)


def first_difference(expected: Sequence[MissionItem], received: Sequence[MissionItem], *,
                     centimetre_altitude: bool = False) -> ItemDifference | None:
    """The first field where ``received`` differs from ``expected`` (both numbered 0..N-1), None if none.

    ``expected`` is what the vehicle should hold (``expected_items``); ``centimetre_altitude`` compares z in
    whole centimetres (ArduPilot's storage). See FIELD_RULES.
    """
    if len(expected) != len(received):
        return ItemDifference(None, "item count", len(expected), len(received))
    for index, (a, b) in enumerate(zip(expected, received)):
        if b.seq != index:
            return ItemDifference(index, "seq", index, b.seq)
        for name in _COMPARED:
            if not _same(name, getattr(a, name), getattr(b, name), centimetre_altitude):
                return ItemDifference(index, name, getattr(a, name), getattr(b, name))
    return None


def expected_items(wire: Sequence[MissionItem], autopilot: Autopilot) -> list[MissionItem]:
    """What a download of the wire-numbered upload ``wire`` returns: each item as ``autopilot`` stores it.

    Raises ItemRefused (``.seq`` the wire seq) for an item the autopilot would refuse.
    """
    return autopilot.store_all(wire)


def centimetre_altitudes(autopilot: Autopilot) -> bool:
    """True when the autopilot keeps altitudes in whole centimetres (ArduPilot)."""
    return autopilot.mav_autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
