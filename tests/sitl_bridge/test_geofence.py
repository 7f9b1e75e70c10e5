"""The simulated vehicle enforces its stored fence: FENCE_STATUS and STATUSTEXT as each firmware reports a breach,
then its fence action. Breach times are checked against the vehicle's own flown track (where it crossed the
boundary, found here from the track), not against the fence module."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING, FlightMode, autopilot_named
from mavlink_mission.fence import FenceZone
from mavlink_mission.geodesy import enu_to_geodetic
from mavlink_mission.item import MissionItem, item_to_message
from sitl_bridge.cli import build_parser, config_from_args
from sitl_bridge.geofence import FenceMonitor
from sitl_bridge.mission_server import Peer
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig
from sitl_support import HOME, mission_items

PEER = Peer(255, 190, 0)
EAST_LIMIT_M = 300.0
SQUARE = [(-200.0, -200.0), (EAST_LIMIT_M, -200.0), (EAST_LIMIT_M, 200.0), (-200.0, 200.0)]


def _fence_item(seq, command, east, north, param1):
    lat, lon, _ = enu_to_geodetic(east, north, 0.0, HOME)
    return MissionItem(seq=seq, frame=m2.MAV_FRAME_GLOBAL, command=command, autocontinue=0, param1=param1,
                       x=round(float(lat) * 1e7), y=round(float(lon) * 1e7), mission_type=m2.MAV_MISSION_TYPE_FENCE)


def square_fence():
    return [_fence_item(i, m2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, e, n, 4.0) for i, (e, n) in enumerate(SQUARE)]


def _upload(vehicle, items, mission_type=m2.MAV_MISSION_TYPE_MISSION):
    vehicle.handle_message(m2.MAVLink_mission_count_message(1, 1, len(items), mission_type), PEER)
    for item in items:
        vehicle.handle_message(item if not isinstance(item, MissionItem) else item_to_message(item, 1, 1), PEER)


def flying_east(autopilot=ARDUPLANE, fence=None, action="report"):
    """A vehicle with ``fence`` stored and a mission east to 3000 m, armed and started; sent messages captured."""
    vehicle = SimulatedVehicle(VehicleConfig(home=HOME, autopilot=autopilot, fence_action=action,
                                             track_limit=100_000))
    sent = []
    vehicle._send_all = sent.append  # synchronous use: no endpoints, keep what the vehicle sends
    _upload(vehicle, mission_items([(3000.0, 0.0)], home_row=autopilot.home_at_seq0))
    _upload(vehicle, fence if fence is not None else square_fence(), m2.MAV_MISSION_TYPE_FENCE)
    assert vehicle.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0]) == 0
    assert vehicle.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0]) == 0
    return vehicle, sent


def _crossing_time(vehicle, east_m):
    """Simulated time the flown track first passed ``east_m`` east of home."""
    return next(p.time for p in vehicle.flown_track if p.x > east_m)


def _of(sent, kind):
    return [m for m in sent if m.get_type() == kind]


def test_monitor_counts_breaches_at_its_check_interval():
    zone = FenceZone(1, True, (0, 1, 2, 3), vertices_m=np.array(SQUARE))
    monitor = FenceMonitor((zone,), ARDUPLANE.fence_rules)
    assert monitor.check(0.0, 0.0, 0.0) is None  # inside: no change
    assert monitor.check(0.1, 350.0, 0.0) is None  # outside, but the next check is due at 1/3 s
    change = monitor.check(1.0 / 3.0, 350.0, 0.0)
    assert change.breached and change.text == "Polygon fence breached" and change.severity == m2.MAV_SEVERITY_NOTICE
    assert change.notify and monitor.breach_count == 1 and monitor.breach_time_ms == 333
    assert monitor.check(1.0, 350.0, 0.0) is None  # still outside: one breach
    cleared = monitor.check(2.0, 0.0, 0.0)
    assert not cleared.breached and cleared.text == "Fence breach cleared"
    again = monitor.check(2.5, 0.0, 250.0)
    assert again.breached and monitor.breach_count == 2 and monitor.breach_time_ms == 2500
    status = monitor.status()
    assert (status.breach_status, status.breach_count, status.breach_type, status.breach_time) == (
        1, 2, m2.FENCE_BREACH_BOUNDARY, 2500)


@pytest.mark.parametrize("action", ["report", "rtl"])
def test_ardupilot_reports_a_breach_with_fence_status_and_statustext_then_acts(action):
    vehicle, sent = flying_east(fence=square_fence(), action=action)
    vehicle.run_for(14.0)
    crossed = _crossing_time(vehicle, EAST_LIMIT_M)
    texts = [m for m in _of(sent, "STATUSTEXT") if m.text == "Polygon fence breached"]
    assert len(texts) == 1 and texts[0].severity == m2.MAV_SEVERITY_NOTICE
    status = [m for m in _of(sent, "FENCE_STATUS") if m.breach_count == 1]
    assert status and status[0].breach_status == 1 and status[0].breach_type == m2.FENCE_BREACH_BOUNDARY
    assert 0.0 <= status[0].breach_time / 1000.0 - crossed <= ARDUPLANE.fence_rules.check_interval_s + 0.02
    assert vehicle.fence_breaches == 1
    if action == "report":
        assert vehicle.fence_breached and vehicle.mode == FlightMode.AUTO and vehicle.state.x > EAST_LIMIT_M + 50.0  # it flies on
    else:
        assert vehicle.mode == FlightMode.RTL
        vehicle.run_for(40.0)
        assert math.hypot(vehicle.state.x, vehicle.state.y) < 150.0  # turned back for home
        assert any(m.text == "Fence breach cleared" for m in _of(sent, "STATUSTEXT"))


def test_fence_status_is_streamed_while_a_fence_is_stored():
    vehicle, sent = flying_east()
    vehicle._links = [object()]  # streams are emitted only with an endpoint; the captured _send_all receives them
    vehicle.run_for(5.0)
    stream = _of(sent, "FENCE_STATUS")
    assert len(stream) >= 4 and all(m.breach_status == 0 and m.breach_count == 0 for m in stream)


def test_px4_reports_a_violation_once_with_statustext_and_no_fence_status():
    vehicle, sent = flying_east(PX4_FIXED_WING)
    vehicle.run_for(14.0)
    texts = [m for m in _of(sent, "STATUSTEXT") if "Geofence" in m.text]
    assert [(m.text, m.severity) for m in texts] == [("Geofence violation", m2.MAV_SEVERITY_CRITICAL)]
    assert _of(sent, "FENCE_STATUS") == []
    assert vehicle.fence_breaches == 1


def _two_circles():
    """Two overlapping inclusion circles holding home: 200 m about home, 250 m about a point 200 m east."""
    return [_fence_item(0, m2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 200.0),
            _fence_item(1, m2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 200.0, 0.0, 250.0)]


@pytest.mark.parametrize("name, leaves_at", [("ardupilot", 200.0), ("px4", 450.0)])
def test_several_inclusion_zones_intersect_on_ardupilot_and_unite_on_px4(name, leaves_at):
    vehicle, sent = flying_east(autopilot_named(name), fence=_two_circles())
    vehicle.run_for(25.0)
    crossed = _crossing_time(vehicle, leaves_at)
    rules = autopilot_named(name).fence_rules
    assert vehicle.fence_breaches == 1
    breach_text = [m for m in _of(sent, "STATUSTEXT") if m.text == rules.breach_text]
    assert len(breach_text) == 1
    # the breach is reported within one check interval of crossing the boundary that matters on that firmware
    assert vehicle._fence.breach_time_ms / 1000.0 - crossed == pytest.approx(rules.check_interval_s / 2,
                                                                             abs=rules.check_interval_s / 2 + 0.02)


def test_an_exclusion_circle_crossed_is_one_breach_cleared_on_leaving():
    keepout = [_fence_item(0, m2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 600.0, 0.0, 100.0)]
    vehicle, sent = flying_east(fence=keepout)
    vehicle.run_for(30.0)
    texts = [m.text for m in _of(sent, "STATUSTEXT")]
    assert texts == ["Polygon fence breached", "Fence breach cleared"]
    entered, left = _crossing_time(vehicle, 500.0), _crossing_time(vehicle, 700.0)
    assert vehicle.fence_breaches == 1 and not vehicle.fence_breached
    assert entered <= vehicle._fence.breach_time_ms / 1000.0 <= entered + 0.36 < left


@pytest.mark.parametrize("action, enabled", [("report", False), ("rtl", True)])
def test_sys_status_geofence_bits_with_a_fence(action, enabled):
    vehicle, _ = flying_east(action=action)
    fence = m2.MAV_SYS_STATUS_GEOFENCE
    before = vehicle._build(m2.MAVLINK_MSG_ID_SYS_STATUS)
    assert before.onboard_control_sensors_present & fence
    assert bool(before.onboard_control_sensors_enabled & fence) == enabled  # AC_Fence: report-only is not enabled
    assert before.onboard_control_sensors_health & fence
    vehicle.run_for(14.0)
    if action == "report":
        assert not vehicle._build(m2.MAVLINK_MSG_ID_SYS_STATUS).onboard_control_sensors_health & fence


def test_a_malformed_fence_is_not_enforced_and_the_vehicle_says_so():
    broken = square_fence()[:3]  # a 4-vertex polygon with 3 vertices
    vehicle, sent = flying_east(fence=broken)
    vehicle.run_for(14.0)
    assert vehicle.fence_breaches == 0
    assert any(m.text.startswith("Fence invalid: fence item 0") for m in _of(sent, "STATUSTEXT"))


def test_fence_action_option():
    args = build_parser().parse_args(["--connect", "udpout:127.0.0.1:14550", "--home", "47.4,8.5,488",
                                      "--fence-action", "rtl"])
    assert config_from_args(args).fence_action == "rtl"
    default = build_parser().parse_args(["--connect", "udpout:127.0.0.1:14550", "--home", "47.4,8.5,488"])
    assert config_from_args(default).fence_action == "report"
    with pytest.raises(ValueError, match="fence_action"):
        SimulatedVehicle(VehicleConfig(home=HOME, fence_action="land"))
