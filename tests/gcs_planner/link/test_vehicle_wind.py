"""The wind a vehicle reports: WIND (ArduPilot) and WIND_COV (NED), converted both ways, from the simulated
vehicle of both personalities (an estimate: the truth plus its seeded error, never the truth itself)."""
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.link import connect
from gcs_planner.link.vehicle_wind import read_vehicle_wind, wind_of_message
from loopback import free_port
from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.wind import Wind
from sitl_bridge import telemetry
from sitl_bridge.flight_model import FlightParams
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig, estimated_wind


def test_wind_says_where_it_comes_from_and_wind_cov_where_the_air_goes_in_ned():
    # a westerly (from 270) at 8 m/s: the air moves east
    assert wind_of_message(m2.MAVLink_wind_message(-90.0, 8.0, 0.0)) == Wind(8.0, 270.0)
    from_ne = wind_of_message(m2.MAVLink_wind_cov_message(0, 0.0, 8.0, 0.0, 0, 0, math.nan, 0, 0))  # y is east
    assert from_ne.speed_m_s == pytest.approx(8.0) and from_ne.from_deg == pytest.approx(270.0)
    northerly = wind_of_message(m2.MAVLink_wind_cov_message(0, -5.0, 0.0, 0.0, 0, 0, math.nan, 0, 0))
    assert northerly.from_deg == pytest.approx(0.0) and northerly.speed_m_s == pytest.approx(5.0)
    assert wind_of_message(m2.MAVLink_wind_cov_message(0, math.nan, math.nan, 0.0, 0, 0, 0, 0, 0)) is None


@pytest.mark.parametrize("east, north", [(7.0, 0.0), (0.0, -4.0), (-3.0, 6.0), (5.0, 5.0)])
def test_the_vehicle_messages_carry_its_estimate_both_ways(east, north):
    assert wind_of_message(telemetry.wind(east, north)) == pytest.approx(Wind.from_east_north(east, north))
    got = wind_of_message(telemetry.wind_cov(east, north, 1.0, 0.5)).east_north_m_s
    assert got == pytest.approx((east, north))


def test_the_estimate_is_the_truth_plus_a_seeded_error():
    truth = (8.0, -3.0)
    exact = estimated_wind(*truth, (0.0, 0.0), np.random.default_rng(1))
    assert exact == pytest.approx(truth)
    a = estimated_wind(*truth, (0.5, 5.0), np.random.default_rng(1))
    b = estimated_wind(*truth, (0.5, 5.0), np.random.default_rng(1))
    c = estimated_wind(*truth, (0.5, 5.0), np.random.default_rng(2))
    assert a == b and a != c and a != pytest.approx(truth)
    assert math.dist(a, truth) < 3.0  # within a few sigma


@pytest.mark.timeout(30)
@pytest.mark.parametrize("autopilot, sends_wind", [(ARDUPLANE, True), (PX4_FIXED_WING, False)])
def test_the_simulated_vehicle_reports_its_estimate(autopilot, sends_wind):
    truth = Wind(10.0, 90.0)
    east, north = truth.east_north_m_s
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(-35.36, 149.16, 584.0), endpoints=(f"udpout:127.0.0.1:{port}",),
                           speedup=20.0, autopilot=autopilot, seed=3, flight=FlightParams(wind_east=east, wind_north=north))
    with SimulatedVehicle(config), connect(f"udpin:127.0.0.1:{port}", timeout_s=5.0) as link:
        estimate = read_vehicle_wind(link.connection, link.info.system_id, 5.0)
        seen = set()
        deadline = time.monotonic() + 1.0  # 1 Hz streams, 20x: every stream several times over
        while time.monotonic() < deadline:
            msg = link.connection.recv_match(type=["WIND", "WIND_COV"], blocking=True, timeout=0.2)
            if msg is not None:
                seen.add(msg.get_type())
    assert estimate is not None and estimate != truth
    assert abs(estimate.speed_m_s - truth.speed_m_s) < 2.5
    assert abs(math.remainder(estimate.from_deg - truth.from_deg, 360.0)) < 25.0
    assert seen == ({"WIND", "WIND_COV"} if sends_wind else {"WIND_COV"})  # PX4 sends only WIND_COV
