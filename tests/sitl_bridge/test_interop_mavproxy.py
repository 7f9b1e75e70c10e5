"""Interoperability with MAVProxy (ArduPilot's command-line ground station, a real process nobody here wrote).

MAVProxy drives the simulated vehicle as a user at its prompt would: ``wp load FILE`` (its own QGC WPL reader
and upload, pymavlink's ``mavwp``), ``wp list`` (its download, printed one row per item), ``arm throttle``, and
AUTO (``mode AUTO`` on ArduPlane). Meanwhile an observer of our own on a second vehicle endpoint downloads what
the vehicle holds and watches MISSION_CURRENT, MISSION_ITEM_REACHED and the position, so that nothing is
taken from MAVProxy's word alone.

PX4: MAVProxy's wp module moves a mission without a home row as it is, so the PX4 personality is driven too;
its mode switch is not (MAVProxy 1.8.74/1.8.75 ``mode MISSION`` on PX4 passes pymavlink's ``px4_map`` tuple as
a float and fails with "required argument is not a float"), so there AUTO is MAV_CMD_MISSION_START, typed as
``long MISSION_START`` (MAVProxy's cmdlong module), which PX4's commander takes as "switch to mission mode".
"""
from __future__ import annotations

import math
import queue
import re
import threading
import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.missions import Mission, read_mission, write_mission
from locations import MISSIONS
from mavlink_mission.autopilots import autopilot_named
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import item_from_message, renumbered
from mavproxy_peer import MavProxy, require_mavproxy
from sitl_support import free_port
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig, open_link

pytestmark = [pytest.mark.interop, pytest.mark.slow]

CMAC = EnuOrigin(-35.363261, 149.165230, 584.0)
"""The home of every example mission (and of the vehicle here)."""
SPEEDUP = 40.0

LIST_ROW = re.compile(r"(?P<command>\d+) (?P<frame>\d+) (?P<x>-?\d+\.\d{10}) (?P<y>-?\d+\.\d{10}) "
                      r"(?P<z>-?\d+\.\d{6}) p1=(?P<p1>\S+) p2=(?P<p2>\S+) p3=(?P<p3>\S+) p4=(?P<p4>\S+) "
                      r"cur=(?P<cur>\d+) auto=(?P<auto>\d+)$")
"""One item as ``wp list`` prints it (MissionItemProtocolModule.show_and_save): command, frame, x and y in
degrees (``%.10f``, MAVProxy's ``x * 1e-7`` for a command with a location), z (``%f``), params (``%.1f``)."""


def mission_file(name: str, tmp_path):
    """The QGC WPL file MAVProxy loads for personality ``name``, and the mission our reader finds in it.

    ArduPlane: ``circuit.waypoints`` as it is (Mission Planner's home row, takeoff, five waypoints, land).
    PX4: ``px4_fixed_wing.plan``'s items written as a QGC WPL file without a home row (MAVProxy reads no
    .plan), the mission a PX4 user would load: positioned takeoff, waypoints, camera start/stop between them,
    a climbing LOITER_TO_ALT and a landing.
    """
    if name == "ardupilot":
        path = MISSIONS / "circuit.waypoints"
    else:
        path = tmp_path / "px4_fixed_wing.waypoints"
        write_mission(Mission(items=read_mission(MISSIONS / "px4_fixed_wing.plan").items), path)
    return path, read_mission(path)


def has_location(command: int) -> bool:
    """MAVProxy's ``has_location``: pymavlink's MAV_CMD entry says whether x/y are a latitude/longitude."""
    return getattr(m2.enums["MAV_CMD"].get(command), "has_location", True)


def as_mavproxy_sends(item):
    """``item`` (read from a QGC WPL row) as MAVProxy uploads it: pymavlink's ``mavwp`` reads x/y as float
    degrees and ``wp_to_mission_item_int`` sends ``int(deg * 1.0e7)``, truncated toward zero, so a coordinate
    whose double falls just short of its degE7 integer arrives 1e-7 deg (about 1 cm) short: -35.3558707 is sent
    as -353558706. The rest as written (the row's float columns are sent as float32, as anyone sends them)."""
    if not has_location(item.command):
        return item
    return replace(item, x=int(item.x / 1e7 * 1.0e7), y=int(item.y / 1e7 * 1.0e7))


