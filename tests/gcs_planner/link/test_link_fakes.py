"""Test doubles for the link tests: a scripted fake vehicle and a lossy UDP proxy (plus tests of the doubles).

``FakeVehicle`` is the vehicle side of the mission and command protocols on its own pymavlink connection, in a
thread, with knobs for the faults the ground station must survive or report. Downloads return items as the
autopilot it reports stores them (``mavlink_mission.autopilots``), not verbatim. ``LossyUdpProxy`` (the
fault proxy of ``tests/fault_proxy.py``) drops a seeded fraction of the datagrams in each direction.
Both stop by themselves (``stop()``/context manager) and never spin: every wait is a bounded select.
"""
from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from mavlink_mission.autopilots import autopilot_of_heartbeat
from mavlink_mission.item import MissionItem, item_from_message
from fault_proxy import FaultProxy

mavlink = mavutil.mavlink

VEHICLE_HOME = MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                           current=0, autocontinue=1, x=-353632610, y=1491652300, z=584.0)
"""What a fake ArduPilot reports as its home (seq 0) on download, whatever was uploaded there."""


@dataclass
class Behaviour:
    """What the fake vehicle does. Defaults: a well-behaved generic fixed-wing autopilot."""

    autopilot: int = mavlink.MAV_AUTOPILOT_GENERIC
    mav_type: int = mavlink.MAV_TYPE_FIXED_WING
    legacy_requests: bool = False
    """Request items with the deprecated MISSION_REQUEST instead of MISSION_REQUEST_INT."""
    rerequest_seqs: frozenset[int] = frozenset()
    """Request each of these items twice in a row (a duplicated request on a noisy link)."""
    invalid_sequence_on_duplicate: bool = False
    """Answer an item it did not ask for with MISSION_ACK INVALID_SEQUENCE and go on (ArduPilot)."""
    request_beyond_count: bool = False
    """After the last item, request item ``count`` instead of acknowledging."""
    reject_count: int | None = None
    """Answer MISSION_COUNT with this MAV_MISSION_RESULT."""
    reject_item: tuple[int, int] | None = None
    """(seq, MAV_MISSION_RESULT): answer that item with this error."""
    reject_text: str | None = None
    """STATUSTEXT sent just before a rejection."""
    quiet_after_items: int | None = None
    """Stop answering anything (heartbeats go on) once this many items were received; 0: from the start."""
    corrupt_readback: Callable[[MissionItem], MissionItem] | None = None
    """Applied to every item sent back on download."""
    readback_limit: int | None = None
    """Report at most this many items on download (a vehicle that kept only part of the mission)."""
    signing_key: bytes | None = None
    """Accept only messages signed with this key; sign its own messages with it."""
    item_timeout_s: float = 0.25
    """Re-request an item when it has not arrived in this long (the spec's item timeout)."""
    max_rerequests: int = 20
    command_results: dict[int, int] = field(default_factory=dict)
    """COMMAND_LONG command -> MAV_RESULT to answer (default ACCEPTED)."""
    ignore_commands: frozenset[int] = frozenset()
    """COMMAND_LONG commands never answered (a vehicle that drops what it does not know)."""
    answer_mission_set_current: bool = True
    heartbeat_period_s: float = 0.2


