"""The simulated vehicle's geofence: the stored fence (mission_type FENCE) checked against its position.

The fence items are read as the firmwares read them (:mod:`mavlink_mission.fence`) in the vehicle's local ENU
plane (origin home) and checked every ``FenceRules.check_interval_s`` of simulated time while the vehicle is
flying, with the autopilot's rules (:class:`mavlink_mission.autopilots.FenceRules`): which side of which zone
is a breach, what FENCE_STATUS (#162) and STATUSTEXT say. A breach is counted when the vehicle goes from inside
to outside (ArduPilot ``AC_Fence::record_breach``: count, and the breach time in ms since boot, taken when no
breach was already recorded); the breach ends when the vehicle is back inside.

What the vehicle then does is its fence action (``FENCE_ACTIONS``): ``report`` (ArduPlane FENCE_ACTION 0,
REPORT_ONLY; PX4 GF_ACTION 1, warning) changes nothing, so that a closed-loop flight still measures the whole
track; ``rtl`` (ArduPlane FENCE_ACTION 1, RTL; PX4 GF_ACTION 3) switches to RTL on a new breach in AUTO.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.autopilots import FenceRules
from mavlink_mission.fence import FenceError, FenceZone, breached, parse_fence
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem

FENCE_ACTIONS = ("report", "rtl")
"""What the vehicle does on a new breach: report it only (default), or return to launch."""
NOTIFY_INTERVAL_S = 1.0
"""A new breach sends FENCE_STATUS at once, but not more often than this (``AC_Fence::record_breach``: 1000 ms)."""


@dataclass(frozen=True)
class FenceChange:
    """A change of the breach state: ``breached`` True when the vehicle has just left the fence, False when it is
    back inside; ``text``/``severity`` the STATUSTEXT to send (None for none); ``notify``: send FENCE_STATUS now."""

    breached: bool
    text: str | None
    severity: int
    notify: bool


class FenceMonitor:
    """The breach state of one stored fence (SI units, simulated seconds)."""

    def __init__(self, zones: Sequence[FenceZone], rules: FenceRules) -> None:
        self.zones = tuple(zones)
        self.rules = rules
        self.breached = False
        self.breach_count = 0
        self.breach_time_ms = 0
        self._next_check_s = 0.0
        self._last_notify_s = -math.inf

    @classmethod
    def from_items(cls, items: Sequence[MissionItem], home: EnuOrigin, rules: FenceRules
                   ) -> tuple["FenceMonitor | None", str | None]:
        """The monitor of the stored fence ``items`` about ``home``, or (None, why) when they make no fence."""
        if not items:
            return None, None
        try:
            fence = parse_fence(items)
        except FenceError as exc:
            return None, f"Fence invalid: {exc}"
        if not fence:
            return None, None
        return cls(fence.local_zones(home), rules), None

    def check(self, time_s: float, x_m: float, y_m: float) -> FenceChange | None:
        """Check the position (ENU m) at simulated ``time_s`` if a check is due; the change of state, if any."""
        if time_s + 1e-9 < self._next_check_s:
            return None
        self._next_check_s = time_s + self.rules.check_interval_s
        outside = bool(breached(self.zones, [(x_m, y_m)], inclusion_union=self.rules.inclusion_union)[0])
        if outside == self.breached:
            return None
        self.breached = outside
        rules = self.rules
        if outside:
            self.breach_count = min(self.breach_count + 1, 65500)  # AC_Fence: "if (_breach_count < 65500)"
            self.breach_time_ms = int(round(time_s * 1000.0)) & 0xFFFFFFFF
            notify = time_s - self._last_notify_s > NOTIFY_INTERVAL_S
            if notify:
                self._last_notify_s = time_s
            return FenceChange(True, rules.breach_text, rules.breach_severity, notify and rules.sends_fence_status)
        return FenceChange(False, rules.cleared_text, rules.breach_severity, False)

    def status(self) -> mavlink2.MAVLink_fence_status_message:
        """FENCE_STATUS as ``GCS_MAVLINK::send_fence_status`` fills it: breached now (0/1), the breach count,
        BOUNDARY for a polygon or circle breach, the last breach's time (ms since boot); mitigation UNKNOWN (a
        plane has no avoidance)."""
        kind = mavlink2.FENCE_BREACH_BOUNDARY if self.breached else mavlink2.FENCE_BREACH_NONE
        return mavlink2.MAVLink_fence_status_message(int(self.breached), self.breach_count, kind,
                                                     self.breach_time_ms, mavlink2.FENCE_MITIGATE_UNKNOWN)


def statustext(text: str, severity: int) -> mavlink2.MAVLink_statustext_message:
    """A STATUSTEXT of ``text`` (at most 50 characters, MAVLink's field) at MAV_SEVERITY ``severity``."""
    return mavlink2.MAVLink_statustext_message(severity, text[:50].encode("ascii", "replace"))
