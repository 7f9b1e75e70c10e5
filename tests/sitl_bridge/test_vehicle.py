"""The vehicle over real loopback sockets, and its synchronous (socket-free) use."""
import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as m2

from sitl_support import HOME, command, download, free_port, mission_items, recv, upload
from sitl_bridge.flight_model import FlightParams
from sitl_bridge.mission_server import Peer
from mavlink_mission.autopilots import FlightMode as Mode
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig, open_link
from mavlink_mission.autopilots import autopilot_named

SQUARE = [(400.0, 0.0), (400.0, 400.0), (0.0, 400.0)]


def config(*endpoints, **kw):
    kw.setdefault("speedup", 50.0)
    kw.setdefault("track_limit", 100_000)
    return VehicleConfig(home=HOME, endpoints=tuple(endpoints), **kw)


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_upload_download_arm_start_and_every_item_reached(gcs_udp, name):
    """Each personality numbers, stores, reports and flies the square as its firmware does: ArduPilot with a
    home row at seq 0 (read back as the vehicle's home), frames read back GLOBAL_RELATIVE_ALT (ArduPilot) or
    GLOBAL_RELATIVE_ALT_INT (PX4), MISSION_CURRENT.total without home; a 2 m acceptance radius makes ArduPlane
    fly every corner, while PX4 ignores it and switches an L1 distance early."""
    port, gcs = gcs_udp
    autopilot = autopilot_named(name)
    items = mission_items(SQUARE, home_row=autopilot.home_at_seq0, acceptance_m=2.0)
    first = 1 if autopilot.home_at_seq0 else 0
    with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}", autopilot=autopilot)) as vehicle:
        hb = recv(gcs, ["HEARTBEAT"])
        assert hb is not None and hb.type == m2.MAV_TYPE_FIXED_WING and hb.autopilot == autopilot.mav_autopilot
        assert not hb.base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED
        ack = upload(gcs, items)
        assert ack is not None and ack.type == m2.MAV_MISSION_ACCEPTED
        back = download(gcs)
        frame = m2.MAV_FRAME_GLOBAL_RELATIVE_ALT if name == "ardupilot" else m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        assert [(m.seq, m.frame, m.command, m.x, m.y, m.z) for m in back[first:]] == \
               [(m.seq, frame, m.command, m.x, m.y, m.z) for m in items[first:]]
        if autopilot.home_at_seq0:
            assert (back[0].x, back[0].y, back[0].frame) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), 0)
        assert command(gcs, m2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == m2.MAV_RESULT_ACCEPTED
        hb = recv(gcs, ["HEARTBEAT"], condition=lambda m: m.base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None
        assert command(gcs, m2.MAV_CMD_MISSION_START, 0.0, 0.0) == m2.MAV_RESULT_ACCEPTED
        reached = []
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and (not reached or reached[-1] != len(items) - 1):
            msg = recv(gcs, ["MISSION_ITEM_REACHED"], timeout=2.0)
            if msg is not None:
                reached.append(msg.seq)
        assert reached == list(range(first, len(items)))
        current = recv(gcs, ["MISSION_CURRENT"], condition=lambda m: m.mission_state == m2.MISSION_STATE_COMPLETE)
        assert current is not None and current.total == len(SQUARE)  # home is not counted
        t_reached = vehicle.sim_time
        deadline = time.monotonic() + 5.0
        while vehicle.sim_time < t_reached + 3.0 and time.monotonic() < deadline:
            time.sleep(0.02)
        track = vehicle.flown_track
        misses = [min(math.hypot(p.x - e, p.y - n) for p in track) for e, n in SQUARE[:-1]]
        if name == "ardupilot":
            assert max(misses) < 3.0
        else:
            assert all(5.0 < miss < 40.0 for miss in misses)  # the corners cut by an L1 distance
        assert command(gcs, m2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0) == m2.MAV_RESULT_DENIED  # in flight


def test_telemetry_streams_and_rates(gcs_udp):
    port, gcs = gcs_udp
    with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}", speedup=20.0)):
        seen = {}
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            msg = gcs.recv_match(blocking=True, timeout=0.2)
            if msg is not None:
                seen.setdefault(msg.get_type(), []).append(msg)
        for kind in ("HEARTBEAT", "SYS_STATUS", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "HOME_POSITION",
                     "MISSION_CURRENT", "AUTOPILOT_VERSION"):
            assert kind in seen, kind
        gpi = seen["GLOBAL_POSITION_INT"]
        span = (gpi[-1].time_boot_ms - gpi[0].time_boot_ms) / 1000.0
        assert span > 5.0
        assert (len(gpi) - 1) / span == pytest.approx(10.0, rel=0.15)  # per simulated second
        hb = seen["HEARTBEAT"]
        assert (len(hb) - 1) / span == pytest.approx(1.0, rel=0.35)
        assert seen["AUTOPILOT_VERSION"][0].capabilities & m2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert seen["AUTOPILOT_VERSION"][0].capabilities & m2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        home = seen["HOME_POSITION"][0]
        assert (home.latitude, home.longitude) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7))
        assert gpi[0].lat == round(HOME.lat_deg * 1e7) and gpi[0].relative_alt == 0
        assert all(m.get_header().srcSystem == 1 for m in gpi)


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_sys_status_geofence_bits_as_the_firmware_sets_them(gcs_udp, name):
    """No fence is present or enabled on either personality. ArduPilot still sets the GEOFENCE health bit
    (GCS_Common.cpp send_sys_status: healthy unless AC_Fence::sys_status_failed, which is false without a
    fence), and a ground station reads a clear bit as a breach: MAVProxy's fence module said "fence breach" on
    connecting to our ArduPlane. PX4's SYS_STATUS stream never sets the bit."""
    port, gcs = gcs_udp
    with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}", autopilot=autopilot_named(name), speedup=10.0)):
        status = recv(gcs, ["SYS_STATUS"])
    assert status is not None
    fence = m2.MAV_SYS_STATUS_GEOFENCE
    assert not status.onboard_control_sensors_present & fence and not status.onboard_control_sensors_enabled & fence
    assert bool(status.onboard_control_sensors_health & fence) == (name == "ardupilot")
    assert status.onboard_control_sensors_health & m2.MAV_SYS_STATUS_SENSOR_GPS  # the sensors stay healthy


