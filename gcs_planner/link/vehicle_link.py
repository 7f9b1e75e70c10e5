"""Ground-station side of the MAVLink mission protocol, on pymavlink connections.

``connect(url)`` waits for a vehicle's HEARTBEAT and returns a :class:`VehicleLink` that uploads, downloads,
clears and verifies missions (https://mavlink.io/en/services/mission.html), sets the current item, arms,
switches to the autopilot's mission mode and starts the mission. The connection answers the vehicle's TIMESYNC
requests whenever it reads (``gcs_planner.link.timesync``).

Timeouts and retries follow QGroundControl's PlanManager: 1.5 s for an acknowledgement (MISSION_REQUEST*,
MISSION_COUNT, MISSION_ACK, COMMAND_ACK), 0.25 s for a requested item during a download, 5 retries, then the
operation fails with a :class:`~gcs_planner.link.errors.LinkError`. During an upload the vehicle owns the
re-requests; when it goes quiet the ground station resends MISSION_COUNT (nothing requested yet) or the last
item it sent (which makes a vehicle that lost our item or its final MISSION_ACK answer again). Every loop is
bounded by a deadline and a message budget, so no call waits for ever.

ArduPilot keeps the home position at seq 0 of the flight plan. For a vehicle whose heartbeat says
MAV_AUTOPILOT_ARDUPILOTMEGA the uploader puts a home item (the mission's home, or a zero placeholder the
autopilot overwrites) at seq 0 and shifts every item, and every DO_JUMP target (param1), up by one; the
downloader strips seq 0 and shifts back. Callers always see items numbered 0..N-1 without the home row.
"""
from __future__ import annotations

import math

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_planner.link.errors import (
    CommandRejected,
    ConnectionFailed,
    InvalidMissionInput,
    LinkTimeout,
    MissionProtocolError,
    MissionRejected,
    NoHeartbeat,
    VerificationFailed,
)
from gcs_planner.link.timesync import answer_timesync
from gcs_planner.link.verification import (
    FIELD_RULES,
    ItemDifference,
    centimetre_altitudes,
    expected_items,
    first_difference,
)
from mavlink_mission.autopilots import Autopilot, FlightMode, ItemRefused, autopilot_of_heartbeat
from mavlink_mission.connection import open_connection
from mavlink_mission.item import MissionItem, item_from_message, item_to_message, renumbered

__all__ = [
    "FIELD_RULES",
    "ACK_TIMEOUT_S",
    "ITEM_TIMEOUT_S",
    "MAX_RETRIES",
    "DownloadedMission",
    "ItemDifference",
    "UploadReport",
    "VehicleInfo",
    "VehicleLink",
    "VerifiedUpload",
    "auto_mode_params",
    "connect",
    "first_difference",
    "from_wire_items",
    "mission_result_name",
    "to_wire_items",
]

ACK_TIMEOUT_S = 1.5
"""QGroundControl's acknowledgement timeout (PlanManager::_ackTimeoutMilliseconds)."""
ITEM_TIMEOUT_S = 0.25
"""QGroundControl's timeout for a requested item during a download (PlanManager::_retryTimeoutMilliseconds)."""
MAX_RETRIES = 5
"""QGroundControl's retry count (PlanManager::_maxRetryCount): the message is sent at most 1 + 5 times."""
HEARTBEAT_PERIOD_S = 1.0

_MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
_INTEGER_FIELD_RANGES = (("frame", 0, 255), ("command", 0, 65535), ("current", 0, 255), ("autocontinue", 0, 255),
                         ("x", -2**31, 2**31 - 1), ("y", -2**31, 2**31 - 1))
_COPTER_TYPES = frozenset({
    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_TYPE_OCTOROTOR,
    mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_TYPE_HELICOPTER, mavlink.MAV_TYPE_COAXIAL,
    mavlink.MAV_TYPE_DODECAROTOR, mavlink.MAV_TYPE_DECAROTOR, mavlink.MAV_TYPE_SUBMARINE,
})
# ArduCopter's (and Sub's) custom_mode number of AUTO; planes, rovers and boats use ArduPlane's table.
_ARDUPILOT_AUTO_COPTER = 3


