"""Vehicle side of the MAVLink mission protocol (https://mavlink.io/en/services/mission.html), socket-free.

``MissionServer`` is a state machine: feed it each received message with the time and the peer it came
from (``handle``), call ``poll`` regularly for timeouts, and send the ``Outgoing`` messages it returns to
their peers. Rules it implements:

- uploads (MISSION_COUNT, then MISSION_REQUEST_INT/MISSION_ITEM_INT per item, then MISSION_ACK) land in a
  staging buffer that replaces the stored plan only when the last item arrives, so a failed upload leaves
  the old plan in place;
- after ``timeout_s`` of silence the pending item is requested again, up to ``max_retries`` times, then
  the upload is abandoned with MAV_MISSION_OPERATION_CANCELLED;
- a count above the capacity of its mission type is refused with MAV_MISSION_NO_SPACE;
- legacy MISSION_ITEM (float) and MISSION_REQUEST are accepted, the replies are always the _INT messages;
- once a transfer is complete, a repeat of its last item is acknowledged again (the uploader missed the ACK);
- while one peer uploads, every mission operation from another peer gets MAV_MISSION_DENIED;
- mission, fence and rally plans are stored separately by ``mission_type``;
- download (MISSION_REQUEST_LIST -> MISSION_COUNT, item requests -> MISSION_ITEM_INT), MISSION_CLEAR_ALL,
  MISSION_SET_CURRENT (and ``set_current`` for MAV_CMD_DO_SET_MISSION_CURRENT);
- every arriving item is stored as the ``autopilot`` stores it (``mavlink_mission.autopilots``): the stored
  form is what a download returns, and an item the autopilot refuses ends the upload with its
  MAV_MISSION_RESULT (the old plan kept). On a home-at-seq-0 autopilot (ArduPilot) a download of seq 0
  returns the vehicle's own home (``home_row``), whatever was uploaded there.

Unlike ArduPilot, which writes each item into its storage as it arrives (``MissionItemProtocol::
handle_mission_item`` -> ``replace_item``/``append_item``, after ``truncate``), the staging buffer makes an
upload all or nothing: a real ArduPilot left with a failed upload holds the new items up to the failure.

Times are seconds on any monotonic clock (the vehicle uses wall time: protocol latency is real even when
the simulation runs fast).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.autopilots import ARDUPLANE, Autopilot, ItemRefused
from mavlink_mission.item import MissionItem, item_from_message, item_to_message

MISSION = mavlink2.MAV_MISSION_TYPE_MISSION
FENCE = mavlink2.MAV_MISSION_TYPE_FENCE
RALLY = mavlink2.MAV_MISSION_TYPE_RALLY
ALL = mavlink2.MAV_MISSION_TYPE_ALL


@dataclass(frozen=True)
class Peer:
    """Who sent a message: MAVLink system and component id, and the index of the link it came through."""

    system: int
    component: int
    link: int = 0


@dataclass(frozen=True)
class Outgoing:
    """A message to send to ``peer`` (through ``peer.link``)."""

    peer: Peer
    message: mavlink2.MAVLink_message


@dataclass
class _Upload:
    """An upload in progress: who, which plan, how many items, what has arrived, retry bookkeeping (s)."""

    peer: Peer
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_activity: float = 0.0
    retries: int = 0


@dataclass(frozen=True)
class _Completed:
    """The last finished upload, to re-acknowledge a repeated final item."""

    peer: Peer
    mission_type: int
    count: int


class MissionServer:
    """Mission protocol state machine of one vehicle (system ``system_id``, component ``component_id``).

    ``capacity``/``fence_capacity``/``rally_capacity``: most items each plan may hold (None: the autopilot's).
    ``autopilot``: how items are stored; ``home_row()``: the seq 0 a download returns when the autopilot keeps
    home there. ``timeout_s``: silence
    (s) before the pending item is requested again; ``max_retries``: re-requests before giving up.
    After a new mission plan is stored, ``revision`` increases and ``current_seq`` is 0; a valid
    MISSION_SET_CURRENT or ``set_current`` increases ``current_revision``.
    """

    def __init__(self, capacity: int | None = None, fence_capacity: int | None = None,
                 rally_capacity: int | None = None, timeout_s: float = 1.5, max_retries: int = 5,
                 system_id: int = 1, component_id: int = 1, autopilot: Autopilot = ARDUPLANE,
                 home_row: Callable[[], MissionItem] | None = None):
        self.autopilot = autopilot
        self.home_row = home_row
        self.capacities = {MISSION: capacity if capacity is not None else autopilot.mission_capacity,
                           FENCE: fence_capacity if fence_capacity is not None else autopilot.fence_capacity,
                           RALLY: rally_capacity if rally_capacity is not None else autopilot.rally_capacity}
        self.timeout_s = timeout_s
        self.max_retries = max_retries
        self.system_id = system_id
        self.component_id = component_id
        self._store: dict[int, tuple[MissionItem, ...]] = {MISSION: (), FENCE: (), RALLY: ()}
        self._upload: _Upload | None = None
        self._completed: _Completed | None = None
        self.current_seq = 0
        self.revision = 0
        self.current_revision = 0

    # ----------------------------------------------------------------------------------------- queries
    def items(self, mission_type: int = MISSION) -> tuple[MissionItem, ...]:
        """The stored plan of ``mission_type`` (never the staging buffer)."""
        return self._store.get(mission_type, ())

    @property
    def uploading(self) -> bool:
        """True while an upload is in progress."""
        return self._upload is not None

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current mission item (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT); False if invalid."""
        if not 0 <= seq < len(self._store[MISSION]):
            return False
        self.current_seq = seq
        self.current_revision += 1
        return True

    # ----------------------------------------------------------------------------------------- inputs
    def handle(self, msg: mavlink2.MAVLink_message, now: float, peer: Peer) -> list[Outgoing]:
        """React to one received message; returns the messages to send. Unrelated messages give []."""
        kind = msg.get_type()
        handler = self._HANDLERS.get(kind)
        if handler is None or not self._addressed_to_me(msg):
            return []
        return handler(self, msg, now, peer)

    def poll(self, now: float) -> list[Outgoing]:
        """Time-driven work: re-request the pending item after silence, cancel after ``max_retries``."""
        up = self._upload
        if up is None or now - up.last_activity < self.timeout_s:
            return []
        if up.retries >= self.max_retries:
            self._upload = None
            return [self._ack(up.peer, mavlink2.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)]
        up.retries += 1
        up.last_activity = now
        return [self._request(up)]

    # ----------------------------------------------------------------------------------------- helpers
    def _addressed_to_me(self, msg: mavlink2.MAVLink_message) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.system_id) and tc in (0, self.component_id)

    def _ack(self, peer: Peer, result: int, mission_type: int) -> Outgoing:
        return Outgoing(peer, mavlink2.MAVLink_mission_ack_message(peer.system, peer.component, result,
                                                                   mission_type))

    def _request(self, up: _Upload) -> Outgoing:
        seq = len(up.items)
        return Outgoing(up.peer, mavlink2.MAVLink_mission_request_int_message(
            up.peer.system, up.peer.component, seq, up.mission_type))

    def _denied_for(self, peer: Peer) -> bool:
        """True if another peer's upload is in progress (so ``peer`` must be denied)."""
        return self._upload is not None and self._upload.peer != peer

    @staticmethod
    def _type_of(msg: mavlink2.MAVLink_message) -> int:
        return int(getattr(msg, "mission_type", 0) or 0)

    # ----------------------------------------------------------------------------------------- upload
    def _on_count(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        if self._denied_for(peer):
            return [self._ack(peer, mavlink2.MAV_MISSION_DENIED, mtype)]
        self._upload = None  # the same peer starting again abandons its previous upload
        self._completed = None
        if mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if msg.count > self.capacities[mtype]:
            return [self._ack(peer, mavlink2.MAV_MISSION_NO_SPACE, mtype)]
        if msg.count == 0:
            self._commit(mtype, ())
            self._completed = _Completed(peer, mtype, 0)
            return [self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mtype)]
        self._upload = _Upload(peer, mtype, int(msg.count), last_activity=now)
        return [self._request(self._upload)]

    def _on_item(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        up = self._upload
        if up is None:
            done = self._completed
            if done is not None and done.peer == peer and done.mission_type == mtype \
                    and done.count > 0 and msg.seq == done.count - 1:
                return [self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mtype)]
            return []
        if up.peer != peer:
            return [self._ack(peer, mavlink2.MAV_MISSION_DENIED, mtype)]
        if mtype != up.mission_type:
            return [self._ack(peer, mavlink2.MAV_MISSION_INVALID, mtype)]
        up.last_activity = now
        up.retries = 0
        if msg.seq != len(up.items):  # repeat of an earlier item, or one ahead: ask again for the one we need
            return [self._request(up)]
        try:
            up.items.append(self.autopilot.store(item_from_message(msg), up.count))
        except ItemRefused as refused:
            self._upload = None  # the upload ends; the old plan stays
            return [self._ack(peer, refused.result, mtype)]
        if len(up.items) < up.count:
            return [self._request(up)]
        self._upload = None
        self._commit(mtype, tuple(up.items))
        self._completed = _Completed(peer, mtype, up.count)
        return [self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mtype)]

    def _commit(self, mission_type: int, items: tuple[MissionItem, ...]) -> None:
        """Swap a complete plan in."""
        self._store[mission_type] = items
        if mission_type == MISSION:
            self.current_seq = 0
            self.revision += 1

    # ----------------------------------------------------------------------------------------- download
    def _on_request_list(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        if self._denied_for(peer):
            return [self._ack(peer, mavlink2.MAV_MISSION_DENIED, mtype)]
        if mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        self._upload = None
        return [Outgoing(peer, mavlink2.MAVLink_mission_count_message(
            peer.system, peer.component, len(self._store[mtype]), mtype))]

    def _on_request(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        if self._denied_for(peer):
            return [self._ack(peer, mavlink2.MAV_MISSION_DENIED, mtype)]
        if mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        plan = self._store[mtype]
        if not 0 <= msg.seq < len(plan):
            return [self._ack(peer, mavlink2.MAV_MISSION_INVALID_SEQUENCE, mtype)]
        item = plan[msg.seq]
        if msg.seq == 0 and mtype == MISSION and self.autopilot.home_at_seq0 and self.home_row is not None:
            item = self.home_row()
        item = replace(item, current=int(mtype == MISSION and msg.seq == self.current_seq))
        return [Outgoing(peer, item_to_message(item, peer.system, peer.component))]

    def _on_ack(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        """A GCS's MISSION_ACK ends its download; a GCS acking during its own upload cancels it."""
        up = self._upload
        if up is not None and up.peer == peer and msg.type != mavlink2.MAV_MISSION_ACCEPTED:
            self._upload = None
        return []

    # ----------------------------------------------------------------------------------------- clear/current
    def _on_clear_all(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        if self._denied_for(peer):
            return [self._ack(peer, mavlink2.MAV_MISSION_DENIED, mtype)]
        if mtype != ALL and mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        self._upload = None
        self._completed = None
        for t in (self.capacities if mtype == ALL else (mtype,)):
            self._commit(t, ())
        return [self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mtype)]

    def _on_set_current(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        self.set_current(int(msg.seq))
        return []

    _HANDLERS = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_ACK": _on_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current,
    }