def test_commands_acked(gcs_udp):
    port, gcs = gcs_udp
    with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}")):
        assert recv(gcs, ["HEARTBEAT"]) is not None
        assert command(gcs, 31999) == m2.MAV_RESULT_UNSUPPORTED
        assert command(gcs, m2.MAV_CMD_MISSION_START) == m2.MAV_RESULT_DENIED  # no mission, not armed
        assert command(gcs, m2.MAV_CMD_REQUEST_MESSAGE, float(m2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)) == 0
        assert recv(gcs, ["AUTOPILOT_VERSION"]) is not None
        assert command(gcs, m2.MAV_CMD_REQUEST_MESSAGE, 9999.0) == m2.MAV_RESULT_DENIED
        assert command(gcs, m2.MAV_CMD_SET_MESSAGE_INTERVAL, float(m2.MAVLINK_MSG_ID_ATTITUDE), -1.0) == 0
        assert upload(gcs, mission_items(SQUARE)).type == m2.MAV_MISSION_ACCEPTED
        assert command(gcs, m2.MAV_CMD_DO_SET_MISSION_CURRENT, 2.0) == m2.MAV_RESULT_ACCEPTED
        assert recv(gcs, ["MISSION_CURRENT"], condition=lambda m: m.seq == 2) is not None
        assert command(gcs, m2.MAV_CMD_DO_SET_MISSION_CURRENT, 7.0) == m2.MAV_RESULT_DENIED
        gcs.mav.send(m2.MAVLink_mission_set_current_message(1, 1, 1))
        assert recv(gcs, ["MISSION_CURRENT"], condition=lambda m: m.seq == 1) is not None
        assert command(gcs, m2.MAV_CMD_DO_SET_MODE, 1.0, 77.0) == m2.MAV_RESULT_DENIED
        assert command(gcs, m2.MAV_CMD_DO_SET_MODE, float(m2.MAV_MODE_FLAG_AUTO_ENABLED)) == 0
        assert command(gcs, m2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == 0  # armed in AUTO: launches
        assert recv(gcs, ["MISSION_ITEM_REACHED"], timeout=10.0, condition=lambda m: m.seq == 2) is not None


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_get_home_position_is_answered_with_home(gcs_udp, name):
    """MAV_CMD_GET_HOME_POSITION (deprecated for REQUEST_MESSAGE, still sent by MAVProxy's wp module until it
    has a HOME_POSITION) is answered as both firmwares do: HOME_POSITION, MAV_RESULT_ACCEPTED. The periodic
    HOME_POSITION stream is off here, so the one that arrives is the answer."""
    port, gcs = gcs_udp
    with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}", autopilot=autopilot_named(name))):
        assert recv(gcs, ["HEARTBEAT"]) is not None
        assert command(gcs, m2.MAV_CMD_SET_MESSAGE_INTERVAL, float(m2.MAVLINK_MSG_ID_HOME_POSITION), -1.0) == 0
        time.sleep(0.2)
        while gcs.recv_match(type="HOME_POSITION", blocking=False) is not None:  # any sent before the stream stopped
            pass
        assert recv(gcs, ["HOME_POSITION"], timeout=0.5) is None
        assert command(gcs, m2.MAV_CMD_GET_HOME_POSITION) == m2.MAV_RESULT_ACCEPTED
        home = recv(gcs, ["HOME_POSITION"], timeout=2.0)
    assert home is not None
    assert (home.latitude, home.longitude) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7))