# --------------------------------------------------------------------------------------------- results


@dataclass(frozen=True)
class VehicleInfo:
    """What the vehicle's HEARTBEAT told us."""

    system_id: int
    component_id: int
    autopilot: int
    mav_type: int

    @property
    def autopilot_name(self) -> str:
        """The MAV_AUTOPILOT enum name, e.g. ``MAV_AUTOPILOT_ARDUPILOTMEGA``."""
        return _enum_name("MAV_AUTOPILOT", self.autopilot)

    @property
    def model(self) -> Autopilot:
        """How this autopilot stores and flies items (``mavlink_mission.autopilots``; GENERIC if unknown)."""
        return autopilot_of_heartbeat(self.autopilot)

    @property
    def is_ardupilot(self) -> bool:
        return self.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

    @property
    def is_px4(self) -> bool:
        return self.autopilot == mavlink.MAV_AUTOPILOT_PX4

    @property
    def home_at_seq0(self) -> bool:
        """ArduPilot stores home as item 0 of the flight plan; PX4 and generic autopilots do not."""
        return self.model.home_at_seq0


@dataclass(frozen=True)
class UploadReport:
    """How an accepted upload went. ``items`` counts the caller's items, ``sent_count`` what went on the wire."""

    items: int
    sent_count: int
    mission_type: int
    home_inserted: bool
    duration_s: float
    requests: int
    rerequests: int
    legacy_requests: int
    invalid_sequence_acks: int
    count_sends: int
    item_resends: int


@dataclass(frozen=True)
class DownloadedMission:
    """A mission read from the vehicle: items 0..N-1 (home stripped) and ArduPilot's home row, if any."""

    items: list[MissionItem]
    home: MissionItem | None
    mission_type: int
    duration_s: float
    item_retries: int


@dataclass(frozen=True)
class VerifiedUpload:
    """An upload whose read-back matched item by item: the only kind of upload reported as a success."""

    upload: UploadReport
    downloaded: DownloadedMission
    duration_s: float


@dataclass
class _UploadStats:
    requests: int = 0
    rerequests: int = 0
    legacy_requests: int = 0
    invalid_sequence_acks: int = 0
    count_sends: int = 0
    item_resends: int = 0
    requested: set[int] = field(default_factory=set)


# --------------------------------------------------------------------------------------------- pure helpers


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum}({value})"


