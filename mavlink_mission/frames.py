"""MAV_FRAME families: which frames carry latitude/longitude, and what their altitude is measured from.

The one table of frame families in the project (the ground station, the viewer and the simulated vehicle all
read it). Values come from pymavlink's generated ``ardupilotmega`` dialect (which includes ``common``).
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

AMSL_FRAMES = frozenset({mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_FRAME_GLOBAL_INT})
"""Global frames whose altitude is above mean sea level."""
RELATIVE_ALT_FRAMES = frozenset({mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
"""Global frames whose altitude is above home."""
TERRAIN_FRAMES = frozenset({mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
"""Global frames whose altitude is above the terrain under the item."""
GLOBAL_FRAMES = AMSL_FRAMES | RELATIVE_ALT_FRAMES | TERRAIN_FRAMES
"""Frames whose x/y are latitude/longitude (degE7 in MISSION_ITEM_INT, degrees in MISSION_ITEM)."""
LOCAL_FRAMES = frozenset({mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_ENU})
"""Local frames about home whose x/y are metres (metres * 1e4 in MISSION_ITEM_INT)."""
MISSION_FRAME = mavlink2.MAV_FRAME_MISSION
"""Items without a position: x/y/z are PARAM5/6/7, carried unscaled."""


def is_global_frame(frame: int) -> bool:
    """True for the frames whose x/y are latitude/longitude."""
    return frame in GLOBAL_FRAMES


def height_above_home_m(z: float, frame: int, home_alt_m: float) -> float:
    """Height above home (m) of an item altitude ``z`` in ``frame``, for a home at ``home_alt_m`` AMSL.

    Relative frames: ``z``; AMSL frames: ``z - home_alt_m``; terrain frames: ``z`` (nothing here models the
    terrain, so it is taken as flat at home's height); local NED: ``-z``; other frames: ``z``. NaN stays NaN.
    """
    if not math.isfinite(z):
        return z
    if frame in AMSL_FRAMES:
        return float(z) - home_alt_m
    if frame == mavlink2.MAV_FRAME_LOCAL_NED:
        return -float(z)
    return float(z)
