"""The vehicle under hostile input: junk datagrams, items that cannot be flown, errors in a step, the ground,
a clear of the mission being flown. Nothing stops it, nothing invalid is stored, it says what happened."""
import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as m2

from sitl_support import HOME, command, mission_items, recv, upload
from mavlink_mission.autopilots import FlightMode, autopilot_named
from sitl_bridge.mission_server import Peer
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig, open_link

PEER = Peer(255, 190, 0)


def _load(vehicle, items):
    """Upload ``items`` synchronously; the vehicle's MISSION_ACK (its last one)."""
    outs = vehicle.handle_message(m2.MAVLink_mission_count_message(1, 1, len(items), 0), PEER)
    for item in items:
        outs += vehicle.handle_message(item, PEER)
    acks = [o.message for o in outs if o.message.get_type() == "MISSION_ACK"]
    return acks[-1] if acks else None


def _fly(vehicle):
    assert vehicle.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0]) == m2.MAV_RESULT_ACCEPTED
    assert vehicle.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0]) == m2.MAV_RESULT_ACCEPTED


def _item(seq, command, p1=0.0, p2=0.0, frame=m2.MAV_FRAME_MISSION, z=0.0):
    return m2.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, p1, p2, 0.0, 0.0, 0, 0, z, 0)


def test_junk_datagrams_do_not_swallow_the_commands_of_other_senders():
    with SimulatedVehicle(VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0",), speedup=20.0)) as vehicle:
        port = vehicle.local_ports[0]
        gcs = open_link(f"udpout:127.0.0.1:{port}", 255, 190, None)
        junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            answered = 0
            for _ in range(20):
                junk.sendto(b"\xfd\xff\x00", ("127.0.0.1", port))  # announces a 255-byte frame
                answered += command(gcs, m2.MAV_CMD_REQUEST_MESSAGE, float(m2.MAVLINK_MSG_ID_HOME_POSITION),
                                    timeout=1.0) == m2.MAV_RESULT_ACCEPTED
        finally:
            junk.close()
            gcs.close()
    assert answered == 20
    assert vehicle.bad_frames >= 0 and vehicle.errors == 0


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e30])
def test_jumps_and_speed_changes_with_impossible_params_never_crash_the_vehicle(name, bad):
    autopilot = autopilot_named(name)
    vehicle = SimulatedVehicle(VehicleConfig(home=HOME, autopilot=autopilot))
    items = mission_items([(300.0, 0.0), (300.0, 300.0)], home_row=autopilot.home_at_seq0)
    n = len(items)
    items += [_item(n, m2.MAV_CMD_DO_CHANGE_SPEED, bad, bad), _item(n + 1, m2.MAV_CMD_DO_JUMP, bad, bad)]
    items.append(mission_items([(0.0, 300.0)], home_row=False)[0])
    items[-1].seq = n + 2
    ack = _load(vehicle, items)
    if math.isinf(bad):  # no vehicle stores an infinite param (AP_Mission's sanity_check_params)
        assert ack.type == m2.MAV_MISSION_INVALID_PARAM1 and vehicle.mission_items == ()
        return
    assert ack.type in (m2.MAV_MISSION_ACCEPTED, m2.MAV_MISSION_INVALID_PARAM1, m2.MAV_MISSION_ERROR)
    if ack.type != m2.MAV_MISSION_ACCEPTED:
        assert vehicle.mission_items == ()
        return
    _fly(vehicle)
    vehicle.run_for(80.0)
    assert vehicle.errors == 0 and vehicle.flying and vehicle.sim_time == pytest.approx(80.0)
    assert vehicle.reached[-1] == n + 2  # the jump went nowhere, the speed change was ignored, the mission went on


@pytest.mark.parametrize("lat, alt", [(95 * 10**7, 50.0), (2**31 - 1, 50.0), (473977420, math.nan)])
@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_positions_no_vehicle_flies_are_refused_with_the_param_that_is_wrong(name, lat, alt):
    autopilot = autopilot_named(name)
    vehicle = SimulatedVehicle(VehicleConfig(home=HOME, autopilot=autopilot))
    items = mission_items([(300.0, 0.0)], home_row=autopilot.home_at_seq0)
    items[-1].x, items[-1].z = lat, alt
    ack = _load(vehicle, items)
    expected = m2.MAV_MISSION_INVALID_PARAM7 if math.isnan(alt) else m2.MAV_MISSION_INVALID_PARAM5_X
    assert ack.type == expected and vehicle.mission_items == ()