def test_two_udp_endpoints_and_tcp_server():
    p1, p2, ptcp = free_port(), free_port(), free_port(socket.SOCK_STREAM)
    g1 = open_link(f"udpin:127.0.0.1:{p1}", 255, 190, None)
    g2 = open_link(f"udpin:127.0.0.1:{p2}", 255, 191, None)
    try:
        cfg = config(f"udpout:127.0.0.1:{p1}", f"udpout:127.0.0.1:{p2}", f"tcpin:127.0.0.1:{ptcp}")
        with SimulatedVehicle(cfg):
            assert recv(g1, ["HEARTBEAT"]) is not None
            assert recv(g2, ["HEARTBEAT"]) is not None
            g3 = open_link(f"tcp:127.0.0.1:{ptcp}", 255, 192, None)
            try:
                assert command(g3, m2.MAV_CMD_REQUEST_MESSAGE, float(m2.MAVLINK_MSG_ID_HOME_POSITION)) == 0
                assert recv(g3, ["HOME_POSITION"]) is not None
                assert upload(g2, mission_items(SQUARE[:1])).type == m2.MAV_MISSION_ACCEPTED
            finally:
                g3.close()
    finally:
        g1.close()
        g2.close()


def test_garbage_mavlink1_and_floods_do_not_stop_it(gcs_udp):
    port, gcs = gcs_udp
    vport = free_port()
    with SimulatedVehicle(config(f"udpin:127.0.0.1:{vport}")) as vehicle:
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            for blob in (b"\xfd\x09garbage", b"\xfe\x05\x00\x00\x00\x00", bytes(range(256)) * 3, b"", b"\xfd" * 300):
                raw.sendto(blob, ("127.0.0.1", vport))
            hb = m2.MAVLink_heartbeat_message(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
            packer = m2.MAVLink(None, 255, 190)
            frame = hb.pack(packer)
            for _ in range(5000):
                raw.sendto(frame, ("127.0.0.1", vport))
            unknown = bytearray(m2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(packer))
            unknown[7:10] = (4242).to_bytes(3, "little")  # a message id nobody defines (CRC now wrong too)
            raw.sendto(bytes(unknown), ("127.0.0.1", vport))
            client = open_link(f"udpout:127.0.0.1:{vport}", 255, 190, None)
            try:
                deadline = time.monotonic() + 10.0
                result = None
                while result is None and time.monotonic() < deadline:
                    result = command(client, m2.MAV_CMD_REQUEST_MESSAGE, float(m2.MAVLINK_MSG_ID_HOME_POSITION),
                                     timeout=1.0)
                assert result == m2.MAV_RESULT_ACCEPTED
            finally:
                client.close()
        finally:
            raw.close()
        assert vehicle.bad_frames > 0


def test_synchronous_use_is_deterministic_for_a_seed():
    def run(seed):
        v = SimulatedVehicle(VehicleConfig(home=HOME, seed=seed, track_limit=10_000,
                                           flight=FlightParams(wind_east=3.0, gust_sigma=1.5)))
        peer = Peer(255, 190, 0)
        items = mission_items(SQUARE[:2])  # home row + 2 waypoints
        v.handle_message(m2.MAVLink_mission_count_message(1, 1, len(items), 0), peer)
        for item in items:
            v.handle_message(item, peer)
        assert len(v.mission_items) == 3
        assert v.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0]) == 0
        assert v.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0]) == 0
        assert v.flying and v.mode == Mode.AUTO
        v.run_for(40.0)
        return v
    a, b, c = run(3), run(3), run(4)
    assert a.reached == [1, 2] and a.mission_complete
    ta, tb, tc = a.flown_track, b.flown_track, c.flown_track
    assert [(p.x, p.y) for p in ta] == [(p.x, p.y) for p in tb]
    assert (ta[-1].x, ta[-1].y) != (tc[-1].x, tc[-1].y)
    assert a.sim_time == pytest.approx(40.0)