class FakeVehicle:
    """A scripted vehicle on ``udpin:127.0.0.1:<port>``; ``url`` is what the ground station connects to."""

    def __init__(self, behaviour: Behaviour | None = None, *, system_id: int = 1, component_id: int = 1,
                 listen: str = "udpin:127.0.0.1:0") -> None:
        self.behaviour = behaviour or Behaviour()
        self.conn = mavutil.mavlink_connection(listen, source_system=system_id, source_component=component_id)
        if listen.startswith("udpin:"):
            self.port = self.conn.port.getsockname()[1]
            self.url = f"udpout:127.0.0.1:{self.port}"
        elif listen.startswith("tcpin:"):
            self.port = self.conn.listen.getsockname()[1]
            self.url = f"tcp:127.0.0.1:{self.port}"
        elif listen.startswith("udpout:"):  # the ground station listens
            self.port = int(listen.rsplit(":", 1)[1])
            self.url = f"udpin:127.0.0.1:{self.port}"
        else:
            raise ValueError(f"fake vehicle cannot listen on {listen}")
        if self.behaviour.signing_key is not None:
            self.conn.setup_signing(self.behaviour.signing_key, sign_outgoing=True,
                                    allow_unsigned_callback=self._reject_unsigned)
        self.missions: dict[int, list[MissionItem]] = {}
        """Stored missions by mission type, exactly as received (wire numbering)."""
        self.received_types: list[str] = []
        self.signed_received = 0
        self.unsigned_rejected = 0
        self.commands: list[tuple[int, tuple[float, ...]]] = []
        self.current_seq = 0
        self.uploads_completed = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._rx: dict | None = None  # upload in progress: count, type, expected, items, deadline, retries
        self._items_received = 0
        self._last_upload: tuple[int, int] | None = None  # (mission_type, count) of the last completed upload
        self._gcs: tuple[int, int] = (255, 190)
        self._stored: tuple[list, int, list[MissionItem]] | None = None  # (received list, its length, as stored)
        self._thread = threading.Thread(target=self._run, name="fake-vehicle", daemon=True)

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> FakeVehicle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()

    def __enter__(self) -> FakeVehicle:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _reject_unsigned(self, _mav: object, _msg_id: int) -> bool:
        self.unsigned_rejected += 1
        return False

    # ------------------------------------------------------------------ loop

    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_heartbeat:
                self.conn.mav.heartbeat_send(self.behaviour.mav_type, self.behaviour.autopilot, 0, 0,
                                             mavlink.MAV_STATE_STANDBY)
                next_heartbeat = now + self.behaviour.heartbeat_period_s
            self._check_rx_timeout(now)
            wait = min(next_heartbeat - now, 0.05)
            if self._rx is not None:
                wait = min(wait, max(self._rx["deadline"] - now, 0.0))
            msg = self.conn.recv_match(blocking=True, timeout=max(wait, 0.001))
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if msg.get_signed():
                self.signed_received += 1
            self.received_types.append(msg.get_type())
            if self._quiet():
                continue
            self._handle(msg)

    def _quiet(self) -> bool:
        limit = self.behaviour.quiet_after_items
        return limit is not None and self._items_received >= limit

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            return
        if getattr(msg, "target_system", 1) not in (0, self.conn.mav.srcSystem):
            return
        self._gcs = (msg.get_srcSystem(), msg.get_srcComponent())
        handler = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": self._on_set_current,
            "COMMAND_LONG": self._on_command,
        }.get(kind)
        if handler is not None:
            handler(msg)

    # ------------------------------------------------------------------ upload (vehicle receives)

    def _ack(self, result: int, mission_type: int) -> None:
        if result != mavlink.MAV_MISSION_ACCEPTED and self.behaviour.reject_text:
            self.conn.mav.statustext_send(mavlink.MAV_SEVERITY_ERROR, self.behaviour.reject_text.encode())
        self.conn.mav.mission_ack_send(*self._gcs, result, mission_type)

    def _request(self, seq: int, mission_type: int) -> None:
        if self.behaviour.legacy_requests:
            self.conn.mav.mission_request_send(*self._gcs, seq, mission_type)
        else:
            self.conn.mav.mission_request_int_send(*self._gcs, seq, mission_type)
        if self._rx is not None:
            self._rx["deadline"] = time.monotonic() + self.behaviour.item_timeout_s

    def _on_count(self, msg) -> None:
        if self.behaviour.reject_count is not None:
            self._ack(self.behaviour.reject_count, msg.mission_type)
            return
        if self._rx is not None and self._rx["count"] == msg.count and self._rx["expected"] == 0:
            self._request(0, msg.mission_type)  # a resent MISSION_COUNT: ask again
            return
        if msg.count == 0:
            with self._lock:
                self.missions[msg.mission_type] = []
            self._ack(mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)
            return
        self._rx = {"count": msg.count, "type": msg.mission_type, "expected": 0, "items": [],
                    "deadline": 0.0, "retries": 0}
        self._request(0, msg.mission_type)

    def _on_item(self, msg) -> None:
        rx = self._rx
        if rx is None:
            if self._last_upload == (msg.mission_type, msg.seq + 1):
                self._ack(mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)  # our final ack was lost: repeat it
            return
        if msg.mission_type != rx["type"]:
            return
        if msg.seq != rx["expected"]:
            if self.behaviour.invalid_sequence_on_duplicate:
                self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, rx["type"])
            return
        self._items_received += 1
        if self.behaviour.reject_item is not None and self.behaviour.reject_item[0] == msg.seq:
            self._rx = None
            self._ack(self.behaviour.reject_item[1], msg.mission_type)
            return
        rx["items"].append(item_from_message(msg))
        rx["expected"] += 1
        rx["retries"] = 0
        if self._quiet():
            return
        if rx["expected"] < rx["count"]:
            seq = rx["expected"]
            self._request(seq, rx["type"])
            if seq in self.behaviour.rerequest_seqs:
                self._request(seq, rx["type"])
            return
        if self.behaviour.request_beyond_count:
            self._request(rx["count"], rx["type"])
            self._rx = None
            return
        with self._lock:
            self.missions[rx["type"]] = rx["items"]
            self.uploads_completed += 1
        self._last_upload = (rx["type"], rx["count"])
        self._rx = None
        self._ack(mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)

    def _check_rx_timeout(self, now: float) -> None:
        rx = self._rx
        if rx is None or now < rx["deadline"] or self._quiet():
            return
        if rx["retries"] >= self.behaviour.max_rerequests:
            self._rx = None  # give up, back to idle (old mission kept)
            return
        rx["retries"] += 1
        self._request(rx["expected"], rx["type"])

    # ------------------------------------------------------------------ download (vehicle sends)

    def _readback(self, mission_type: int) -> list[MissionItem]:
        """What a download returns: the items as the reported autopilot stores them (ArduPilot's seq 0: its
        own home). ``missions`` keeps them exactly as received."""
        with self._lock:
            received = self.missions.get(mission_type, [])
            items = list(received)
        cached = self._stored
        if cached is not None and cached[0] is received and cached[1] == len(items):  # once per upload, not request
            items = list(cached[2])
        else:
            model = autopilot_of_heartbeat(self.behaviour.autopilot)
            items = [model.store(item, len(items)) for item in items]
            self._stored = (received, len(items), list(items))
        model = autopilot_of_heartbeat(self.behaviour.autopilot)
        if model.home_at_seq0 and mission_type == mavlink.MAV_MISSION_TYPE_MISSION and items:
            items[0] = replace(VEHICLE_HOME, seq=0)
        if self.behaviour.readback_limit is not None:
            items = items[:self.behaviour.readback_limit]
        return items

    def _on_request_list(self, msg) -> None:
        self.conn.mav.mission_count_send(*self._gcs, len(self._readback(msg.mission_type)), msg.mission_type)

    def _on_request(self, msg) -> None:
        items = self._readback(msg.mission_type)
        if msg.seq >= len(items):
            self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        item = items[msg.seq]
        if self.behaviour.corrupt_readback is not None:
            item = self.behaviour.corrupt_readback(item)
        self.conn.mav.mission_item_int_send(
            *self._gcs, item.seq, item.frame, item.command, int(item.seq == self.current_seq), item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z, msg.mission_type)

    def _on_clear(self, msg) -> None:
        with self._lock:
            self.missions[msg.mission_type] = []
        self._ack(mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)

    # ------------------------------------------------------------------ commands

    def _on_set_current(self, msg) -> None:
        if not self.behaviour.answer_mission_set_current:
            return
        self.current_seq = msg.seq
        self.conn.mav.mission_current_send(msg.seq)

    def _on_command(self, msg) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self.commands.append((msg.command, params))
        if msg.command in self.behaviour.ignore_commands:
            return
        result = self.behaviour.command_results.get(msg.command, mavlink.MAV_RESULT_ACCEPTED)
        if msg.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and result == mavlink.MAV_RESULT_ACCEPTED:
            self.current_seq = int(msg.param1)
        self.conn.mav.command_ack_send(msg.command, result, 0, 0, *self._gcs)