def expected_download(autopilot, mission):
    """What a download returns after MAVProxy uploads ``mission``'s rows (home row included where the file has
    one), item by item as the autopilot stores them: ArduPlane keeps its own home at seq 0."""
    stored = autopilot.stored_mission([as_mavproxy_sends(item) for item in mission.items])
    if not autopilot.home_at_seq0:
        return stored
    home = autopilot.home_row(round(CMAC.lat_deg * 1e7), round(CMAC.lon_deg * 1e7), CMAC.alt_m)
    return [home] + [renumbered(item, 1) for item in stored]


def assert_listing_agrees(rows: list[re.Match], held) -> None:
    """Each row ``wp list`` printed is the downloaded item, to the precision MAVProxy prints."""
    assert len(rows) == len(held)
    for row, item in zip(rows, held):
        assert (int(row["command"]), int(row["frame"]), int(row["auto"])) == (item.command, item.frame, 1)
        scale = 1e7 if has_location(item.command) else 1.0
        assert (round(float(row["x"]) * scale), round(float(row["y"]) * scale)) == (item.x, item.y), row[0]
        assert float(row["z"]) == pytest.approx(item.z, abs=5e-7), row[0]
        for field, value in (("p1", item.param1), ("p2", item.param2), ("p3", item.param3), ("p4", item.param4)):
            if math.isnan(value):
                assert row[field] == "nan", row[0]
            else:
                assert float(row[field]) == pytest.approx(value, abs=0.05), row[0]