def flying(points, autopilot=None) -> SimulatedVehicle:
    """A synchronous vehicle (of ``autopilot``, default ArduPlane) given waypoints at ``points``, armed and
    started."""
    v = SimulatedVehicle(VehicleConfig(home=HOME) if autopilot is None else
                         VehicleConfig(home=HOME, autopilot=autopilot))
    peer = Peer(255, 190, 0)
    items = mission_items(points, home_row=v.config.autopilot.home_at_seq0)
    v.handle_message(m2.MAVLink_mission_count_message(1, 1, len(items), 0), peer)
    for item in items:
        v.handle_message(item, peer)
    v.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0])
    v.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0])
    return v


def test_rtl_and_loiter_modes():
    v = flying([(3000.0, 0.0)])
    v.run_for(20.0)
    assert v.state.x == pytest.approx(600.0, abs=5.0)
    assert v.command(m2.MAV_CMD_NAV_RETURN_TO_LAUNCH, [0, 0, 0, 0]) == 0
    v.run_for(60.0)
    assert math.hypot(v.state.x, v.state.y) < 80.0
    assert v.command(m2.MAV_CMD_DO_SET_MODE, [float(m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 12.0, 0.0, 0]) == 0
    assert v.mode == Mode.LOITER


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_a_speed_command_sets_the_airspeed_in_the_modes_the_autopilot_takes_it(name):
    """GCS_MAVLINK_Plane::handle_command_DO_CHANGE_SPEED takes it only in AUTO (or guided) and refuses one that
    changes nothing; PX4's navigator takes it in any mode and acknowledges every one ACCEPTED."""
    autopilot = autopilot_named(name)
    v = flying([(5000.0, 0.0)], autopilot)
    v.run_for(5.0)
    cruise = v.state.airspeed
    assert v.command(m2.MAV_CMD_DO_CHANGE_SPEED, [0.0, cruise - 4.0, -1.0, 0.0]) == m2.MAV_RESULT_ACCEPTED
    v.run_for(5.0)
    assert v.state.airspeed == pytest.approx(cruise - 4.0, abs=0.01)  # 3 m/s^2: there in 1.3 s
    idle = v.command(m2.MAV_CMD_DO_CHANGE_SPEED, [0.0, -1.0, -1.0, 0.0])
    assert idle == (m2.MAV_RESULT_FAILED if name == "ardupilot" else m2.MAV_RESULT_ACCEPTED)
    v.command(m2.MAV_CMD_DO_SET_MODE, list(autopilot.set_mode_params(Mode.LOITER)) + [0.0])
    assert v.mode == Mode.LOITER
    in_loiter = v.command(m2.MAV_CMD_DO_CHANGE_SPEED, [0.0, cruise, -1.0, 0.0])
    assert in_loiter == (m2.MAV_RESULT_FAILED if name == "ardupilot" else m2.MAV_RESULT_ACCEPTED)


# ------------------------------------------------------------------------------------------- repeatability


def _drain(conn, into: list) -> None:
    while (msg := conn.recv_msg()) is not None:
        into.append(msg)


def _flown_stream(gcs, port, *, tube_s, start_after_s, seed=5):
    """Fly a square synchronously (no thread): ``tube_s`` simulated seconds in the tube, then armed and AUTO (which
    launches), MISSION_START ``start_after_s`` later. Returns what the ground station received from the launch on,
    as (ms since the launch, type, fields) with the launch = the first GLOBAL_POSITION_INT moving."""
    vehicle = SimulatedVehicle(VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), seed=seed,
                                             flight=FlightParams(wind_east=4.0, wind_north=-2.0, gust_sigma=1.5)))
    vehicle.open()
    received: list = []
    try:
        peer = Peer(255, 190, 0)
        items = mission_items(SQUARE)
        vehicle.handle_message(m2.MAVLink_mission_count_message(1, 1, len(items), 0), peer)
        for item in items:
            vehicle.handle_message(item, peer)
        vehicle.run_for(tube_s)
        _drain(gcs, [])
        assert vehicle.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0]) == 0
        assert vehicle.command(m2.MAV_CMD_DO_SET_MODE, [float(m2.MAV_MODE_FLAG_AUTO_ENABLED), 0, 0, 0]) == 0
        assert vehicle.flying
        vehicle.run_for(start_after_s)
        assert vehicle.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0]) == 0
        for _ in range(60):  # one simulated second at a time, read in between: no socket buffer fills
            vehicle.run_for(1.0)
            _drain(gcs, received)
    finally:
        vehicle.close()
    launch = next(m.time_boot_ms for m in received if m.get_type() == "GLOBAL_POSITION_INT" and (m.vx or m.vy))
    stream, last_ms = [], None
    for msg in received:
        kind = msg.get_type()
        if kind in ("GLOBAL_POSITION_INT", "ATTITUDE"):
            last_ms = msg.time_boot_ms
        if last_ms is None or not launch <= last_ms < launch + 50_000:  # 50 s of flight: the square and more
            continue
        if kind == "GLOBAL_POSITION_INT":
            stream.append((msg.time_boot_ms - launch, kind, msg.lat, msg.lon, msg.vx, msg.vy))
        elif kind == "ATTITUDE":
            stream.append((msg.time_boot_ms - launch, kind, msg.roll))
        elif kind == "MISSION_ITEM_REACHED":
            stream.append((last_ms - launch, kind, msg.seq))
    return stream