def LossyUdpProxy(vehicle_port: int, *, loss: float = 0.1, seed: int = 1) -> FaultProxy:
    """The fault proxy dropping ``loss`` of the datagrams each way (and nothing else)."""
    return FaultProxy(vehicle_port, loss=loss, seed=seed)


def waypoints(n: int, *, lat0: int = 473977418, lon0: int = 85455939) -> list[MissionItem]:
    """``n`` NAV_WAYPOINT items along a line, distinct in every compared field."""
    return [MissionItem(seq=i, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                        current=int(i == 0), autocontinue=1, param1=0.0, param2=2.0 + 0.1 * (i % 7),
                        param3=0.0, param4=float("nan"), x=lat0 + 137 * i, y=lon0 - 211 * i, z=50.0 + 0.25 * i)
            for i in range(n)]


# ---------------------------------------------------------------------- tests of the doubles


def test_proxy_drops_about_the_asked_fraction_each_way() -> None:
    echo = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    echo.bind(("127.0.0.1", 0))
    echo.settimeout(0.5)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    received = []

    def drain() -> None:  # read as it arrives: an unread socket overflows at a few hundred datagrams
        try:
            while True:
                received.append(echo.recvfrom(100)[0])
        except (socket.timeout, OSError):
            pass

    reader = threading.Thread(target=drain, daemon=True)
    try:
        with LossyUdpProxy(echo.getsockname()[1], loss=0.1, seed=7) as proxy:
            reader.start()
            front = int(proxy.url.rsplit(":", 1)[1])
            for i in range(200):  # fewer than the echo socket's receive buffer holds
                client.sendto(b"%d" % i, ("127.0.0.1", front))
                if i % 50 == 49:
                    time.sleep(0.02)  # as a radio paces its datagrams: the proxy's own socket must not overflow
            deadline = time.monotonic() + 10.0  # the proxy thread may lag on a busy machine
            while proxy.forwarded["up"] + proxy.dropped["up"] < 200 and time.monotonic() < deadline:
                time.sleep(0.01)
            reader.join(timeout=5.0)
        assert len(received) == proxy.forwarded["up"]
        assert 8 <= proxy.dropped["up"] <= 35  # 20 expected
    finally:
        echo.close()
        client.close()


def test_fake_vehicle_sends_heartbeats_to_a_ground_station() -> None:
    with FakeVehicle() as vehicle:
        gcs = mavutil.mavlink_connection(vehicle.url, source_system=255, source_component=190)
        try:
            gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            heartbeat = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        finally:
            gcs.close()
    assert heartbeat is not None and heartbeat.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
