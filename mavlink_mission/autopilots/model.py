"""The shape of an autopilot personality, and the C conversions its storage tables are written in.

An :class:`Autopilot` says how a firmware stores an uploaded item (``store``: the item exactly as a download
returns it, or :class:`ItemRefused` with the MAV_MISSION_RESULT the firmware answers), how it numbers a
mission (home at seq 0 or not), and how it flies the items the planner must predict: waypoint acceptance,
loiter radius and exit, takeoff, speed requests, flight modes.

Storage is emulated at the level of the C code: a float parameter travels as a float32; a field of another C
type is the C conversion of that float32 (truncation toward zero; out of range saturates to the 32-bit range
then keeps the low bits, as GCC's ``vcvt`` + truncation does on the ARM flight controllers). See
:func:`c_unsigned` and :func:`c_signed`.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.item import MissionItem, renumbered
from mavlink_mission.item import float32 as f32  # the float32 MAVLink carries; the autopilots' tables use it

R = mavlink2


class FlightMode(enum.Enum):
    """What a flying vehicle does: hold wings level, fly the mission, circle here, return home."""

    MANUAL = "MANUAL"
    AUTO = "AUTO"
    LOITER = "LOITER"
    RTL = "RTL"


class ItemRefused(ValueError):
    """An item the autopilot does not store: ``result`` is the MAV_MISSION_RESULT it answers, ``reason`` why."""

    def __init__(self, result: int, reason: str) -> None:
        name = R.enums["MAV_MISSION_RESULT"][result].name if result in R.enums["MAV_MISSION_RESULT"] else str(result)
        super().__init__(f"{name}: {reason}")
        self.result = result
        self.result_name = name
        self.reason = reason
        self.seq: int | None = None  # wire seq of the refused item, when known


@dataclass(frozen=True)
class SpeedRequest:
    """What a DO_CHANGE_SPEED asks of the vehicle (m/s; None where it leaves a setting alone).

    ``airspeed_m_s``: the new airspeed target; ``min_groundspeed_m_s``: a floor on the ground speed (ArduPlane's
    ground-speed type); ``to_default``: go back to the default cruise airspeed.
    """

    airspeed_m_s: float | None = None
    min_groundspeed_m_s: float | None = None
    to_default: bool = False


def c_unsigned(value: float, bits: int) -> int:
    """The C conversion of float32 ``value`` to an unsigned integer field of ``bits`` bits.

    Truncation toward zero; NaN and negatives give 0 and values beyond 2^32 - 1 saturate (ARM ``vcvt.u32.f32``),
    then the low ``bits`` bits are kept (the store into the narrower field).
    """
    v = f32(value)
    if math.isnan(v) or v <= 0.0:
        return 0
    return min(int(v), 2**32 - 1) & ((1 << bits) - 1)


def c_signed(value: float, bits: int) -> int:
    """The C conversion of float32 ``value`` to a signed integer field of ``bits`` bits (two's complement)."""
    v = f32(value)
    if math.isnan(v):
        return 0
    n = max(min(int(v), 2**31 - 1), -(2**31)) & ((1 << bits) - 1)
    return n - (1 << bits) if n >= 1 << (bits - 1) else n


def c_bool(value: float) -> float:
    """A C ``(param > 0)`` flag read back as a float: 1.0 or 0.0."""
    return 1.0 if f32(value) > 0.0 else 0.0


@dataclass(frozen=True)
class FenceRules:
    """How a firmware enforces its fence (mission_type FENCE) in flight; see the subclass for the source.

    Attributes:
        check_interval_s: how often the position is checked against the fence (s).
        inclusion_union: several inclusion zones allow their union (else their intersection).
        sends_fence_status: FENCE_STATUS (#162) is streamed while a fence is enabled and sent on a new breach.
        breach_text / breach_severity: the STATUSTEXT of a new breach and its MAV_SEVERITY.
        cleared_text: the STATUSTEXT when the breach clears (same severity), None if none is sent.
    """

    check_interval_s: float = 0.1
    inclusion_union: bool = False
    sends_fence_status: bool = False
    breach_text: str = "Fence breached"
    breach_severity: int = R.MAV_SEVERITY_CRITICAL
    cleared_text: str | None = None


SHAPE_MEMO_SIZE = 4096
"""Stored forms of item shapes (``Autopilot.storable_mission``) a personality keeps between missions."""


class Autopilot:
    """A firmware's mission storage and flight rules. Subclasses fill the class attributes and the methods.

    Attributes:
        name: the personality's name (``--autopilot NAME``).
        label: the firmware in words.
        mav_autopilot: the MAV_AUTOPILOT its HEARTBEAT reports.
        home_at_seq0: the flight plan's seq 0 is the home position (ArduPilot).
        mission_capacity: items the flight plan holds by default (see the subclass for the source).
        fence_capacity / rally_capacity: items of a fence / rally plan.
        loiter_radius_m: the loiter radius used where an item gives none.
        takeoff_uses_position: NAV_TAKEOFF climbs toward the item's position (else on the vehicle's heading).
        takeoff_min_distance_m: a takeoff position closer than this to the launch point gives no direction.
        mission_current_counts_home: MISSION_CURRENT.total includes the home row.
        sends_wind: the vehicle reports WIND (#168) as well as WIND_COV (#231).
        geofence_healthy_unless_breached: SYS_STATUS sets the MAV_SYS_STATUS_GEOFENCE health bit whenever no
            fence is breached, a fence or not (ArduPilot); otherwise the bit is never set.
        uses_item_acceptance: a NAV_WAYPOINT's param2 sets where the vehicle takes it as reached (ArduPlane;
            PX4's fixed wing ignores it).
        loiter_altitude_tolerance_m: a LOITER_TO_ALT's altitude counts as reached this close (m).
        fence_rules: how the fence is checked and a breach reported (:class:`FenceRules`).
        mission_rerequest_s: during an upload, the vehicle requests the pending item again after this long
            without it (s).
        mission_upload_timeout_s: an upload that brings no new item for this long is cancelled
            (MAV_MISSION_OPERATION_CANCELLED, s).
        busy_result: the MAV_MISSION_RESULT a second uploader (other system/component ids) gets while an upload
            runs.
        clear_during_upload_result: the answer to MISSION_CLEAR_ALL while an upload runs (None: no answer).
        clear_while_running: MISSION_CLEAR_ALL erases a mission that is being flown (else MAV_MISSION_ERROR).
        speed_command_modes: the flight modes in which a MAV_CMD_DO_CHANGE_SPEED command (COMMAND_LONG/INT, not
            a mission item) is taken; in others it is refused with MAV_RESULT_FAILED (all modes: frozenset of
            every FlightMode).
        refuses_idle_speed_command: such a command that asks for no change (``speed_request`` None) is refused
            with MAV_RESULT_FAILED (else accepted and ignored).
        empty_upload_keeps_flying: after an upload of 0 items during a flown mission the vehicle goes on flying
            the item it was flying, which never completes (else the mission ends: the vehicle loiters).
    """

    name: str = ""
    label: str = ""
    mav_autopilot: int = R.MAV_AUTOPILOT_GENERIC
    home_at_seq0: bool = False
    mission_capacity: int = 0
    fence_capacity: int = 0
    rally_capacity: int = 0
    loiter_radius_m: float = 0.0
    takeoff_uses_position: bool = False
    takeoff_min_distance_m: float = 10.0
    mission_current_counts_home: bool = False
    sends_wind: bool = False
    geofence_healthy_unless_breached: bool = False
    uses_item_acceptance: bool = False
    loiter_altitude_tolerance_m: float = 5.0
    fence_rules: FenceRules = FenceRules()
    mission_rerequest_s: float = 1.0
    mission_upload_timeout_s: float = 8.0
    busy_result: int = R.MAV_MISSION_DENIED
    clear_during_upload_result: int | None = R.MAV_MISSION_ERROR
    clear_while_running: bool = False
    empty_upload_keeps_flying: bool = False
    speed_command_modes: frozenset = frozenset()
    refuses_idle_speed_command: bool = False

    # ------------------------------------------------------------------ storage
    def store(self, item: MissionItem, count: int) -> MissionItem:
        """``item`` (of an upload of ``count`` items, wire numbering) as stored and read back; ItemRefused if not.

        ``current`` reads back 0 (the vehicle sets it on the item it flies).
        """
        raise NotImplementedError

    def store_all(self, items: Sequence[MissionItem]) -> list[MissionItem]:
        """Every item of a wire-numbered upload as stored; ItemRefused (with ``seq``) at the first refused."""
        stored = []
        for item in items:
            try:
                stored.append(self.store(item, len(items)))
            except ItemRefused as exc:
                exc.seq = item.seq
                raise
        return stored

    def storable(self, item: MissionItem, count: int) -> MissionItem:
        """The item nearest ``item`` that a download returns unchanged: ``store(storable(x)) == storable(x)``.

        What the planner sends, so that the saved timed mission is exactly what the vehicle then holds. The
        stored form repeated until it no longer changes (ItemRefused if not storable at all); ``current`` is kept.
        """
        stored = self.store(item, count)
        for _ in range(4):
            again = self.store(stored, count)
            if again == stored:
                break
            stored = again
        return stored.with_fields(current=item.current)

    def stored_mission(self, items: Sequence[MissionItem]) -> list[MissionItem]:
        """A mission numbered 0..N-1 without a home row, item by item as a download returns it, same numbering.

        On an autopilot that keeps home at seq 0 the items are stored as wire items 1..N (DO_JUMP targets
        shifted along). ItemRefused (``seq`` the item's index in ``items``) at the first item refused.
        """
        return self._each(items, self.store)

    def storable_mission(self, items: Sequence[MissionItem], storable: Sequence[bool] | None = None
                         ) -> list[MissionItem]:
        """As :meth:`stored_mission` with :meth:`storable`: what to send so that a download returns it unchanged.

        Items whose position the autopilot stores apart from their other fields (:meth:`keeps_position`) and
        that differ only in it (a timed mission's inserted waypoints: same frame and params) are worked out
        once: the stored form of the first, with each one's own seq and :meth:`storable_position`. Those stored
        forms are kept for the next missions too (up to SHAPE_MEMO_SIZE of them a personality: the item budget
        builds a mission at two tolerances, a campaign the same mission for every run), and so are those of the
        other items, each stored on its own, by every field (a DO_CHANGE_SPEED: 2 us against 15 us to store it
        again).

        ``storable``: True where an item is already in the form this gives it (:meth:`stored_shape` with the
        item's seq, x, y and the z of :meth:`storable_positions`): kept as it is.
        """
        offset, count = self._wire_numbering(items)
        alone = self.__dict__.setdefault("_stored_items", {})
        if len(alone) >= SHAPE_MEMO_SIZE:
            alone.clear()

        def on_its_own(item: MissionItem) -> MissionItem:
            key = (repr(item), offset, count)  # every field exactly (a sign of zero, a NaN), and the numbering
            stored = alone.get(key)
            if stored is None:
                stored = alone[key] = renumbered(self.storable(renumbered(item, offset), count), -offset)
            return stored

        out = []
        for index, item in enumerate(items):
            try:
                if storable is not None and storable[index]:
                    out.append(item)
                    continue
                if not self.keeps_position(item):
                    out.append(on_its_own(item))
                    continue
                try:
                    stored = self.stored_shape(item, count)
                except ItemRefused:  # refused for itself, or only at (0, 0): the item on its own
                    out.append(on_its_own(item))
                    continue
                x, y, z = self.storable_position(item)  # its refusals come last in store's order
                out.append(stored.with_fields(seq=item.seq, x=x, y=y, z=z))
            except ItemRefused as exc:
                exc.seq = index
                raise
        return out

    def stored_shape(self, item: MissionItem, count: int = 1) -> MissionItem:
        """The storable form of ``item`` (one that :meth:`keeps_position`) at seq 0 and position (0, 0), with its
        z: what every item of its other fields is stored as, but for seq and position. Worked out once a shape
        (kept for SHAPE_MEMO_SIZE shapes); ItemRefused as :meth:`storable` refuses it there. ``count``: the
        mission's, on which no such item depends."""
        known = self.__dict__.setdefault("_stored_shapes", {})
        key = item.fields_but_position()
        stored = known.get(key)
        if stored is None:
            if len(known) >= SHAPE_MEMO_SIZE:
                known.clear()
            stored = known[key] = self.storable(item.with_fields(seq=0, x=0, y=0), count)
        return stored

    def storable_positions(self, x_e7: np.ndarray, y_e7: np.ndarray, z_m: np.ndarray) -> np.ndarray | None:
        """The stored z (K,) of :meth:`storable_position` for K items that :meth:`keeps_position`, at ``x_e7``,
        ``y_e7`` (K,) int64 and ``z_m`` (K,), when it keeps x and y as they come and none is refused; None if
        any is (default: None, no array form)."""
        return None

    def keeps_position(self, item: MissionItem) -> bool:
        """Whether :meth:`store` keeps ``item``'s position (x, y, z) apart: stored as :meth:`storable_position`
        gives it, refused only there and after any other field's refusal, while every other field is stored
        independently of it, of seq and of the item count (default: no item; each autopilot names its location
        commands)."""
        return False

    def storable_position(self, item: MissionItem) -> tuple[int, int, float]:
        """(x, y, z) of :meth:`storable` ``(item)`` for an item :meth:`keeps_position`; ItemRefused as
        :meth:`store` refuses its position."""
        raise NotImplementedError

    def _wire_numbering(self, items: Sequence[MissionItem]) -> tuple[int, int]:
        """(seq offset, item count) of ``items`` on the wire: a home-at-seq-0 autopilot's mission starts at 1."""
        offset = 1 if self.home_at_seq0 and items and items[0].mission_type == R.MAV_MISSION_TYPE_MISSION else 0
        return offset, len(items) + offset

    def _each(self, items: Sequence[MissionItem], keep) -> list[MissionItem]:
        offset, count = self._wire_numbering(items)
        out = []
        for index, item in enumerate(items):
            try:
                out.append(renumbered(keep(renumbered(item, offset), count), -offset))
            except ItemRefused as exc:
                exc.seq = index
                raise
        return out

    def in_own_frame(self, item: MissionItem) -> MissionItem:
        """``item`` in the frame this autopilot takes its command in, where another ground station's frame means
        the same (default: unchanged). What a ground station writes for this firmware."""
        return item

    def home_row(self, lat_e7: int, lon_e7: int, alt_m: float) -> MissionItem:
        """The seq 0 a home-at-seq-0 autopilot returns for a home at (degE7, degE7, m AMSL)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ flying
    def waypoint_acceptance_m(self, stored: MissionItem, turn_deg: float, l1_distance_m: float) -> float:
        """Distance (m) from a NAV_WAYPOINT at which the vehicle takes it as reached (it also takes it once past
        the finish line through it): ``turn_deg`` the turn onto the next leg, ``l1_distance_m`` its L1 distance."""
        raise NotImplementedError

    def waypoint_pass_by_m(self, stored: MissionItem) -> float:
        """Distance (m) the vehicle flies on past a NAV_WAYPOINT along its leg before turning (0: none)."""
        return 0.0

    def loiter_circle(self, stored: MissionItem) -> tuple[float, int]:
        """(radius m, direction: +1 counter-clockwise, -1 clockwise) a loiter item is flown at."""
        raise NotImplementedError

    def loiter_exit_on_heading(self, stored: MissionItem) -> bool:
        """A finished loiter is left only once the heading points at the next waypoint."""
        raise NotImplementedError

    def speed_request(self, stored: MissionItem) -> SpeedRequest | None:
        """What a DO_CHANGE_SPEED item asks, None for any other item or a request the autopilot ignores."""
        raise NotImplementedError

    # ------------------------------------------------------------------ modes
    def custom_mode(self, mode: FlightMode) -> int:
        """HEARTBEAT custom_mode of ``mode``."""
        raise NotImplementedError

    def set_mode_params(self, mode: FlightMode) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE param1 (base mode), param2 (custom mode), param3 (custom sub mode) for ``mode``."""
        raise NotImplementedError

    def mode_of(self, base_mode: float, custom: float, sub: float) -> FlightMode | None:
        """The mode a MAV_CMD_DO_SET_MODE asks for, None if this autopilot has no such mode."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<autopilot {self.name}>"


def zeroed(item: MissionItem, **fields) -> MissionItem:
    """``item`` with ``current`` 0, every param, x, y, z and frame 0, then ``fields`` set (a read-back skeleton)."""
    return item.with_fields(**{**_ZEROED, **fields})


_ZEROED = dict(current=0, autocontinue=1, param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=0, y=0, z=0.0,
               frame=R.MAV_FRAME_GLOBAL)