def test_a_seeded_flight_shows_the_same_telemetry_whenever_it_was_started(gcs_udp):
    """Wind, gusts and a fixed seed: launched after 3.36 s or 5 s in the tube, started at once or 0.46 s after the
    switch to AUTO, the ground station sees the same messages at the same times after the launch, to the bit.
    (Streams restart at the launch; a MISSION_START while the mission runs does not restart its guidance.)"""
    port, gcs = gcs_udp
    first = _flown_stream(gcs, port, tube_s=3.36, start_after_s=0.0)
    second = _flown_stream(gcs, port, tube_s=5.0, start_after_s=0.46)
    other_seed = _flown_stream(gcs, port, tube_s=5.0, start_after_s=0.0, seed=6)
    reached = [row[2] for row in first if row[1] == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 3]
    assert [row[0] for row in first if row[1] == "GLOBAL_POSITION_INT"][:3] == [0, 100, 200]
    assert first == second
    assert first != other_seed  # the gusts are the seed's


def _tube_telemetry_losses(*, lead_s, read_for_s=1.5, per_message_s=0.002):
    """Messages lost by a slow ground station (``per_message_s`` a message, a small socket buffer, TIMESYNC
    answered) reading a vehicle at full speed paced with ``lead_s`` (None: unpaced); and how far it got."""
    import socket as sockets

    port = free_port()
    gcs = open_link(f"udpin:127.0.0.1:{port}", 255, 190, None)
    try:
        gcs.port.setsockopt(sockets.SOL_SOCKET, sockets.SO_RCVBUF, 32768)
        with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}", speedup=0.0, consumer_lead_s=lead_s)) as vehicle:
            deadline = time.monotonic() + read_for_s
            while time.monotonic() < deadline:
                msg = gcs.recv_match(blocking=True, timeout=0.05)
                if msg is not None and msg.get_type() == "TIMESYNC" and msg.tc1 == 0:
                    gcs.mav.timesync_send(1, msg.ts1)
                time.sleep(per_message_s)
            sim_time = vehicle.sim_time
        return gcs.mav_loss, sim_time
    finally:
        gcs.close()


def test_a_vehicle_paced_by_timesync_never_outruns_a_slow_ground_station():
    """At full speed a ground station reading 500 messages a second through a 32 KiB socket buffer loses most of
    the telemetry; paced to 1 s ahead of the last TIMESYNC echo the vehicle slows to the reader's pace and loses
    nothing (and still flies tens of simulated seconds)."""
    lost_unpaced, _ = _tube_telemetry_losses(lead_s=None)
    lost_paced, sim_paced = _tube_telemetry_losses(lead_s=1.0)
    assert lost_unpaced > 100
    assert lost_paced == 0
    assert sim_paced > 10.0  # 1.5 s of reading at ~26 messages a simulated second


def test_timesync_requests_are_answered_with_the_simulated_time(gcs_udp):
    port, gcs = gcs_udp
    with SimulatedVehicle(config(f"udpout:127.0.0.1:{port}", speedup=10.0)):
        assert recv(gcs, ["HEARTBEAT"]) is not None
        gcs.mav.timesync_send(0, 123456789)
        reply = recv(gcs, ["TIMESYNC"], condition=lambda m: m.ts1 == 123456789)
    assert reply is not None and reply.tc1 > 0
