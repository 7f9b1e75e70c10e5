"""Vehicle side of the MAVLink mission protocol (https://mavlink.io/en/services/mission.html), socket-free.

``MissionServer`` is a state machine: feed it each received message with the time and the peer it came
from (``handle``), call ``poll`` regularly for timeouts, and send the ``Outgoing`` messages it returns to
their peers. The firmware's rules (``mavlink_mission.autopilots``: each personality cites its sources) and,
where the firmware would let two uploads mix, stricter ones:

- uploads (MISSION_COUNT, then MISSION_REQUEST_INT/MISSION_ITEM_INT per item, then MISSION_ACK) land in a
  staging buffer that replaces the stored plan only when the last item arrives, so a failed upload leaves
  the old plan in place (a real ArduPilot writes each item into its storage as it arrives, ``replace_item``/
  ``append_item`` after ``truncate``: a failed upload there leaves the new items up to the failure);
- a transfer is the uploader's ids *and* the link and address it came through (``Peer``), its count, and the
  items as received. Any anomaly cancels it (MAV_MISSION_OPERATION_CANCELLED to the uploader, the old plan
  kept): a MISSION_COUNT during the transfer (but a repeat of the uploader's own, same count from the same link
  and address: before any item arrived it is answered with the request again, as PX4 does, later it is a late
  copy and ignored), an item for a seq not yet requested, a re-sent item whose
  content differs from what arrived the first time, an item of the uploader's ids from another link or
  address. Neither firmware cancels on these (ArduPilot restarts on a second MISSION_COUNT from the same ids,
  PX4 answers it MAV_MISSION_ERROR and goes on): two ground stations with the same ids on one radio then mix
  their items into one mission, which must never happen;
- a duplicate of an item already stored is ignored when it comes within ``DUPLICATE_HOLDOFF_S`` of our answer
  (the network repeated it), and answered with the pending request again when it comes later (the uploader
  missed our request and sent its item again); the firmware answers every repeat (ArduPilot with a
  MISSION_ACK INVALID_SEQUENCE), which with a ground station that answers every request makes traffic grow
  with each duplicated datagram;
- after the personality's re-request time without the pending item it is requested again; after its upload
  timeout without a new item the upload is cancelled (MAV_MISSION_OPERATION_CANCELLED);
- while one uploader's transfer runs, a MISSION_COUNT or item from other ids gets the personality's
  ``busy_result`` (ArduPilot MAV_MISSION_DENIED, PX4 MAV_MISSION_ERROR) and the transfer goes on; downloads
  from other ids get MAV_MISSION_DENIED;
- a count above the capacity of its mission type is refused with MAV_MISSION_NO_SPACE;
- legacy MISSION_ITEM (float) and MISSION_REQUEST are accepted, the replies are always the _INT messages;
- once a transfer is complete, a repeat of its last item is acknowledged again (the uploader missed the ACK);
- mission, fence and rally plans are stored separately by ``mission_type``;
- download (MISSION_REQUEST_LIST -> MISSION_COUNT, item requests -> MISSION_ITEM_INT), MISSION_CLEAR_ALL,
  MISSION_SET_CURRENT (and ``set_current`` for MAV_CMD_DO_SET_MISSION_CURRENT);
- MISSION_CLEAR_ALL of a mission being flown (``mission_running()``) is refused with MAV_MISSION_ERROR where
  the personality refuses it (ArduPilot), and so is a clear during an upload (PX4 ignores that one); an
  upload of 0 items is accepted by both;
- every arriving item is checked against the one table of item validity (``mavlink_mission.item.item_problem``:
  out-of-range latitude/longitude, non-finite altitude of a navigation item, infinite params, unknown command
  or frame) and refused with its MAV_MISSION_RESULT, for every personality (PX4's protocol layer would store
  some of these and leave them to its feasibility checker; this vehicle never flies them);
- every arriving item is stored as the ``autopilot`` stores it (``mavlink_mission.autopilots``): the stored
  form is what a download returns, and an item the autopilot refuses ends the upload with its
  MAV_MISSION_RESULT (the old plan kept). On a home-at-seq-0 autopilot (ArduPilot) a download of seq 0
  returns the vehicle's own home (``home_row``), whatever was uploaded there.

Times are seconds on any monotonic clock (the vehicle uses wall time: protocol latency is real even when
the simulation runs fast).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.autopilots import ARDUPLANE, Autopilot, ItemRefused
from mavlink_mission.item import MissionItem, item_from_message, item_problem, item_to_message

MISSION = mavlink2.MAV_MISSION_TYPE_MISSION
FENCE = mavlink2.MAV_MISSION_TYPE_FENCE
RALLY = mavlink2.MAV_MISSION_TYPE_RALLY
ALL = mavlink2.MAV_MISSION_TYPE_ALL
DUPLICATE_HOLDOFF_S = 0.1
"""A repeat of a message already answered less than this long ago (s) is a network duplicate: not answered."""


@dataclass(frozen=True)
class Peer:
    """Who sent a message: MAVLink system and component id, the index of the link it came through, and the
    sender's address on that link ("HOST:PORT" on UDP; None where the link has a single peer)."""

    system: int
    component: int
    link: int = 0
    address: str | None = None

    def same_ids(self, other: "Peer") -> bool:
        """True if ``other`` has the same system and component ids (whatever link or address)."""
        return (self.system, self.component) == (other.system, other.component)


