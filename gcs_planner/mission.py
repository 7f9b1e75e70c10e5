"""Missions as MAVLink sees them: items with exactly the fields of MISSION_ITEM_INT, plus home.

Positions are kept as the integers MAVLink sends (degrees * 1e7) so that a read/write/read round trip is
lossless. Altitude ``z`` is in metres in the item's frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class MissionItem:
    """One mission item, field for field as MISSION_ITEM_INT (common.xml).

    ``x``/``y`` are latitude/longitude in degE7 for global frames (local frames: metres * 1e4, as MAVLink
    defines), ``z`` altitude in metres. ``mission_type`` is a MAV_MISSION_TYPE value.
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


@dataclass
class Mission:
    """A mission: the ordered items (seq 0..N-1, no home row), the home position, fence and rally items."""

    items: list[MissionItem] = field(default_factory=list)
    home: MissionItem | None = None
    fence: list[MissionItem] = field(default_factory=list)
    rally: list[MissionItem] = field(default_factory=list)
