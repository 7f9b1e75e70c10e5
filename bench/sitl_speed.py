"""How fast the simulated vehicle runs: simulated seconds per wall second.

    python bench/sitl_speed.py

1. as fast as possible, synchronous, no endpoints (pure model + guidance + mission logic);
2. threaded, as fast as possible (speedup 0), streaming telemetry to one loopback UDP endpoint;
3. threaded with --speedup 100 requested: the achieved ratio should be ~100.
Prints one line per case. Not a test: timings depend on the machine.
"""
from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as m2

from mavlink_mission.geodesy import EnuOrigin
from sitl_bridge.mission_server import Peer
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

HOME = EnuOrigin(47.397742, 8.545594, 488.0)
SQUARE = [(600.0, 0.0), (600.0, 600.0), (0.0, 600.0), (0.0, 0.0)]


def load_and_start(vehicle: SimulatedVehicle) -> None:
    peer = Peer(255, 190, 0)
    vehicle.handle_message(m2.MAVLink_mission_count_message(1, 1, len(SQUARE), 0), peer)
    for i, (e, n) in enumerate(SQUARE):
        lat, lon, _ = HOME.point_to_geodetic(e, n, 100.0)
        vehicle.handle_message(m2.MAVLink_mission_item_int_message(
            1, 1, i, 6, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 100.0, 0), peer)
    vehicle.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0])
    vehicle.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0])


def synchronous(sim_seconds: float = 120.0) -> float:
    v = SimulatedVehicle(VehicleConfig(home=HOME))
    load_and_start(v)
    t0 = time.perf_counter()
    v.run_for(sim_seconds, poll_network=False)
    return sim_seconds / (time.perf_counter() - t0)


def threaded(speedup: float, wall_seconds: float = 3.0) -> float:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))  # the telemetry sink holds its port; the vehicle sends to it
    port = sink.getsockname()[1]
    v = SimulatedVehicle(VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), speedup=speedup))
    load_and_start(v)
    with v:
        time.sleep(0.5)  # let the thread start before measuring
        s0, t0 = v.sim_time, time.perf_counter()
        time.sleep(wall_seconds)
        ratio = (v.sim_time - s0) / (time.perf_counter() - t0)
    sink.close()
    return ratio


if __name__ == "__main__":
    print(f"synchronous, no endpoints:        {synchronous():8.0f} x real time")
    print(f"threaded, speedup 0 (max), 1 UDP: {threaded(0.0):8.0f} x real time")
    print(f"threaded, speedup 100 requested:  {threaded(100.0):8.1f} x real time")