def mission_result_name(result: int) -> tuple[str, str]:
    """(name, description) of a MAV_MISSION_RESULT, from pymavlink's enum table; unknown codes get a made-up name."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    if entry is None or entry.name.endswith("_ENUM_END"):
        return f"MAV_MISSION_RESULT({result})", "unknown result code"
    return entry.name, entry.description.strip().rstrip(".")


def _placeholder_home(mission_type: int) -> MissionItem:
    return MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL_INT, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                       current=0, autocontinue=1, mission_type=mission_type)


def _sendable_home(home: MissionItem | None, mission_type: int) -> MissionItem:
    """The home row to send: the mission's home, its altitude 0 where it has none (a .plan's null altitude),
    else a zero placeholder. ArduPilot checks seq 0 like any item (``mavlink_int_to_mission_cmd`` refuses a NaN
    altitude) but then keeps its own home there, so only validity matters."""
    if home is None or (home.x, home.y) == (0, 0):
        return _placeholder_home(mission_type)
    if not math.isfinite(home.z):
        return replace(home, z=0.0)
    return home


def to_wire_items(items: Sequence[MissionItem], *, mission_type: int = 0, home_at_seq0: bool = False,
                  home: MissionItem | None = None) -> list[MissionItem]:
    """The items as they go on the wire.

    ``items`` must be numbered 0..N-1 in order and be of ``mission_type`` (anything else is refused, never
    renumbered silently). With ``home_at_seq0`` (ArduPilot, flight plans only) ``home`` or a zero placeholder
    becomes seq 0 and every item and DO_JUMP target moves up by one.
    """
    for index, item in enumerate(items):
        if item.seq != index:
            raise InvalidMissionInput(f"mission item at position {index} has seq {item.seq}; expected {index}")
        if item.mission_type != mission_type:
            raise InvalidMissionInput(
                f"mission item {index} has mission_type {item.mission_type}, uploading mission_type {mission_type}")
        for name, low, high in _INTEGER_FIELD_RANGES:
            value = getattr(item, name)
            if not low <= value <= high:
                raise InvalidMissionInput(f"mission item {index} field {name} = {value} does not fit MISSION_ITEM_INT")
    if not (home_at_seq0 and mission_type == _MISSION_TYPE_MISSION):
        return list(items)
    head = replace(_sendable_home(home, mission_type), seq=0, mission_type=mission_type)
    return [head] + [renumbered(item, 1) for item in items]


def from_wire_items(wire: Sequence[MissionItem], *, mission_type: int = 0,
                    home_at_seq0: bool = False) -> tuple[list[MissionItem], MissionItem | None]:
    """Inverse of :func:`to_wire_items`: (items numbered 0..N-1, home row or None)."""
    if not (home_at_seq0 and mission_type == _MISSION_TYPE_MISSION) or not wire:
        return list(wire), None
    return [renumbered(item, -1) for item in wire[1:]], wire[0]


def auto_mode_params(info: VehicleInfo) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE (param1 base mode, param2 custom mode, param3 custom sub mode) for mission mode.

    ArduPilot: custom mode AUTO (3 for copters and subs, 10 for planes, VTOLs, rovers, boats). PX4: main mode
    AUTO, sub mode MISSION. Any other autopilot: base mode MAV_MODE_FLAG_AUTO_ENABLED, no custom mode.
    """
    if info.is_ardupilot and info.mav_type in _COPTER_TYPES:
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(_ARDUPILOT_AUTO_COPTER), 0.0
    return info.model.set_mode_params(FlightMode.AUTO)


def _is_vehicle_heartbeat(msg: Any, own_system: int) -> bool:
    """A heartbeat from a vehicle: not a ground station, not MAV_AUTOPILOT_INVALID, not our own echo."""
    return (msg.get_type() == "HEARTBEAT"
            and msg.type != mavlink.MAV_TYPE_GCS
            and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and msg.get_srcSystem() != own_system)


# --------------------------------------------------------------------------------------------- the link


