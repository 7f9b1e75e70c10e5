"""Ground-station side of the MAVLink mission protocol, on pymavlink connections.

``connect(url)`` waits for a vehicle's HEARTBEAT and returns a :class:`VehicleLink` that uploads, downloads,
clears and verifies missions (https://mavlink.io/en/services/mission.html), sets the current item, arms,
switches to the autopilot's mission mode and starts the mission. The connection answers the vehicle's TIMESYNC
requests whenever it reads (``gcs_planner.link.timesync``).

Timeouts and retries follow QGroundControl's PlanManager (``src/MissionManager/PlanManager.h``:
``_ackTimeoutMilliseconds`` 1500, ``_retryTimeoutMilliseconds`` 250, ``_maxRetryCount`` 5): 1.5 s for an
acknowledgement (MISSION_COUNT, MISSION_REQUEST_LIST, MISSION_CLEAR_ALL, COMMAND_ACK), sent 1 + 5 times; 0.25 s
before a requested item is asked for again. Where QGroundControl gives up on the first silence, this link asks
again every 0.25 s until the vehicle has been silent for six acknowledgement timeouts (9 s): during an upload
it resends the last item (the vehicle answers with its pending request), during a download it requests the
item again. Each side answers a duplicate once: a request for an older item than the newest one, or for the
item answered less than ``DUPLICATE_HOLDOFF_S`` ago, is ignored, so duplicated datagrams cannot make traffic
grow. Every loop is bounded by a deadline and a message budget, so no call waits for ever; ``upload_and_verify``
has an overall deadline too, and after any failure once its MISSION_COUNT is sent it reads the vehicle's
mission back and says what the vehicle holds (``gcs_planner.link.errors.VehicleHolds``).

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
    LinkError,
    LinkTimeout,
    MissionProtocolError,
    MissionRejected,
    NoHeartbeat,
    UploadDeadline,
    VehicleHolds,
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
from mavlink_mission.item import MissionItem, item_from_message, item_problem, item_to_message, renumbered
from mavlink_mission.signing import ReplayGuard, require_signing

__all__ = [
    "FIELD_RULES",
    "ACK_TIMEOUT_S",
    "VehicleHolds",
    "vehicle_holds",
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
DUPLICATE_HOLDOFF_S = 0.1
"""A request for the item answered less than this long ago (s) is the network's duplicate: not answered again."""
READBACK_ATTEMPTS = 3
"""A read-back that times out (or finds the vehicle busy) is tried this many times before it is a failure."""
UPLOAD_DEADLINE_BASE_S = 60.0
"""The whole upload's default deadline: this (s) ..."""
UPLOAD_DEADLINE_PER_ITEM_S = 1.0
"""... and this (s) for each item: three transfers of an item take about 0.04 s over a 57600-baud radio, about
1 s with 30 % of the datagrams lost each way (ArduPlane asks again for a lost item after 1 s)."""

_MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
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
    signs: bool = False  # its HEARTBEAT came MAVLink 2 signed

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
    ignored_requests: int = 0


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
    """An upload whose read-back matched item by item: the only kind of upload reported as a success.
    ``previous``: what the vehicle held before."""

    upload: UploadReport
    downloaded: DownloadedMission
    duration_s: float
    previous: DownloadedMission | None = None


@dataclass
class _UploadStats:
    requests: int = 0
    rerequests: int = 0
    legacy_requests: int = 0
    invalid_sequence_acks: int = 0
    count_sends: int = 0
    item_resends: int = 0
    ignored_requests: int = 0
    accepted: bool = False
    requested: set[int] = field(default_factory=set)


# --------------------------------------------------------------------------------------------- pure helpers


def _earlier(a: float, b: float | None) -> float:
    """The earlier of two ``time.monotonic()`` instants, ``b`` None meaning never."""
    return a if b is None else min(a, b)