def test_an_error_in_a_step_is_reported_and_the_vehicle_loiters_on(gcs_udp):
    port, gcs = gcs_udp
    with SimulatedVehicle(VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), speedup=20.0)) as v:
        assert recv(gcs, ["HEARTBEAT"]) is not None  # the vehicle's address is known from here on
        assert upload(gcs, mission_items([(3000.0, 0.0)])).type == m2.MAV_MISSION_ACCEPTED
        assert command(gcs, m2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == m2.MAV_RESULT_ACCEPTED
        assert command(gcs, m2.MAV_CMD_MISSION_START, 0.0, 0.0) == m2.MAV_RESULT_ACCEPTED

        def broken(state):
            raise ValueError("guidance is broken")

        v._follower.update = broken
        text = recv(gcs, ["STATUSTEXT"], timeout=5.0, condition=lambda m: "step error" in m.text)
        assert text is not None and "guidance is broken" in text.text
        assert text.severity == m2.MAV_SEVERITY_ERROR
        t0 = v.sim_time
        assert recv(gcs, ["HEARTBEAT"], timeout=3.0, condition=lambda m: m.custom_mode == 12) is not None  # LOITER
        assert v.sim_time > t0 and v.flying and v.errors >= 1 and v.mode == FlightMode.LOITER


def test_below_home_altitude_the_vehicle_reports_the_impact_and_disarms(gcs_udp):
    port, gcs = gcs_udp
    with SimulatedVehicle(VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), speedup=50.0,
                                        launch_altitude=30.0)) as v:
        assert recv(gcs, ["HEARTBEAT"]) is not None
        assert upload(gcs, mission_items([(2000.0, 0.0)], alt=-40.0)).type == m2.MAV_MISSION_ACCEPTED
        assert command(gcs, m2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == m2.MAV_RESULT_ACCEPTED
        assert command(gcs, m2.MAV_CMD_MISSION_START, 0.0, 0.0) == m2.MAV_RESULT_ACCEPTED
        text = recv(gcs, ["STATUSTEXT"], timeout=10.0, condition=lambda m: "Impact" in m.text)
        assert text is not None and text.severity == m2.MAV_SEVERITY_CRITICAL
        hb = recv(gcs, ["HEARTBEAT"], timeout=3.0, condition=lambda m: not m.base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None and v.crashed and not v.flying and v.state.z == 0.0
        position = recv(gcs, ["GLOBAL_POSITION_INT"])
        assert position.relative_alt == 0  # on the ground, not below it


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_a_clear_or_an_empty_upload_during_the_mission_does_what_the_firmware_does(name):
    autopilot = autopilot_named(name)
    vehicle = SimulatedVehicle(VehicleConfig(home=HOME, autopilot=autopilot))
    far = (4000.0, 0.0)
    _load(vehicle, mission_items([far, (4000.0, 400.0)], home_row=autopilot.home_at_seq0))
    _fly(vehicle)
    vehicle.run_for(10.0)
    clear = vehicle.handle_message(m2.MAVLink_mission_clear_all_message(1, 1, 0), PEER)[0].message
    vehicle.run_for(10.0)
    east = vehicle.state.x
    if name == "ardupilot":  # AP_Mission::clear refuses while the mission runs
        assert clear.type == m2.MAV_MISSION_ERROR and vehicle.mission_items
        assert east > 550.0 and abs(vehicle.state.y) < 5.0  # still on its way to the first waypoint
        empty = vehicle.handle_message(m2.MAVLink_mission_count_message(1, 1, 0, 0), PEER)[0].message
        assert empty.type == m2.MAV_MISSION_ACCEPTED and vehicle.mission_items == ()
        vehicle.run_for(200.0)  # truncated: the waypoint being flown is flown on and never completes
        passes = [p for p in vehicle.reached]
        assert passes == [] and math.hypot(vehicle.state.x - far[0], vehicle.state.y) < 400.0
    else:  # PX4 clears, and a flying vehicle without a mission loiters
        assert clear.type == m2.MAV_MISSION_ACCEPTED and vehicle.mission_items == ()
        vehicle.run_for(60.0)
        assert vehicle.state.x < east + 200.0 and vehicle.reached == []


def test_the_track_is_kept_only_when_asked_and_then_only_its_newest_steps():
    def flown(limit):
        vehicle = SimulatedVehicle(VehicleConfig(home=HOME, track_limit=limit))
        _load(vehicle, mission_items([(3000.0, 0.0)]))
        _fly(vehicle)
        vehicle.run_for(20.0)
        return vehicle.flown_track
    assert flown(0) == []
    track = flown(100)
    assert len(track) == 100 and track[-1].time == pytest.approx(20.0) and track[0].time == pytest.approx(18.02)


def test_a_fast_upload_neither_slows_nor_speeds_the_simulated_clock():
    """Messages are handled the moment they arrive, between steps; the clock is paced by the wall alone."""
    from gcs_planner import link as gcs_link
    from mavlink_mission.item import MissionItem

    waypoints = [MissionItem(seq=i, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=m2.MAV_CMD_NAV_WAYPOINT,
                             x=473977418 + 91 * i, y=85455939 - 37 * i, z=50.0 + i % 40) for i in range(1000)]
    speedup = 20.0
    with SimulatedVehicle(VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0",), speedup=speedup,
                                        mission_capacity=2000)) as v:
        with gcs_link.connect(f"udpout:127.0.0.1:{v.local_ports[0]}", timeout_s=5) as gcs:
            wall0, sim0 = time.monotonic(), v.sim_time
            result = gcs.upload_and_verify(waypoints)
            wall, sim = time.monotonic() - wall0, v.sim_time - sim0
    assert 1000 / (result.upload.duration_s + result.downloaded.duration_s) > 500  # items/s (the bench: ~4500)
    assert sim == pytest.approx(speedup * wall, rel=0.1, abs=0.1)