@dataclass(frozen=True)
class Outgoing:
    """A message to send to ``peer`` (through ``peer.link``)."""

    peer: Peer
    message: mavlink2.MAVLink_message


@dataclass
class _Upload:
    """An upload in progress: who, which plan, how many items, what arrived (stored and as received), and the
    times (s) of the last new item and of our last request."""

    peer: Peer
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    received: list[MissionItem] = field(default_factory=list)
    last_receive: float = 0.0
    last_request: float = 0.0


@dataclass(frozen=True)
class _Completed:
    """The last finished upload, to re-acknowledge a repeat of its final item."""

    peer: Peer
    mission_type: int
    count: int
    last_item: MissionItem | None


class MissionServer:
    """Mission protocol state machine of one vehicle (system ``system_id``, component ``component_id``).

    ``capacity``/``fence_capacity``/``rally_capacity``: most items each plan may hold (None: the autopilot's).
    ``autopilot``: how items are stored and the protocol's timing and answers; ``home_row()``: the seq 0 a
    download returns when the autopilot keeps home there; ``mission_running()``: True while the stored mission
    is being flown. ``rerequest_s``/``upload_timeout_s``: re-request and cancel times (s; None: the autopilot's).
    After a new mission plan is stored, ``revision`` increases and ``current_seq`` is 0; a valid
    MISSION_SET_CURRENT or ``set_current`` increases ``current_revision``. ``cancelled`` counts the uploads
    ended by an anomaly.
    """

    def __init__(self, capacity: int | None = None, fence_capacity: int | None = None,
                 rally_capacity: int | None = None, rerequest_s: float | None = None,
                 upload_timeout_s: float | None = None, system_id: int = 1, component_id: int = 1,
                 autopilot: Autopilot = ARDUPLANE, home_row: Callable[[], MissionItem] | None = None,
                 mission_running: Callable[[], bool] | None = None):
        self.autopilot = autopilot
        self.home_row = home_row
        self.mission_running = mission_running or (lambda: False)
        self.capacities = {MISSION: capacity if capacity is not None else autopilot.mission_capacity,
                           FENCE: fence_capacity if fence_capacity is not None else autopilot.fence_capacity,
                           RALLY: rally_capacity if rally_capacity is not None else autopilot.rally_capacity}
        self.rerequest_s = rerequest_s if rerequest_s is not None else autopilot.mission_rerequest_s
        self.upload_timeout_s = upload_timeout_s if upload_timeout_s is not None else autopilot.mission_upload_timeout_s
        self.system_id = system_id
        self.component_id = component_id
        self._store: dict[int, tuple[MissionItem, ...]] = {MISSION: (), FENCE: (), RALLY: ()}
        self._upload: _Upload | None = None
        self._completed: _Completed | None = None
        self.current_seq = 0
        self.revision = 0
        self.current_revision = 0
        self.cancelled = 0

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
        """Time-driven work: re-request the pending item, cancel an upload that brings nothing new."""
        up = self._upload
        if up is None:
            return []
        if now - up.last_receive > self.upload_timeout_s:
            return self._cancel()
        if now - up.last_request >= self.rerequest_s:
            return [self._request(up, now)]
        return []

    # ----------------------------------------------------------------------------------------- helpers
    def _addressed_to_me(self, msg: mavlink2.MAVLink_message) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.system_id) and tc in (0, self.component_id)

    def _ack(self, peer: Peer, result: int, mission_type: int) -> Outgoing:
        return Outgoing(peer, mavlink2.MAVLink_mission_ack_message(peer.system, peer.component, result,
                                                                   mission_type))

    def _request(self, up: _Upload, now: float) -> Outgoing:
        up.last_request = now
        return Outgoing(up.peer, mavlink2.MAVLink_mission_request_int_message(
            up.peer.system, up.peer.component, len(up.items), up.mission_type))

    def _cancel(self, *also: Peer) -> list[Outgoing]:
        """End the upload in progress (the old plan stays): OPERATION_CANCELLED to its uploader and ``also``."""
        up, self._upload = self._upload, None
        self.cancelled += 1
        peers = [up.peer] + [p for p in also if p != up.peer]
        return [self._ack(p, mavlink2.MAV_MISSION_OPERATION_CANCELLED, up.mission_type) for p in peers]

    def _other_uploader(self, peer: Peer) -> bool:
        """True if an upload of other system/component ids is in progress."""
        return self._upload is not None and not self._upload.peer.same_ids(peer)

    @staticmethod
    def _type_of(msg: mavlink2.MAVLink_message) -> int:
        return int(getattr(msg, "mission_type", 0) or 0)

    # ----------------------------------------------------------------------------------------- upload
    def _on_count(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        up = self._upload
        if up is not None:
            if not up.peer.same_ids(peer):
                return [self._ack(peer, self.autopilot.busy_result, mtype)]
            if peer == up.peer and int(msg.count) == up.count and mtype == up.mission_type:
                if up.items:  # a late copy of its own MISSION_COUNT: the network duplicated it
                    return []
                # the uploader sent its MISSION_COUNT again: our first request was lost (PX4 asks again)
                return [self._request(up, now)] if now - up.last_request >= DUPLICATE_HOLDOFF_S else []
            return self._cancel(peer)
        self._completed = None
        if mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if msg.count > self.capacities[mtype]:
            return [self._ack(peer, mavlink2.MAV_MISSION_NO_SPACE, mtype)]
        if msg.count == 0:  # both firmwares accept it at any time (see the personalities)
            self._commit(mtype, ())
            self._completed = _Completed(peer, mtype, 0, None)
            return [self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mtype)]
        self._upload = _Upload(peer, mtype, int(msg.count), last_receive=now)
        return [self._request(self._upload, now)]

    def _on_item(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        up = self._upload
        if up is None:
            done = self._completed
            if done is not None and done.peer == peer and done.mission_type == mtype and done.count > 0 \
                    and msg.seq == done.count - 1 and item_from_message(msg) == done.last_item:
                return [self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mtype)]
            return []
        if not up.peer.same_ids(peer):
            return [self._ack(peer, self.autopilot.busy_result, mtype)]
        if peer != up.peer or mtype != up.mission_type or msg.seq > len(up.items):
            return self._cancel(peer)  # the uploader's ids from elsewhere, another plan, or a seq not requested
        received = item_from_message(msg)
        if msg.seq < len(up.items):
            if received != up.received[msg.seq]:
                return self._cancel()  # an item that changed on a re-send: not one uploader's mission
            late = msg.seq == len(up.items) - 1 and now - up.last_request >= DUPLICATE_HOLDOFF_S
            return [self._request(up, now)] if late else []
        problem = item_problem(received)  # the shared table first: nothing invalid is ever stored or flown
        if problem is not None:
            self._upload = None
            return [self._ack(peer, problem.result, mtype)]
        try:
            up.items.append(self.autopilot.store(received, up.count))
        except ItemRefused as refused:
            self._upload = None  # the upload ends; the old plan stays
            return [self._ack(peer, refused.result, mtype)]
        up.received.append(received)
        up.last_receive = now
        if len(up.items) < up.count:
            return [self._request(up, now)]
        self._upload = None
        self._commit(mtype, tuple(up.items))
        self._completed = _Completed(peer, mtype, up.count, received)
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
        if self._other_uploader(peer):
            return [self._ack(peer, mavlink2.MAV_MISSION_DENIED, mtype)]
        if mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if self._upload is not None:
            self._upload = None  # the uploader reads back instead: its upload is over, the old plan kept
        return [Outgoing(peer, mavlink2.MAVLink_mission_count_message(
            peer.system, peer.component, len(self._store[mtype]), mtype))]

    def _on_request(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        if self._other_uploader(peer):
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
        if up is not None and up.peer.same_ids(peer) and msg.type != mavlink2.MAV_MISSION_ACCEPTED:
            self._upload = None
        return []

    # ----------------------------------------------------------------------------------------- clear/current
    def _on_clear_all(self, msg, now: float, peer: Peer) -> list[Outgoing]:
        mtype = self._type_of(msg)
        if self._upload is not None:
            result = self.autopilot.clear_during_upload_result
            return [] if result is None else [self._ack(peer, result, mtype)]
        if mtype != ALL and mtype not in self.capacities:
            return [self._ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if mtype in (MISSION, ALL) and self.mission_running() and not self.autopilot.clear_while_running:
            return [self._ack(peer, mavlink2.MAV_MISSION_ERROR, mtype)]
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