class VehicleLink:
    """A pymavlink connection to one vehicle, with the ground-station side of the mission and command protocols.

    Made by :func:`connect`. Not thread-safe: one operation at a time. Use as a context manager or call
    :meth:`close`.
    """

    def __init__(self, conn: Any, info: VehicleInfo, *, url: str, ack_timeout_s: float = ACK_TIMEOUT_S,
                 item_timeout_s: float = ITEM_TIMEOUT_S, max_retries: int = MAX_RETRIES) -> None:
        self._conn = conn
        self.info = info
        self.url = url
        self.ack_timeout_s = ack_timeout_s
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self._next_heartbeat = 0.0
        self._status_text: str | None = None

    # ----------------------------------------------------------------- plumbing

    def close(self) -> None:
        """Close the underlying connection."""
        self._conn.close()

    def __enter__(self) -> VehicleLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connection(self) -> Any:
        """The pymavlink connection (for telemetry readers); do not read from it during an operation."""
        return self._conn

    def _send_heartbeat_if_due(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat:
            self._conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                          mavlink.MAV_STATE_ACTIVE)
            self._next_heartbeat = now + HEARTBEAT_PERIOD_S

    def _from_vehicle(self, msg: Any) -> bool:
        return (msg.get_srcSystem() == self.info.system_id
                and msg.get_srcComponent() == self.info.component_id)

    def _addressed_to_us(self, msg: Any) -> bool:
        target_system = getattr(msg, "target_system", 0)
        target_component = getattr(msg, "target_component", 0)
        return (target_system in (0, self._conn.mav.srcSystem)
                and target_component in (0, self._conn.mav.srcComponent))

    def _next(self, types: Sequence[str], deadline: float) -> Any | None:
        """The next message of ``types`` from the vehicle and addressed to us, or None at ``deadline``.

        Keeps our 1 Hz HEARTBEAT going and remembers the vehicle's last STATUSTEXT for error messages.
        """
        wanted = list(types) + ["STATUSTEXT"]
        while True:
            self._send_heartbeat_if_due()
            now = time.monotonic()
            if now >= deadline:
                return None
            wait = max(min(deadline, self._next_heartbeat) - now, 0.0005)
            msg = self._conn.recv_match(type=wanted, blocking=True, timeout=wait)
            if msg is None or not self._from_vehicle(msg):
                continue
            if msg.get_type() == "STATUSTEXT":
                self._status_text = msg.text
                continue
            if self._addressed_to_us(msg):
                return msg

    def _message_budget(self, count: int) -> int:
        """Most messages an operation on ``count`` items may take before the vehicle is deemed broken."""
        return (count + 1) * (self.max_retries + 1) * 4 + 64

    def _send_item(self, item: MissionItem) -> None:
        self._conn.mav.send(item_to_message(item, self.info.system_id, self.info.component_id))

    def _send_mission_ack(self, result: int, mission_type: int) -> None:
        self._conn.mav.mission_ack_send(self.info.system_id, self.info.component_id, result, mission_type)

    def _rejected(self, msg: Any, operation: str, seq: int | None) -> MissionRejected:
        name, description = mission_result_name(msg.type)
        return MissionRejected(name, result=msg.type, operation=operation, description=description, seq=seq,
                               status_text=self._status_text)

    # ----------------------------------------------------------------- upload

    def upload_mission(self, items: Sequence[MissionItem], *, mission_type: int = 0,
                       progress: Callable[[int, int], None] | None = None,
                       home: MissionItem | None = None) -> UploadReport:
        """Upload ``items`` (numbered 0..N-1) and return once the vehicle sent MISSION_ACK ACCEPTED.

        On ArduPilot (flight plans) ``home`` (default: a zero placeholder) is sent as seq 0 first.
        ``progress(sent, total)`` is called each time the vehicle requests an item it had not requested
        before. An empty ``items`` is refused (InvalidMissionInput) before anything is sent: a count of 0
        erases the vehicle's mission, which only :meth:`clear_mission` may do.
        Raises MissionRejected, MissionProtocolError, LinkTimeout or InvalidMissionInput.
        """
        if not items:
            raise InvalidMissionInput("refusing to upload an empty mission: the vehicle would lose the one it "
                                      "holds; erase it explicitly with clear_mission()")
        wire = to_wire_items(items, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0, home=home)
        started = time.monotonic()
        try:
            stats = self._run_upload(wire, mission_type, progress)
        except LinkTimeout:
            self._send_mission_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)  # let it go idle
            raise
        return UploadReport(
            items=len(items), sent_count=len(wire), mission_type=mission_type,
            home_inserted=len(wire) != len(items), duration_s=time.monotonic() - started,
            requests=stats.requests, rerequests=stats.rerequests, legacy_requests=stats.legacy_requests,
            invalid_sequence_acks=stats.invalid_sequence_acks, count_sends=stats.count_sends,
            item_resends=stats.item_resends)

    def _run_upload(self, wire: list[MissionItem], mission_type: int,
                    progress: Callable[[int, int], None] | None) -> _UploadStats:
        """The upload state machine: MISSION_COUNT, answer requests, wait for the final MISSION_ACK."""
        count = len(wire)
        operation = f"{_mission_type_label(mission_type)} upload"
        stats = _UploadStats()
        self._status_text = None
        self._conn.mav.mission_count_send(self.info.system_id, self.info.component_id, count, mission_type)
        stats.count_sends = 1
        attempts, last_sent = 1, None
        deadline = time.monotonic() + self.ack_timeout_s
        budget = self._message_budget(count)
        while True:
            msg = self._next(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), deadline)
            if msg is None:
                if attempts > self.max_retries:
                    waiting_for = "MISSION_REQUEST" if last_sent is None else "MISSION_REQUEST or MISSION_ACK"
                    raise LinkTimeout(operation, waiting_for, attempts, self.ack_timeout_s)
                attempts += 1
                if last_sent is None:
                    self._conn.mav.mission_count_send(self.info.system_id, self.info.component_id, count,
                                                      mission_type)
                    stats.count_sends += 1
                else:
                    self._send_item(wire[last_sent])
                    stats.item_resends += 1
                deadline = time.monotonic() + self.ack_timeout_s
                continue
            budget -= 1
            if budget < 0:
                raise MissionProtocolError(f"{operation} failed: vehicle sent more than "
                                           f"{self._message_budget(count)} messages without finishing")
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                if self._upload_ack_finishes(msg, stats, count, operation, last_sent):
                    return stats
                continue
            seq = msg.seq
            if seq >= count:
                self._send_mission_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)
                raise MissionProtocolError(
                    f"{operation} failed: vehicle requested item {seq} of a {count}-item mission")
            stats.requests += 1
            stats.legacy_requests += msg.get_type() == "MISSION_REQUEST"
            if seq in stats.requested:
                stats.rerequests += 1
            else:
                stats.requested.add(seq)
                if progress is not None:
                    progress(len(stats.requested), count)
            self._send_item(wire[seq])
            attempts, last_sent = 1, seq
            deadline = time.monotonic() + self.ack_timeout_s

    def _upload_ack_finishes(self, msg: Any, stats: _UploadStats, count: int, operation: str,
                             last_sent: int | None) -> bool:
        """True when this MISSION_ACK completes the upload; raises when it reports a failure; False to go on."""
        if msg.type == mavlink.MAV_MISSION_ACCEPTED:
            if len(stats.requested) == count:
                return True
            if not stats.requested:
                return False  # a stale ACCEPTED from an earlier transfer; our MISSION_COUNT is still pending
            raise MissionProtocolError(f"{operation} failed: vehicle accepted the mission after requesting "
                                       f"only {len(stats.requested)} of {count} items")
        if msg.type == mavlink.MAV_MISSION_INVALID_SEQUENCE and stats.requested:
            # ArduPilot answers a duplicated item with this mid-transfer and goes on; so do we (timeouts guard).
            stats.invalid_sequence_acks += 1
            return False
        raise self._rejected(msg, operation, last_sent)

    # ----------------------------------------------------------------- download

    def download(self, mission_type: int = 0, *,
                 progress: Callable[[int, int], None] | None = None) -> DownloadedMission:
        """Read the vehicle's mission of ``mission_type``: MISSION_REQUEST_LIST, COUNT, REQUEST_INT each, ACK."""
        started = time.monotonic()
        operation = f"{_mission_type_label(mission_type)} download"
        self._status_text = None
        count = self._request_count(mission_type, operation)
        wire: list[MissionItem] = []
        retries = 0
        try:
            for seq in range(count):
                item, used = self._request_item(seq, mission_type, operation)
                wire.append(item)
                retries += used
                if progress is not None:
                    progress(seq + 1, count)
        except LinkTimeout:
            self._send_mission_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)  # let it go idle
            raise
        self._send_mission_ack(mavlink.MAV_MISSION_ACCEPTED, mission_type)
        items, home = from_wire_items(wire, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0)
        return DownloadedMission(items=items, home=home, mission_type=mission_type,
                                 duration_s=time.monotonic() - started, item_retries=retries)

    def download_mission(self, mission_type: int = 0) -> list[MissionItem]:
        """The vehicle's mission items, numbered 0..N-1 (ArduPilot's home row stripped)."""
        return self.download(mission_type).items

    def _request_count(self, mission_type: int, operation: str) -> int:
        for _ in range(self.max_retries + 1):
            self._conn.mav.mission_request_list_send(self.info.system_id, self.info.component_id, mission_type)
            deadline = time.monotonic() + self.ack_timeout_s
            while (msg := self._next(("MISSION_COUNT", "MISSION_ACK"), deadline)) is not None:
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.get_type() == "MISSION_COUNT":
                    return msg.count
                if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                    raise self._rejected(msg, operation, None)
        raise LinkTimeout(operation, "MISSION_COUNT", self.max_retries + 1, self.ack_timeout_s)

    def _request_item(self, seq: int, mission_type: int, operation: str) -> tuple[MissionItem, int]:
        """Item ``seq`` and how many retries it took."""
        for attempt in range(self.max_retries + 1):
            self._conn.mav.mission_request_int_send(self.info.system_id, self.info.component_id, seq, mission_type)
            deadline = time.monotonic() + self.item_timeout_s
            while (msg := self._next(("MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"), deadline)) is not None:
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type in (mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_INVALID_SEQUENCE):
                        continue  # stale or duplicate-induced; the retry below covers it
                    raise self._rejected(msg, operation, seq)
                if msg.seq == seq:
                    return item_from_message(msg), attempt
        raise LinkTimeout(f"{operation} of item {seq}", "MISSION_ITEM_INT", self.max_retries + 1,
                          self.item_timeout_s)

    # ----------------------------------------------------------------- verify, clear, current

    def upload_and_verify(self, items: Sequence[MissionItem], *, mission_type: int = 0,
                          progress: Callable[[int, int], None] | None = None,
                          home: MissionItem | None = None) -> VerifiedUpload:
        """Upload, read back, compare item by item with what the autopilot should hold (``expected``); raise
        VerificationFailed at the first difference (``gcs_planner.link.verification.FIELD_RULES``).

        Before anything is sent, every item is checked against the autopilot's storage: one it would refuse
        is InvalidMissionInput naming the item and the MAV_MISSION_RESULT, and the vehicle keeps its mission.
        """
        started = time.monotonic()
        expected = self.expected_readback(items, mission_type=mission_type, home=home)
        report = self.upload_mission(items, mission_type=mission_type, progress=progress, home=home)
        downloaded = self.download(mission_type)
        difference = first_difference(expected, downloaded.items,
                                      centimetre_altitude=centimetre_altitudes(self.info.model))
        if difference is not None:
            raise VerificationFailed(difference.describe(), seq=difference.seq, field=difference.field,
                                     sent=difference.expected, received=difference.received)
        return VerifiedUpload(upload=report, downloaded=downloaded, duration_s=time.monotonic() - started)

    def expected_readback(self, items: Sequence[MissionItem], *, mission_type: int = 0,
                          home: MissionItem | None = None) -> list[MissionItem]:
        """``items`` (numbered 0..N-1) as this vehicle's autopilot stores them and a download returns them.

        Raises InvalidMissionInput for an item the autopilot refuses (nothing has been sent).
        """
        wire = to_wire_items(items, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0, home=home)
        try:
            stored = expected_items(wire, self.info.model)
        except ItemRefused as refused:
            seq = refused.seq - (len(wire) - len(items)) if refused.seq is not None else None
            what = "the home row (seq 0)" if seq is not None and seq < 0 else f"item {seq}"
            raise InvalidMissionInput(f"{self.info.model.label} would refuse {what}: {refused}; nothing was "
                                      "sent") from None
        return from_wire_items(stored, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0)[0]

    def clear_mission(self, mission_type: int = 0) -> None:
        """MISSION_CLEAR_ALL, retried until the vehicle's MISSION_ACK; raises MissionRejected on an error ack."""
        operation = f"{_mission_type_label(mission_type)} clear"
        self._status_text = None
        for _ in range(self.max_retries + 1):
            self._conn.mav.mission_clear_all_send(self.info.system_id, self.info.component_id, mission_type)
            deadline = time.monotonic() + self.ack_timeout_s
            while (msg := self._next(("MISSION_ACK",), deadline)) is not None:
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                    return
                raise self._rejected(msg, operation, None)
        raise LinkTimeout(operation, "MISSION_ACK", self.max_retries + 1, self.ack_timeout_s)

    def set_current(self, seq: int) -> None:
        """Make item ``seq`` (0-based, home excluded) current.

        Sends MAV_CMD_DO_SET_MISSION_CURRENT; done on its COMMAND_ACK ACCEPTED or on a MISSION_CURRENT carrying
        the new seq (which the protocol makes the vehicle broadcast on success). A vehicle answering
        UNSUPPORTED gets the legacy MISSION_SET_CURRENT instead; one that does not answer at all gets both on
        every retry. Any other refusal raises CommandRejected.
        """
        wire_seq = seq + 1 if self.info.home_at_seq0 else seq
        command = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
        use_command, use_message = True, False
        self._status_text = None
        for confirmation in range(self.max_retries + 1):
            if use_command:
                self._conn.mav.command_long_send(self.info.system_id, self.info.component_id, command,
                                                 confirmation, float(wire_seq), 0, 0, 0, 0, 0, 0)
            if use_message:
                self._conn.mav.mission_set_current_send(self.info.system_id, self.info.component_id, wire_seq)
            deadline = time.monotonic() + self.ack_timeout_s
            while (msg := self._next(("COMMAND_ACK", "MISSION_CURRENT"), deadline)) is not None:
                if msg.get_type() == "MISSION_CURRENT":
                    if msg.seq == wire_seq:
                        return
                    continue
                if msg.command != command or msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    continue
                if msg.result == mavlink.MAV_RESULT_ACCEPTED:
                    return
                if msg.result != mavlink.MAV_RESULT_UNSUPPORTED:
                    raise CommandRejected(_enum_name("MAV_CMD", command), _enum_name("MAV_RESULT", msg.result),
                                          result=msg.result, status_text=self._status_text)
                if use_command:
                    use_command, use_message = False, True
                    self._conn.mav.mission_set_current_send(self.info.system_id, self.info.component_id,
                                                            wire_seq)
                    deadline = time.monotonic() + self.ack_timeout_s
            use_message = True
        raise LinkTimeout(f"set current item {seq}", f"COMMAND_ACK or MISSION_CURRENT with seq {wire_seq}",
                          self.max_retries + 1, self.ack_timeout_s)

    # ----------------------------------------------------------------- commands

    def command(self, command: int, p1: float = 0.0, p2: float = 0.0, p3: float = 0.0, p4: float = 0.0,
                p5: float = 0.0, p6: float = 0.0, p7: float = 0.0) -> None:
        """COMMAND_LONG until COMMAND_ACK ACCEPTED (retries bump ``confirmation``); raise on anything else.

        IN_PROGRESS acks extend the wait, at most ``max_retries`` times per attempt.
        """
        name = _enum_name("MAV_CMD", command)
        self._status_text = None
        for confirmation in range(self.max_retries + 1):
            self._conn.mav.command_long_send(self.info.system_id, self.info.component_id, command, confirmation,
                                             p1, p2, p3, p4, p5, p6, p7)
            deadline = time.monotonic() + self.ack_timeout_s
            extensions = 0
            while (msg := self._next(("COMMAND_ACK",), deadline)) is not None:
                if msg.command != command:
                    continue
                if msg.result == mavlink.MAV_RESULT_ACCEPTED:
                    return
                if msg.result == mavlink.MAV_RESULT_IN_PROGRESS and extensions < self.max_retries:
                    extensions += 1
                    deadline = time.monotonic() + self.ack_timeout_s
                    continue
                raise CommandRejected(name, _enum_name("MAV_RESULT", msg.result), result=msg.result,
                                      status_text=self._status_text)
        raise LinkTimeout(name, "COMMAND_ACK", self.max_retries + 1, self.ack_timeout_s)

    def start_mission(self) -> None:
        """MAV_CMD_MISSION_START from the current item."""
        self.command(mavlink.MAV_CMD_MISSION_START, 0.0, 0.0)

    def arm(self) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM with param1 = 1."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def disarm(self) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM with param1 = 0."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)

    def set_auto_mode(self) -> None:
        """MAV_CMD_DO_SET_MODE to the autopilot's mission mode (see :func:`auto_mode_params`)."""
        self.command(mavlink.MAV_CMD_DO_SET_MODE, *auto_mode_params(self.info))