def vehicle_holds(expected: Sequence[MissionItem], previous: Sequence[MissionItem],
                  held: Sequence[MissionItem] | None, accepted: bool, *,
                  centimetre_altitude: bool = False) -> VehicleHolds:
    """What a vehicle holds after a failed upload: ``expected`` what it should hold after the upload (as its
    autopilot stores it), ``previous`` what it held before (read back), ``held`` what it holds now (read back;
    None if that could not be read), ``accepted`` whether it acknowledged the upload with MISSION_ACK ACCEPTED.

    The new mission if the read-back matches ``expected`` (or cannot be read after the vehicle accepted it:
    unverified); the previous one if it matches ``previous``; neither if it matches neither; unknown if it could
    not be read and the vehicle never said it accepted.
    """
    if held is None:
        return VehicleHolds.NEW_UNVERIFIED if accepted else VehicleHolds.UNKNOWN
    if first_difference(expected, held, centimetre_altitude=centimetre_altitude) is None:
        return VehicleHolds.NEW_UNVERIFIED
    if first_difference(previous, held) is None:
        return VehicleHolds.PREVIOUS
    return VehicleHolds.NEITHER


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
        problem = item_problem(item)  # the one table the files and the vehicle check too
        if problem is not None:
            raise InvalidMissionInput(f"mission item {index} field {problem.field}: {problem.reason}; nothing was sent")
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
        self._upload_stats = _UploadStats()

    # ----------------------------------------------------------------- plumbing
    def _timeout(self, operation: str, waiting_for: str, attempts: int, timeout_s: float) -> LinkTimeout:
        """A LinkTimeout, with a hint when the vehicle signs its messages and we do not: it may ignore unsigned
        commands (``sitl-bridge --signing-key-file``, ArduPilot with signing set up)."""
        error = LinkTimeout(operation, waiting_for, attempts, timeout_s)
        if self.info.signs and not getattr(getattr(self._conn.mav, "signing", None), "sign_outgoing", False):
            error.noted("no reply; the vehicle signs its messages and may require MAVLink signing: give "
                        "--signing-key-file")
        return error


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
                       home: MissionItem | None = None, deadline: float | None = None) -> UploadReport:
        """Upload ``items`` (numbered 0..N-1) and return once the vehicle sent MISSION_ACK ACCEPTED.

        On ArduPilot (flight plans) ``home`` (default: a zero placeholder) is sent as seq 0 first.
        ``progress(sent, total)`` is called each time the vehicle requests an item it had not requested
        before. An empty ``items`` is refused (InvalidMissionInput) before anything is sent: a count of 0
        erases the vehicle's mission, which only :meth:`clear_mission` may do. ``deadline``: a
        ``time.monotonic()`` instant at which the upload gives up (UploadDeadline).
        Raises MissionRejected, MissionProtocolError, LinkTimeout, UploadDeadline or InvalidMissionInput.
        """
        if not items:
            raise InvalidMissionInput("refusing to upload an empty mission: the vehicle would lose the one it "
                                      "holds; erase it explicitly with clear_mission()")
        wire = to_wire_items(items, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0, home=home)
        started = time.monotonic()
        self._upload_stats = stats = _UploadStats()
        try:
            self._run_upload(wire, mission_type, progress, stats, deadline)
        except (LinkTimeout, UploadDeadline):
            self._send_mission_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)  # let it go idle
            raise
        return self._upload_report(items, wire, mission_type, started, stats)

    @staticmethod
    def _upload_report(items, wire, mission_type: int, started: float, stats: _UploadStats) -> UploadReport:
        return UploadReport(
            items=len(items), sent_count=len(wire), mission_type=mission_type,
            home_inserted=len(wire) != len(items), duration_s=time.monotonic() - started,
            requests=stats.requests, rerequests=stats.rerequests, legacy_requests=stats.legacy_requests,
            invalid_sequence_acks=stats.invalid_sequence_acks, count_sends=stats.count_sends,
            item_resends=stats.item_resends, ignored_requests=stats.ignored_requests)

    def _quiet_limit_s(self) -> float:
        """How long (s) an operation waits in all for a vehicle that answers nothing: QGroundControl's
        acknowledgement timeout once for each of its 1 + ``max_retries`` attempts (9 s by default)."""
        return self.ack_timeout_s * (self.max_retries + 1)

    def _run_upload(self, wire: list[MissionItem], mission_type: int,
                    progress: Callable[[int, int], None] | None, stats: _UploadStats,
                    deadline: float | None) -> None:
        """The upload state machine: MISSION_COUNT, answer requests, wait for the final MISSION_ACK.

        MISSION_COUNT is sent again after each ``ack_timeout_s`` without an answer, 1 + ``max_retries`` times in
        all (QGroundControl's ``_writeMissionCount`` retries). Once items are requested, a vehicle that goes
        quiet for ``item_timeout_s`` gets the last item again (QGroundControl's retry timeout; QGroundControl
        itself fails the upload after 1.5 s without a request), until it has been quiet for ``_quiet_limit_s``.
        Requests are answered once: a request for an item older than the newest one requested is stale, and one
        for the item we answered less than ``DUPLICATE_HOLDOFF_S`` ago a duplicate of the network; both are
        ignored, so duplicated datagrams cannot make traffic grow. A request for an item beyond the next one
        (we never sent the one before it) is not our transfer: MissionProtocolError.
        """
        count = len(wire)
        operation = f"{_mission_type_label(mission_type)} upload"
        self._status_text = None
        self._conn.mav.mission_count_send(self.info.system_id, self.info.component_id, count, mission_type)
        stats.count_sends = 1
        last_sent: int | None = None
        answered_at = -math.inf
        newest = -1
        now = time.monotonic()
        quiet_since = now
        wait_until = now + self.ack_timeout_s
        budget = self._message_budget(count)
        while True:
            if deadline is not None and time.monotonic() >= deadline:
                raise UploadDeadline(operation, len(stats.requested), count)
            limit = wait_until if deadline is None else min(wait_until, deadline)
            msg = self._next(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), limit)
            if msg is None:
                now = time.monotonic()
                if now < wait_until:
                    continue  # the overall deadline: checked at the top
                if last_sent is None:
                    if stats.count_sends > self.max_retries:
                        raise self._timeout(operation, "MISSION_REQUEST", stats.count_sends, self.ack_timeout_s)
                    self._conn.mav.mission_count_send(self.info.system_id, self.info.component_id, count,
                                                      mission_type)
                    stats.count_sends += 1
                    wait_until = now + self.ack_timeout_s
                    continue
                if now - quiet_since >= self._quiet_limit_s():
                    raise self._timeout(operation, "MISSION_REQUEST or MISSION_ACK", stats.item_resends + 1,
                                      self.item_timeout_s)
                self._send_item(wire[last_sent])
                stats.item_resends += 1
                wait_until = now + self.item_timeout_s
                continue
            budget -= 1
            if budget < 0:
                raise MissionProtocolError(f"{operation} failed: vehicle sent more than "
                                           f"{self._message_budget(count)} messages without finishing")
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                if self._upload_ack_finishes(msg, stats, count, operation, last_sent):
                    return
                continue
            seq = msg.seq
            now = time.monotonic()
            if seq >= count or seq > newest + 1:
                self._send_mission_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)
                what = f"item {seq} of a {count}-item mission" if seq >= count else \
                    f"item {seq} before item {newest + 1}: not our transfer, another ground station may be uploading"
                raise MissionProtocolError(f"{operation} failed: vehicle requested {what}")
            stats.requests += 1
            stats.legacy_requests += msg.get_type() == "MISSION_REQUEST"
            if seq < newest or (seq == last_sent and now - answered_at < DUPLICATE_HOLDOFF_S):
                stats.ignored_requests += 1
                continue  # stale, or the network's duplicate of a request we answered
            if seq in stats.requested:
                stats.rerequests += 1
            else:
                stats.requested.add(seq)
                if progress is not None:
                    progress(len(stats.requested), count)
            newest = max(newest, seq)
            self._send_item(wire[seq])
            last_sent, answered_at, quiet_since = seq, now, now
            wait_until = now + self.item_timeout_s

    def _upload_ack_finishes(self, msg: Any, stats: _UploadStats, count: int, operation: str,
                             last_sent: int | None) -> bool:
        """True when this MISSION_ACK completes the upload; raises when it reports a failure; False to go on."""
        if msg.type == mavlink.MAV_MISSION_ACCEPTED:
            if len(stats.requested) == count:
                stats.accepted = True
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

    def download(self, mission_type: int = 0, *, progress: Callable[[int, int], None] | None = None,
                 deadline: float | None = None) -> DownloadedMission:
        """Read the vehicle's mission of ``mission_type``: MISSION_REQUEST_LIST, COUNT, REQUEST_INT each, ACK.

        MISSION_REQUEST_LIST is sent again after each ``ack_timeout_s``, 1 + ``max_retries`` times in all; each
        item is requested again every ``item_timeout_s`` (QGroundControl's timeouts) until it has gone
        unanswered for ``_quiet_limit_s`` (9 s by default): a link that is slow, lossy or flooded is waited
        for, not given up on after 1.5 s. ``deadline``: a ``time.monotonic()`` instant at which it gives up.
        """
        started = time.monotonic()
        operation = f"{_mission_type_label(mission_type)} download"
        self._status_text = None
        count = self._request_count(mission_type, operation, deadline)
        wire: list[MissionItem] = []
        retries = 0
        try:
            for seq in range(count):
                item, used = self._request_item(seq, mission_type, operation, deadline, count)
                wire.append(item)
                retries += used
                if progress is not None:
                    progress(seq + 1, count)
        except (LinkTimeout, UploadDeadline):
            self._send_mission_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)  # let it go idle
            raise
        self._send_mission_ack(mavlink.MAV_MISSION_ACCEPTED, mission_type)
        items, home = from_wire_items(wire, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0)
        return DownloadedMission(items=items, home=home, mission_type=mission_type,
                                 duration_s=time.monotonic() - started, item_retries=retries)

    def download_mission(self, mission_type: int = 0) -> list[MissionItem]:
        """The vehicle's mission items, numbered 0..N-1 (ArduPilot's home row stripped)."""
        return self.download(mission_type).items

    def _request_count(self, mission_type: int, operation: str, deadline: float | None = None) -> int:
        for _ in range(self.max_retries + 1):
            self._conn.mav.mission_request_list_send(self.info.system_id, self.info.component_id, mission_type)
            until = time.monotonic() + self.ack_timeout_s
            while (msg := self._next(("MISSION_COUNT", "MISSION_ACK"), _earlier(until, deadline))) is not None:
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.get_type() == "MISSION_COUNT":
                    return msg.count
                if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                    raise self._rejected(msg, operation, None)
            self._check_deadline(deadline, operation, 0, 0)
        raise self._timeout(operation, "MISSION_COUNT", self.max_retries + 1, self.ack_timeout_s)

    def _request_item(self, seq: int, mission_type: int, operation: str, deadline: float | None = None,
                      count: int = 0) -> tuple[MissionItem, int]:
        """Item ``seq`` and how many retries it took."""
        give_up = time.monotonic() + self._quiet_limit_s()
        attempt = 0
        while True:
            self._conn.mav.mission_request_int_send(self.info.system_id, self.info.component_id, seq, mission_type)
            until = _earlier(time.monotonic() + self.item_timeout_s, deadline)
            while (msg := self._next(("MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"), until)) is not None:
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type in (mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_INVALID_SEQUENCE):
                        continue  # stale or duplicate-induced; the retry below covers it
                    raise self._rejected(msg, operation, seq)
                if msg.seq == seq:
                    return item_from_message(msg), attempt
            self._check_deadline(deadline, f"{operation} of item {seq}", seq, count)
            attempt += 1
            if time.monotonic() >= give_up:
                raise self._timeout(f"{operation} of item {seq}", "MISSION_ITEM_INT", attempt, self.item_timeout_s)

    def _check_deadline(self, deadline: float | None, operation: str, done: int, total: int) -> None:
        if deadline is not None and time.monotonic() >= deadline:
            raise UploadDeadline(operation, done, total)

    # ----------------------------------------------------------------- verify, clear, current

    def upload_deadline_s(self, count: int) -> float:
        """The default deadline (s) of a whole ``upload_and_verify`` of ``count`` items: UPLOAD_DEADLINE_BASE_S and
        UPLOAD_DEADLINE_PER_ITEM_S for each item (three transfers: the old mission read, the upload, the read-back)."""
        return UPLOAD_DEADLINE_BASE_S + UPLOAD_DEADLINE_PER_ITEM_S * count

    def upload_and_verify(self, items: Sequence[MissionItem], *, mission_type: int = 0,
                          progress: Callable[[int, int], None] | None = None,
                          home: MissionItem | None = None, deadline_s: float | None = None,
                          stage: Callable[[str], None] | None = None) -> VerifiedUpload:
        """Upload, read back, compare item by item with what the autopilot should hold (``expected``).

        1. Before anything is sent, every item is checked against the autopilot's storage: one it would refuse
           is InvalidMissionInput naming the item and the MAV_MISSION_RESULT, and the vehicle keeps its mission.
        2. The vehicle's mission is read (what it holds before: the only way to tell it afterwards), tried again
           as the read-back is.
        3. Upload, then read back (a read-back that merely timed out is tried again, ``READBACK_ATTEMPTS`` times).
        4. On any failure from here on, the vehicle's mission is read again and the error says what it holds
           (``LinkError.holds``: its previous mission, the new one unverified, neither, or unknown): a failure
           is never reported as if nothing had happened. A read-back equal to what was sent is a success, however
           the upload went (its final MISSION_ACK lost, say).

        ``deadline_s``: the whole operation's deadline (default ``upload_deadline_s``), after which it stops with
        UploadDeadline. ``progress(done, total)`` counts items of each transfer, ``stage(text)`` names each one.
        Raises VerificationFailed at the first field that differs (``gcs_planner.link.verification.FIELD_RULES``).
        """
        started = time.monotonic()
        deadline = started + (deadline_s if deadline_s is not None else self.upload_deadline_s(len(items)))
        say = stage or (lambda _text: None)
        expected = self.expected_readback(items, mission_type=mission_type, home=home)
        cm = centimetre_altitudes(self.info.model)
        say("reading the vehicle's mission")
        try:
            previous = self._read_back(mission_type, progress, deadline)
        except LinkError as failure:
            raise failure.noted("nothing was sent: the vehicle keeps its mission") from None
        say("uploading")
        report = None
        try:
            report = self.upload_mission(items, mission_type=mission_type, progress=progress, home=home,
                                         deadline=deadline)
            say("verifying")
            downloaded = self._read_back(mission_type, progress, deadline)
        except LinkError as failure:
            say("checking what the vehicle holds")
            check_until = max(deadline, time.monotonic()) + self._quiet_limit_s() \
                + UPLOAD_DEADLINE_PER_ITEM_S * len(expected) / 3  # one more transfer, even past the deadline
            held = self._read_back(mission_type, None, check_until, quiet=True)
            if held is None or first_difference(expected, held.items, centimetre_altitude=cm) is not None:
                accepted = report is not None or self._upload_stats.accepted
                raise failure.found(vehicle_holds(expected, previous.items, None if held is None else held.items,
                                                  accepted, centimetre_altitude=cm)) from None
            downloaded = held  # the read-back matches what was sent: the upload did what it had to
            if report is None:
                wire = to_wire_items(items, mission_type=mission_type, home_at_seq0=self.info.home_at_seq0,
                                     home=home)
                report = self._upload_report(items, wire, mission_type, started, self._upload_stats)
        difference = first_difference(expected, downloaded.items, centimetre_altitude=cm)
        if difference is not None:
            failure = VerificationFailed(difference.describe(), seq=difference.seq, field=difference.field,
                                         sent=difference.expected, received=difference.received)
            raise failure.found(vehicle_holds(expected, previous.items, downloaded.items, True,
                                              centimetre_altitude=cm))
        return VerifiedUpload(upload=report, downloaded=downloaded, duration_s=time.monotonic() - started,
                              previous=previous)

    def _read_back(self, mission_type: int, progress, deadline: float, *, quiet: bool = False
                   ) -> DownloadedMission | None:
        """The vehicle's mission, tried up to READBACK_ATTEMPTS times while the read merely times out or the vehicle
        is busy (another upload running: DENIED, ERROR); ``quiet``: None instead of the last error."""
        error: LinkError | None = None
        for _ in range(READBACK_ATTEMPTS):
            try:
                return self.download(mission_type, progress=progress, deadline=deadline)
            except UploadDeadline as exc:
                error = exc
                break
            except (LinkTimeout, MissionRejected) as exc:
                error = exc
                if isinstance(exc, MissionRejected):
                    self._pause(min(self.ack_timeout_s, max(deadline - time.monotonic(), 0.0)))
        if quiet:
            return None
        raise error

    def _pause(self, seconds: float) -> None:
        """Wait ``seconds`` (s), keeping the heartbeat going and the messages read."""
        until = time.monotonic() + seconds
        while self._next((), until) is not None:
            pass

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
        raise self._timeout(operation, "MISSION_ACK", self.max_retries + 1, self.ack_timeout_s)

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
        raise self._timeout(f"set current item {seq}", f"COMMAND_ACK or MISSION_CURRENT with seq {wire_seq}",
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
        raise self._timeout(name, "COMMAND_ACK", self.max_retries + 1, self.ack_timeout_s)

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
        if signing_key is not None:  # replies need not be signed, but a bad signature or a replay is refused
            require_signing(conn, signing_key, ReplayGuard(), accept_unsigned=True)
        answer_timesync(conn)
        heartbeat = _wait_vehicle_heartbeat(conn, source_system, time.monotonic() + timeout_s, target_system)
        if heartbeat is None:
            error = NoHeartbeat(url, timeout_s)
            if getattr(conn.mav, "signatures_refused", 0):
                error.noted(f"{conn.mav.signatures_refused} frame(s) came signed with another key or replayed: "
                            "check --signing-key-file")
            raise error
    except BaseException:
        conn.close()
        raise
    info = VehicleInfo(system_id=heartbeat.get_srcSystem(), component_id=heartbeat.get_srcComponent(),
                       autopilot=heartbeat.autopilot, mav_type=heartbeat.type,
                       signs=bool(heartbeat.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED))
    conn.target_system, conn.target_component = info.system_id, info.component_id
    return VehicleLink(conn, info, url=url, ack_timeout_s=ack_timeout_s, item_timeout_s=item_timeout_s,
                       max_retries=max_retries)