class Observer(threading.Thread):
    """Our own ground station on a second vehicle endpoint (a pymavlink ``udpin`` link), read by this thread from
    start to end: a UDP socket left unread for a fraction of a second at this speedup fills with telemetry and
    the kernel drops what comes next, a MISSION_COUNT as readily as an ATTITUDE.

    Records ``heartbeats``, ``current`` (MISSION_CURRENT seqs as they change), ``reached``
    (MISSION_ITEM_REACHED seqs) and ``farthest`` (the largest horizontal distance from home that
    GLOBAL_POSITION_INT reported, m); :meth:`download` reads the mission through it.
    """

    def __init__(self, port: int) -> None:
        super().__init__(name="observer", daemon=True)
        self.conn = open_link(f"udpin:127.0.0.1:{port}", 255, 190, None)
        self.heartbeats = 0
        self.current: list[int] = []
        self.reached: list[int] = []
        self.farthest = 0.0
        self._mission: queue.Queue = queue.Queue()
        self._stop_event = threading.Event()

    def run(self) -> None:
        while not self._stop_event.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self.heartbeats += 1
            elif kind in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK"):
                self._mission.put(msg)
            elif kind == "MISSION_CURRENT" and (not self.current or self.current[-1] != msg.seq):
                self.current.append(msg.seq)
            elif kind == "MISSION_ITEM_REACHED":
                self.reached.append(msg.seq)
            elif kind == "GLOBAL_POSITION_INT":
                e, n, _ = CMAC.point_to_enu(msg.lat / 1e7, msg.lon / 1e7, CMAC.alt_m)
                self.farthest = max(self.farthest, math.hypot(e, n))

    def wait(self, condition, timeout: float) -> bool:
        """Poll ``condition()`` until true or ``timeout`` s; its last value."""
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            time.sleep(0.02)
        return bool(condition())

    def _next(self, kind: str, timeout: float, seq: int | None = None):
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                msg = self._mission.get(timeout=left)
            except queue.Empty:
                break
            if msg.get_type() == kind and (seq is None or msg.seq == seq):
                return msg
        raise AssertionError(f"the observer's download got no {kind} (seq {seq}) within {timeout} s")

    def download(self, timeout: float = 5.0) -> list:
        """The vehicle's mission, MISSION_ITEM_INT by MISSION_ITEM_INT as it sends them (wire numbering)."""
        while not self._mission.empty():
            self._mission.get_nowait()
        self.conn.mav.send(m2.MAVLink_mission_request_list_message(1, 1, 0))
        count = self._next("MISSION_COUNT", timeout).count
        items = []
        for seq in range(count):
            self.conn.mav.send(m2.MAVLink_mission_request_int_message(1, 1, seq, 0))
            items.append(item_from_message(self._next("MISSION_ITEM_INT", timeout, seq)))
        self.conn.mav.send(m2.MAVLink_mission_ack_message(1, 1, m2.MAV_MISSION_ACCEPTED, 0))
        return items

    def stop(self) -> None:
        self._stop_event.set()
        if self.is_alive():
            self.join(2.0)
        self.conn.close()


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_mavproxy_loads_lists_arms_and_flies_the_mission(name, tmp_path):
    require_mavproxy()
    autopilot = autopilot_named(name)
    path, mission = mission_file(name, tmp_path)
    expected = expected_download(autopilot, mission)
    first = 1 if autopilot.home_at_seq0 else 0
    nav_seqs = [item.seq for item in expected[first:] if item.command < m2.MAV_CMD_NAV_LAST]  # MAV_CMD_NAV_*
    mavproxy_port, observer_port = free_port(), free_port()
    observer = Observer(observer_port)
    observer.start()
    config = VehicleConfig(home=CMAC, speedup=SPEEDUP, autopilot=autopilot,
                           endpoints=(f"udpout:127.0.0.1:{mavproxy_port}", f"udpout:127.0.0.1:{observer_port}"))
    started = time.monotonic()
    try:
        with MavProxy(f"udpin:127.0.0.1:{mavproxy_port}", tmp_path / "mavproxy") as mavproxy, \
                SimulatedVehicle(config):
            mavproxy.wait_for(r"Detected vehicle 1:1", timeout=20.0)
            # a udpin link answers the address it last heard from: hear the vehicle before asking it anything
            assert observer.wait(lambda: observer.heartbeats > 0, timeout=5.0)

            since = mavproxy.send(f"wp load {path}")
            rows = len(expected)
            mavproxy.wait_for(rf"Loaded {rows} waypoints from", since)
            ack = mavproxy.wait_for(r"Got MISSION_ACK: TYPE_MISSION: (\w+)", since)[0]
            assert ack[1] == "ACCEPTED", mavproxy.output(since)

            since = mavproxy.send("wp list")
            listing = mavproxy.wait_for(LIST_ROW.pattern, since, count=rows)

            held = observer.download()
            assert [replace(i, current=0) for i in held] == expected  # what MAVProxy loaded, as the autopilot stores it
            assert_listing_agrees(listing, held)

            since = mavproxy.send("arm throttle")
            mavproxy.wait_for(r"COMPONENT_ARM_DISARM: ACCEPTED", since)
            mavproxy.wait_for(r"\bARMED\b", since)
            since = mavproxy.send("mode AUTO" if name == "ardupilot" else "long MISSION_START")
            mavproxy.wait_for(r"(DO_SET_MODE|MISSION_START): ACCEPTED", since)
            # MAVProxy names the vehicle's new HEARTBEAT custom mode with pymavlink's ArduPlane / PX4 mode tables
            mavproxy.wait_for(r"Mode AUTO" if name == "ardupilot" else r"Mode MISSION", since)

            observer.wait(lambda: nav_seqs[-1] in observer.reached, timeout=60.0)
            assert observer.reached == nav_seqs, (observer.reached, nav_seqs)
            assert observer.current[-1] == nav_seqs[-1] and observer.current == sorted(observer.current)
            assert observer.farthest > 500.0
            # MAVProxy followed along: it announced the items the vehicle flew (its wp module, from MISSION_CURRENT)
            mavproxy.wait_for(rf"waypoint {nav_seqs[-1]}\b", since)
            if name == "ardupilot":
                # ArduPlane reports the GEOFENCE bit healthy without a fence; MAVProxy announces a clear bit as a
                # breach (so it does against a real PX4, whose SYS_STATUS never sets it)
                assert "fence breach" not in mavproxy.output()
    finally:
        observer.stop()
    assert time.monotonic() - started < 90.0