def _mission_type_label(mission_type: int) -> str:
    return {mavlink.MAV_MISSION_TYPE_MISSION: "mission", mavlink.MAV_MISSION_TYPE_FENCE: "fence",
            mavlink.MAV_MISSION_TYPE_RALLY: "rally"}.get(mission_type, f"mission type {mission_type}")


# --------------------------------------------------------------------------------------------- connect


def _wait_vehicle_heartbeat(conn: Any, own_system: int, deadline: float, target_system: int | None) -> Any | None:
    """First vehicle heartbeat before ``deadline`` (sending our own GCS heartbeat at 1 Hz meanwhile)."""
    next_heartbeat = 0.0
    while (now := time.monotonic()) < deadline:
        if now >= next_heartbeat:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                    mavlink.MAV_STATE_ACTIVE)
            next_heartbeat = now + HEARTBEAT_PERIOD_S
        wait = max(min(deadline, next_heartbeat) - now, 0.0005)
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=wait)
        if msg is None or not _is_vehicle_heartbeat(msg, own_system):
            continue
        if target_system is None or msg.get_srcSystem() == target_system:
            return msg
    return None


def connect(url: str, *, source_system: int = 255, source_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
            signing_key: bytes | None = None, timeout_s: float = 10.0, baud: int = 57600,
            target_system: int | None = None, ack_timeout_s: float = ACK_TIMEOUT_S,
            item_timeout_s: float = ITEM_TIMEOUT_S, max_retries: int = MAX_RETRIES) -> VehicleLink:
    """Open ``url`` (``udpin:``, ``udpout:``, ``tcp:``, ``tcpin:``, a serial device with ``baud``) and wait
    for a vehicle's HEARTBEAT, ignoring ground stations and MAV_AUTOPILOT_INVALID senders.

    With ``signing_key`` (32 bytes) everything the ground station sends is MAVLink 2 signed; unsigned replies
    are still accepted (a vehicle need not sign). ``target_system`` picks one vehicle among several.
    Raises ConnectionFailed if the connection cannot be opened, NoHeartbeat after ``timeout_s``.
    """
    if signing_key is not None and len(signing_key) != 32:
        raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(signing_key)}")
    try:
        conn = open_connection(url, system_id=source_system, component_id=source_component, baud=baud)
    except (OSError, ValueError) as error:  # pyserial's SerialException is an OSError
        raise ConnectionFailed(url, error) from error
    except ImportError as error:  # a serial device without pyserial installed
        raise ConnectionFailed(url, RuntimeError(f"serial links need the pyserial package ({error})")) from error
    try:
        if signing_key is not None:
            conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=lambda _mav, _msg_id: True)
        answer_timesync(conn)
        heartbeat = _wait_vehicle_heartbeat(conn, source_system, time.monotonic() + timeout_s, target_system)
        if heartbeat is None:
            raise NoHeartbeat(url, timeout_s)
    except BaseException:
        conn.close()
        raise
    info = VehicleInfo(system_id=heartbeat.get_srcSystem(), component_id=heartbeat.get_srcComponent(),
                       autopilot=heartbeat.autopilot, mav_type=heartbeat.type)
    conn.target_system, conn.target_component = info.system_id, info.component_id
    return VehicleLink(conn, info, url=url, ack_timeout_s=ack_timeout_s, item_timeout_s=item_timeout_s,
                       max_retries=max_retries)
